//! Which pixels a frame re-traces: an object that does not move causes none; a moving
//! sphere causes exactly its projected previous and current boxes plus the boxes of
//! the objects on its shadow and illumination nets (computed here, independently, from
//! the scene and the camera: an f64 ray tracer finds the nets, an f64 projection the
//! rectangles).

mod coherence_harness;
use coherence_harness::*;
use glam::DVec3;
use ppds_host::scene::{Scene, Shape};
use std::collections::BTreeSet;

const W: u32 = 64;
const H: u32 = 48;

/// A small scene: A above B (A shadows B: the light is above), a mirror M behind and to
/// the left (it reflects A), C on the right, unrelated to A.
const SCENE: &str = "v\nfrom 0 0 20\nat 0 0 0\nup 0 1 0\nangle 40\nhither 1\nresolution 64 48\n\
b 0.1 0.1 0.2\nl 0.5 30 2\n\
f 0.9 0.5 0.4 0.8 0 20 0 1\ns 0 1 0 1\n\
f 0.4 0.8 0.5 0.8 0 20 0 1\ns 0 -2.6 0 1.5\n\
f 0.9 0.9 0.9 0.2 0.8 40 0 1\ns -3.2 1 -1 1.5\n\
f 0.4 0.5 0.9 0.8 0 20 0 1\ns 5 2 -1 1\n";
const A: u32 = 1;
const B: u32 = 2;
const M: u32 = 3;
const C: u32 = 4;

#[test]
fn an_object_that_does_not_move_causes_no_pixel_to_be_retraced() {
    let scene = nff(SCENE);
    // Frame 1: an empty MOTION; frame 2: sphere C "moved" to where it is.
    let script = vec![vec![], vec![(C, [5.0, 2.0, -1.0])]];
    let cfg = Config::new(scene.clone(), W, H, 3, true, Motion::Script(script));
    let r = run(&cfg);
    assert_eq!(r.retraced(0), (W * H) as usize);
    for k in 1..3 {
        assert_eq!(r.retraced(k), 0, "frame {k}");
        assert_eq!(r.reported[k], 0, "frame {k}: FRAMEDONE's pixel count");
        assert_eq!(r.frames[k], r.frames[0], "frame {k}: the image stays");
    }
    // Random motion at speed 0: nothing moves either.
    let cfg = Config::new(
        scene,
        W,
        H,
        2,
        true,
        Motion::Random {
            seed: 3,
            speed: 0.0,
            moving: 0,
        },
    );
    let r = run(&cfg);
    assert_eq!(r.retraced(1), 0);
}

// ---- the independent computation -------------------------------------------------

struct Cam {
    from: DVec3,
    dir: DVec3,
    right: DVec3,
    up: DVec3,
    pitch: f64,
}

fn camera(scene: &Scene) -> Cam {
    let c = &scene.camera;
    let dir = (c.at - c.from).normalize();
    let right = dir.cross(c.up).normalize();
    let up = right.cross(dir);
    Cam {
        from: c.from,
        dir,
        right,
        up,
        pitch: 2.0 * (c.angle.to_radians() / 2.0).tan() / H as f64,
    }
}

/// The firmware's box of a sphere: centre ± radius, widened as the ray tracer's records
/// are (`ppds_raytrace::objects::EXTENT_PAD`, `EXTENT_PAD_REL`).
fn sphere_box(c: DVec3, r: f64) -> [[f64; 2]; 3] {
    use ppds_raytrace::objects::{EXTENT_PAD, EXTENT_PAD_REL};
    let mut b = [[0.0; 2]; 3];
    for k in 0..3 {
        let (lo, hi) = (c[k] - r, c[k] + r);
        b[k] = [
            lo - (EXTENT_PAD + lo.abs() * EXTENT_PAD_REL),
            hi + (EXTENT_PAD + hi.abs() * EXTENT_PAD_REL),
        ];
    }
    b
}

