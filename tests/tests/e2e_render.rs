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

/// A star-shaped (concave) polygon of `n` vertices in the plane z = 0, lit by two lights,
/// with a sphere in front casting a shadow on it, written as an NFF file.
fn star_scene(n: usize) -> PathBuf {
    let mut t = String::from(
        "v\nfrom 0 0 6\nat 0 0 0\nup 0 1 0\nangle 40\nhither 1\nresolution 64 48\n\
         b 0.1 0.1 0.2\nl 2 3 6\nl -3 1 5\nf 0.8 0.3 0.2 0.7 0.3 20 0 1\n",
    );
    t.push_str(&format!("p {n}\n"));
    for k in 0..n {
        let a = std::f64::consts::TAU * k as f64 / n as f64;
        let r = if k % 2 == 0 { 1.8 } else { 1.1 };
        t.push_str(&format!("{:.5} {:.5} 0\n", r * a.cos(), r * a.sin()));
    }
    t.push_str("f 0.2 0.6 0.9 0.6 0.4 30 0 1\ns 0.4 0.3 1.2 0.5\n");
    let p = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("star-{n}.nff"));
    std::fs::write(&p, t).unwrap();
    p
}

/// An OBJ longer than a landing buffer (43 words: a polygon of more than 13 vertices
/// with C40 scalars, 6 with f64) goes from the root to its workers in OBJP parts
/// (`docs/protocol.md`), which each worker puts together. The frame is the same on one
/// and three workers of the PPDS and on the 3×3 grid of 8 workers (whose messages to
/// most workers are forwarded by other workers, part by part), and near the reference
/// renderer.
#[test]
fn a_polygon_of_many_vertices_goes_in_parts_and_renders_near_the_reference() {
    for (n, scalar) in [
        (60, ScalarKind::C40),
        (85, ScalarKind::C40),
        (40, ScalarKind::F64),
    ] {
        let path = star_scene(n);
        let runs: Vec<RunSummary> = [1, 3, 8]
            .into_iter()
            .map(|workers| {
                let opts = RunOptions {
                    scene: Some(path.clone()),
                    workers: Some(workers),
                    frames: Some(1),
                    scalar,
                    keep_frames: true,
                    ..RunOptions::default()
                };
                run::run(&opts).unwrap_or_else(|e| panic!("{n} vertices, {workers} workers: {e}"))
            })
            .collect();
        // The parts went: ceil(OBJ words / OBJ_PART_WORDS) to each worker (the star
        // spans every worker's space), each once on the PPDS, where the root reaches every
        // worker in one hop; on the grid each part also crosses the workers between.
        let w = if scalar == ScalarKind::F64 { 2 } else { 1 };
        let parts = (4 + 3 * w * n as u64).div_ceil(ppds_protocol::OBJ_PART_WORDS as u64);
        let objp: Vec<u64> = runs
            .iter()
            .map(|s| {
                s.report.frames[0]
                    .messages
                    .iter()
                    .filter(|m| m.kind == "OBJP")
                    .map(|m| m.messages)
                    .sum()
            })
            .collect();
        assert_eq!(objp[0], parts, "{n} vertices, 1 worker");
        assert_eq!(objp[1], 3 * parts, "{n} vertices, 3 workers");
        assert!(
            objp[2] > 8 * parts && objp[2] % parts == 0,
            "{n} vertices, the grid: {} OBJP messages, {parts} parts an object",
            objp[2]
        );
        let frames: Vec<&Image> = runs.iter().map(|s| &s.frames[0].image).collect();
        assert_eq!(frames[0], frames[1], "{n} vertices: 1 and 3 workers differ");
        assert_eq!(
            frames[0], frames[2],
            "{n} vertices: the PPDS and the grid differ"
        );
        let scene = ppds_host::nff::read_file(&path).unwrap().scene;
        let reference = reference::render(&scene, W, H, &reference::Options::default());
        let c = frames[0].compare(&reference).unwrap();
        // The polygon is really there: the star's pixels (lit, or in the sphere's
        // shadow) against a scene with the sphere alone.
        let mut alone = scene.clone();
        alone
            .objects
            .retain(|o| !matches!(o.shape, ppds_host::scene::Shape::Polygon { .. }));
        let without = reference::render(&alone, W, H, &reference::Options::default());
        let star = frames[0].compare(&without).unwrap().differing;
        // (Measured: 614 of the 3072 pixels for 60 vertices.)
        assert!(
            star > c.pixels / 10,
            "{n} vertices: the star covers {star} pixels"
        );
        eprintln!(
            "star polygon of {n} vertices ({scalar:?}): {star} pixels of the star; PSNR {:.2} dB, {} of {} pixels differ, max {}",
            c.psnr, c.differing, c.pixels, c.max_diff
        );
        assert!(c.psnr >= MIN_PSNR_DB, "{n} vertices: PSNR {:.2} dB", c.psnr);
    }
}
