//! `ppds model fit` on synthetic sweep results whose right answers are known: Equation 5's
//! S recovered as footnote 13 computes it, the resource model's printer-port and worker
//! terms, Hockney lines from hop sums, the training split, and the errors of bad input.

use ppds_host::model::{self, FitOptions, Split};
use ppds_host::sweep::tracestats::{TraceStats, TypeStats};
use ppds_host::sweep::{RunConfig, RunResult, Status, TopologyChoice, FORMAT, VERSION};
use serde_json::json;
use std::path::PathBuf;

const HZ: f64 = 25_000_000.0;

/// A frame: (seconds, [(pixels, blocks, compute cycles) per worker], printer bytes to the
/// PC, messages [(type, hops, words)]).
struct F {
    seconds: f64,
    workers: Vec<(u64, u64, u64)>,
    to_pc: u64,
    messages: Vec<(&'static str, u64, u64)>,
}

fn result(id: &str, workers: usize, objects: u32, seed: u32, frames: &[F]) -> RunResult {
    let config = RunConfig {
        objects: Some(objects),
        workers: Some(workers as u32),
        topology: TopologyChoice::Auto,
        size: (100, 100),
        frames: frames.len() as u32,
        seed,
        topology_name: format!("net-{workers}"),
        nodes: workers + 1,
        ..RunConfig::default()
    };
    let fr: Vec<serde_json::Value> = frames
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let mut nodes = vec![json!({"role": "root", "pixels": 0, "blocks": 0, "compute": 10})];
            for (p, b, c) in &f.workers {
                nodes.push(json!({"role": "worker", "pixels": p, "blocks": b, "compute": c}));
            }
            json!({
                "frame": i + 1,
                "seconds": f.seconds,
                "nodes": nodes,
                "messages": f.messages.iter().map(|(t, n, w)| json!({"type": t, "messages": n, "words": w})).collect::<Vec<_>>(),
                "printer_port": {"bytes_to_pc": f.to_pc, "bytes_to_board": 0},
            })
        })
        .collect();
    RunResult {
        format: FORMAT.into(),
        version: VERSION,
        sweep: "synthetic".into(),
        index: 0,
        id: id.into(),
        config,
        status: Status::Ok,
        error: None,
        wall_seconds: 0.0,
        report: Some(json!({
            "run": {"link_word_cycles": 5},
            "outcome": {"frames_completed": frames.len()},
            "frames": fr,
        })),
        trace: None,
    }
}

/// Equal shares of `pixels` over `p` workers, `cpp` cycles a pixel, `blocks` in all.
fn shares(p: usize, pixels: u64, blocks: u64, cpp: u64) -> Vec<(u64, u64, u64)> {
    (0..p)
        .map(|_| {
            (
                pixels / p as u64,
                blocks / p as u64,
                pixels / p as u64 * cpp,
            )
        })
        .collect()
}

/// Equation 5 with S = 0.05, T = 2 s, Z = 20, coherence 0.88 (1 200 of the 10 000 pixels
/// traced): every frame of every run obeys it exactly.
fn eq5_runs() -> Vec<RunResult> {
    let (t, s, z, c) = (2.0, 0.05, 20.0, 0.88);
    let q = |p: f64| t / p + s * z * (p - 1.0) * (1.0 - c);
    [1usize, 2, 3, 5, 8]
        .iter()
        .map(|&p| {
            let frames: Vec<F> = (0..4)
                .map(|_| F {
                    seconds: q(p as f64),
                    workers: shares(p, 1200, 40, 100),
                    to_pc: 4400,
                    messages: vec![],
                })
                .collect();
            result(&format!("eq5-w{p}"), p, z as u32, 0, &frames)
        })
        .collect()
}

