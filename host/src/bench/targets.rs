//! Every target of `targets.md` with its figure from a bench file, met or not.

use super::model::{median, BenchFile, QuantumPoint, SpeedSection};
use std::fmt::Write;

/// One target.
#[derive(Clone, Debug, PartialEq)]
pub struct TargetRow {
    /// The id in `targets.md`.
    pub id: &'static str,
    /// What it measures.
    pub what: &'static str,
    /// The target.
    pub target: &'static str,
    /// The measured figure, or why there is none.
    pub figure: String,
    /// Met, not met, or not measured.
    pub met: Option<bool>,
    /// The command that measures it.
    pub command: String,
}

impl TargetRow {
    /// `met`, `NOT met`, or `not measured`.
    pub fn verdict(&self) -> &'static str {
        match self.met {
            Some(true) => "met",
            Some(false) => "NOT met",
            None => "not measured",
        }
    }
}

/// The point at `q`.
pub fn point(s: &SpeedSection, q: u64) -> Option<&QuantumPoint> {
    s.quanta.iter().find(|p| p.quantum == q)
}

/// The largest quantum whose per-frame error stays within `pct` %.
pub fn largest_within(s: &SpeedSection, pct: f64) -> Option<&QuantumPoint> {
    s.quanta
        .iter()
        .filter(|p| !p.frame_cycles.is_empty() && p.max_frame_error_pct <= pct)
        .max_by_key(|p| p.quantum)
}

/// speed-overhead: `(ratio, timed wall, functional wall, frames)` — the timed runs at the
/// default quantum against the functional runs, medians, over the frames both ran.
pub fn overhead(s: &SpeedSection) -> Option<(f64, f64, f64, u32)> {
    let timed = if s.overhead_timed_wall_seconds.is_empty() {
        point(s, s.default_quantum).map_or(0.0, |p| p.wall_median)
    } else {
        median(&s.overhead_timed_wall_seconds)
    };
    let frames = if s.overhead_frames == 0 {
        s.workload.frames
    } else {
        s.overhead_frames
    };
    (timed > 0.0 && s.functional_wall_median > 0.0).then(|| {
        (
            timed / s.functional_wall_median,
            timed,
            s.functional_wall_median,
            frames,
        )
    })
}

/// speed-overhead in host CPU seconds (timed ÷ functional, medians), when measured.
pub fn overhead_cpu(s: &SpeedSection) -> Option<f64> {
    let timed = if s.overhead_timed_cpu_seconds.is_empty() {
        point(s, s.default_quantum).map_or(0.0, |p| p.cpu_median)
    } else {
        median(&s.overhead_timed_cpu_seconds)
    };
    let f = median(&s.functional_cpu_seconds);
    (timed > 0.0 && f > 0.0).then(|| timed / f)
}

fn cmd(meta_cmd: &str, fallback: &str) -> String {
    if meta_cmd.is_empty() {
        fallback.to_string()
    } else {
        meta_cmd.to_string()
    }
}

fn none(
    id: &'static str,
    what: &'static str,
    target: &'static str,
    why: &str,
    c: &str,
) -> TargetRow {
    TargetRow {
        id,
        what,
        target,
        figure: why.to_string(),
        met: None,
        command: c.to_string(),
    }
}

