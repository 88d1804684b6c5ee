//! Analytic cases: colours computed by hand (or by an independent few lines of `f64`
//! in the test) against the firmware, with `f64`, `f32` and the C40's own arithmetic.

mod common;

use c40::{Scalar, F40};
use common::*;
use ppds_raytrace::*;

/// Colour tolerance per scalar: f64 computes nearly the same bits, f32 and the C40
/// store the scene in single precision.
fn tol<S: Scalar>() -> f64 {
    match S::NAME {
        "f64" => 1e-9,
        "f32" => 2e-4,
        _ => 2e-5,
    }
}

fn close<S: Scalar>(c: Vec3<S>, e: P, what: &str) {
    let got = [c.x.to_f64(), c.y.to_f64(), c.z.to_f64()];
    for k in 0..3 {
        assert!(
            (got[k] - e[k]).abs() <= tol::<S>(),
            "{} {what}: got {got:?}, expected {e:?}",
            S::NAME
        );
    }
}

/// An observer that records everything.
#[derive(Default)]
struct Rec {
    hits: Vec<(u32, u32)>,
    shadows: Vec<(u32, u32, u32)>,
    reached: Vec<(u32, u32, Path, f64)>,
}

impl<S: Scalar> Observer<S> for Rec {
    fn hit(&mut self, level: u32, object: u32) {
        self.hits.push((level, object));
    }
    fn shadowed(&mut self, object: u32, light: u32, blocker: u32) {
        self.shadows.push((object, light, blocker));
    }
    fn reached(&mut self, object: u32, source: u32, path: Path, weight: S) {
        self.reached.push((object, source, path, weight.to_f64()));
    }
}

fn sub(a: P, b: P) -> P {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: P, b: P) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn norm(a: P) -> P {
    let l = dot(a, a).sqrt();
    [a[0] / l, a[1] / l, a[2] / l]
}
fn add_s(a: P, t: f64, d: P) -> P {
    [a[0] + t * d[0], a[1] + t * d[1], a[2] + t * d[2]]
}

/// The camera looking down −z from (0, 0, 10) with up +y: the test's own primary ray.
fn eye_dir(x: u32, y: u32, w: u32, h: u32, angle: f64) -> P {
    let pitch = 2.0 * (angle.to_radians() / 2.0).tan() / h as f64;
    let px = (x as f64 + 0.5 - w as f64 / 2.0) * pitch;
    let py = (h as f64 / 2.0 - y as f64 - 0.5) * pitch;
    norm([px, py, -1.0])
}

fn sphere_head_on<S: Scalar>() {
    let mut ts = TScene::new([0.0, 0.0, 10.0], [0.0; 3], 30.0);
    ts.background = [0.1, 0.2, 0.3];
    ts.lights = vec![[0.0, 0.0, 10.0]];
    ts.surfaces = vec![TSurf::diffuse([1.0, 1.0, 1.0], 0.8)];
    ts.objects = vec![(0, TShape::Sphere([0.0; 3], 1.0))];
    let (w, h) = (9, 9);
    let mut m = Flat::local();
    let (l, hier) = load::<S>(&mut m, &ts, w, h);
    let hs = [hier];
    let mut t = Tracer::<S>::new(&mut m, &l.scene, &hs, Options::default()).unwrap();
    // The centre pixel's ray runs down the axis: N = L = +z, colour kd·1·brightness.
    let c = t.trace_pixel(&mut m, &mut NoObserver, 4, 4).unwrap();
    close(c, [0.8, 0.8, 0.8], "centre");
    for y in 0..h {
        for x in 0..w {
            let d = eye_dir(x, y, w, h, 30.0);
            let o = [0.0, 0.0, 10.0];
            let v = sub([0.0; 3], o);
            let b = dot(v, d);
            let disc = b * b - dot(v, v) + 1.0;
            let expect = if disc < 0.0 {
                ts.background
            } else {
                let p = add_s(o, b - disc.sqrt(), d);
                let nl = dot(p, norm(sub(ts.lights[0], p))).max(0.0);
                [0.8 * nl; 3]
            };
            let c = t.trace_pixel(&mut m, &mut NoObserver, x, y).unwrap();
            close(c, expect, &format!("pixel ({x}, {y})"));
        }
    }
    let out = out_addr(&m);
    let (words, stats) = render::<S>(&mut m, &l.scene, &hs, Options::default(), out);
    assert_eq!(words[4 * 9 + 4], 204, "grey of 0.8: floor(255·0.8 + 0.5)");
    assert_eq!(stats.pixels, 81);
    assert_eq!(stats.rays, 81);
}

