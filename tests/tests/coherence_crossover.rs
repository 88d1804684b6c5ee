//! The many-moving-objects crossover (issue 6; thesis §6.1.4, §6.2.3: "at some large
//! number of moving objects, the results point to the algorithm exceeding the time
//! required for ray tracing without picture coherence" — the thesis could not find the
//! number): on thesis-160 (the sweep's thesis-N scene, `ppds_host::sweep::scenes`, as
//! `ppds bench`'s crossover uses), the first `M` spheres move at speed 1, and each
//! coherence run is timed against the full re-render of the same motion through
//! `ppds run`'s path (printer-port card at 166 KB/s). Few movers pay; all 160 moving
//! cost more than re-rendering.
//!
//! `cargo test --release -p ppds-integration --test coherence_crossover -- --nocapture`
//! prints the table.

use ppds_host::run::{self, RunOptions, RunSummary};

const W: u32 = 64;
const H: u32 = 48;
const FRAMES: u32 = 4;
const OBJECTS: u32 = 160;

fn ok(o: &RunOptions) -> RunSummary {
    run::run(o).unwrap_or_else(|e| panic!("{e}"))
}

/// Mean emulated seconds of frames 2.. with and without coherence, the mean coherence,
/// and the most pixels of a frame that differ from the full re-render.
fn point(scene: &std::path::Path, moving: u32) -> (f64, f64, f64, usize) {
    let full = RunOptions {
        scene: Some(scene.to_path_buf()),
        size: Some((W, H)),
        frames: Some(FRAMES),
        seed: 1,
        moving: Some(moving),
        keep_frames: true,
        ..RunOptions::default()
    };
    let coh = RunOptions {
        coherence: true,
        ..full.clone()
    };
    let rc = ok(&coh);
    let rf = ok(&full);
    let k = (FRAMES - 1) as f64;
    let later = |s: &RunSummary| s.report.frames[1..].iter().map(|p| p.seconds).sum::<f64>() / k;
    let coherence = rc.report.frames[1..]
        .iter()
        .map(|p| p.coherence.unwrap())
        .sum::<f64>()
        / k;
    let differing = rc
        .frames
        .iter()
        .zip(&rf.frames)
        .map(|(a, b)| a.image.compare(&b.image).unwrap().differing)
        .max()
        .unwrap();
    (later(&rc), later(&rf), coherence, differing)
}

#[test]
fn coherence_stops_paying_when_most_of_thesis_160_moves() {
    let path = std::env::temp_dir().join(format!("ppds-crossover-{}.nff", std::process::id()));
    std::fs::write(&path, ppds_host::sweep::scenes::thesis_n(OBJECTS)).unwrap();
    let mut rows = Vec::new();
    println!("thesis-{OBJECTS} {W}x{H}, speed 1: moving | coherence ms | full ms | speed-up | coherence | max differing");
    for moving in [10, 40, 80, 160] {
        let (c, f, coh, d) = point(&path, moving);
        println!(
            "{moving:4} | {:8.2} | {:8.2} | {:5.2}× | {:5.1} % | {d}",
            c * 1e3,
            f * 1e3,
            f / c,
            100.0 * coh
        );
        rows.push((moving, f / c, coh));
    }
    let _ = std::fs::remove_file(&path);
    // Measured (docs/coherence.md): 10 moving 5.2×, 40 2.0×, 80 1.25×, 160 0.91×.
    assert!(rows[0].1 > 2.0, "10 of 160 moving pays: {:?}", rows[0]);
    assert!(
        rows[3].1 < 1.0,
        "all 160 moving costs more than re-rendering: {:?}",
        rows[3]
    );
    for w in rows.windows(2) {
        assert!(w[1].1 < w[0].1, "the speed-up falls as more move: {rows:?}");
        assert!(w[1].2 < w[0].2, "and so does the coherence: {rows:?}");
    }
}
