//! `ppds chart`: charts and the results page from a bench file.

use ppds_host::bench::model::*;
use ppds_host::chart::{charts, plot, results};
use std::path::Path;

fn meta(cmd: &str) -> Meta {
    Meta {
        machine: Machine {
            nproc: 2,
            cpu: "Test CPU".into(),
            load_before: Some(1.5),
        },
        commit: "abc1234".into(),
        date: "2026-12-14 12:00".into(),
        command: cmd.into(),
        seconds: 10.0,
        quick: false,
    }
}

fn sample() -> BenchFile {
    let mut f = BenchFile::new();
    let wl = Workload {
        scene: "thesis-20".into(),
        width: 640,
        height: 480,
        frames: 2,
        workers: 3,
        runs: 3,
    };
    f.speed = Some(SpeedSection {
        meta: meta("ppds bench --only speed"),
        workload: wl.clone(),
        reference_quantum: 5,
        default_quantum: 5,
        quanta: vec![
            QuantumPoint {
                quantum: 5,
                frame_cycles: vec![100, 100],
                emulated_seconds: 7.7,
                wall_seconds: vec![5.0, 5.5, 6.0],
                wall_median: 5.5,
                real_time_factor: 1.4,
                ..QuantumPoint::default()
            },
            QuantumPoint {
                quantum: 500,
                frame_cycles: vec![100, 101],
                emulated_seconds: 7.7,
                wall_seconds: vec![2.0],
                wall_median: 2.0,
                max_frame_error_pct: 1.0,
                mean_frame_error_pct: 0.5,
                real_time_factor: 3.8,
                ..QuantumPoint::default()
            },
        ],
        functional_wall_seconds: vec![1.0],
        functional_wall_median: 1.0,
        overhead_pairs: vec![5.5],
        overhead_frames: 2,
        overhead_timed_wall_seconds: vec![],
        functional_cpu_seconds: vec![0.9],
        overhead_timed_cpu_seconds: vec![],
        errors: vec![],
    });
    f.accuracy = Some(AccuracySection {
        meta: meta("ppds bench --only accuracy"),
        workload: wl,
        reference_wall_seconds: 0.3,
        formats: vec![
            FormatPoint {
                scalar: "c40".into(),
                backend: "timed".into(),
                wall_seconds: 1.0,
                cpu_seconds: 0.9,
                emulated_seconds: Some(2.0),
                psnr_db: Some(60.0),
                differing: 3,
                max_diff: 2,
            },
            FormatPoint {
                scalar: "f64".into(),
                backend: "functional".into(),
                wall_seconds: 0.2,
                cpu_seconds: 0.2,
                emulated_seconds: None,
                psnr_db: None,
                differing: 0,
                max_diff: 0,
            },
        ],
        processors: (1..=3)
            .map(|w| ProcessorPoint {
                workers: w,
                frame_seconds: vec![20.0 / w as f64, 18.0 / w as f64],
                mean_later_seconds: 18.0 / w as f64,
                worker_compute_pct: 90.0,
                printer_port_pct: 40.0,
                wall_seconds: 9.0,
            })
            .collect(),
        identical_across_workers: true,
        worker_differences: vec![],
        calibration: Some(Calibration {
            one_worker_frame_seconds: 18.0,
            one_worker_compute_seconds: 17.5,
            printer_port_seconds: 7.4,
            thesis_t_seconds: 8.5,
            ratio: 18.0 / 8.5,
            width: 640,
            height: 480,
        }),
        errors: vec![],
    });
    f.coherence = Some(CoherenceSection {
        meta: meta("ppds bench --only coherence"),
        status: "not measurable yet".into(),
        ..CoherenceSection::default()
    });
    f.stability = Some(StabilitySection {
        meta: meta("ppds bench --only stability"),
        nr_operands: 10,
        nr: (0..=3)
            .map(|s| NrRow {
                op: "a/b".into(),
                steps: s,
                c40_bits: 8.0 * (s + 1) as f64,
                f64_bits: (8.0 * 2f64.powi(s as i32)).min(53.0),
                ..NrRow::default()
            })
            .collect(),
        sphere: vec![SphereRow {
            case: "far".into(),
            distance: 100.0,
            grazing: 1.0,
            scalar: "c40".into(),
            rays: 10,
            max_rel_t_error: 1e-7,
            ..SphereRow::default()
        }],
        acne_size: (64, 48),
        acne: vec![AcneRow {
            epsilon: 0.0,
            scalar: "c40".into(),
            differing: 5,
            max_diff: 100,
            psnr_db: Some(30.0),
            darker: 5,
        }],
        errors: vec![],
    });
    f
}

