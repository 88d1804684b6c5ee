//! Issue 5's end-to-end test: `ppds run` (as the library function
//! `ppds_host::run::run`) renders a small scene at 64×48 through the whole system —
//! the PC program, the 166 KB/s printer-port card, the root and the workers on the
//! emulated PPDS with C40 arithmetic — on 1, 2 and 3 workers. The frames are
//! bit-identical across worker counts, and each is within a stated PSNR of the f64
//! reference renderer (`ppds_host::reference`).
//!
//! Run with `--nocapture` to see the figures.

use ppds_host::image::{Image, PixelFormat};
use ppds_host::reference;
use ppds_host::run::{self, RunOptions, RunSummary, ScalarKind};
use std::path::PathBuf;

const W: u32 = 64;
const H: u32 = 48;

/// The bound: the C40's 40-bit registers and single-precision memory against f64 (the
/// target image-accuracy is 40 dB at 640×480; measured at 64×48: see the test output).
const MIN_PSNR_DB: f64 = 40.0;

fn scene_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenes")
        .join(name)
}

fn render(scene: Option<PathBuf>, workers: u32, rgb: bool) -> RunSummary {
    let opts = RunOptions {
        scene,
        workers: Some(workers),
        frames: Some(1),
        size: Some((W, H)),
        scalar: ScalarKind::C40,
        keep_frames: true,
        rgb,
        ..RunOptions::default()
    };
    match run::run(&opts) {
        Ok(s) => s,
        Err(e) => panic!("{workers} workers: {e}"),
    }
}

fn check(name: &str, scene: Option<PathBuf>, rgb: bool) {
    let t0 = std::time::Instant::now();
    let runs: Vec<RunSummary> = (1..=3).map(|n| render(scene.clone(), n, rgb)).collect();
    let wall = t0.elapsed().as_secs_f64();
    let frames: Vec<&Image> = runs.iter().map(|s| &s.frames[0].image).collect();
    for (i, f) in frames.iter().enumerate() {
        assert_eq!((f.width(), f.height()), (W, H));
        assert_eq!(runs[i].report.totals.pixels_received, Some((W * H) as u64));
        let traced: u64 = runs[i].report.totals.nodes.iter().map(|n| n.pixels).sum();
        assert_eq!(
            traced,
            (W * H) as u64,
            "{} workers: every pixel traced once",
            i + 1
        );
    }
    assert_eq!(
        frames[0], frames[1],
        "{name}: 1 and 2 workers give different frames"
    );
    assert_eq!(
        frames[0], frames[2],
        "{name}: 1 and 3 workers give different frames"
    );

    let parsed = match &scene {
        Some(p) => ppds_host::nff::read_file(p).unwrap().scene,
        None => {
            ppds_host::nff::parse_str(run::THESIS_20, "thesis-20.nff")
                .unwrap()
                .scene
        }
    };
    // The pre-flight memory check predicts what each worker really uses: the scene
    // record, the stand-ins and its permanent objects with their hierarchy.
    for (i, s) in runs.iter().enumerate() {
        let topo = run::topology_for_workers(i as u32 + 1).unwrap();
        for need in run::worker_memory::<c40::F40>(&parsed, &topo) {
            let used = s.report.memory[need.node].scene_words;
            let predicted = need.scene_words + need.stand_in_words + need.permanent_words;
            assert_eq!(
                used,
                Some(predicted as u32),
                "{name}, {} workers, node {}",
                i + 1,
                need.node
            );
        }
    }
    let format = if rgb {
        PixelFormat::Rgb
    } else {
        PixelFormat::Grey
    };
    let reference = reference::render(
        &parsed,
        W,
        H,
        &reference::Options {
            format,
            ..Default::default()
        },
    );
    let c = frames[2].compare(&reference).unwrap();
    for (i, s) in runs.iter().enumerate() {
        let r = &s.report;
        eprintln!(
            "{name} on {} worker(s): frame {:.3} ms emulated, printer port {} bytes {:.3} ms (bytes/166000 = {:.3} ms)",
            i + 1,
            r.frames[0].seconds * 1e3,
            r.frames[0].printer_port.bytes,
            r.frames[0].printer_port.busy_seconds * 1e3,
            r.frames[0].printer_port.bytes_over_rate_seconds * 1e3
        );
    }
    eprintln!(
        "{name}: PSNR {:.2} dB vs the reference, {} of {} pixels differ, max difference {}; 3 runs in {wall:.2} s",
        c.psnr, c.differing, c.pixels, c.max_diff
    );
    assert!(
        c.psnr >= MIN_PSNR_DB,
        "{name}: PSNR {:.2} dB < {MIN_PSNR_DB} dB ({} pixels differ, max {})",
        c.psnr,
        c.differing,
        c.max_diff
    );
}

#[test]
fn thesis_20_at_64x48_is_the_same_on_one_two_and_three_workers_and_near_the_reference() {
    check("thesis-20", None, false);
}

#[test]
fn balls_2_in_rgb_is_the_same_on_one_two_and_three_workers_and_near_the_reference() {
    check("balls-2", Some(scene_path("balls-2.nff")), true);
}

/// The full-size measurement of `docs/results.md` (thesis-20, 640×480, frame 1 on the
/// PPDS): `cargo test --release -p ppds-integration --test e2e_render -- --ignored
/// --nocapture`.
#[test]
#[ignore = "full-size measurement: run with --release -- --ignored --nocapture"]
fn thesis_20_full_size_frame_1() {
    let opts = RunOptions {
        frames: Some(1),
        keep_frames: true,
        ..RunOptions::default()
    };
    let s = run::run(&opts).unwrap_or_else(|e| panic!("{e}"));
    let scene = ppds_host::nff::parse_str(run::THESIS_20, "thesis-20.nff")
        .unwrap()
        .scene;
    let reference = reference::render(
        &scene,
        640,
        480,
        &reference::Options {
            threads: 2,
            ..Default::default()
        },
    );
    let c = s.frames[0].image.compare(&reference).unwrap();
    let r = &s.report;
    let f = &r.frames[0];
    eprintln!(
        "thesis-20 640x480 frame 1: {:.3} s emulated; printer port {} bytes, busy {:.4} s, bytes/166000 = {:.4} s; \
         workers' mean compute {:.1}% wait {:.1}%; PSNR {:.2} dB ({} pixels differ, max {}); wall {:.2} s, RTF {:.2}, peak RSS {:?} KiB",
        f.seconds,
        f.printer_port.bytes,
        f.printer_port.busy_seconds,
        f.printer_port.bytes_over_rate_seconds,
        100.0 * f.split.worker_compute / f.cycles as f64,
        100.0 * f.split.worker_wait / f.cycles as f64,
        c.psnr,
        c.differing,
        c.max_diff,
        r.host.wall_seconds,
        r.host.real_time_factor,
        r.host.peak_rss_kib
    );
    assert!(c.psnr >= MIN_PSNR_DB);
}
