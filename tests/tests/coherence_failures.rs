//! Where motion picture coherence fails, measured: each scene of `scenes/fail-*.nff`
//! (`scenes/README.md`) is animated with the PC's MOTION, once with coherence and once
//! re-rendering every frame in full. The method's error is the pixels where the
//! coherence frame differs from the full re-render of the same frame (the full
//! re-renders here match the reference renderer exactly, so it is also the error
//! against the ground truth); the asserted numbers are the measured ones
//! (`docs/coherence.md`, "Measured failures").
//!
//! `cargo test -p ppds-integration --test coherence_failures -- --nocapture` prints them.

mod coherence_harness;
use coherence_harness::*;
use ppds_protocol::net::note;

const W: u32 = 64;
const H: u32 = 48;

/// The error of one animation frame: (pixels where coherence ≠ full re-render, largest
/// difference, bounding box of those pixels), and what each run's frame is against the
/// reference renderer.
struct Failure {
    differ: usize,
    max_diff: u8,
    bbox: Option<(u32, u32, u32, u32)>,
    coh_vs_reference: (usize, u8, f64),
    full_vs_reference: (usize, u8, f64),
    retraced: usize,
}

fn measure(cfg_coh: &Config, cfg_full: &Config) -> (Vec<Failure>, Run) {
    let rc = run(cfg_coh);
    let rf = run(cfg_full);
    let scenes = frame_scenes(cfg_coh);
    let mut out = Vec::new();
    for k in 0..cfg_coh.frames as usize {
        let reference = reference(&scenes[k], W, H);
        let mut bbox: Option<(u32, u32, u32, u32)> = None;
        let mut max_diff = 0u8;
        let mut n = 0;
        for i in 0..(W * H) as usize {
            let (a, b) = (rc.frames[k][i], rf.frames[k][i]);
            if a != b {
                n += 1;
                max_diff = max_diff.max((a as i32 - b as i32).unsigned_abs() as u8);
                assert!(!rc.received[k][i], "a re-traced pixel is right");
                let (x, y) = (i as u32 % W, i as u32 / W);
                bbox = Some(match bbox {
                    None => (x, y, x, y),
                    Some((x0, y0, x1, y1)) => (x0.min(x), y0.min(y), x1.max(x), y1.max(y)),
                });
            }
        }
        out.push(Failure {
            differ: n,
            max_diff,
            bbox,
            coh_vs_reference: error(&rc.frames[k], &reference, W, H),
            full_vs_reference: error(&rf.frames[k], &reference, W, H),
            retraced: rc.retraced(k),
        });
    }
    (out, rc)
}

fn scripted(name: &str, script: Vec<Vec<(u32, [f64; 3])>>) -> (Config, Config) {
    let scene = scene_file(name);
    let frames = script.len() as u32 + 1;
    (
        Config::new(
            scene.clone(),
            W,
            H,
            frames,
            true,
            Motion::Script(script.clone()),
        ),
        Config::new(scene, W, H, frames, false, Motion::Script(script)),
    )
}

fn report(name: &str, f: &[Failure]) {
    for (k, r) in f.iter().enumerate() {
        println!(
            "{name} frame {k}: re-traced {:4} | coherence ≠ full: {:3} pixels, max {:3}, box {:?} | coherence vs reference {:?} | full vs reference {:?}",
            r.retraced, r.differ, r.max_diff, r.bbox, r.coh_vs_reference, r.full_vs_reference
        );
    }
}

#[test]
fn a_newly_cast_shadow_outside_the_movers_boxes_is_missed() {
    let (c, f) = scripted("fail-new-shadow.nff", vec![vec![(1, [-2.0, 1.2, 0.0])]]);
    let (m, _) = measure(&c, &f);
    report("fail-new-shadow", &m);
    assert_eq!(m[0].differ, 0);
    assert_eq!(m[1].full_vs_reference.0, 0, "the full re-render is right");
    // Measured: the new shadow on D's lit side, 16 pixels, up to 255 grey levels (lit
    // against black: MTV has no ambient term), all right of the image centre (D is at
    // x = 4, A at x = −2).
    assert_eq!((m[1].differ, m[1].max_diff), (16, 255));
    assert_eq!(m[1].coh_vs_reference.0, 16);
    let (x0, _, _, _) = m[1].bbox.unwrap();
    assert!(x0 > W / 2, "the missed shadow is on D: {:?}", m[1].bbox);
}

