//! `ppds bench`'s sections on a tiny workload: structure and the figures that do not
//! depend on the host (never timings).

use ppds_host::bench::model::{median, BenchFile};
use ppds_host::bench::{targets, workloads, Config};
use std::path::PathBuf;

fn tiny() -> Config {
    Config {
        quick: true,
        runs: 1,
        width: 64,
        height: 48,
        // One frame: independent of the animation firmware's later frames.
        frames: 1,
        quanta: vec![100],
        workspace: PathBuf::from("."),
        cargo: PathBuf::from("cargo"),
        progress: false,
    }
}

#[test]
fn the_speed_section_measures_every_quantum_against_the_reference() {
    let s = workloads::speed(&tiny());
    assert!(s.errors.is_empty(), "{:?}", s.errors);
    let quanta: Vec<u64> = s.quanta.iter().map(|p| p.quantum).collect();
    assert!(quanta.contains(&c40_sim::WORD_TIME) && quanta.contains(&100));
    // The quantum `ppds run` chooses for the workload at this size is always measured.
    let planned = ppds_host::run::plan_quantum(
        &ppds_host::run::topology_for_workers(3).unwrap(),
        &ppds_host::run::VmPlan::whole("test"),
        64 * 48,
    )
    .0;
    assert!(quanta.contains(&planned), "{planned} in {quanta:?}");
    assert_eq!(
        s.default_quantum, planned,
        "the section's default is ppds run's"
    );
    let r = targets::point(&s, s.reference_quantum).unwrap();
    assert_eq!(r.max_frame_error_pct, 0.0);
    assert!(!r.frame_cycles.is_empty());
    for p in &s.quanta {
        assert_eq!(p.frame_cycles.len(), r.frame_cycles.len());
        assert_eq!(p.wall_seconds.len(), 1);
    }
    assert_eq!(s.functional_wall_seconds.len(), 1);
    assert_eq!(s.overhead_pairs.len(), 1);
    let mut f = BenchFile::new();
    f.speed = Some(s);
    let rows = targets::rows(&f);
    for id in [
        "speed-rtf",
        "speed-overhead",
        "fidelity-error",
        "fidelity-speed",
    ] {
        let row = rows.iter().find(|r| r.id == id).unwrap();
        assert!(row.met.is_some(), "{id}: {}", row.figure);
    }
    let fe = rows.iter().find(|r| r.id == "fidelity-error").unwrap();
    if c40_sim::SimConfig::default().quantum == c40_sim::WORD_TIME {
        assert_eq!(fe.met, Some(true));
    }
    // The file survives a round trip (serde_json's default float parsing may be one ulp
    // off for 17-digit values, so numbers compare to 1e-15 relative).
    let back = BenchFile::parse(&f.to_json()).unwrap();
    let a: serde_json::Value = serde_json::from_str(&back.to_json()).unwrap();
    let b: serde_json::Value = serde_json::from_str(&f.to_json()).unwrap();
    assert!(close(&a, &b), "{a}\n{b}");
}

fn close(a: &serde_json::Value, b: &serde_json::Value) -> bool {
    use serde_json::Value as V;
    match (a, b) {
        (V::Number(x), V::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            x == y || (x - y).abs() <= 1e-15 * x.abs().max(y.abs())
        }
        (V::Array(x), V::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(x, y)| close(x, y))
        }
        (V::Object(x), V::Object(y)) => {
            x.len() == y.len() && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| close(v, w)))
        }
        _ => a == b,
    }
}

#[test]
fn the_accuracy_section_compares_formats_and_network_sizes() {
    let a = workloads::accuracy(&tiny());
    assert!(a.errors.is_empty(), "{:?}", a.errors);
    assert_eq!(a.formats.len(), 6);
    let c40 = a
        .formats
        .iter()
        .find(|p| p.scalar == "c40" && p.backend == "timed")
        .unwrap();
    assert!(c40.psnr_db.is_none_or(|d| d >= 40.0), "{c40:?}");
    assert!(c40.emulated_seconds.is_some());
    let f = a
        .formats
        .iter()
        .find(|p| p.scalar == "f64" && p.backend == "functional")
        .unwrap();
    assert_eq!(f.emulated_seconds, None);
    assert_eq!(a.processors.len(), 3);
    assert!(a.identical_across_workers, "{:?}", a.worker_differences);
    let c = a.calibration.as_ref().unwrap();
    assert!(c.one_worker_frame_seconds > 0.0);
    assert_eq!(c.thesis_t_seconds, 8.5);
}

#[test]
fn bad_bench_files_are_clear_errors() {
    assert!(BenchFile::parse("{").unwrap_err().contains("not JSON"));
    assert!(
        BenchFile::parse("{\"format\": \"ppds-run-report\", \"version\": 1}")
            .unwrap_err()
            .contains("not a bench file")
    );
    assert!(
        BenchFile::parse("{\"format\": \"ppds-bench\", \"version\": 99}")
            .unwrap_err()
            .contains("version 99")
    );
    let e = BenchFile::parse("{\"format\": \"ppds-bench\", \"version\": 1,\n\"speed\": 3}")
        .unwrap_err();
    // It says where: the line and column of the bad value.
    assert!(
        e.contains("not a valid bench file") && e.contains("line 2"),
        "{e}"
    );
    let e = BenchFile::read(std::path::Path::new("/nonexistent/bench.json")).unwrap_err();
    assert!(e.contains("/nonexistent/bench.json"), "{e}");
    assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
    assert_eq!(median(&[4.0, 1.0]), 2.5);
    assert_eq!(median(&[]), 0.0);
}

#[test]
fn a_bench_saves_the_file_after_each_section() {
    use ppds_host::bench::{measure, Section};
    let mut f = BenchFile::new();
    let mut saved: Vec<(bool, bool)> = Vec::new();
    measure(
        &tiny(),
        &[Section::Speed, Section::Accuracy],
        &mut f,
        &mut |f: &BenchFile| saved.push((f.speed.is_some(), f.accuracy.is_some())),
    );
    // The first save already holds the speed section, before accuracy ran.
    assert_eq!(saved, vec![(true, false), (true, true)]);
    let s = f.speed.as_ref().unwrap();
    assert!(
        s.meta.command.contains("--only speed"),
        "{}",
        s.meta.command
    );
    assert!(s.meta.seconds > 0.0);
}

/// A bench file read and written again is the same text, to the last digit: `ppds bench
/// --only X` rewrites the file, and must leave the sections it did not run as they were
/// (serde_json's `float_roundtrip`; without it the stability section's errors changed in
/// their 16th digit).
#[test]
fn the_committed_bench_file_reads_back_to_the_same_text() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../results/bench.json");
    let text = std::fs::read_to_string(&path).unwrap();
    let again = BenchFile::parse(&text).unwrap().to_json() + "\n";
    assert!(
        again == text,
        "results/bench.json does not read back to itself"
    );
}
