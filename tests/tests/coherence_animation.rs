//! Coherence against full re-rendering over the same animation (thesis §6.1.1, Figures
//! 26–27): thesis-20 at 64×48, all twenty spheres moving at speed 1 and at speed 5, ten
//! frames. For every frame the test measures each run's pixel error against the
//! reference renderer on the host-reproduced positions, checks that the coherence frame
//! is exactly what the full re-render's frames predict through the pixels it received
//! (a pixel's value depends on the scene only, so a re-traced pixel equals the full
//! run's and a kept one is the last re-traced value), and that frames 1..9 take less
//! emulated time with coherence.
//!
//! `cargo test -p ppds-integration --test coherence_animation -- --nocapture` prints the
//! table.

mod coherence_harness;
use coherence_harness::*;

const W: u32 = 64;
const H: u32 = 48;
const FRAMES: u32 = 10;

struct Row {
    retraced: usize,
    coh_s: f64,
    full_s: f64,
    coh_err: (usize, u8, f64),
    full_err: (usize, u8, f64),
    method: usize,
}

fn animate(speed: f64) -> Vec<Row> {
    let motion = Motion::Random {
        seed: 1,
        speed,
        moving: 0,
    };
    let coh = Config::new(thesis20(), W, H, FRAMES, true, motion.clone());
    let full = Config::new(thesis20(), W, H, FRAMES, false, motion);
    let rc = run(&coh);
    let rf = run(&full);
    let scenes = frame_scenes(&coh);
    let mut predicted = rf.frames[0].clone();
    let mut rows = Vec::new();
    println!("speed {speed}: frame | re-traced | coherence | time coh / full (ms) | speed-up | error coh: differ, max, PSNR | error full | coh ≠ full");
    for k in 0..FRAMES as usize {
        assert_eq!(
            rf.retraced(k),
            (W * H) as usize,
            "the full run re-traces everything"
        );
        if k > 0 {
            for (i, p) in predicted.iter_mut().enumerate() {
                if rc.received[k][i] {
                    *p = rf.frames[k][i];
                }
            }
        }
        assert!(predicted == rc.frames[k], "speed {speed}, frame {k}: the coherence frame is the full frames through its re-traced pixels");
        let reference = reference(&scenes[k], W, H);
        let row = Row {
            retraced: rc.retraced(k),
            coh_s: rc.frame_seconds(k),
            full_s: rf.frame_seconds(k),
            coh_err: error(&rc.frames[k], &reference, W, H),
            full_err: error(&rf.frames[k], &reference, W, H),
            method: rc.frames[k]
                .iter()
                .zip(&rf.frames[k])
                .filter(|(a, b)| a != b)
                .count(),
        };
        assert_eq!(row.coh_err, error(&predicted, &reference, W, H));
        println!(
            "{k:2} | {:4} | {:5.1} % | {:6.2} / {:6.2} | {:5.2}× | {:3} {:2} {:6.1} | {:3} {:2} {:6.1} | {}",
            row.retraced,
            100.0 * (1.0 - row.retraced as f64 / (W * H) as f64),
            row.coh_s * 1e3,
            row.full_s * 1e3,
            row.full_s / row.coh_s,
            row.coh_err.0,
            row.coh_err.1,
            row.coh_err.2,
            row.full_err.0,
            row.full_err.1,
            row.full_err.2,
            row.method
        );
        rows.push(row);
    }
    for (k, r) in rows.iter().enumerate().skip(1) {
        assert!(
            r.coh_s < r.full_s,
            "speed {speed}, frame {k}: coherence is faster"
        );
    }
    rows
}

/// (re-traced pixels, coherence ≠ full, coherence vs reference, full vs reference) per
/// frame.
fn figures(rows: &[Row]) -> [Vec<usize>; 4] {
    [
        rows.iter().map(|r| r.retraced).collect(),
        rows.iter().map(|r| r.method).collect(),
        rows.iter().map(|r| r.coh_err.0).collect(),
        rows.iter().map(|r| r.full_err.0).collect(),
    ]
}

#[test]
fn thesis20_speed_1_coherence_against_full_rerender() {
    let rows = animate(1.0);
    let [retraced, method, coh_err, full_err] = figures(&rows);
    // Measured (docs/coherence.md): 87–88 % coherence; the method adds no error on this
    // scene at this size; both runs differ from the f64 reference in 2 pixels of frame 5,
    // by 1 grey level (the C40's arithmetic).
    assert_eq!(
        retraced,
        [3072, 387, 371, 375, 385, 385, 367, 371, 387, 371]
    );
    assert_eq!(method, [0; 10]);
    assert_eq!(coh_err, [0, 0, 0, 0, 0, 2, 0, 0, 0, 0]);
    assert_eq!(full_err, coh_err);
}

#[test]
fn thesis20_speed_5_coherence_against_full_rerender() {
    let rows = animate(5.0);
    let [retraced, method, coh_err, full_err] = figures(&rows);
    // Measured: fewer pixels each frame as the spheres wander out of the view.
    assert_eq!(
        retraced,
        [3072, 471, 411, 355, 345, 299, 300, 295, 295, 273]
    );
    assert_eq!(method, [0; 10]);
    assert_eq!(coh_err, [0; 10]);
    assert_eq!(full_err, [0; 10]);
}
