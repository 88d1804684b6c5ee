//! The reference renderer against values worked out by hand from `docs/ray-tracer.md`.

use glam::DVec3;
use ppds_host::image::{channel_to_u8, PixelFormat};
use ppds_host::nff;
use ppds_host::reference::{render, Options, Ray, Renderer};
use ppds_host::scene::Scene;
use ppds_host::spd;

fn scene(text: &str) -> Scene {
    match nff::parse_str(text, "test.nff") {
        Ok(p) => p.scene,
        Err(e) => panic!("{e}"),
    }
}

/// Odd sizes put a pixel centre exactly on the view axis: pixel (32, 24) of 65×49.
const W: u32 = 65;
const H: u32 = 49;

fn renderer(text: &str) -> Renderer {
    Renderer::new(&scene(text), W, H, &Options::default())
}

fn rgb8(c: DVec3) -> [u8; 3] {
    [channel_to_u8(c.x), channel_to_u8(c.y), channel_to_u8(c.z)]
}

const HEAD_ON: &str = "v from 0 0 10 at 0 0 0 up 0 1 0 angle 30 hither 1 resolution 65 49\n";

#[test]
fn sphere_lit_head_on() {
    // Eye ray (0,0,-1) from (0,0,10) hits the unit sphere at (0,0,1), t = 9; N = L = +z,
    // N·L = 1, one light so brightness 1, no highlight (shine 0):
    // colour = kd·(r,g,b) = 0.8·(1, 0.5, 0.25) = (0.8, 0.4, 0.2)
    // → floor(255·c + 0.5) = (204, 102, 51); grey = (77·204 + 150·102 + 29·51 + 128) >> 8 = 127.
    let r = renderer(&format!(
        "{HEAD_ON}b 0 0 0\nl 0 0 10\nf 1 0.5 0.25 0.8 0 0 0 1\ns 0 0 0 1\n"
    ));
    let ray = r.primary_ray(32, 24);
    assert_eq!(ray.dir, DVec3::new(0.0, 0.0, -1.0));
    let hit = r.nearest(&ray).unwrap();
    assert_eq!((hit.t, hit.object_id), (9.0, 1));
    assert_eq!(r.pixel_rgb(32, 24), [204, 102, 51]);
    assert_eq!(r.pixel_grey(32, 24), 127);
    // A corner pixel misses: background.
    assert_eq!(r.pixel_rgb(0, 0), [0, 0, 0]);
}

#[test]
fn white_highlight_and_brightness() {
    // Light at (0,9,10): from P = (0,0,1), L = (0,1,1)/√2, N·L = 1/√2. Mirror direction
    // R = (0,0,1), R·L = 1/√2, shine 2 → highlight (1/√2)² = 0.5, white, not scaled by ks.
    // One light: 0.4·(1/√2)·0.5 + 0.5 = 0.641421 → 164 in every channel.
    let one = renderer(&format!(
        "{HEAD_ON}l 0 9 10\nf 0.5 0.5 0.5 0.4 0 2 0 1\ns 0 0 0 1\n"
    ));
    let c = one.trace_pixel(32, 24);
    let expect = 0.4 * 0.5f64.sqrt() * 0.5 + 0.5;
    assert!(
        (c - DVec3::splat(expect)).abs().max_element() < 1e-12,
        "{c}"
    );
    assert_eq!(one.pixel_rgb(32, 24), [164; 3]);
    // Two symmetric lights: brightness 1/√2 each, 2·0.641421/√2 = 0.907107 → 231.
    let two = renderer(&format!(
        "{HEAD_ON}l 0 9 10\nl 0 -9 10\nf 0.5 0.5 0.5 0.4 0 2 0 1\ns 0 0 0 1\n"
    ));
    assert_eq!(two.pixel_rgb(32, 24), [231; 3]);
}

const FLOOR: &str = "p 4\n-50 -50 0\n50 -50 0\n50 50 0\n-50 50 0\n";
const OBLIQUE: &str = "v from 0 -10 10 at 0 0 0 up 0 0 1 angle 30 hither 1 resolution 65 49\n";

