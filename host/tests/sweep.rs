//! `ppds sweep`: the sweep file's expansion and errors, a tiny sweep end to end (result
//! files, a failing run that keeps its partial result, skip-existing), and the emitted
//! jobs.

use ppds_host::sweep::{self, file, Emit, Status, SweepOptions, TopologyChoice};
use std::path::Path;

fn parse(text: &str) -> Result<sweep::SweepFile, file::SweepFileError> {
    file::parse(text, "t.toml", Path::new("."))
}

fn err(text: &str) -> String {
    parse(text).unwrap_err().to_string()
}

#[test]
fn vary_is_a_product_with_the_last_key_fastest_then_the_runs() {
    let s = parse(
        r#"
name = "x"
[base]
size = "32x24"
frames = 2
[vary]
workers = [1, 2]
speed = [1, 5]
[[run]]
topology = "grid-3x3x3-centre"
"#,
    )
    .unwrap();
    assert_eq!(s.name, "x");
    assert_eq!(s.runs.len(), 5);
    let w: Vec<(usize, f64)> = s.runs.iter().map(|r| (r.worker_count(), r.speed)).collect();
    assert_eq!(w, vec![(1, 1.0), (1, 5.0), (2, 1.0), (2, 5.0), (26, 1.0)]);
    assert!(s.runs.iter().all(|r| r.size == (32, 24) && r.frames == 2));
    assert_eq!(s.runs[4].topology_name, "grid-3x3x3-centre");
    assert_eq!(s.runs[4].root.clone(), sweep::RootChoice::Corner); // not used by a name
                                                                   // Ids are unique and file-name safe.
    let mut ids: Vec<String> = s.runs.iter().enumerate().map(|(i, r)| r.id(i)).collect();
    assert!(ids.iter().all(|i| i
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))));
    ids.sort();
    ids.dedup();
    assert_eq!(ids.len(), 5);
}

#[test]
fn grids_from_a_worker_count() {
    let s = parse(
        r#"
[vary]
workers = [7, 26, 63]
topology = ["grid3d", "auto"]
root = ["corner", "centre"]
"#,
    )
    .unwrap();
    let names: Vec<&str> = s.runs.iter().map(|r| r.topology_name.as_str()).collect();
    assert_eq!(
        names,
        vec![
            "grid-2x2x2-corner",
            "grid-2x2x2-centre",
            "grid-2x2x2-corner",
            "grid-2x2x2-centre",
            "grid-3x3x3-corner",
            "grid-3x3x3-centre",
            "grid-3x3x3-corner",
            "grid-3x3x3-centre",
            "grid-4x4x4-corner",
            "grid-4x4x4-centre",
            "grid-4x4x4-corner",
            "grid-4x4x4-centre",
        ]
    );
    assert_eq!(s.runs[5].nodes, 27);
    let t = parse("[base]\nworkers = 8\ntopology = \"grid2d\"\n").unwrap();
    assert_eq!(t.runs[0].topology_name, "grid-3x3-corner");
    assert_eq!(t.runs[0].topology, TopologyChoice::Grid2d);
}

#[test]
fn bad_files_name_the_line() {
    assert!(err("[base]\nsize = \"64\"\n").starts_with("t.toml:2: size \"64\""));
    assert!(err("[base]\nfrmes = 3\n").starts_with("t.toml:2: unknown field `frmes`"));
    assert!(err("[vary]\nworkers = [1, 0]\n").starts_with("t.toml:2: workers = 0"));
    assert!(err("[vary]\nworkers = []\n").contains("t.toml:2: vary.workers is an empty list"));
    assert!(err("[base]\nspeed = -1\n").starts_with("t.toml:2: speed = -1"));
    assert!(err("[base]\nspeed = \"fast\"\n").starts_with("t.toml:2:"));
    assert!(err("[base]\ntopology = \"torus-9\"\n").starts_with("t.toml:2: topology \"torus-9\""));
    assert!(err("[base]\nroot = \"middle\"\n").starts_with("t.toml:2: root \"middle\""));
    assert!(err("[base]\nscalar = \"f16\"\n").starts_with("t.toml:2: unknown scalar"));
    assert!(err("[base]\nscene = \"nope.nff\"\n")
        .starts_with("t.toml:2: scene \"nope.nff\": no such file"));
    assert!(
        err("\n[base]\nworkers = 3\ntopology = \"grid-3x3x3-corner\"\n")
            .starts_with("t.toml:4: workers = 3 but topology grid-3x3x3-corner has 27 nodes")
    );
    assert!(err("[base]\nworkers = 3\n[base]\n").starts_with("t.toml:3:"));
    assert!(err("[vary]\nseed = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]\nframes = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]\nspeed = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]\nworkers = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11]\n").contains("more than 10000 runs"));
    if !sweep::COHERENCE_AVAILABLE {
        assert!(err("[base]\ncoherence = true\n").starts_with("t.toml:2: coherence = true"));
    }
    // Missing files are errors, not panics.
    let e = file::read(Path::new("/nonexistent/sweep.toml")).unwrap_err();
    assert!(e.to_string().contains("cannot read"));
}