fn shadow<S: Scalar>() {
    // A floor at y = −1, a sphere above it, a light straight above the sphere.
    let mut ts = TScene::new([0.0, 2.0, 10.0], [0.0, -1.0, 0.0], 40.0);
    ts.lights = vec![[0.0, 10.0, 0.0]];
    ts.surfaces = vec![
        TSurf::diffuse([0.5, 1.0, 0.25], 1.0),
        TSurf::diffuse([1.0, 1.0, 1.0], 0.5),
    ];
    ts.objects = vec![
        (
            0,
            TShape::Poly(vec![
                [-10.0, -1.0, 10.0],
                [10.0, -1.0, 10.0],
                [10.0, -1.0, -10.0],
                [-10.0, -1.0, -10.0],
            ]),
        ),
        (1, TShape::Sphere([0.0; 3], 1.0)),
    ];
    let mut m = Flat::local();
    let (l, hier) = load::<S>(&mut m, &ts, 16, 16);
    let hs = [hier];
    let mut t = Tracer::<S>::new(&mut m, &l.scene, &hs, Options::default()).unwrap();
    // Into the sphere's shadow, from just above the floor, passing under the sphere.
    let o = [0.0, -0.99, 1.5];
    let target = [0.0, -1.0, 0.3];
    let ray = Ray {
        origin: v::<S>(o),
        dir: v::<S>(norm(sub(target, o))),
    };
    let mut rec = Rec::default();
    let (c, id) = t.trace_ray(&mut m, &mut rec, &ray, 0, S::one()).unwrap();
    assert_eq!(id, Some(1), "{}: the floor", S::NAME);
    close(c, [0.0; 3], "in the shadow");
    assert_eq!(
        rec.shadows,
        vec![(1, 0, 2)],
        "floor shadowed from light 0 by the sphere"
    );
    // A nearby shadowed ray: answered by the shadow cache.
    let before = t.stats().shadow_cache_hits;
    let o = [0.0, -0.99, 1.5];
    let ray = Ray {
        origin: v::<S>(o),
        dir: v::<S>(norm(sub([0.0, -1.0, 0.2], o))),
    };
    let (c, _) = t
        .trace_ray(&mut m, &mut NoObserver, &ray, 0, S::one())
        .unwrap();
    close(c, [0.0; 3], "in the shadow, cached");
    assert_eq!(t.stats().shadow_cache_hits, before + 1);
    // A lit floor point: kd · N·L · colour (and the cache entry is cleared).
    let target = [3.0, -1.0, 2.0];
    let o = [3.0, 0.0, 4.0];
    let ray = Ray {
        origin: v::<S>(o),
        dir: v::<S>(norm(sub(target, o))),
    };
    let (c, _) = t
        .trace_ray(&mut m, &mut NoObserver, &ray, 0, S::one())
        .unwrap();
    let nl = norm(sub(ts.lights[0], target))[1];
    close(c, [0.5 * nl, nl, 0.25 * nl], "lit floor");
}

fn mirror<S: Scalar>() {
    // A mirror in the plane z = 0 facing the eye; a red sphere behind the eye, lit from
    // between the eye and the mirror. The centre ray goes to the mirror, back along +z
    // and hits the sphere head on.
    let mut ts = TScene::new([0.0, 0.0, 10.0], [0.0; 3], 30.0);
    ts.lights = vec![[0.0, 0.0, 5.0]];
    ts.surfaces = vec![
        TSurf {
            color: [1.0; 3],
            kd: 0.0,
            ks: 0.8,
            shine: 0.0,
            kt: 0.0,
            ior: 1.0,
        },
        TSurf::diffuse([1.0, 0.2, 0.0], 1.0),
    ];
    ts.objects = vec![
        (
            0,
            TShape::Poly(vec![
                [-5.0, -5.0, 0.0],
                [5.0, -5.0, 0.0],
                [5.0, 5.0, 0.0],
                [-5.0, 5.0, 0.0],
            ]),
        ),
        (1, TShape::Sphere([0.0, 0.0, 20.0], 2.0)),
    ];
    let mut m = Flat::local();
    let (l, hier) = load::<S>(&mut m, &ts, 9, 9);
    let hs = [hier];
    let opts = Options {
        format: PixelFormat::Rgb,
        ..Options::default()
    };
    let mut t = Tracer::<S>::new(&mut m, &l.scene, &hs, opts).unwrap();
    let mut rec = Rec::default();
    let c = t.trace_pixel(&mut m, &mut rec, 4, 4).unwrap();
    close(c, [0.8, 0.16, 0.0], "mirrored sphere, weighted by ks");
    assert_eq!(rec.hits, vec![(0, 1), (1, 2)]);
    assert_eq!(rec.reached.len(), 1);
    let (a, b, path, wgt) = rec.reached[0];
    assert_eq!((a, b, path), (1, 2, Path::Reflection));
    assert!((wgt - 0.8).abs() < 1e-6);
    assert_eq!(t.stats().reflected_rays, 1);
    let out = out_addr(&m);
    let (words, _) = render::<S>(&mut m, &l.scene, &hs, opts, out);
    assert_eq!(words[4 * 9 + 4], 204 | 41 << 8, "{}: packed RGB", S::NAME);
}