#[test]
fn shadowed_point() {
    // The centre pixel sees the floor at the origin; the light is straight above it.
    // Unshadowed: N·L = 1, colour 0.8 → 204. A sphere between point and light (any
    // object, transparent ones too) blocks it: no ambient term, so 0 — not the grey
    // background 51.
    let lit = renderer(&format!(
        "{OBLIQUE}b 0.2 0.2 0.2\nl 0 0 20\nf 1 1 1 0.8 0 0 0 1\n{FLOOR}"
    ));
    assert_eq!(lit.nearest(&lit.primary_ray(32, 24)).unwrap().object_id, 1);
    assert_eq!(lit.pixel_rgb(32, 24), [204; 3]);
    for blocker in ["f 1 1 1 1 0 0 0 1", "f 1 1 1 0 0 0 1 1.5"] {
        let dark = renderer(&format!(
            "{OBLIQUE}b 0.2 0.2 0.2\nl 0 0 20\nf 1 1 1 0.8 0 0 0 1\n{FLOOR}{blocker}\ns 0 0 2 0.5\n"
        ));
        assert_eq!(
            dark.nearest(&dark.primary_ray(32, 24)).unwrap().object_id,
            1
        );
        assert_eq!(dark.pixel_rgb(32, 24), [0; 3], "{blocker}");
        assert!(dark.occluded(DVec3::ZERO, DVec3::Z, 20.0));
        // Beyond the light (t ≥ dist) does not count.
        assert!(!dark.occluded(DVec3::ZERO, DVec3::Z, 1.4));
    }
}

#[test]
fn pure_mirror() {
    // Mirror floor (kd 0, ks 1, shine 0). The centre ray hits it at the origin and is
    // reflected towards the centre of the sphere at (0,10,5).
    let text = format!(
        "v from 0 -10 5 at 0 0 0 up 0 0 1 angle 30 hither 1 resolution 65 49\n\
         b 0.2 0.4 0.6\nl 0 0 5\nf 0 0 0 0 1 0 0 1\n{FLOOR}f 1 1 1 0.8 0 0 0 1\ns 0 10 5 1\n"
    );
    let r = renderer(&text);
    // By hand: the reflected ray runs along R = (0,10,5)/√125 from the origin and meets
    // the sphere at Q = R·(√125 − 1), where N = −R; diffuse 0.8·N·L with L towards (0,0,5).
    let rr = DVec3::new(0.0, 10.0, 5.0) / 125f64.sqrt();
    let q = rr * (125f64.sqrt() - 1.0);
    let l = (DVec3::new(0.0, 0.0, 5.0) - q).normalize();
    let expect = 0.8 * (-rr).dot(l);
    let c = r.trace_pixel(32, 24);
    assert!(
        (c - DVec3::splat(expect)).abs().max_element() < 1e-9,
        "{c} vs {expect}"
    );
    assert_eq!(r.pixel_rgb(32, 24), [channel_to_u8(expect); 3]);
    // The bottom-centre pixel's reflection misses everything: exactly the background.
    assert_eq!(r.pixel_rgb(32, 48), [51, 102, 153]);
    // With the depth limit at 1 the reflection is not traced: black.
    let shallow = Renderer::new(
        &scene(&text),
        W,
        H,
        &Options {
            max_level: 1,
            ..Options::default()
        },
    );
    assert_eq!(shallow.pixel_rgb(32, 24), [0; 3]);
}

#[test]
fn depth_limit_and_minimum_weight() {
    // Two parallel mirrors; the centre ray bounces between them.
    let mirrors = |ks: f64| {
        format!(
            "{HEAD_ON}b 1 1 1\nl 3 3 5\nf 1 1 1 0 {ks} 0 0 1\n\
             p 4\n-50 -50 -1\n50 -50 -1\n50 50 -1\n-50 50 -1\n\
             p 4\n-50 -50 11\n-50 50 11\n50 50 11\n50 -50 11\n"
        )
    };
    // ks 1: levels 0..4 are traced (5 rays), level 5 returns black; nothing is lit.
    let (c, n) = renderer(&mirrors(1.0)).trace_pixel_counted(32, 24);
    assert_eq!((c, n.rays), (DVec3::ZERO, 5));
    // ks 0.05: the reflection at weight 0.05 is traced, the next (0.0025 ≤ 0.01) is not.
    let (_, n) = renderer(&mirrors(0.05)).trace_pixel_counted(32, 24);
    assert_eq!(n.rays, 2);
}