#[test]
fn equation_5_recovers_s_as_footnote_13_does() {
    let runs = eq5_runs();
    let split = Split::parse("workers=1-3").unwrap();
    let f = model::fit(&runs, &split, "workers=1-3", FitOptions::default());
    // Frames 2-4 of the P = 2 and P = 3 runs: 6 values of S, all 0.05.
    assert_eq!(f.eq5.n, 6);
    assert!((f.eq5.s - 0.05).abs() < 1e-12, "S = {}", f.eq5.s);
    assert!(f.eq5.s_std < 1e-12);
    assert_eq!(f.eq5.t.values().copied().collect::<Vec<_>>(), vec![2.0]);
    // Held out: P = 5 and 8, predicted exactly.
    assert_eq!(f.test_errors.0.n, 6);
    assert!(f.test_errors.0.max_abs_pct < 1e-9);
    // Frame 1 is not counted (footnote 12) unless asked.
    let f1 = model::fit(&runs, &split, "", FitOptions { from_frame: 1 });
    assert_eq!(f1.eq5.n, 8);
    // Training on every run leaves nothing to test on: the table says so instead of a
    // perfect 0.0 % (found by the black-box test).
    let all = model::fit(
        &runs,
        &Split::parse("workers=1-8").unwrap(),
        "workers=1-8",
        FitOptions::default(),
    );
    assert_eq!(all.test_errors.0.n, 0);
    let table = all.table();
    let held_out = &table[table.find("held-out frames").unwrap()..];
    assert!(held_out.contains("none: no frames"), "{held_out}");
    assert!(!held_out.contains("median |error|"), "{held_out}");
}

#[test]
fn equation_5_takes_t_from_a_held_out_single_worker_run() {
    let runs = eq5_runs();
    // Train on P = 2, 3 only: T must come from the held-out P = 1 run, and says so.
    let split = Split::parse("workers=2,3").unwrap();
    let f = model::fit(&runs, &split, "workers=2,3", FitOptions::default());
    assert!((f.eq5.s - 0.05).abs() < 1e-12);
    assert_eq!(f.eq5.t_held_out.len(), 1);
    // P = 1 frames are never scored (T is the P = 1 measurement itself).
    assert!(f.test_errors.0.n == 6 && f.test_errors.1.n == 6);
}

fn printer_trace(bytes: u64, cycles_per_byte: u64) -> TraceStats {
    TraceStats {
        printer_bytes: bytes,
        printer_cycles: bytes * cycles_per_byte,
        ..TraceStats::default()
    }
}

#[test]
fn resource_model_printer_and_worker_terms() {
    // 1000 cycles a pixel, 10 000 pixels in 100 blocks, 40 400 bytes to the PC, the port
    // at 150 cycles a byte (traced). P = 1 is compute-bound: W + tail 0 + drain; P = 4
    // and 8 are printer-bound: bytes × 150 cycles.
    let (cpp, px, bl, bytes, cpb) = (1000.0, 10_000u64, 100u64, 40_400u64, 150.0);
    let w = cpp * px as f64 / HZ;
    let drain = 4.0 * px as f64 / bl as f64 * cpb / HZ;
    let printer = bytes as f64 * cpb / HZ;
    let q = |p: usize| {
        let pf = p as f64;
        printer.max(w / pf + w / bl as f64 * (1.0 - 1.0 / pf) + drain)
    };
    let mut runs = Vec::new();
    for p in [1usize, 2, 4, 8] {
        let frames: Vec<F> = (0..3)
            .map(|_| F {
                seconds: q(p),
                workers: shares(p, px, bl, cpp as u64),
                to_pc: bytes,
                messages: vec![],
            })
            .collect();
        let mut r = result(&format!("res-w{p}"), p, 20, 0, &frames);
        // The trace covers the 3 frames' bytes.
        r.trace = Some(printer_trace(3 * bytes, cpb as u64));
        runs.push(r);
    }
    let split = Split::parse("workers=1,2").unwrap();
    let f = model::fit(&runs, &split, "workers=1,2", FitOptions::default());
    assert!((f.resource.printer_cycles_per_byte - cpb).abs() < 1e-9);
    assert_eq!(f.resource.traced_runs, 2);
    assert!((f.resource.cycles_per_pixel[&1] - cpp).abs() < 1e-9);
    // Every frame predicted exactly; P = 4, 8 by the printer term.
    for r in &f.residuals {
        let t = r.resource.expect("a prediction");
        assert!(
            (t.total - r.measured).abs() < 1e-12,
            "{} frame {}: {} vs {}",
            r.run,
            r.frame,
            t.total,
            r.measured
        );
        if r.workers >= 4 {
            assert_eq!(t.total, t.printer);
        }
    }
    assert!(f.test_errors.1.max_abs_pct < 1e-9);
    // Equation 5 cannot follow the printer floor: its held-out error is large.
    assert!(f.test_errors.0.median_abs_pct > 10.0);
}

