//! The SPD "balls" scene (Eric Haines's sphereflake) at any size factor.
//!
//! Written from the published description of the Standard Procedural Databases generator
//! (public domain): a sphere of radius ½ at the origin sprouts 9 children of a third of
//! its radius, touching it, in three rings of three around the direction it grew in; each
//! child does the same, down to the size factor. The scene adds SPD's floor square, its
//! three lights, its view and its two materials. Size factor *n* gives Σₖ₌₀ⁿ 9ᵏ spheres:
//! 1 → 10, 2 → 91, 3 → 820, 4 → 7381.

use glam::DVec3;

use crate::nff;
use crate::scene::{Camera, Light, Scene, Shape, Surface};

/// Largest size factor [`balls`] generates (7 gives 5 380 840 spheres).
pub const MAX_SIZE_FACTOR: u32 = 7;

/// Why the generator refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SpdError {
    /// The size factor is above [`MAX_SIZE_FACTOR`].
    #[error("size factor {0} is too large: at most {MAX_SIZE_FACTOR}")]
    TooLarge(u32),
}

/// Number of spheres of the sphereflake at a size factor: Σₖ₌₀ⁿ 9ᵏ.
pub fn balls_sphere_count(size_factor: u32) -> u64 {
    (0..=size_factor).fold(0u64, |acc, k| acc.saturating_add(9u64.saturating_pow(k)))
}

/// The rotation of `v` by `angle` radians about the unit vector `axis` (right-handed).
fn rotate(v: DVec3, axis: DVec3, angle: f64) -> DVec3 {
    let (s, c) = angle.sin_cos();
    v * c + axis.cross(v) * s + axis * axis.dot(v) * (1.0 - c)
}

/// The nine unit directions, relative to a parent growing along +z, in which children
/// sit: three rings of three, each ring a copy of the first turned by 120° about z.
fn child_directions() -> [DVec3; 9] {
    let h = std::f64::consts::FRAC_1_SQRT_2;
    // One group of three before it is tilted: the unit directions along (1,1,0),
    // (1,0,−1) and (0,1,−1). Tilting them by asin(2/√6) about the (1,−1,0) diagonal puts
    // the first at height √(2/3) (54.7° up) and the other two on the equator; the three
    // copies turned by 120° give six children around the parent's equator, 60° apart,
    // and three above it.
    let ring = [
        DVec3::new(h, h, 0.0),
        DVec3::new(h, 0.0, -h),
        DVec3::new(0.0, h, -h),
    ];
    let tilt_axis = DVec3::new(1.0, -1.0, 0.0).normalize();
    let tilt = (2.0 / 6.0f64.sqrt()).asin();
    let ring = ring.map(|d| rotate(d, tilt_axis, tilt));
    let mut out = [DVec3::ZERO; 9];
    for k in 0..3 {
        let turn = k as f64 * 2.0 * std::f64::consts::PI / 3.0;
        for (j, d) in ring.iter().enumerate() {
            out[k * 3 + j] = rotate(*d, DVec3::Z, turn);
        }
    }
    out
}

/// Maps a direction given relative to +z into the frame of a parent growing along `dir`.
fn orient(v: DVec3, dir: DVec3) -> DVec3 {
    if dir.z >= 0.9999 {
        v
    } else if dir.z <= -0.9999 {
        // Half a turn about y.
        DVec3::new(-v.x, v.y, -v.z)
    } else {
        let axis = DVec3::Z.cross(dir).normalize();
        rotate(v, axis, dir.z.clamp(-1.0, 1.0).acos())
    }
}

/// Child radius over parent radius.
const RATIO: f64 = 1.0 / 3.0;

fn grow(
    scene: &mut Scene,
    surface: usize,
    dirs: &[DVec3; 9],
    depth: u32,
    center: DVec3,
    radius: f64,
    dir: DVec3,
) {
    // The surface index is valid by construction, so `add_object` cannot fail.
    let _ = scene.add_object(surface, Shape::Sphere { center, radius });
    if depth == 0 {
        return;
    }
    // A child of radius r/3 touches its parent when its centre is r·(1 + 1/3) away.
    let dist = radius * (1.0 + RATIO);
    for d in dirs {
        let child_dir = orient(*d, dir);
        grow(
            scene,
            surface,
            dirs,
            depth - 1,
            center + child_dir * dist,
            radius * RATIO,
            child_dir,
        );
    }
}