#[test]
fn refraction() {
    // A clear sphere (kt 1) in front of the background: at normal incidence the ray goes
    // straight through whatever the ior (eye ray, inside ray, outgoing ray = 3 rays) and
    // the pixel is the background. With ior 1 every ray goes straight.
    for ior in ["1", "1.5"] {
        let r = renderer(&format!(
            "{HEAD_ON}b 0.2 0.4 0.6\nl 0 0 10\nf 1 1 1 0 0 0 1 {ior}\ns 0 0 0 1\n"
        ));
        let (c, n) = r.trace_pixel_counted(32, 24);
        assert_eq!(n.rays, 3);
        assert_eq!(rgb8(c), [51, 102, 153], "ior {ior}");
    }
    let r = renderer(&format!(
        "{HEAD_ON}b 0.2 0.4 0.6\nl 0 0 10\nf 1 1 1 0 0 0 1 1\ns 0 0 0 1\n"
    ));
    for (x, y) in [(30, 22), (34, 27), (29, 24)] {
        assert_eq!(r.pixel_rgb(x, y), [51, 102, 153], "pixel {x},{y}");
    }
}

#[test]
fn camera_maps_at_to_the_image_centre() {
    let text = "v from 3 4 5 at 1 -2 0.5 up 0 0 1 angle 40 hither 1 resolution 65 49\n\
                l 0 0 9\nf 1 1 1 1 0 0 0 1\ns 1 -2 0.5 0.05\n";
    let r = renderer(text);
    let view = (DVec3::new(1.0, -2.0, 0.5) - DVec3::new(3.0, 4.0, 5.0)).normalize();
    let centre = r.primary_ray(32, 24);
    assert!((centre.dir - view).length() < 1e-15, "{}", centre.dir);
    assert_eq!(centre.origin, DVec3::new(3.0, 4.0, 5.0));
    assert_eq!(r.nearest(&centre).unwrap().object_id, 1);
    assert!(r.nearest(&r.primary_ray(32 + 4, 24)).is_none());
    assert!(r.nearest(&r.primary_ray(32, 24 - 4)).is_none());

    // x runs left to right, y top to bottom; the angle spans the image height, so the
    // top edge of the image (not the top pixel centre) is at half the angle.
    let r = renderer(&format!("{HEAD_ON}l 0 0 9\n"));
    let right = r.primary_ray(64, 24).dir;
    let top = r.primary_ray(32, 0).dir;
    assert!(right.x > 0.0 && right.y.abs() < 1e-15);
    assert!(top.y > 0.0 && top.x.abs() < 1e-15);
    let pitch = 2.0 * 15f64.to_radians().tan() / 49.0;
    assert!((top.y / -top.z - 24.0 * pitch).abs() < 1e-14);
    assert!((right.x / -right.z - 32.0 * pitch).abs() < 1e-14);

    // Even size: the four pixels round the centre are symmetric about the view axis.
    let r = Renderer::new(&scene(text), 64, 48, &Options::default());
    let sum: DVec3 = [(31, 23), (32, 23), (31, 24), (32, 24)]
        .iter()
        .map(|&(x, y)| r.primary_ray(x, y).dir)
        .sum();
    assert!((sum.normalize() - view).length() < 1e-15);
}