fn refraction<S: Scalar>() {
    // A clear sphere in front of a lit backdrop: the centre ray crosses it undeviated
    // (normal incidence), weighted kt twice.
    let mut ts = TScene::new([0.0, 0.0, 10.0], [0.0; 3], 30.0);
    ts.lights = vec![[5.0, 5.0, 10.0]];
    ts.surfaces = vec![
        TSurf {
            color: [1.0; 3],
            kd: 0.0,
            ks: 0.0,
            shine: 0.0,
            kt: 0.9,
            ior: 1.5,
        },
        TSurf::diffuse([0.2, 0.4, 0.8], 1.0),
    ];
    ts.objects = vec![
        (0, TShape::Sphere([0.0; 3], 1.0)),
        (
            1,
            TShape::Poly(vec![
                [-20.0, -20.0, -5.0],
                [20.0, -20.0, -5.0],
                [20.0, 20.0, -5.0],
                [-20.0, 20.0, -5.0],
            ]),
        ),
    ];
    let mut m = Flat::local();
    let (l, hier) = load::<S>(&mut m, &ts, 9, 9);
    let hs = [hier];
    let mut t = Tracer::<S>::new(&mut m, &l.scene, &hs, Options::default()).unwrap();
    let mut rec = Rec::default();
    let c = t.trace_pixel(&mut m, &mut rec, 4, 4).unwrap();
    let nl = norm(sub(ts.lights[0], [0.0, 0.0, -5.0]))[2];
    let k = 0.81 * nl;
    close(c, [0.2 * k, 0.4 * k, 0.8 * k], "through the sphere");
    assert_eq!(rec.hits, vec![(0, 1), (1, 1), (2, 2)]);
    assert_eq!(t.stats().refracted_rays, 2);
    let paths: Vec<_> = rec.reached.iter().map(|r| (r.0, r.1, r.2)).collect();
    assert_eq!(
        paths,
        vec![(1, 2, Path::Refraction), (1, 1, Path::Refraction)]
    );
}

fn cylinder_and_cone<S: Scalar>() {
    // A cylinder along y, lit from the eye: shading follows the analytic normal.
    let mut ts = TScene::new([0.0, 0.0, 10.0], [0.0; 3], 30.0);
    ts.lights = vec![[0.0, 0.0, 10.0]];
    ts.surfaces = vec![TSurf::diffuse([1.0; 3], 1.0)];
    ts.objects = vec![(0, TShape::Cone([0.0, -1.0, 0.0], 1.0, [0.0, 1.0, 0.0], 1.0))];
    let (w, h) = (15, 15);
    let mut m = Flat::local();
    let (l, hier) = load::<S>(&mut m, &ts, w, h);
    let hs = [hier];
    let mut t = Tracer::<S>::new(&mut m, &l.scene, &hs, Options::default()).unwrap();
    let mut hits = 0;
    for y in 0..h {
        for x in 0..w {
            let d = eye_dir(x, y, w, h, 30.0);
            let o = [0.0, 0.0, 10.0];
            // x² + z² = 1: (d.x t)² + (10 + d.z t)² = 1.
            let a = d[0] * d[0] + d[2] * d[2];
            let b = 2.0 * 10.0 * d[2];
            let c = 100.0 - 1.0;
            let disc = b * b - 4.0 * a * c;
            let mut expect = [0.0; 3];
            if disc >= 0.0 {
                let t0 = (-b - disc.sqrt()) / (2.0 * a);
                let p = add_s(o, t0, d);
                if p[1].abs() <= 1.0 {
                    let n = norm([p[0], 0.0, p[2]]);
                    let nl = dot(n, norm(sub(ts.lights[0], p))).max(0.0);
                    expect = [nl; 3];
                    hits += 1;
                }
            }
            // Skip the pixels whose rays graze the rims (|y| within rounding of 1).
            let p_rim = {
                let t0 = (-b - disc.max(0.0).sqrt()) / (2.0 * a);
                add_s(o, t0, d)[1].abs()
            };
            if (p_rim - 1.0).abs() < 1e-3 {
                continue;
            }
            let c = t.trace_pixel(&mut m, &mut NoObserver, x, y).unwrap();
            close(c, expect, &format!("cylinder pixel ({x}, {y})"));
        }
    }
    assert!(hits > 20);

    // A cone from radius 1 at y = −1 to a point at y = 1: at (0, 0, 0.5) its normal is
    // normalize(0, 0.5, 1).
    ts.objects = vec![(0, TShape::Cone([0.0, -1.0, 0.0], 1.0, [0.0, 1.0, 0.0], 0.0))];
    let mut m = Flat::local();
    let (l, hier) = load::<S>(&mut m, &ts, 9, 9);
    let hs = [hier];
    let mut t = Tracer::<S>::new(&mut m, &l.scene, &hs, Options::default()).unwrap();
    let c = t.trace_pixel(&mut m, &mut NoObserver, 4, 4).unwrap();
    let nl = 1.0 / 1.25f64.sqrt();
    close(c, [nl; 3], "cone centre");
}