/// SPD's Phong exponent for a highlight that falls to half strength at `angle` degrees.
fn phong_power(angle_deg: f64) -> f64 {
    let a = angle_deg.to_radians();
    if a <= 0.0 {
        100_000.0
    } else if a >= std::f64::consts::FRAC_PI_2 {
        1.0
    } else {
        0.5f64.ln() / a.cos().ln()
    }
}

/// The sphereflake scene at a size factor.
///
/// Object 1 is the floor square; the spheres follow depth first, the big one (object 2)
/// first. View, lights, colours and materials are SPD's: eye (2.1, 1.3, 1.7) looking at
/// the origin with z up and a 45° field, lights at (4, 3, 2), (1, −4, 4), (−3, 1, 5), a
/// sky-blue background, a beige diffuse floor and mirrored spheres (kd 0.5, ks 0.5,
/// highlight half-angle 37°).
pub fn balls(size_factor: u32) -> Result<Scene, SpdError> {
    if size_factor > MAX_SIZE_FACTOR {
        return Err(SpdError::TooLarge(size_factor));
    }
    let mut scene = Scene::new(Camera {
        from: DVec3::new(2.1, 1.3, 1.7),
        at: DVec3::ZERO,
        up: DVec3::Z,
        angle: 45.0,
        hither: 0.01,
        resolution: (512, 512),
    });
    scene.background = DVec3::new(0.078, 0.361, 0.753);
    for p in [
        DVec3::new(4.0, 3.0, 2.0),
        DVec3::new(1.0, -4.0, 4.0),
        DVec3::new(-3.0, 1.0, 5.0),
    ] {
        scene.lights.push(Light { position: p });
    }

    // The flake fits in a sphere of radius 1 about the origin; the floor is a 24×24
    // square half a radius below its centre.
    let radius = 1.0;
    let floor = scene.add_surface(Surface {
        color: DVec3::new(1.0, 0.75, 0.33),
        kd: 0.8,
        ks: 0.0,
        shine: phong_power(0.0),
        kt: 0.0,
        ior: 1.0,
    });
    let (e, z) = (12.0 * radius, -radius / 2.0);
    let _ = scene.add_object(
        floor,
        Shape::Polygon {
            vertices: vec![
                DVec3::new(e, e, z),
                DVec3::new(-e, e, z),
                DVec3::new(-e, -e, z),
                DVec3::new(e, -e, z),
            ],
        },
    );

    let shiny = scene.add_surface(Surface {
        color: DVec3::new(1.0, 0.9, 0.7),
        kd: 0.5,
        ks: 0.5,
        shine: phong_power(37.0),
        kt: 0.0,
        ior: 1.0,
    });
    let dirs = child_directions();
    scene
        .objects
        .reserve(balls_sphere_count(size_factor) as usize);
    grow(
        &mut scene,
        shiny,
        &dirs,
        size_factor,
        DVec3::ZERO,
        radius / 2.0,
        DVec3::Z,
    );
    Ok(scene)
}

/// The sphereflake as NFF text, background first as SPD v3 writes it, with a header
/// comment. Reading it back with [`crate::nff::parse_str`] gives [`balls`] exactly.
pub fn balls_nff(size_factor: u32) -> Result<String, SpdError> {
    let scene = balls(size_factor)?;
    let (s, _, p, _) = scene.counts();
    let mut out = format!(
        "# SPD balls (sphereflake), size factor {size_factor}: {s} spheres, {p} polygon, \
         3 lights\n# generated by ppds-host spd::balls_nff\n"
    );
    out.push_str(&nff::write_with(&scene, true));
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn directions_six_on_the_equator_three_above() {
        let d = child_directions();
        for v in d {
            assert!((v.length() - 1.0).abs() < 1e-12);
        }
        let equator = d.iter().filter(|v| v.z.abs() < 1e-12).count();
        let above = d
            .iter()
            .filter(|v| (v.z - (2.0f64 / 3.0).sqrt()).abs() < 1e-12)
            .count();
        assert_eq!((equator, above), (6, 3), "{d:?}");
    }

    #[test]
    fn children_touch_their_parent() {
        let s = balls(1).unwrap();
        let Shape::Sphere {
            center: c0,
            radius: r0,
        } = s.objects[1].shape
        else {
            panic!()
        };
        for o in &s.objects[2..] {
            let Shape::Sphere { center, radius } = o.shape else {
                panic!()
            };
            assert!(((center - c0).length() - (r0 + radius)).abs() < 1e-12);
            assert!((radius - r0 / 3.0).abs() < 1e-15);
        }
    }
}