/// Every pixel of a 64×48 image, classified by an analytic test (`None` = too close to
/// an edge to call), must agree with the renderer's nearest hit.
fn check_silhouette(text: &str, expect: impl Fn(&Ray) -> Option<bool>) -> (usize, usize) {
    let r = Renderer::new(&scene(text), 64, 48, &Options::default());
    let (mut hits, mut checked) = (0, 0);
    for y in 0..48 {
        for x in 0..64 {
            let ray = r.primary_ray(x, y);
            if let Some(e) = expect(&ray) {
                assert_eq!(r.nearest(&ray).is_some(), e, "pixel {x},{y}");
                checked += 1;
                hits += e as usize;
            }
        }
    }
    (hits, checked)
}

/// Where the ray meets the plane z = 0.
fn on_z0(ray: &Ray) -> DVec3 {
    ray.origin + ray.dir * (-ray.origin.z / ray.dir.z)
}

const TOP_DOWN: &str =
    "v from 0.3 0.2 10 at 0.3 0.2 0 up 0 1 0 angle 60 hither 1 resolution 64 48\n\
                        l 0 0 100\nf 1 1 1 1 0 0 0 1\n";

#[test]
fn polygon_renders_where_expected() {
    // A concave L-shaped hexagon in z = 0.
    let text = format!("{TOP_DOWN}p 6\n-3 -3 0\n3 -3 0\n3 -1 0\n-1 -1 0\n-1 3 0\n-3 3 0\n");
    let (hits, checked) = check_silhouette(&text, |ray| {
        let p = on_z0(ray);
        let near = |v: f64, e: f64| (v - e).abs() < 1e-9;
        if [p.x, p.y]
            .iter()
            .any(|&v| near(v, -3.0) || near(v, 3.0) || near(v, -1.0))
        {
            return None;
        }
        let in_square = p.x.abs() < 3.0 && p.y.abs() < 3.0;
        let in_notch = p.x > -1.0 && p.y > -1.0;
        Some(in_square && !in_notch)
    });
    assert!(hits > 200 && checked == 64 * 48, "{hits} of {checked}");
}

#[test]
fn patch_renders_where_expected_with_interpolated_normals() {
    let text = format!("{TOP_DOWN}pp 3\n0 0 0 0 0 1\n4 0 0 1 0 1\n0 4 0 0 1 1\n");
    let (hits, _) = check_silhouette(&text, |ray| {
        let p = on_z0(ray);
        if p.x.abs() < 1e-9 || p.y.abs() < 1e-9 || (p.x + p.y - 4.0).abs() < 1e-9 {
            return None;
        }
        Some(p.x > 0.0 && p.y > 0.0 && p.x + p.y < 4.0)
    });
    assert!(hits > 100, "{hits}");
    // Shading uses normalize((1−β−γ)·n0 + β·n1 + γ·n2) with β = x/4, γ = y/4 here.
    let r = Renderer::new(&scene(&text), 64, 48, &Options::default());
    for (x, y) in [(40, 20), (36, 20), (34, 22)] {
        let p = on_z0(&r.primary_ray(x, y));
        let (b, g) = (p.x / 4.0, p.y / 4.0);
        assert!(b > 0.0 && g > 0.0 && b + g < 1.0);
        let n = ((1.0 - b - g) * DVec3::Z
            + b * DVec3::new(1.0, 0.0, 1.0)
            + g * DVec3::new(0.0, 1.0, 1.0))
        .normalize();
        let l = (DVec3::new(0.0, 0.0, 100.0) - p).normalize();
        let c = r.trace_pixel(x, y);
        assert!(
            (c - DVec3::splat(n.dot(l))).abs().max_element() < 1e-9,
            "{c}"
        );
    }
}