#[test]
fn charts_are_written_with_labelled_axes_and_their_source() {
    let f = sample();
    let dir = std::env::temp_dir().join(format!("ppds-chart-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let list = charts(&f, Path::new("results/bench.json"));
    let files: Vec<&str> = list.iter().map(|c| c.file).collect();
    for want in [
        "fidelity.svg",
        "formats.svg",
        "fig28-processors.svg",
        "fig26-27-frames.svg",
        "newton-raphson.svg",
        "sphere-far.svg",
        "acne.svg",
    ] {
        assert!(files.contains(&want), "{want} in {files:?}");
    }
    for c in &list {
        let path = dir.join(c.file);
        plot::draw(&c.chart, &path).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        assert!(svg.starts_with("<svg"), "{}", c.file);
        assert!(
            svg.contains(&c.chart.x.label.replace('&', "&amp;")),
            "{}: x label",
            c.file
        );
        assert!(
            svg.contains("results/bench.json"),
            "{}: data source",
            c.file
        );
        assert!(svg.contains("abc1234"), "{}: commit", c.file);
    }
    // Deterministic: the same data draws the same bytes.
    let c = &list[0];
    plot::draw(&c.chart, &dir.join("again.svg")).unwrap();
    assert_eq!(
        std::fs::read(dir.join(c.file)).unwrap(),
        std::fs::read(dir.join("again.svg")).unwrap()
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_results_page_has_every_target_chart_machine_and_kept_section() {
    let f = sample();
    let list = charts(&f, Path::new("results/bench.json"));
    let hand = "## f40-throughput\n\nhand-written figures\n";
    let page = results::page(
        &f,
        Path::new("results/bench.json"),
        "../results/charts",
        &list,
        hand,
    );
    for id in [
        "speed-rtf",
        "speed-overhead",
        "f40-throughput",
        "fidelity-error",
        "fidelity-speed",
        "link-equivalence",
        "image-accuracy",
        "coherence-speedup",
        "memory",
        "| ci |",
    ] {
        assert!(page.contains(id), "{id}");
    }
    for c in &list {
        assert!(
            page.contains(&format!("../results/charts/{}", c.file)),
            "{}",
            c.file
        );
    }
    assert!(page.contains("Test CPU") && page.contains("abc1234"));
    assert!(page.contains("hand-written figures"));
    assert!(page.contains("not measurable yet"));
    assert!(page.contains("T = 8.5 s") || page.contains("8.5"));
    // Regenerating keeps every section: the page's own headings are generated or kept.
    results::check_kept(&page, hand).unwrap();
    assert!(results::check_kept("## Someone's notes\n", hand).is_err());
}

fn coherence_run(
    mode: &str,
    speed: f64,
    moving: u32,
    later: f64,
    differing: usize,
) -> CoherenceRun {
    CoherenceRun {
        mode: mode.into(),
        speed,
        moving,
        workers: 3,
        frames: (0..4)
            .map(|k| CoherenceFrame {
                seconds: if k == 0 { 8.0 } else { later },
                retraced: if mode == "full" { 640 * 480 } else { 15_000 },
                coherence: if mode == "full" || k == 0 { 0.0 } else { 0.95 },
                differing: if k == 0 { 0 } else { differing },
                max_diff: if differing > 0 { 3 } else { 0 },
                psnr_db: (k > 0 && differing > 0).then_some(55.0),
                differing_from_full: None,
                psnr_from_full_db: None,
            })
            .collect(),
        wall_seconds: 10.0,
    }
}

#[test]
fn coherence_runs_give_the_speedup_target_and_figures_26_27_30_31() {
    let mut f = sample();
    let mut runs = Vec::new();
    for speed in [1.0, 5.0] {
        runs.push(coherence_run("full", speed, 20, 7.5, 0));
        runs.push(coherence_run("coherence", speed, 20, 0.4 * speed, 12));
        runs.push(coherence_run("local-first", speed, 20, 0.3 * speed, 40));
    }
    runs.push(coherence_run("full", 1.0, 5, 7.5, 0));
    runs.push(coherence_run("coherence", 1.0, 5, 0.2, 3));
    f.coherence = Some(CoherenceSection {
        meta: meta("ppds bench --only coherence"),
        status: "measured".into(),
        workload: Workload {
            scene: "thesis-20".into(),
            width: 640,
            height: 480,
            frames: 4,
            workers: 3,
            runs: 1,
        },
        ground_truth: "the full re-render of the same frame".into(),
        runs,
        errors: vec![],
        crossover: None,
    });
    let back = BenchFile::parse(&f.to_json()).unwrap();
    assert_eq!(back, f);
    let list = charts(&f, Path::new("results/bench.json"));
    let files: Vec<&str> = list.iter().map(|c| c.file).collect();
    for want in [
        "coherence.svg",
        "fig26-speed1.svg",
        "fig27-speed5.svg",
        "fig30-coherence.svg",
        "fig31-moving.svg",
    ] {
        assert!(files.contains(&want), "{want} in {files:?}");
    }
    // The full-re-render-only Figures 26-27 give way to the coherence ones.
    assert!(!files.contains(&"fig26-27-frames.svg"));
    let rows = ppds_host::bench::targets::rows(&f);
    let row = rows.iter().find(|r| r.id == "coherence-speedup").unwrap();
    // 3 later frames of 7.5 s against 3 of 0.4 s.
    assert_eq!(row.met, Some(true), "{}", row.figure);
    assert!(row.figure.starts_with("18.75×"), "{}", row.figure);
    assert!(row.figure.contains("12 pixels"), "{}", row.figure);
    let page = results::page(&f, Path::new("results/bench.json"), "c", &list, "");
    for c in &list {
        assert!(page.contains(&format!("c/{}", c.file)), "{}", c.file);
    }
    assert!(page.contains("local-first"));
    results::check_kept(&page, "").unwrap();
    let dir = std::env::temp_dir().join(format!("ppds-coh-chart-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for c in list
        .iter()
        .filter(|c| c.file.starts_with("fig3") || c.file == "coherence.svg")
    {
        plot::draw(&c.chart, &dir.join(c.file)).unwrap();
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