/// Point in polygon by the test's own rule (convex: all edges on the same side).
fn inside_convex(p: [f64; 2], poly: &[[f64; 2]]) -> bool {
    let n = poly.len();
    (0..n).all(|i| {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) > 0.0
    })
}

fn polygons<S: Scalar>() {
    // A convex pentagon and a concave L in the plane z = 0, counter-clockwise from the
    // eye, lit from the eye.
    let pent: Vec<[f64; 2]> = (0..5)
        .map(|i| {
            let a = 0.3 + i as f64 * std::f64::consts::TAU / 5.0;
            [-2.0 + 1.5 * a.cos(), 1.5 * a.sin()]
        })
        .collect();
    let ell: Vec<[f64; 2]> = vec![
        [1.0, -1.5],
        [3.5, -1.5],
        [3.5, -0.5],
        [2.0, -0.5],
        [2.0, 1.5],
        [1.0, 1.5],
    ];
    let mut ts = TScene::new([0.0, 0.0, 10.0], [0.0; 3], 30.0);
    ts.background = [0.25, 0.5, 0.75];
    ts.lights = vec![[0.0, 0.0, 10.0]];
    ts.surfaces = vec![TSurf::diffuse([1.0; 3], 0.9)];
    ts.objects = vec![
        (
            0,
            TShape::Poly(pent.iter().map(|p| [p[0], p[1], 0.0]).collect()),
        ),
        (
            0,
            TShape::Poly(ell.iter().map(|p| [p[0], p[1], 0.0]).collect()),
        ),
    ];
    let (w, h) = (32, 24);
    let mut m = Flat::local();
    let (l, hier) = load::<S>(&mut m, &ts, w, h);
    let hs = [hier];
    let mut t = Tracer::<S>::new(&mut m, &l.scene, &hs, Options::default()).unwrap();
    let in_ell = |p: [f64; 2]| {
        (p[0] > 1.0 && p[0] < 3.5 && p[1] > -1.5 && p[1] < -0.5)
            || (p[0] > 1.0 && p[0] < 2.0 && p[1] > -1.5 && p[1] < 1.5)
    };
    let (mut n_pent, mut n_ell) = (0, 0);
    for y in 0..h {
        for x in 0..w {
            let d = eye_dir(x, y, w, h, 30.0);
            let p = add_s([0.0, 0.0, 10.0], 10.0 / -d[2], d);
            let q = [p[0], p[1]];
            let near_edge = pent
                .iter()
                .chain(ell.iter())
                .any(|v| (v[0] - q[0]).abs() < 1e-6 || (v[1] - q[1]).abs() < 1e-6);
            if near_edge {
                continue;
            }
            let expect = if inside_convex(q, &pent) || in_ell(q) {
                if inside_convex(q, &pent) {
                    n_pent += 1;
                } else {
                    n_ell += 1;
                }
                let nl = norm(sub(ts.lights[0], p))[2];
                [0.9 * nl; 3]
            } else {
                ts.background
            };
            let c = t.trace_pixel(&mut m, &mut NoObserver, x, y).unwrap();
            close(c, expect, &format!("polygon pixel ({x}, {y})"));
        }
    }
    assert!(n_pent > 20 && n_ell > 20, "{n_pent} {n_ell}");
}