#[test]
fn cylinder_renders_where_expected() {
    // Axis along y from -3 to 3, radius 1, no caps; eye on the z axis at 10.
    let text = format!("{HEAD_ON}l 0 0 100\nf 1 1 1 1 0 0 0 1\nc\n0 -3 0 1\n0 3 0 1\n");
    let (hits, _) = check_silhouette(&text, |ray| {
        let (o, d) = (ray.origin, ray.dir);
        // Distance of the ray from the y axis, in the xz plane.
        let dist = (o.z * d.x - o.x * d.z).abs() / (d.x * d.x + d.z * d.z).sqrt();
        if (dist - 1.0).abs() < 1e-9 {
            return None;
        }
        if dist > 1.0 {
            return Some(false);
        }
        // Near root of |(o + t d)_xz| = 1, and the height there.
        let (a, b, c) = (
            d.x * d.x + d.z * d.z,
            o.x * d.x + o.z * d.z,
            o.x * o.x + o.z * o.z - 1.0,
        );
        let t = (-b - (b * b - a * c).sqrt()) / a;
        let y = o.y + t * d.y;
        let t2 = (-b + (b * b - a * c).sqrt()) / a;
        let y2 = o.y + t2 * d.y;
        if (y.abs() - 3.0).abs() < 1e-9 || (y2.abs() - 3.0).abs() < 1e-9 {
            return None;
        }
        // Through the open end the far wall can still be seen from inside.
        Some(y.abs() < 3.0 || y2.abs() < 3.0)
    });
    assert!(hits > 100, "{hits}");
}

#[test]
fn cone_hit_and_normal() {
    // Base (0,-2,0) radius 1.5, apex (0,2,0) radius 0: at y = 0 the radius is 0.75, so the
    // centre ray meets it at z = 0.75 (t = 9.25). Slope k = -1.5/4; normal ∝ (0, -k, 1).
    let r = renderer(&format!(
        "{HEAD_ON}l 0 0 10\nf 1 1 1 1 0 0 0 1\nc\n0 -2 0 1.5\n0 2 0 0\n"
    ));
    let hit = r.nearest(&r.primary_ray(32, 24)).unwrap();
    assert!((hit.t - 9.25).abs() < 1e-12, "{}", hit.t);
    let n = DVec3::new(0.0, 0.375, 1.0).normalize();
    let c = r.trace_pixel(32, 24);
    assert!((c - DVec3::splat(n.z)).abs().max_element() < 1e-12, "{c}");
}

#[test]
fn lower_object_id_wins_a_tie() {
    let red = "f 1 0 0 1 0 0 0 1\ns 0 0 0 1\n";
    let blue = "f 0 0 1 1 0 0 0 1\ns 0 0 0 1\n";
    let a = renderer(&format!("{HEAD_ON}l 0 0 10\n{red}{blue}"));
    let b = renderer(&format!("{HEAD_ON}l 0 0 10\n{blue}{red}"));
    assert_eq!(a.pixel_rgb(32, 24), [255, 0, 0]);
    assert_eq!(b.pixel_rgb(32, 24), [0, 0, 255]);
    // Also between different primitives in different parts of the hierarchy: a square
    // at z = 1 and the unit sphere both meet the centre ray at exactly t = 9.
    let square = "p 4\n-0.5 -0.5 1\n0.5 -0.5 1\n0.5 0.5 1\n-0.5 0.5 1\n";
    let sphere = "s 0 0 0 1\n";
    // Whichever comes first in the file (blue, id 41) wins over the later one (red, id 82).
    for (first, second) in [(square, sphere), (sphere, square)] {
        let mut text = format!("{HEAD_ON}l 0 0 10\nf 1 1 1 1 0 0 0 1\n");
        for i in 0..40 {
            text.push_str(&format!("s {} {} -3 0.2\n", i % 7 - 3, i / 7 - 3));
        }
        text.push_str(&format!("f 0 0 1 1 0 0 0 1\n{first}"));
        for i in 0..40 {
            text.push_str(&format!("s {} {} -5 0.2\n", i % 7 - 3, i / 7 - 3));
        }
        text.push_str(&format!("f 1 0 0 1 0 0 0 1\n{second}"));
        let r = renderer(&text);
        let ray = r.primary_ray(32, 24);
        let hit = r.nearest(&ray).unwrap();
        assert_eq!((hit.t, hit.object_id), (9.0, 41));
        assert_eq!(r.nearest_linear(&ray), Some(hit));
        assert_eq!(r.pixel_rgb(32, 24), [0, 0, 255]);
    }
}