#[test]
fn a_tiny_sweep_writes_one_result_per_run_and_keeps_failures() {
    let dir = std::env::temp_dir().join(format!("ppds-sweep-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    // Run 1 cannot start (a scene that does not parse); run 2 is traced.
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("bad.nff"), "s 0 0 0\n").unwrap();
    let text = r#"
name = "tiny"
[base]
size = "32x24"
frames = 2
[vary]
workers = [1, 2]
[[run]]
scene = "bad.nff"
[[run]]
objects = 5
workers = 1
trace = true
"#;
    let s = file::parse(text, "tiny.toml", &dir).unwrap();
    let out = dir.join("out");
    let opts = SweepOptions {
        out: out.clone(),
        jobs: 2,
        only: None,
        skip_existing: false,
        keep_traces: false,
        progress: false,
    };
    let summary = sweep::run_sweep(&s, &opts).unwrap();
    assert_eq!(summary.runs.len(), 4);
    assert!(summary.write_errors.is_empty());
    let results: Vec<sweep::RunResult> = (0..4)
        .map(|i| sweep::read_result(&out.join(format!("{}.json", s.runs[i].id(i)))).unwrap())
        .collect();
    assert_eq!(results[0].status, Status::Ok);
    assert_eq!(results[1].status, Status::Ok);
    assert_eq!(results[2].status, Status::Error);
    assert!(results[2].error.as_deref().unwrap().contains("bad.nff"));
    assert!(results[2].report.is_none());
    assert_eq!(results[3].status, Status::Ok);
    // The report is `ppds run --json`'s.
    let rep = results[0].report.as_ref().unwrap();
    assert_eq!(rep["format"], "ppds-run-report");
    assert_eq!(rep["frames"].as_array().unwrap().len(), 2);
    assert_eq!(rep["run"]["nodes"], 2);
    // The traced run keeps its statistics, not its trace.
    let t = results[3].trace.as_ref().unwrap();
    assert!(t
        .types
        .iter()
        .any(|x| x.kind == "IMAGE" && x.card && x.messages > 0));
    assert!(t.printer_bytes > 0);
    assert!(!out.join(format!("{}.trace", s.runs[3].id(3))).exists());
    assert_eq!(rep["run"]["scene"], "built-in thesis-20");
    let r3 = results[3].report.as_ref().unwrap();
    assert!(r3["run"]["scene"]
        .as_str()
        .unwrap()
        .ends_with("thesis-5.nff"));
    // Deterministic: the same run gives the same report (host figures aside).
    let again = sweep::run_one("tiny", 0, &s.runs[0], &out, false);
    let strip = |v: &serde_json::Value| {
        let mut v = v.clone();
        v.as_object_mut().unwrap().remove("host");
        v
    };
    assert_eq!(strip(again.report.as_ref().unwrap()), strip(rep));
    // Skip-existing runs only what is missing or not ok.
    let again = sweep::run_sweep(
        &s,
        &SweepOptions {
            skip_existing: true,
            ..opts.clone()
        },
    )
    .unwrap();
    assert_eq!(again.skipped, 3);
    assert_eq!(again.runs.len(), 1);
    // A bad --only is an error naming the range.
    let e = sweep::run_sweep(
        &s,
        &SweepOptions {
            only: Some(vec![9]),
            ..opts
        },
    )
    .unwrap_err();
    assert!(e.contains("runs 0 to 3"), "{e}");
    // A result file that is not one is an error naming the file and line.
    std::fs::write(dir.join("x.json"), "{\n  \"format\": 3\n}").unwrap();
    let e = sweep::read_result(&dir.join("x.json")).unwrap_err();
    assert!(e.contains("x.json:2:"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn emitted_jobs_are_one_per_run() {
    let s = parse("[vary]\nworkers = [1, 2, 3]\n").unwrap();
    let p = sweep::emit(
        &s,
        Emit::Parallel,
        "ppds",
        Path::new("scenes/sweeps/x y.toml"),
        Path::new("results/x"),
    );
    let lines: Vec<&str> = p.lines().collect();
    assert_eq!(lines.len(), 3);
    assert_eq!(
        lines[2],
        "ppds sweep 'scenes/sweeps/x y.toml' --only 2 --out results/x --jobs 1 -q"
    );
    let sl = sweep::emit(
        &s,
        Emit::Slurm,
        "/opt/ppds",
        Path::new("a.toml"),
        Path::new("r"),
    );
    assert!(sl.starts_with("#!/bin/bash\n"));
    assert!(sl.contains("#SBATCH --array=0-2\n"));
    assert!(sl.contains("/opt/ppds sweep a.toml --only \"$SLURM_ARRAY_TASK_ID\" --out r"));
}