fn patch<S: Scalar>() {
    // A triangle in z = 0 whose vertex normals lean apart: the shading follows the
    // barycentric blend of the normals, not the flat normal.
    let verts = [[-2.0, -1.5, 0.0], [2.0, -1.5, 0.0], [0.0, 2.0, 0.0]];
    let normals = [[-0.5, -0.3, 1.0], [0.5, -0.3, 1.0], [0.0, 0.6, 1.0]];
    let mut ts = TScene::new([0.0, 0.0, 10.0], [0.0; 3], 30.0);
    ts.lights = vec![[0.0, 0.0, 10.0]];
    ts.surfaces = vec![TSurf::diffuse([1.0; 3], 1.0)];
    ts.objects = vec![(0, TShape::Patch(verts, normals))];
    let (w, h) = (20, 20);
    let mut m = Flat::local();
    let (l, hier) = load::<S>(&mut m, &ts, w, h);
    let hs = [hier];
    let mut t = Tracer::<S>::new(&mut m, &l.scene, &hs, Options::default()).unwrap();
    let mut inside = 0;
    for y in 0..h {
        for x in 0..w {
            let d = eye_dir(x, y, w, h, 30.0);
            let p = add_s([0.0, 0.0, 10.0], 10.0 / -d[2], d);
            // Barycentric coordinates by areas in the plane.
            let area =
                |a: P, b: P, c: P| (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
            let full = area(verts[0], verts[1], verts[2]);
            let beta = area(verts[0], p, verts[2]) / full;
            let gamma = area(verts[0], verts[1], p) / full;
            let alpha = 1.0 - beta - gamma;
            if alpha.min(beta).min(gamma).abs() < 1e-6 {
                continue; // on an edge
            }
            let expect = if alpha > 0.0 && beta > 0.0 && gamma > 0.0 {
                inside += 1;
                let n = norm([
                    alpha * normals[0][0] + beta * normals[1][0] + gamma * normals[2][0],
                    alpha * normals[0][1] + beta * normals[1][1] + gamma * normals[2][1],
                    alpha * normals[0][2] + beta * normals[1][2] + gamma * normals[2][2],
                ]);
                let nl = dot(n, norm(sub(ts.lights[0], p))).max(0.0);
                [nl; 3]
            } else {
                [0.0; 3]
            };
            let c = t.trace_pixel(&mut m, &mut NoObserver, x, y).unwrap();
            close(c, expect, &format!("patch pixel ({x}, {y})"));
        }
    }
    assert!(inside > 50);
}

macro_rules! for_scalars {
    ($($name:ident),*) => {
        mod f64_ {
            $( #[test] fn $name() { super::$name::<f64>(); } )*
        }
        mod f32_ {
            $( #[test] fn $name() { super::$name::<f32>(); } )*
        }
        mod c40_ {
            use c40::F40;
            $( #[test] fn $name() { super::$name::<F40>(); } )*
        }
    };
}

for_scalars!(
    sphere_head_on,
    shadow,
    mirror,
    refraction,
    cylinder_and_cone,
    polygons,
    patch
);

#[test]
fn c40_and_f64_agree_on_the_head_on_sphere_word() {
    // The same scene in both precisions gives the same grey word at the centre.
    let mut ts = TScene::new([0.0, 0.0, 10.0], [0.0; 3], 30.0);
    ts.lights = vec![[0.0, 0.0, 10.0]];
    ts.surfaces = vec![TSurf::diffuse([1.0; 3], 0.6)];
    ts.objects = vec![(0, TShape::Sphere([0.0; 3], 1.0))];
    let mut words = vec![];
    for s in 0..2 {
        let mut m = Flat::local();
        let out = out_addr(&m);
        let w = if s == 0 {
            let (l, h) = load::<f64>(&mut m, &ts, 5, 5);
            render::<f64>(&mut m, &l.scene, &[h], Options::default(), out).0
        } else {
            let (l, h) = load::<F40>(&mut m, &ts, 5, 5);
            render::<F40>(&mut m, &l.scene, &[h], Options::default(), out).0
        };
        words.push(w);
    }
    assert_eq!(words[0][12], words[1][12]);
}