#[test]
fn epsilon_is_a_setting() {
    let s = scene(&format!(
        "{HEAD_ON}l 0 0 10\nf 1 1 1 1 0 0 0 1\ns 0 0 0 1\n"
    ));
    let with = |epsilon: f64| {
        let r = Renderer::new(
            &s,
            W,
            H,
            &Options {
                epsilon,
                ..Options::default()
            },
        );
        r.nearest(&r.primary_ray(32, 24)).map(|h| h.t)
    };
    assert_eq!(with(1e-4), Some(9.0));
    assert_eq!(with(9.5), Some(11.0)); // the near root is within ε: the far one counts
    assert_eq!(with(12.0), None);
}

/// A small deterministic generator for test rays.
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn vec(&mut self, lo: f64, hi: f64) -> DVec3 {
        DVec3::new(self.next(), self.next(), self.next()) * (hi - lo) + DVec3::splat(lo)
    }
}

#[test]
fn hierarchy_never_changes_the_nearest_hit() {
    let s = spd::balls(3).unwrap();
    let r = Renderer::new(&s, 48, 48, &Options::default());
    let mut n = 0;
    for y in 0..48 {
        for x in 0..48 {
            let ray = r.primary_ray(x, y);
            assert_eq!(r.nearest(&ray), r.nearest_linear(&ray), "pixel {x},{y}");
        }
    }
    let mut g = Lcg(7);
    for _ in 0..3000 {
        let origin = g.vec(-1.2, 1.2);
        let dir = g.vec(-1.0, 1.0).normalize();
        let ray = Ray { origin, dir };
        let a = r.nearest(&ray);
        assert_eq!(a, r.nearest_linear(&ray), "{ray:?}");
        n += a.is_some() as usize;
        // Any-hit shadow queries agree with the nearest hit.
        let dist = 0.5;
        assert_eq!(r.occluded(origin, dir, dist), a.is_some_and(|h| h.t < dist));
    }
    assert!(n > 1000, "{n}");
}

fn thesis_20() -> Scene {
    nff::read_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenes/thesis-20.nff"
    ))
    .unwrap()
    .scene
}

#[test]
fn thesis_20_small_render() {
    let s = thesis_20();
    let grey = render(&s, 64, 48, &Options::default());
    let rgb = render(
        &s,
        64,
        48,
        &Options {
            format: PixelFormat::Rgb,
            ..Options::default()
        },
    );
    assert_eq!(rgb.to_grey(), grey);
    // Background grey of (0.05, 0.05, 0.1) is (13,13,26) → 14.
    let bg = grey.data().iter().filter(|&&g| g == 14).count();
    let covered = 1.0 - bg as f64 / (64.0 * 48.0);
    assert!((0.02..0.15).contains(&covered), "spheres cover {covered}");
    // Thread count does not change a byte.
    let threaded = render(
        &s,
        64,
        48,
        &Options {
            threads: 3,
            ..Options::default()
        },
    );
    assert_eq!(threaded, grey);
}

#[test]
fn balls_2_small_render() {
    let s = nff::read_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenes/balls-2.nff"
    ))
    .unwrap()
    .scene;
    let img = render(
        &s,
        64,
        48,
        &Options {
            format: PixelFormat::Rgb,
            threads: 2,
            ..Options::default()
        },
    );
    // As SPD reports for balls, no eye ray misses (0 % background): floor and flake
    // fill the view, and the sky shows only in reflections.
    let sky = [
        channel_to_u8(0.078),
        channel_to_u8(0.361),
        channel_to_u8(0.753),
    ];
    let pixels: Vec<[u8; 3]> = (0..48)
        .flat_map(|y| (0..64).map(move |x| (x, y)))
        .filter_map(|(x, y)| img.rgb(x, y))
        .collect();
    assert!(!pixels.contains(&sky));
    let mut distinct = pixels.clone();
    distinct.sort();
    distinct.dedup();
    assert!(distinct.len() > 100, "{}", distinct.len());
    let r = Renderer::new(&s, 64, 48, &Options::default());
    assert!(r.nearest(&r.primary_ray(32, 24)).unwrap().object_id >= 2);
}