/// The rows, in `targets.md`'s order.
pub fn rows(f: &BenchFile) -> Vec<TargetRow> {
    let mut v = Vec::new();
    let base = "cargo run --release -p ppds-host -- bench --only";
    // speed-rtf, speed-overhead, fidelity-error, fidelity-speed
    let speed_cmd = f
        .speed
        .as_ref()
        .map_or(format!("{base} speed"), |s| cmd(&s.meta.command, ""));
    match f.speed.as_ref() {
        Some(s) => {
            let def = point(s, s.default_quantum);
            let refp = point(s, s.reference_quantum);
            match def.filter(|p| p.wall_median > 0.0) {
                Some(p) => v.push(TargetRow {
                    id: "speed-rtf",
                    what: "emulated ÷ wall seconds, thesis-20, C40, default quantum",
                    target: "≥ 10",
                    figure: format!(
                        "{:.2} (quantum {}: emulated {:.2} s, wall {:.2} s median of {}{})",
                        p.real_time_factor,
                        p.quantum,
                        p.emulated_seconds,
                        p.wall_median,
                        p.wall_seconds.len(),
                        if p.cpu_median > 0.0 {
                            format!(
                                "; per host CPU second {:.2}, CPU {:.2} s",
                                p.emulated_seconds / p.cpu_median,
                                p.cpu_median
                            )
                        } else {
                            String::new()
                        }
                    ),
                    met: Some(p.real_time_factor >= 10.0),
                    command: speed_cmd.clone(),
                }),
                None => v.push(none(
                    "speed-rtf",
                    "emulated ÷ wall seconds",
                    "≥ 10",
                    "no run at the default quantum",
                    &speed_cmd,
                )),
            }
            match overhead(s) {
                Some((r, timed_wall, fwall, frames)) => {
                    v.push(TargetRow {
                        id: "speed-overhead",
                        what:
                            "wall(timed emulator, C40) ÷ wall(functional backend, f64), thesis-20",
                        target: "≤ 5",
                        figure: format!(
                            "{r:.2} ({timed_wall:.2} s ÷ {fwall:.2} s, {frames} frame(s){}; per-run pairs median {:.2})",
                            if frames != s.workload.frames {
                                " — the functional backend fails on the later frames"
                            } else {
                                ""
                            },
                            median(&s.overhead_pairs)
                        ) + &overhead_cpu(s).map_or(String::new(), |c| {
                            format!("; CPU time ratio {c:.2}")
                        }),
                        met: Some(r <= 5.0),
                        command: speed_cmd.clone(),
                    });
                }
                None => v.push(none(
                    "speed-overhead",
                    "timed ÷ functional wall time",
                    "≤ 5",
                    "no functional run",
                    &speed_cmd,
                )),
            }
            let within = largest_within(s, 1.0);
            match (def, refp) {
                (Some(d), Some(r)) if !d.frame_cycles.is_empty() => {
                    v.push(TargetRow {
                        id: "fidelity-error",
                        what: "per-frame emulated time, default vs reference quantum, thesis-20",
                        target: "within 1 %",
                        figure: format!(
                            "{:.4} % (quantum {} vs {}; largest quantum within 1 %: {})",
                            d.max_frame_error_pct,
                            d.quantum,
                            r.quantum,
                            within.map_or("none".into(), |p| p.quantum.to_string())
                        ),
                        met: Some(d.max_frame_error_pct <= 1.0),
                        command: speed_cmd.clone(),
                    });
                    let ratio = if d.wall_median > 0.0 {
                        r.wall_median / d.wall_median
                    } else {
                        0.0
                    };
                    let best = within
                        .filter(|p| p.wall_median > 0.0)
                        .map(|p| (p.quantum, r.wall_median / p.wall_median));
                    let cpu_ratio = (d.cpu_median > 0.0 && r.cpu_median > 0.0)
                        .then(|| r.cpu_median / d.cpu_median);
                    v.push(TargetRow {
                        id: "fidelity-speed",
                        what: "wall at the reference quantum ÷ wall at the default quantum",
                        target: "≥ 5",
                        figure: format!(
                            "{ratio:.2} ({:.2} s ÷ {:.2} s wall{}){}{}",
                            r.wall_median,
                            d.wall_median,
                            cpu_ratio.map_or(String::new(), |c| format!(
                                "; CPU time ratio {c:.2}, {:.2} s ÷ {:.2} s",
                                r.cpu_median, d.cpu_median
                            )),
                            if d.quantum == r.quantum {
                                " (the default is the reference quantum)"
                            } else {
                                ""
                            },
                            best.map_or(String::new(), |(q, x)| format!(
                                "; at quantum {q}, the largest within 1 %: {x:.2}"
                            ))
                        ),
                        met: Some(ratio >= 5.0),
                        command: speed_cmd.clone(),
                    });
                }
                _ => {
                    v.push(none(
                        "fidelity-error",
                        "per-frame timing error",
                        "within 1 %",
                        "no runs",
                        &speed_cmd,
                    ));
                    v.push(none(
                        "fidelity-speed",
                        "reference ÷ default wall time",
                        "≥ 5",
                        "no runs",
                        &speed_cmd,
                    ));
                }
            }
        }
        None => {
            for (id, t) in [
                ("speed-rtf", "≥ 10"),
                ("speed-overhead", "≤ 5"),
                ("fidelity-error", "within 1 %"),
                ("fidelity-speed", "≥ 5"),
            ] {
                v.push(none(id, "", t, "not measured", &speed_cmd));
            }
        }
    }
    // f40-throughput
    let f40_cmd = f
        .f40
        .as_ref()
        .map_or(format!("{base} f40"), |s| cmd(&s.meta.command, ""));
    match f.f40.as_ref() {
        Some(s) if !s.rows.is_empty() => {
            let get = |b: &str| s.rows.iter().find(|r| r.bench == b);
            let ma = get("mul_add");
            let ch = get("mul_add_chain");
            let ops = ma.map_or(0.0, |r| r.c40_melem_s * r.ops_per_element as f64);
            let chain = ch.map_or(0.0, |r| r.c40_melem_s * r.ops_per_element as f64);
            let ratio = ma.map_or(0.0, |r| r.c40_melem_s / r.f64_melem_s.max(1e-9));
            v.push(TargetRow {
                id: "f40-throughput",
                what: "C40 add+multiply operations per second on one core, and ÷ f64",
                target: "≥ 150 million",
                figure: format!(
                    "{ops:.0} M ops/s independent, {chain:.0} M ops/s dependent chain; {ratio:.2}× f64"
                ),
                met: Some(ops >= 150.0 && chain >= 150.0),
                command: f40_cmd,
            });
        }
        Some(s) => v.push(none(
            "f40-throughput",
            "",
            "≥ 150 million",
            s.error.as_deref().unwrap_or("no rows"),
            &f40_cmd,
        )),
        None => v.push(none(
            "f40-throughput",
            "",
            "≥ 150 million",
            "not measured",
            &f40_cmd,
        )),
    }
    // link-equivalence
    let link_cmd = f
        .link_equivalence
        .as_ref()
        .map_or(format!("{base} link"), |s| cmd(&s.meta.command, ""));
    match f.link_equivalence.as_ref() {
        Some(s) if s.error.is_none() => v.push(TargetRow {
            id: "link-equivalence",
            what: "word-level vs signal-level link model on generated traffic",
            target: "identical on ≥ 10 000 cases",
            figure: format!(
                "{}/{} identical (lazy ends one word apart: {}/{})",
                s.identical, s.cases, s.lazy_identical, s.cases
            ),
            met: Some(s.cases >= 10_000 && s.identical == s.cases && s.lazy_identical == s.cases),
            command: link_cmd,
        }),
        Some(s) => v.push(none(
            "link-equivalence",
            "",
            "identical on ≥ 10 000 cases",
            s.error.as_deref().unwrap_or(""),
            &link_cmd,
        )),
        None => v.push(none(
            "link-equivalence",
            "",
            "identical on ≥ 10 000 cases",
            "not measured",
            &link_cmd,
        )),
    }
    // image-accuracy
    let acc_cmd = f
        .accuracy
        .as_ref()
        .map_or(format!("{base} accuracy"), |s| cmd(&s.meta.command, ""));
    match f.accuracy.as_ref() {
        Some(s) => {
            let c40 = s
                .formats
                .iter()
                .find(|p| p.scalar == "c40" && p.backend == "timed");
            match c40 {
                Some(p) => {
                    let psnr_ok = p.psnr_db.is_none_or(|x| x >= 40.0);
                    v.push(TargetRow {
                        id: "image-accuracy",
                        what: "C40 frame 1 vs the f64 reference renderer; 1/2/3 workers bit-identical",
                        target: "PSNR ≥ 40 dB, bit-identical",
                        figure: format!(
                            "{} ({} pixels differ, max {}); 1/2/3 workers {}",
                            p.psnr_db.map_or("identical (∞ dB)".into(), |x| format!("{x:.1} dB")),
                            p.differing,
                            p.max_diff,
                            if s.identical_across_workers {
                                "bit-identical".to_string()
                            } else if s.worker_differences.is_empty() {
                                let ran: Vec<String> =
                                    s.processors.iter().map(|p| p.workers.to_string()).collect();
                                format!(
                                    "not shown: only {} worker(s) ran ({} the same frames); the other runs failed: {}",
                                    ran.join(" and "),
                                    if ran.len() >= 2 { "bit-identical on" } else { "nothing to compare" },
                                    s.errors
                                        .iter()
                                        .map(|e| e.lines().next().unwrap_or(""))
                                        .collect::<Vec<_>>()
                                        .join("; ")
                                )
                            } else {
                                format!("differ: {}", s.worker_differences.join("; "))
                            }
                        ),
                        met: Some(psnr_ok && s.identical_across_workers),
                        command: acc_cmd,
                    });
                }
                None => v.push(none(
                    "image-accuracy",
                    "",
                    "PSNR ≥ 40 dB, bit-identical",
                    &s.errors.join("; "),
                    &acc_cmd,
                )),
            }
        }
        None => v.push(none(
            "image-accuracy",
            "",
            "PSNR ≥ 40 dB, bit-identical",
            "not measured",
            &acc_cmd,
        )),
    }
    // coherence-speedup
    let coh_cmd = f
        .coherence
        .as_ref()
        .map_or(format!("{base} coherence"), |s| cmd(&s.meta.command, ""));
    let measured = f.coherence.as_ref().and_then(|c| {
        let full = c.run("full", 1.0)?;
        let on = c.run("coherence", 1.0)?;
        let t = on.later_seconds();
        (t > 0.0).then(|| (full.later_seconds() / t, full, on))
    });
    match measured {
        Some((x, full, on)) => v.push(TargetRow {
            id: "coherence-speedup",
            what: "emulated time of frames 2–10, coherence on vs full re-render, speed 1",
            target: "≥ 15×, pixel error reported",
            figure: format!(
                "{x:.2}× ({:.2} s ÷ {:.2} s, frames 2–{}); {:.0} pixels per frame differ from the ground truth (worst frame {})",
                full.later_seconds(),
                on.later_seconds(),
                on.frames.len(),
                on.mean_later_differing(),
                on.worst_later_psnr()
                    .map_or("identical".into(), |p| format!("{p:.1} dB"))
            ),
            met: Some(x >= 15.0),
            command: coh_cmd,
        }),
        None => v.push(none(
            "coherence-speedup",
            "emulated time of frames 2–10, coherence on vs full re-render, speed 1",
            "≥ 15×, pixel error reported",
            f.coherence
                .as_ref()
                .map_or("not measured", |c| c.status.as_str()),
            &coh_cmd,
        )),
    }
    // memory
    let mem_cmd = f
        .memory
        .as_ref()
        .map_or(format!("{base} memory"), |s| cmd(&s.meta.command, ""));
    match f.memory.as_ref() {
        Some(m) if m.peak_rss_mb.is_some() => {
            let mb = m.peak_rss_mb.unwrap_or(0.0);
            v.push(TargetRow {
                id: "memory",
                what: "peak resident memory of thesis-20 with every trace enabled",
                target: "≤ 200 MB",
                figure: format!(
                    "{mb:.1} MB (trace file {:.0} MB, {} events; without the trace {})",
                    m.trace_bytes as f64 / 1e6,
                    m.trace_events,
                    m.untraced_peak_rss_mb
                        .map_or("?".into(), |x| format!("{x:.1} MB"))
                ),
                met: Some(mb <= 200.0),
                command: mem_cmd,
            });
        }
        Some(m) => v.push(none(
            "memory",
            "",
            "≤ 200 MB",
            m.error.as_deref().unwrap_or("no figure"),
            &mem_cmd,
        )),
        None => v.push(none("memory", "", "≤ 200 MB", "not measured", &mem_cmd)),
    }
    // ci
    let ci_cmd =
        f.ci.as_ref()
            .map_or(format!("{base} ci"), |s| cmd(&s.meta.command, ""));
    match f.ci.as_ref() {
        Some(c) if c.seconds > 0.0 => v.push(TargetRow {
            id: "ci",
            what: "cargo test --workspace from a clean checkout, build included",
            target: "≤ 10 minutes",
            figure: format!(
                "{:.1} min ({} tests passed, {} failed{})",
                c.seconds / 60.0,
                c.tests_passed,
                c.tests_failed,
                if c.passed { "" } else { "; the run FAILED" }
            ),
            met: Some(c.seconds <= 600.0 && c.passed),
            command: ci_cmd,
        }),
        Some(c) => v.push(none(
            "ci",
            "",
            "≤ 10 minutes",
            c.error.as_deref().unwrap_or("no figure"),
            &ci_cmd,
        )),
        None => v.push(none("ci", "", "≤ 10 minutes", "not measured", &ci_cmd)),
    }
    v
}

/// The rows as a table for the terminal.
pub fn table(f: &BenchFile) -> String {
    let mut out = String::new();
    let quick = [
        f.speed.as_ref().map(|s| s.meta.quick),
        f.accuracy.as_ref().map(|s| s.meta.quick),
        f.memory.as_ref().map(|s| s.meta.quick),
    ]
    .iter()
    .flatten()
    .any(|&q| q);
    let _ = writeln!(
        out,
        "\nppds bench: targets (targets.md){}",
        if quick {
            " — QUICK mode figures: smaller images, fewer frames"
        } else {
            ""
        }
    );
    for r in rows(f) {
        let _ = writeln!(
            out,
            "  {:<18} {:<13} target {:<28} {}",
            r.id,
            r.verdict(),
            r.target,
            r.figure
        );
    }
    out
}