/// Pixels whose centre lies in the projected box's bounding rectangle, widened by the
/// documented margin (`ppds_node::anim::PROJECTION_MARGIN`). Panics if a rounding
/// boundary is so close that the C40's arithmetic could land on the other side.
fn project(cam: &Cam, b: &[[f64; 2]; 3]) -> BTreeSet<(u32, u32)> {
    let margin = ppds_node::anim::PROJECTION_MARGIN;
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for c in 0..8 {
        let p = DVec3::new(b[0][c & 1], b[1][(c >> 1) & 1], b[2][(c >> 2) & 1]);
        let d = p - cam.from;
        let depth = d.dot(cam.dir);
        assert!(depth > 1.0);
        let x = d.dot(cam.right) / (depth * cam.pitch) + W as f64 / 2.0 - 0.5;
        let y = H as f64 / 2.0 - 0.5 - d.dot(cam.up) / (depth * cam.pitch);
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    for v in [x0 - margin, x1 + margin, y0 - margin, y1 + margin] {
        assert!(
            (v - v.round()).abs() > 1e-3,
            "projection too close to a pixel centre: {v}"
        );
    }
    let xa = ((x0 - margin).ceil().max(0.0)) as u32;
    let xb = ((x1 + margin).floor().min(W as f64 - 1.0)) as i64;
    let ya = ((y0 - margin).ceil().max(0.0)) as u32;
    let yb = ((y1 + margin).floor().min(H as f64 - 1.0)) as i64;
    let mut s = BTreeSet::new();
    for y in ya as i64..=yb {
        for x in xa as i64..=xb {
            s.insert((x as u32, y as u32));
        }
    }
    s
}

/// Spheres: (id, centre, radius, ks).
fn spheres_of(scene: &Scene) -> Vec<(u32, DVec3, f64, f64)> {
    scene
        .objects
        .iter()
        .map(|o| match o.shape {
            Shape::Sphere { center, radius } => (o.id, center, radius, scene.surface_of(o).ks),
            _ => panic!("spheres only"),
        })
        .collect()
}

fn hits(sp: &[(u32, DVec3, f64, f64)], o: DVec3, d: DVec3) -> Vec<(f64, usize)> {
    let mut v = Vec::new();
    for (i, &(_, c, r, _)) in sp.iter().enumerate() {
        let oc = o - c;
        let b = oc.dot(d);
        let disc = b * b - (oc.dot(oc) - r * r);
        if disc < 0.0 {
            continue;
        }
        let q = disc.sqrt();
        for t in [-b - q, -b + q] {
            if t > 1e-4 {
                v.push((t, i));
                break;
            }
        }
    }
    v.sort_by(|a, b| a.0.partial_cmp(&b.0).unwrap());
    v
}

/// The objects on `mover`'s nets after a full frame: every Y such that a ray at Y (any
/// recursion level) has its shadow ray blocked by `mover`, or a reflected ray of weight
/// above the threshold (0.01) from Y hitting `mover`.
fn net_of(scene: &Scene, mover: u32) -> BTreeSet<u32> {
    let sp = spheres_of(scene);
    let cam = camera(scene);
    let lights: Vec<DVec3> = scene.lights.iter().map(|l| l.position).collect();
    let mut net = BTreeSet::new();
    fn trace(
        sp: &[(u32, DVec3, f64, f64)],
        lights: &[DVec3],
        mover: u32,
        o: DVec3,
        d: DVec3,
        level: u32,
        weight: f64,
        net: &mut BTreeSet<u32>,
    ) -> Option<u32> {
        if level >= 5 {
            return None;
        }
        let (t, i) = *hits(sp, o, d).first()?;
        let (id, c, _, ks) = sp[i];
        let p = o + d * t;
        let mut n = (p - c).normalize();
        if n.dot(d) > 0.0 {
            n = -n;
        }
        for &lp in lights {
            let lv = lp - p;
            let dist = lv.length();
            let l = lv / dist;
            if n.dot(l) <= 0.0 {
                continue;
            }
            let blockers: Vec<u32> = hits(sp, p, l)
                .iter()
                .filter(|h| h.0 < dist)
                .map(|h| sp[h.1].0)
                .collect();
            assert!(
                blockers.len() <= 1,
                "two objects on one shadow ray: the scene is ambiguous"
            );
            if blockers.first() == Some(&mover) && id != mover {
                net.insert(id);
            }
        }
        let wr = ks * weight;
        if wr > 0.01 {
            let r = d - 2.0 * n.dot(d) * n;
            if let Some(src) = trace(sp, lights, mover, p, r, level + 1, wr, net) {
                if src == mover && id != mover && wr > 0.01 {
                    net.insert(id);
                }
            }
        }
        Some(id)
    }
    for y in 0..H {
        for x in 0..W {
            let px = (x as f64 + 0.5 - W as f64 / 2.0) * cam.pitch;
            let py = (H as f64 / 2.0 - y as f64 - 0.5) * cam.pitch;
            let d = (cam.dir + cam.right * px + cam.up * py).normalize();
            trace(&sp, &lights, mover, cam.from, d, 0, 1.0, &mut net);
        }
    }
    net
}

#[test]
fn a_moving_sphere_retraces_its_old_and_new_boxes_and_its_nets_objects() {
    let scene = nff(SCENE);
    let new_a = [0.6, 1.3, 0.2];
    let cfg = Config::new(
        scene.clone(),
        W,
        H,
        2,
        true,
        Motion::Script(vec![vec![(A, new_a)]]),
    );
    let scenes = frame_scenes(&cfg);
    let net = net_of(&scenes[0], A);
    assert_eq!(
        net,
        BTreeSet::from([B, M]),
        "A shadows B and is reflected in M"
    );
    let cam = camera(&scene);
    let box_of = |s: &Scene, id: u32| {
        let (_, c, r, _) = spheres_of(s).into_iter().find(|o| o.0 == id).unwrap();
        sphere_box(c, r)
    };
    let mut expected = project(&cam, &box_of(&scenes[0], A));
    expected.extend(project(&cam, &box_of(&scenes[1], A)));
    for &y in &net {
        expected.extend(project(&cam, &box_of(&scenes[0], y)));
    }
    let r = run(&cfg);
    let got: BTreeSet<(u32, u32)> = (0..W * H)
        .filter(|&i| r.received[1][i as usize])
        .map(|i| (i % W, i / W))
        .collect();
    eprintln!(
        "expected {} pixels, re-traced {}",
        expected.len(),
        got.len()
    );
    assert_eq!(got, expected);
    // And the frame is right.
    let e = error(&r.frames[1], &reference(&scenes[1], W, H), W, H);
    eprintln!("frame 1 against the reference: {e:?}");
    assert_eq!(e.0, 0);
    // C is on no net of A's: none of its own pixels is re-traced.
    let c = project(&cam, &box_of(&scenes[0], C));
    assert!(got.is_disjoint(&c));
}