#[test]
fn hockney_lines_from_hop_sums() {
    // Hops of 4, 10 and 40 words taking 100 + 7 n cycles, each with 30 cycles of stall.
    let mut s = TypeStats {
        kind: "OBJR".into(),
        ..TypeStats::default()
    };
    for n in [4u64, 10, 40, 10] {
        let t = 100 + 7 * n + 30;
        s.messages += 1;
        s.words += n;
        s.cycles += t;
        s.stall += 30;
        s.words_sq += (n * n) as f64;
        s.words_cycles += (n * t) as f64;
        s.cycles_sq += (t * t) as f64;
        *s.words_stall.get_or_insert(0.0) += (n * 30) as f64;
    }
    let h = model::hockney_from(&s, 5.0);
    assert!(h.transfer_only);
    assert!((h.alpha - 100.0).abs() < 1e-6 && (h.beta - 7.0).abs() < 1e-9);
    assert!((h.stall - 30.0).abs() < 1e-9);
    // Without the stall sums (older results) the stall stays in α.
    s.words_stall = None;
    let h = model::hockney_from(&s, 5.0);
    assert!(!h.transfer_only);
    assert!((h.alpha - 130.0).abs() < 1e-6 && (h.beta - 7.0).abs() < 1e-9);
    // One length only: no slope to see, β is the one given.
    let one = TypeStats {
        kind: "RQ".into(),
        messages: 3,
        words: 12,
        cycles: 3 * 50,
        words_sq: 48.0,
        words_cycles: 12.0 * 50.0,
        ..TypeStats::default()
    };
    let h = model::hockney_from(&one, 5.0);
    assert_eq!((h.alpha, h.beta), (30.0, 5.0));
    // The common slope of two types with different intercepts.
    let mut a = s.clone();
    a.words_stall = Some(0.0);
    a.stall = 0;
    let slope = model::pooled_slope(&[&a, &one]).unwrap();
    assert!((slope - 7.0).abs() < 1e-9, "{slope}");
}

#[test]
fn errors_of_known_pairs() {
    let e = model::Errors::of(&[(1.0, 1.1), (2.0, 1.0), (4.0, 4.0)]);
    assert_eq!(e.n, 3);
    assert!((e.median_abs_pct - 10.0).abs() < 1e-9);
    assert!((e.max_abs_pct - 50.0).abs() < 1e-9);
    assert!((e.mean_abs_pct - 20.0).abs() < 1e-9);
    assert!((e.rmse - ((0.01 + 1.0) / 3.0f64).sqrt()).abs() < 1e-12);
    assert_eq!(model::Errors::of(&[]).n, 0);
}

