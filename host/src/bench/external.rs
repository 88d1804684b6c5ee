//! Targets measured by other processes: peak memory (`ppds run --trace` as a child, so
//! its VmHWM is its own), the criterion benchmark of C40 arithmetic, the link
//! equivalence example, and `cargo test --workspace` from a clean checkout.

use super::model::{CiSection, F40Row, F40Section, LinkSection, MemorySection};
use super::Config;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

/// A scratch directory for one measurement, removed when dropped.
struct Scratch(PathBuf);

impl Scratch {
    fn new(what: &str) -> Result<Scratch, String> {
        let p = std::env::temp_dir().join(format!("ppds-bench-{what}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).map_err(|e| format!("{}: cannot create: {e}", p.display()))?;
        Ok(Scratch(p))
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn output(cmd: &mut Command, what: &str) -> Result<(bool, String, String), String> {
    let out = cmd
        .stdin(Stdio::null())
        .output()
        .map_err(|e| format!("{what}: cannot start: {e}"))?;
    Ok((
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    ))
}

fn last_lines(s: &str, n: usize) -> String {
    let v: Vec<&str> = s.lines().collect();
    v[v.len().saturating_sub(n)..].join("\n")
}

/// One `ppds run` child with `args`: its JSON report.
fn ppds_run(args: &[String], json: &Path) -> Result<serde_json::Value, String> {
    let exe = std::env::current_exe().map_err(|e| format!("the ppds executable: {e}"))?;
    let (ok, _, err) = output(
        Command::new(&exe)
            .arg("run")
            .args(args)
            .arg("--json")
            .arg(json),
        "ppds run",
    )?;
    if !ok {
        return Err(format!(
            "ppds run {}: {}",
            args.join(" "),
            last_lines(&err, 3)
        ));
    }
    let text = std::fs::read_to_string(json)
        .map_err(|e| format!("{}: cannot read the report: {e}", json.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("{}: {e}", json.display()))
}

fn rss_mb(v: &serde_json::Value) -> Option<f64> {
    v.pointer("/host/peak_rss_kib")
        .and_then(|k| k.as_f64())
        .map(|k| k * 1024.0 / 1e6)
}

/// Peak memory of thesis-20 with every trace enabled (`ppds run --trace FILE`), and of
/// the same run without a trace, each in its own process.
pub fn memory(cfg: &Config) -> MemorySection {
    let wl = cfg.workload(3, cfg.frames);
    let mut s = MemorySection {
        workload: wl.clone(),
        ..MemorySection::default()
    };
    let go = || -> Result<MemorySection, String> {
        let dir = Scratch::new("memory")?;
        let base = vec![
            "--size".to_string(),
            format!("{}x{}", wl.width, wl.height),
            "--frames".into(),
            wl.frames.to_string(),
            "--out".into(),
            dir.0.join("out").display().to_string(),
            "-q".into(),
        ];
        let trace = dir.0.join("run.ppdstrace");
        let mut traced = base.clone();
        traced.push("--trace".into());
        traced.push(trace.display().to_string());
        let t = Instant::now();
        let r = ppds_run(&traced, &dir.0.join("traced.json"))?;
        let wall = t.elapsed().as_secs_f64();
        let trace_bytes = std::fs::metadata(&trace).map_or(0, |m| m.len());
        let _ = std::fs::remove_file(&trace);
        let u = ppds_run(&base, &dir.0.join("untraced.json"))?;
        Ok(MemorySection {
            peak_rss_mb: rss_mb(&r),
            untraced_peak_rss_mb: rss_mb(&u),
            trace_bytes,
            trace_events: r
                .pointer("/host/trace_events")
                .and_then(|v| v.as_u64())
                .unwrap_or(0),
            wall_seconds: wall,
            ..MemorySection::default()
        })
    };
    match go() {
        Ok(m) => {
            cfg.say(&format!(
                "[memory] traced run: peak RSS {} MB, trace {:.1} MB; untraced {} MB",
                m.peak_rss_mb.map_or("?".into(), |v| format!("{v:.1}")),
                m.trace_bytes as f64 / 1e6,
                m.untraced_peak_rss_mb
                    .map_or("?".into(), |v| format!("{v:.1}"))
            ));
            s.peak_rss_mb = m.peak_rss_mb;
            s.untraced_peak_rss_mb = m.untraced_peak_rss_mb;
            s.trace_bytes = m.trace_bytes;
            s.trace_events = m.trace_events;
            s.wall_seconds = m.wall_seconds;
        }
        Err(e) => s.error = Some(e),
    }
    s
}

/// Parses criterion's output: `(benchmark id, elements per second)` per benchmark, from
/// its `thrpt:` lines (the point estimate, the middle value).
pub fn parse_criterion(text: &str) -> Vec<(String, f64)> {
    let mut out = Vec::new();
    let mut name: Option<String> = None;
    for line in text.lines() {
        if !line.starts_with(char::is_whitespace) && !line.trim().is_empty() {
            if let Some(first) = line.split_whitespace().next() {
                if first.contains('/') {
                    name = Some(first.to_string());
                }
            }
        }
        let Some(pos) = line.find("thrpt:") else {
            continue;
        };
        let inner = line[pos + 6..]
            .trim()
            .trim_start_matches('[')
            .trim_end_matches(']');
        let parts: Vec<&str> = inner.split_whitespace().collect();
        // [lo unit mid unit hi unit]
        if parts.len() >= 4 {
            let scale = match parts[3] {
                "elem/s" => 1.0,
                "Kelem/s" => 1e3,
                "Melem/s" => 1e6,
                "Gelem/s" => 1e9,
                _ => continue,
            };
            if let (Some(n), Ok(v)) = (name.clone(), parts[2].parse::<f64>()) {
                out.push((n, v * scale));
            }
        }
    }
    out
}

/// `cargo bench -p c40 --bench f40` in the workspace, parsed (quick mode: 1 s warm-up,
/// 2 s measurement per benchmark).
pub fn f40(cfg: &Config) -> F40Section {
    let mut s = F40Section::default();
    let mut cmd = Command::new(&cfg.cargo);
    cmd.current_dir(&cfg.workspace)
        .args(["bench", "-p", "c40", "--bench", "f40", "--"]);
    if cfg.quick {
        cmd.args(["--warm-up-time", "1", "--measurement-time", "2"]);
    }
    cfg.say("[f40] cargo bench -p c40 --bench f40 (criterion; a few minutes)");
    match output(&mut cmd, "cargo bench") {
        Ok((true, out, _)) => {
            let m = parse_criterion(&out);
            let get = |id: &str| m.iter().find(|(n, _)| n == id).map(|(_, v)| v / 1e6);
            for b in ["add", "mul", "div", "sqrt", "mul_add", "mul_add_chain"] {
                if let (Some(c), Some(f)) = (get(&format!("c40/{b}")), get(&format!("f64/{b}"))) {
                    s.rows.push(F40Row {
                        bench: b.into(),
                        c40_melem_s: c,
                        f64_melem_s: f,
                        ops_per_element: if b.starts_with("mul_add") { 2 } else { 1 },
                    });
                }
            }
            if s.rows.is_empty() {
                s.error = Some(format!(
                    "no throughput in criterion's output: {}",
                    last_lines(&out, 4)
                ));
            }
        }
        Ok((false, _, err)) => {
            s.error = Some(format!("cargo bench failed: {}", last_lines(&err, 4)))
        }
        Err(e) => s.error = Some(e),
    }
    for r in &s.rows {
        cfg.say(&format!(
            "[f40] {}: C40 {:.1} M/s, f64 {:.1} M/s",
            r.bench, r.c40_melem_s, r.f64_melem_s
        ));
    }
    s
}

/// Parses the link-equivalence example's output.
pub fn parse_link(text: &str) -> Option<(u64, u64, u64, String)> {
    let frac = |key: &str| -> Option<(u64, u64)> {
        let line = text.lines().find(|l| l.starts_with(key))?;
        let f = line[key.len()..].split_whitespace().next()?;
        let (a, b) = f.split_once('/')?;
        Some((a.parse().ok()?, b.parse().ok()?))
    };
    let (identical, cases) = frac("link-equivalence:")?;
    let (lazy, _) = frac("lazy processing:")?;
    let covered = text
        .lines()
        .find(|l| l.starts_with("covered:"))
        .map(|l| l.trim_start_matches("covered:").trim().to_string())
        .unwrap_or_default();
    Some((cases, identical, lazy, covered))
}

/// `cargo run --release -p c40-sim --example link_equivalence -- N`.
pub fn link(cfg: &Config) -> LinkSection {
    let n = if cfg.quick { 2_000 } else { 10_000 };
    let mut s = LinkSection::default();
    let mut cmd = Command::new(&cfg.cargo);
    cmd.current_dir(&cfg.workspace).args([
        "run",
        "--release",
        "-q",
        "-p",
        "c40-sim",
        "--example",
        "link_equivalence",
        "--",
        &n.to_string(),
    ]);
    cfg.say(&format!("[link] link_equivalence example, {n} cases"));
    match output(&mut cmd, "cargo run --example link_equivalence") {
        Ok((_, out, err)) => match parse_link(&out) {
            Some((cases, identical, lazy, covered)) => {
                s.cases = cases;
                s.identical = identical;
                s.lazy_identical = lazy;
                s.covered = covered;
                cfg.say(&format!(
                    "[link] {identical}/{cases} identical, lazy {lazy}/{cases}"
                ));
            }
            None => {
                s.error = Some(format!(
                    "no result in the example's output: {}",
                    last_lines(&(out + &err), 4)
                ))
            }
        },
        Err(e) => s.error = Some(e),
    }
    s
}

/// Sums cargo test's `test result:` lines: `(passed, failed)`.
pub fn parse_test_results(text: &str) -> (u64, u64) {
    let mut passed = 0;
    let mut failed = 0;
    for line in text.lines().filter(|l| l.contains("test result:")) {
        let num = |key: &str| -> u64 {
            line.split(';')
                .find(|p| p.trim_end().ends_with(key))
                .and_then(|p| p.split_whitespace().rev().nth(1))
                .and_then(|n| n.parse().ok())
                .unwrap_or(0)
        };
        passed += num("passed");
        failed += num("failed");
    }
    (passed, failed)
}

/// `cargo test --workspace` in a fresh clone of the workspace's HEAD with an empty target
/// directory: the CI figure, build included.
pub fn ci(cfg: &Config) -> CiSection {
    let mut s = CiSection::default();
    let go = || -> Result<CiSection, String> {
        let dir = Scratch::new("ci")?;
        let repo = dir.0.join("repo");
        let (ok, _, err) = output(
            Command::new("git")
                .arg("clone")
                .arg("--quiet")
                .arg("--no-hardlinks")
                .arg(&cfg.workspace)
                .arg(&repo),
            "git clone",
        )?;
        if !ok {
            return Err(format!("git clone: {}", last_lines(&err, 3)));
        }
        // CI has the shared material beside the checkout.
        let shared = cfg.workspace.join("..").join("shared");
        if shared.is_dir() {
            #[cfg(unix)]
            let _ = std::os::unix::fs::symlink(&shared, dir.0.join("shared"));
        }
        cfg.say("[ci] cargo test --workspace in a clean clone (build included; about 10 minutes)");
        let t = Instant::now();
        let (ok, out, err) = output(
            Command::new(&cfg.cargo)
                .current_dir(&repo)
                .env("CARGO_TARGET_DIR", repo.join("target"))
                .args(["test", "--workspace"]),
            "cargo test",
        )?;
        let seconds = t.elapsed().as_secs_f64();
        let (passed, failed) = parse_test_results(&(out.clone() + &err));
        Ok(CiSection {
            seconds,
            passed: ok,
            tests_passed: passed,
            tests_failed: failed,
            error: (!ok).then(|| format!("cargo test failed: {}", last_lines(&err, 4))),
            ..CiSection::default()
        })
    };
    match go() {
        Ok(c) => {
            cfg.say(&format!(
                "[ci] {:.0} s, {} passed, {} failed",
                c.seconds, c.tests_passed, c.tests_failed
            ));
            s = c;
        }
        Err(e) => s.error = Some(e),
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn criterion_lines_parse() {
        let out = "c40/add                 time:   [20.184 µs 20.209 µs 20.238 µs]\n                        thrpt:  [202.40 Melem/s 202.69 Melem/s 202.94 Melem/s]\nc40/mul_add_chain\n                        time:   [53.1 µs 53.4 µs 53.6 µs]\n                        thrpt:  [76.4 Melem/s 76.7 Melem/s 77.1 Melem/s]\nf64/add time: [1 µs 1 µs 1 µs]\n   thrpt:  [803.1 Melem/s 1.0041 Gelem/s 805.9 Melem/s]\n";
        let m = parse_criterion(out);
        assert_eq!(m.len(), 3);
        assert_eq!(m[0], ("c40/add".to_string(), 202.69e6));
        assert_eq!(m[1].0, "c40/mul_add_chain");
        assert!((m[2].1 - 1.0041e9).abs() < 1.0);
    }

    #[test]
    fn link_output_parses() {
        let out = "link-equivalence: 10000/10000 cases identical (word-level vs signal-level reference)\nlazy processing:  9999/10000 cases identical (ends one word time apart vs lockstep)\ncovered: 5 words, 2 token handovers, 1 words stalled\nhost time 1.00 s\n";
        let (cases, id, lazy, cov) = parse_link(out).unwrap();
        assert_eq!((cases, id, lazy), (10000, 10000, 9999));
        assert!(cov.starts_with("5 words"));
        assert_eq!(parse_link("nothing"), None);
    }

    #[test]
    fn test_results_sum() {
        let t = "test result: ok. 6 passed; 0 failed; 0 ignored\nx\ntest result: FAILED. 3 passed; 1 failed; 2 ignored; 0 measured\n";
        assert_eq!(parse_test_results(t), (9, 1));
    }
}