#[test]
fn a_mover_newly_seen_in_a_mirror_is_missed() {
    let (c, f) = scripted("fail-mirror.nff", vec![vec![(1, [-6.0, 0.5, 2.0])]]);
    let (m, _) = measure(&c, &f);
    report("fail-mirror", &m);
    assert_eq!(m[0].differ, 0);
    assert_eq!(m[1].full_vs_reference.0, 0);
    // Measured: A's reflection in the flat mirror (right of the centre), 15 pixels, up
    // to 155 grey levels.
    assert_eq!((m[1].differ, m[1].max_diff), (15, 155));
    assert_eq!(m[1].coh_vs_reference.0, 15);
    assert!(m[1].bbox.unwrap().0 > W / 2);
}

#[test]
fn indirect_illumination_is_missed() {
    let (c, f) = scripted("fail-indirect.nff", vec![vec![(3, [-4.0, 1.2, -1.8])]]);
    let (m, _) = measure(&c, &f);
    report("fail-indirect", &m);
    assert_eq!(m[0].differ, 0);
    assert_eq!(m[1].full_vs_reference.0, 0);
    // Measured: the sphere seen in mirror 1 through mirror 2 stays where it was: 21
    // pixels of mirror 1 (right of the centre), up to 149 grey levels. Mirror 2, on the
    // sphere's net, is re-traced and right.
    assert_eq!((m[1].differ, m[1].max_diff), (21, 149));
    assert_eq!(m[1].coh_vs_reference.0, 21);
    assert!(m[1].bbox.unwrap().0 > W / 2);
}

#[test]
fn a_move_across_two_node_spaces_is_kept_by_the_old_holder() {
    // Five workers on a 3 × 2 grid; A (held by node 3, bottom left) jumps to the bottom
    // right tile (node 5's), not a neighbour of node 3's, then moves a little there.
    let script = vec![vec![(1, [7.0, -1.5, 0.0])], vec![(1, [7.2, -1.3, 0.0])]];
    let (mut c, mut f) = scripted("fail-far-move.nff", script.clone());
    c.topology = grid_3x2();
    f.topology = grid_3x2();
    let (m, rc) = measure(&c, &f);
    report("fail-far-move", &m);
    // No neighbour of node 3 took A, so node 3 keeps it, outside its space, in both
    // frames; nobody sent it anywhere.
    let kept: Vec<(usize, u32)> = rc
        .notes_with(note::KEPT_OUTSIDE)
        .iter()
        .map(|&(n, _, v)| (n, v))
        .collect();
    assert_eq!(kept, vec![(3, 1), (3, 1)]);
    assert!(rc.notes_with(note::XFER_SENT).is_empty());
    // Measured: with the true nearest-hit search the image does not suffer — node 3's
    // space (its BV) now reaches over A, and rays there fetch node 3's memory: 0 pixels.
    for r in &m {
        assert_eq!(
            (r.differ, r.coh_vs_reference.0, r.full_vs_reference.0),
            (0, 0, 0)
        );
    }
    // With the thesis's local-first search it does: node 5 traces its tile, finds the
    // large sphere behind A in its own memory first and never looks for A. Against the
    // frame rendered with A where it belongs (held by node 5): measured 9 pixels in the
    // full re-render; 0 with coherence (A's pixels are on node 3's job list, and node 3
    // has A). With local-first a pixel depends on the node that traced it, and which
    // node takes which block depends on the timing of the job requests: these runs use
    // the reference quantum (one word time), so the count is the exact timing's.
    let placed = {
        let scenes = frame_scenes(&c);
        let mut s = Config::new(scenes[1].clone(), W, H, 1, false, Motion::Script(vec![]));
        s.topology = grid_3x2();
        s.local_first = true;
        s.quantum = Some(c40_sim::WORD_TIME);
        run(&s).frames.remove(0)
    };
    let mut lost = Vec::new();
    for coherence in [false, true] {
        let mut cfg = Config::new(
            scene_file("fail-far-move.nff"),
            W,
            H,
            2,
            coherence,
            Motion::Script(vec![script[0].clone()]),
        );
        cfg.topology = grid_3x2();
        cfg.local_first = true;
        cfg.quantum = Some(c40_sim::WORD_TIME);
        let r = run(&cfg);
        lost.push(differ(&r.frames[1], &placed));
    }
    println!("fail-far-move, local-first search: frame 1 differs from the correctly placed frame in {} pixels (full re-render), {} (coherence)", lost[0], lost[1]);
    assert_eq!(lost, vec![9, 0]);
}
