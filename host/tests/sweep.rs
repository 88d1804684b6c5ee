//! `ppds sweep`: the sweep file's expansion and errors, a tiny sweep end to end (result
//! files, a failing run that keeps its partial result, skip-existing), the emitted
//! jobs, the command line (`--only`, the exit status), trace temporaries, and the `vm`
//! key against `ppds run`'s own choice.

use clap::Parser;
use ppds_host::run::{self, RunOptions, Vm};
use ppds_host::sweep::cli::{RunList, SweepArgs};
use ppds_host::sweep::{self, file, Emit, RunConfig, Status, SweepOptions, TopologyChoice};
use std::path::{Path, PathBuf};
use std::process::Command;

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
        stop: None,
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

/// A fresh directory for one test.
fn temp_dir(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("sweep-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `ppds ARGS` in `dir`: exit code, stdout, stderr.
fn ppds(dir: &Path, args: &[&str]) -> (Option<i32>, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_ppds"))
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn json_files(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".json"))
        .collect();
    v.sort();
    v
}

#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    sweep: SweepArgs,
}

/// `--only LIST` is one value giving a list (clap panicked on every `--only`, the
/// emitted jobs' among them); only the listed runs run, and `--list` and `--emit` show
/// only them.
#[test]
fn only_runs_the_listed_runs() {
    for (args, want) in [
        (&["ppds", "s.toml", "--only", "1,3"][..], vec![1, 3]),
        (&["ppds", "s.toml", "--only", "0"][..], vec![0]),
        (&["ppds", "s.toml", "--only=0-1", "--list"][..], vec![0, 1]),
    ] {
        let a = Cli::try_parse_from(args).unwrap().sweep;
        assert_eq!(a.only, Some(RunList(want)), "{args:?}");
    }
    assert_eq!(
        Cli::try_parse_from(["ppds", "s.toml"]).unwrap().sweep.only,
        None
    );
    assert!(Cli::try_parse_from(["ppds", "s.toml", "--only", "x"]).is_err());
    assert!(Cli::try_parse_from(["ppds", "s.toml", "--only", ","]).is_err());

    let dir = temp_dir("only");
    std::fs::write(
        dir.join("s.toml"),
        "name = \"only\"\n[base]\nsize = \"16x12\"\nframes = 1\n[vary]\nworkers = [1, 2, 3]\n",
    )
    .unwrap();
    let s = file::read(&dir.join("s.toml")).unwrap();
    let (rc, out, err) = ppds(
        &dir,
        &["sweep", "s.toml", "--only", "0,2", "--out", "o", "-q"],
    );
    assert_eq!(rc, Some(0), "{err}");
    assert_eq!(out, "");
    assert_eq!(
        json_files(&dir.join("o")),
        vec![
            format!("{}.json", s.runs[0].id(0)),
            format!("{}.json", s.runs[2].id(2))
        ]
    );
    let (rc, out, err) = ppds(&dir, &["sweep", "s.toml", "--only=0-1", "--list"]);
    assert_eq!(rc, Some(0), "{err}");
    assert_eq!(out.lines().count(), 3, "{out}");
    assert!(
        out.contains(&s.runs[1].id(1)) && !out.contains(&s.runs[2].id(2)),
        "{out}"
    );
    assert!(out.ends_with("2 of 3 runs\n"), "{out}");
    // An emitted job runs as it is written.
    let (rc, out, err) = ppds(
        &dir,
        &[
            "sweep", "s.toml", "--emit", "parallel", "--only", "1", "--out", "p",
        ],
    );
    assert_eq!(rc, Some(0), "{err}");
    assert_eq!(out, "ppds sweep s.toml --only 1 --out p --jobs 1 -q\n");
    let job: Vec<&str> = out.split_whitespace().skip(1).collect();
    let (rc, _, err) = ppds(&dir, &job);
    assert_eq!(rc, Some(0), "{err}");
    assert_eq!(
        json_files(&dir.join("p")),
        vec![format!("{}.json", s.runs[1].id(1))]
    );
    let (_, out, _) = ppds(
        &dir,
        &["sweep", "s.toml", "--emit", "slurm", "--only", "0,2"],
    );
    assert!(out.contains("#SBATCH --array=0,2\n"), "{out}");
    let (rc, _, err) = ppds(&dir, &["sweep", "s.toml", "--only", "5", "--list"]);
    assert_eq!(rc, Some(1));
    assert!(err.contains("runs 0 to 2"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A sweep with a run that is not ok exits 1 and says how many, also with -q.
#[test]
fn a_run_not_ok_fails_the_sweep_even_quietly() {
    let dir = temp_dir("status");
    std::fs::write(dir.join("bad.nff"), "s 0 0 0\n").unwrap();
    std::fs::write(
        dir.join("s.toml"),
        "[base]\nsize = \"16x12\"\nframes = 1\nworkers = 1\n[[run]]\n[[run]]\nscene = \"bad.nff\"\n",
    )
    .unwrap();
    let (rc, out, err) = ppds(&dir, &["sweep", "s.toml", "--out", "o", "-q"]);
    assert_eq!(rc, Some(1), "{err}");
    assert_eq!(out, "");
    assert!(err.contains("1 of 2 runs not ok"), "{err}");
    // Both results are written all the same.
    assert_eq!(json_files(&dir.join("o")).len(), 2);
    let (rc, out, err) = ppds(&dir, &["sweep", "s.toml", "--out", "o", "--only", "0"]);
    assert_eq!(rc, Some(0), "{err}");
    assert!(out.contains("1 runs, 0 not ok"), "{out}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A run traces into `<id>.trace.tmp`, which is gone after the run (renamed to
/// `<id>.trace` with --keep-traces); what an interrupted sweep left of its runs (a
/// temporary trace, a half-written result) goes when they run again, and is never read
/// as theirs; other runs' files stay (emitted jobs may be running them).
#[test]
fn trace_temporaries_go_and_stale_ones_too() {
    let dir = temp_dir("traces");
    std::fs::write(dir.join("bad.nff"), "s 0 0 0\n").unwrap();
    let text = "[base]\nsize = \"16x12\"\nframes = 1\nworkers = 1\ntrace = true\n[[run]]\n[[run]]\nscene = \"bad.nff\"\n[[run]]\nseed = 1\n";
    let s = file::parse(text, "t.toml", &dir).unwrap();
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    let id: Vec<String> = (0..3).map(|i| s.runs[i].id(i)).collect();
    let stale = [
        format!("{}.trace.tmp", id[0]),
        format!("{}.trace.tmp", id[1]),
        format!("{}.tmp4242-0", id[1]),
    ];
    let other = format!("{}.trace.tmp", id[2]);
    for f in stale.iter().chain([&other]) {
        std::fs::write(out.join(f), "an interrupted run's").unwrap();
    }
    let opts = SweepOptions {
        out: out.clone(),
        jobs: 2,
        only: Some(vec![0, 1]),
        skip_existing: false,
        keep_traces: false,
        progress: false,
        stop: None,
    };
    let summary = sweep::run_sweep(&s, &opts).unwrap();
    assert_eq!(summary.runs.len(), 2);
    for f in &stale {
        assert!(!out.join(f).exists(), "{f} is still there");
    }
    assert!(out.join(&other).exists(), "run 2's file went");
    let r0 = sweep::read_result(&out.join(format!("{}.json", id[0]))).unwrap();
    assert_eq!(r0.status, Status::Ok);
    assert!(r0.trace.is_some());
    let r1 = sweep::read_result(&out.join(format!("{}.json", id[1]))).unwrap();
    assert_eq!(r1.status, Status::Error);
    assert!(r1.trace.is_none());
    assert!(
        !r1.error.as_deref().unwrap().contains("trace analysis"),
        "{:?}",
        r1.error
    );
    assert!(!out.join(format!("{}.trace", id[0])).exists());
    // Kept: the finished trace under its own name, no temporary.
    let kept = sweep::run_one("t", 0, &s.runs[0], &out, true);
    assert_eq!(kept.status, Status::Ok);
    assert!(out.join(format!("{}.trace", id[0])).is_file());
    assert!(!out.join(format!("{}.trace.tmp", id[0])).exists());
    assert_eq!(kept.trace, r0.trace);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Ctrl-C in a sweep (its flag, `SweepOptions::stop`): a run under way stops as `ppds
/// run` does, as a failed run whose trace temporary is removed (an interrupted sweep
/// left them behind until the run ran again); once the flag is set no run starts, and
/// the summary says the sweep was interrupted.
#[test]
fn a_stopped_sweep_stops_its_runs_and_leaves_no_temporaries() {
    let dir = temp_dir("stop");
    let text = "[base]\nsize = \"16x12\"\nframes = 2\nworkers = 1\ntrace = true\n[[run]]\n[[run]]\nseed = 1\n";
    let s = file::parse(text, "t.toml", &dir).unwrap();
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    let id = s.runs[0].id(0);
    let stop = run::StopFlag::default();
    stop.0.store(true, std::sync::atomic::Ordering::Relaxed);
    let r = sweep::run_one_watched("t", 0, &s.runs[0], &out, false, Some(&stop), None);
    assert_eq!(r.status, Status::Failed, "{:?}", r.error);
    let e = r.error.as_deref().unwrap();
    assert!(e.contains("interrupted"), "{e}");
    assert!(!out.join(format!("{id}.trace.tmp")).exists());
    assert!(!out.join(format!("{id}.trace")).exists());
    let opts = SweepOptions {
        out: out.clone(),
        jobs: 1,
        only: None,
        skip_existing: false,
        keep_traces: false,
        progress: false,
        stop: Some(stop),
    };
    let summary = sweep::run_sweep(&s, &opts).unwrap();
    assert!(summary.interrupted);
    assert!(summary.runs.is_empty(), "{:?}", summary.runs);
    let left: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `vm` in a sweep file: unset or "auto" is what `ppds run` picks without `--vm`
/// (`run::plan_vm`), "whole" and "pages" force it as `--vm` does; files without `vm`
/// give the results (configuration, ids) they gave before.
#[test]
fn vm_is_ppds_runs_choice_unless_the_file_forces_it() {
    let s = parse("[vary]\nvm = [\"auto\", \"whole\", \"pages\"]\n").unwrap();
    let vms: Vec<Option<Vm>> = s.runs.iter().map(|r| r.vm).collect();
    assert_eq!(vms, vec![None, Some(Vm::Whole), Some(Vm::Pages)]);
    assert!(s.runs[0].id(0).ends_with("-f3"), "{}", s.runs[0].id(0));
    assert!(
        s.runs[2].id(2).ends_with("-f3-vmpages"),
        "{}",
        s.runs[2].id(2)
    );
    assert!(err("[base]\nvm = \"paged\"\n").starts_with("t.toml:2: vm \"paged\""));
    assert!(err("[base]\nvm = 1\n").starts_with("t.toml:2:"));
    assert!(err("[base]\ncoherence = true\n\nvm = \"pages\"\n")
        .starts_with("t.toml:4: vm = \"pages\" does not go with coherence"));
    let o = sweep::run_options(&s.runs[2], Path::new("/nonexistent"), None).unwrap();
    assert_eq!(o.vm, Some(Vm::Pages));
    // No `vm` key: none in the result's configuration either, and such a configuration
    // (every result written before the key) reads back equal.
    let c = RunConfig::default();
    let j = serde_json::to_value(&c).unwrap();
    assert!(j.get("vm").is_none(), "{j}");
    assert_eq!(serde_json::from_value::<RunConfig>(j).unwrap(), c);
    let forced = serde_json::to_value(&s.runs[2]).unwrap();
    assert_eq!(forced["vm"], "pages");
    assert_eq!(
        serde_json::from_value::<RunConfig>(forced).unwrap(),
        s.runs[2]
    );

    // Run: balls-2 on the PPDS, where ppds run picks whole memories, and forced pages.
    let dir = temp_dir("vm");
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/balls-2.nff");
    std::fs::copy(&scene, dir.join("balls-2.nff")).unwrap();
    let s = file::parse(
        "[base]\nscene = \"balls-2.nff\"\nsize = \"16x12\"\nframes = 1\n[vary]\nvm = [\"auto\", \"pages\"]\n",
        "t.toml",
        &dir,
    )
    .unwrap();
    for (i, c) in s.runs.iter().enumerate() {
        let r = sweep::run_one("vm", i, c, &dir, false);
        assert_eq!(r.status, Status::Ok, "{:?}", r.error);
        let by_run = run::run(&RunOptions {
            scene: Some(dir.join("balls-2.nff")),
            size: Some((16, 12)),
            frames: Some(1),
            vm: c.vm,
            ..RunOptions::default()
        })
        .unwrap();
        let rep = r.report.unwrap();
        assert_eq!(rep["run"]["vm"], by_run.report.run.vm);
        assert_eq!(rep["run"]["vm_reason"], by_run.report.run.vm_reason);
        assert_eq!(rep["run"]["vm"], if i == 0 { "whole" } else { "pages" });
        assert_eq!(
            rep["frames"][0]["seconds"].as_f64().unwrap(),
            by_run.report.frames[0].seconds
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A sweep takes the frame counts `ppds run --frames` takes (1 to 1 000 000).
#[test]
fn frames_have_ppds_runs_bound() {
    assert_eq!(file::MAX_FRAMES, 1_000_000);
    assert_eq!(
        parse("[base]\nframes = 1000000\n").unwrap().runs[0].frames,
        1_000_000
    );
    assert_eq!(
        parse("[base]\nframes = 20000\n").unwrap().runs[0].frames,
        20_000
    );
    assert!(err("[base]\nframes = 1000001\n")
        .starts_with("t.toml:2: frames = 1000001: must be 1 to 1000000"));
    assert!(err("[base]\nframes = 0\n").starts_with("t.toml:2: frames = 0"));
    // ppds run's own bound, through its command line.
    let dir = temp_dir("frames");
    let (rc, _, err) = ppds(&dir, &["run", "--frames", "1000001"]);
    assert_eq!(rc, Some(2), "{err}");
    assert!(err.contains("1..=1000000"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