#[test]
fn split_rules_and_their_errors() {
    let runs = eq5_runs();
    let s = Split::parse("workers=1-3; objects=20").unwrap();
    let taken: Vec<&str> = runs
        .iter()
        .filter(|r| s.takes(r))
        .map(|r| r.id.as_str())
        .collect();
    assert_eq!(taken, vec!["eq5-w1", "eq5-w2", "eq5-w3"]);
    assert!(Split::parse("").unwrap().takes(&runs[4]));
    assert!(Split::parse("coherence=off").unwrap().takes(&runs[0]));
    assert!(!Split::parse("coherence=on").unwrap().takes(&runs[0]));
    for (rule, says) in [
        ("workers", "KEY=VALUES"),
        ("colour=red", "unknown key"),
        ("seed=", "no values"),
        ("workers=x", "workers"),
        ("coherence=yes", "on or off"),
        ("speed=fast", "not a number"),
    ] {
        let e = Split::parse(rule).unwrap_err();
        assert!(e.contains(says), "{rule}: {e}");
    }
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ppds-model-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn bad_input_is_an_error_naming_what() {
    let d = tmp("bad");
    // No result files.
    let e = model::fit_files(std::slice::from_ref(&d), "", FitOptions::default()).unwrap_err();
    assert!(e.contains("no result files"), "{e}");
    // Not JSON: the file, line and column.
    std::fs::write(d.join("a.json"), "{\n  \"format\": 3,\n").unwrap();
    let e = model::fit_files(&[d.join("a.json")], "", FitOptions::default()).unwrap_err();
    assert!(
        e.contains("a.json:2:") && e.contains("not a ppds sweep result"),
        "{e}"
    );
    // Another format.
    let mut r = eq5_runs().remove(0);
    r.format = "something-else".into();
    std::fs::write(d.join("b.json"), serde_json::to_string(&r).unwrap()).unwrap();
    let e = model::fit_files(&[d.join("b.json")], "", FitOptions::default()).unwrap_err();
    assert!(e.contains("b.json") && e.contains("something-else"), "{e}");
    // A missing file.
    let e = model::fit_files(&[d.join("none.json")], "", FitOptions::default()).unwrap_err();
    assert!(e.contains("none.json") && e.contains("cannot read"), "{e}");
    // Good files, but a split taking nothing, no single-worker run, frame 0.
    let d2 = tmp("good");
    for r in eq5_runs().into_iter().skip(1) {
        std::fs::write(
            d2.join(format!("{}.json", r.id)),
            serde_json::to_string(&r).unwrap(),
        )
        .unwrap();
    }
    let e = model::fit_files(
        std::slice::from_ref(&d2),
        "workers=40",
        FitOptions::default(),
    )
    .unwrap_err();
    assert!(e.contains("no training frame"), "{e}");
    let e = model::fit_files(std::slice::from_ref(&d2), "", FitOptions::default()).unwrap_err();
    assert!(e.contains("Equation 5 needs T"), "{e}");
    let e =
        model::fit_files(std::slice::from_ref(&d2), "", FitOptions { from_frame: 0 }).unwrap_err();
    assert!(e.contains("from 1"), "{e}");
    let e =
        model::fit_files(std::slice::from_ref(&d2), "workers", FitOptions::default()).unwrap_err();
    assert!(e.contains("KEY=VALUES"), "{e}");
    let _ = std::fs::remove_dir_all(&d);
    let _ = std::fs::remove_dir_all(&d2);
}

#[test]
fn a_fit_writes_json_and_charts() {
    let d = tmp("charts");
    for r in eq5_runs() {
        std::fs::write(
            d.join(format!("{}.json", r.id)),
            serde_json::to_string(&r).unwrap(),
        )
        .unwrap();
    }
    let (runs, f) = model::fit_files(
        std::slice::from_ref(&d),
        "workers=1-3",
        FitOptions::default(),
    )
    .unwrap();
    assert_eq!(runs.len(), 5);
    let v: serde_json::Value = serde_json::from_str(&f.to_json()).unwrap();
    assert_eq!(v["format"], "ppds-model-fit");
    assert!((v["eq5"]["s"].as_f64().unwrap() - 0.05).abs() < 1e-12);
    assert!(f.table().contains("S = 0.050000"));
    let sp = Split::parse("workers=1-3").unwrap();
    let pts = model::points(&runs, &|r| sp.takes(r));
    let files = model::chart::write_charts(&f, &pts, &d.join("charts"), "test").unwrap();
    assert_eq!(files.len(), 2);
    for p in &files {
        let svg = std::fs::read_to_string(p).unwrap();
        assert!(
            svg.starts_with("<svg") || svg.contains("<svg"),
            "{}",
            p.display()
        );
    }
    // Same input, same fit.
    let (_, g) = model::fit_files(
        std::slice::from_ref(&d),
        "workers=1-3",
        FitOptions::default(),
    )
    .unwrap();
    assert_eq!(f.to_json(), g.to_json());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn equation_5_uses_the_same_frame_on_one_processor() {
    // T differs frame by frame (frame 1 a full render, later frames less): S is still
    // recovered exactly, frame 1 included, because each frame is divided by its own T.
    let ts = [8.0, 2.0, 1.0, 3.0];
    let (s, z, c) = (0.02, 20.0, 0.88);
    let runs: Vec<RunResult> = [1usize, 2, 3, 6]
        .iter()
        .map(|&p| {
            let pf = p as f64;
            let frames: Vec<F> = ts
                .iter()
                .map(|t| F {
                    seconds: t / pf + s * z * (pf - 1.0) * (1.0 - c),
                    workers: shares(p, 1200, 40, 100),
                    to_pc: 4400,
                    messages: vec![],
                })
                .collect();
            result(&format!("tf-w{p}"), p, 20, 0, &frames)
        })
        .collect();
    let split = Split::parse("workers=1-3").unwrap();
    let f = model::fit(&runs, &split, "", FitOptions { from_frame: 1 });
    assert!((f.eq5.s - s).abs() < 1e-12, "S = {}", f.eq5.s);
    assert!(f.test_errors.0.max_abs_pct < 1e-9);
    // The group's T is the mean.
    assert_eq!(f.eq5.t.values().copied().collect::<Vec<_>>(), vec![3.5]);
}
