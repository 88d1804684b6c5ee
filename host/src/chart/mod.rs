//! `ppds chart`: the bench file (`results/bench.json`) as SVG charts
//! (`results/charts/`), and with `--results` the whole of `docs/results.md`, generated.
//!
//! Each chart names its data source (the file, the section's command, commit, machine
//! and date) in its footer. Charts whose data the file does not have are not drawn; the
//! results page says why.

pub mod coherence;
pub mod plot;
pub mod results;

use crate::bench::model::{BenchFile, Meta};
use crate::bench::targets;
use clap::Args;
use plot::{Axis, Chart, Series, Style};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// What the thesis says, read from its text (chapter 6); the figures' plotted values are
/// not in the text.
pub mod thesis {
    /// T: one processor, seconds (§6.1.2).
    pub const T: f64 = 8.5;
    /// Parallel efficiency on three processors (§6.1.2).
    pub const EFFICIENCY_3: f64 = 0.92;
    /// Equation 5's S, fitted (§6.1.2).
    pub const S: f64 = 0.1209;
    /// Objects in the scene (§6.1).
    pub const Z: f64 = 20.0;
    /// Frame-to-frame coherence used for Figure 29 (§6.1.2).
    pub const COHERENCE: f64 = 0.95;
    /// Average processing time with coherence, seconds per frame (§6.2.1).
    pub const AVERAGE_WITH_COHERENCE: f64 = 3.0;
    /// Computation reduced by this factor with coherence (§6.2.5).
    pub const REDUCTION: f64 = 20.0;

    /// Equation 5: `Q = T/P + S·Z·(P − 1)·(1 − coherence)`.
    pub fn equation5(p: f64) -> f64 {
        T / p + S * Z * (p - 1.0) * (1.0 - COHERENCE)
    }
}

/// `ppds chart [--input FILE] [--out DIR] [--results [FILE]]`
#[derive(Debug, Args)]
pub struct ChartArgs {
    /// The bench file (from ppds bench).
    #[arg(long, value_name = "FILE", default_value = "results/bench.json")]
    pub input: PathBuf,
    /// Directory for the SVG charts.
    #[arg(long, value_name = "DIR", default_value = "results/charts")]
    pub out: PathBuf,
    /// Also write the results page (every target, chart, table, machine and command).
    #[arg(long, value_name = "FILE", num_args = 0..=1,
          default_missing_value = "docs/results.md")]
    pub results: Option<PathBuf>,
    /// The hand-written sections the results page keeps (markdown, `## ` headings).
    #[arg(long, value_name = "FILE", default_value = "results/handwritten.md")]
    pub handwritten: PathBuf,
}

/// A footer naming the data source.
pub fn footer(input: &Path, section: &str, m: &Meta) -> Vec<String> {
    vec![
        format!(
            "data: {} [{section}], from `{}`{}",
            input.display(),
            m.command,
            if m.quick { " (QUICK mode)" } else { "" }
        ),
        format!(
            "commit {}, {} UTC; nproc {}, {}{}",
            m.commit,
            m.date,
            m.machine.nproc,
            m.machine.cpu,
            m.machine
                .load_before
                .map_or(String::new(), |l| format!(", load {l:.2} at start"))
        ),
    ]
}

/// One chart: its file name and drawing.
pub struct Named {
    /// File name in the output directory.
    pub file: &'static str,
    /// The chart.
    pub chart: Chart,
}

/// Every chart the file has data for.
pub fn charts(f: &BenchFile, input: &Path) -> Vec<Named> {
    let mut v = Vec::new();
    if let Some(s) = &f.speed {
        // Host CPU seconds where measured (the other jobs of a shared machine move wall
        // time far more), else wall seconds.
        let cpu = s.quanta.iter().all(|p| p.cpu_median > 0.0);
        let host = |p: &crate::bench::model::QuantumPoint| {
            if cpu {
                p.cpu_median
            } else {
                p.wall_median
            }
        };
        let pts: Vec<(f64, f64)> = s
            .quanta
            .iter()
            .filter(|p| host(p) > 0.0)
            .map(|p| (host(p), p.max_frame_error_pct.max(1e-4)))
            .collect();
        let mut series = Series::new(
            "timed emulator, C40 (label: quantum, cycles)",
            pts,
            Style::LinePoints,
            0,
        );
        series.labels = s
            .quanta
            .iter()
            .filter(|p| host(p) > 0.0)
            .map(|p| {
                let mut l = format!("q={}", p.quantum);
                if p.quantum == s.default_quantum {
                    l += " (default)";
                }
                if p.quantum == s.reference_quantum {
                    l += " (reference)";
                }
                l
            })
            .collect();
        let mut all = vec![series];
        let same_frames = s.overhead_frames == 0 || s.overhead_frames == s.workload.frames;
        let fhost = if cpu {
            crate::bench::model::median(&s.functional_cpu_seconds)
        } else {
            s.functional_wall_median
        };
        if fhost > 0.0 && same_frames {
            all.push(Series::new(
                "functional backend, f64 (untimed: no error to plot, shown at 1e-4)",
                vec![(fhost, 1e-4)],
                Style::Points,
                1,
            ));
        }
        v.push(Named {
            file: "fidelity.svg",
            chart: Chart {
                title: format!(
                    "Emulator fidelity: thesis-20 {}x{}, {} frames, 3 workers",
                    s.workload.width, s.workload.height, s.workload.frames
                ),
                x: Axis::log(if cpu {
                    "host CPU time of the run, s (median; user + system)"
                } else {
                    "host wall time of the run, s (median)"
                }),
                y: Axis::log("largest per-frame timing error vs quantum 5, % (0 shown as 1e-4)"),
                series: all,
                hlines: vec![(1.0, "fidelity-error target: 1 %".into())],
                footer: footer(input, "speed", &s.meta),
            },
        });
    }
    if let Some(a) = &f.accuracy {
        let cap = 100.0;
        let fcpu = a.formats.iter().all(|p| p.cpu_seconds > 0.0);
        let mut series = Vec::new();
        for (i, backend) in ["timed", "functional"].iter().enumerate() {
            let pts: Vec<&crate::bench::model::FormatPoint> =
                a.formats.iter().filter(|p| p.backend == *backend).collect();
            let mut s = Series::new(
                format!("{backend} backend (label: arithmetic)"),
                pts.iter()
                    .map(|p| {
                        (
                            if fcpu { p.cpu_seconds } else { p.wall_seconds },
                            p.psnr_db.unwrap_or(cap).min(cap),
                        )
                    })
                    .collect(),
                Style::Points,
                i,
            );
            s.labels = pts
                .iter()
                .map(|p| {
                    format!(
                        "{}{}",
                        p.scalar,
                        if p.psnr_db.is_none() {
                            " (identical)"
                        } else {
                            ""
                        }
                    )
                })
                .collect();
            series.push(s);
        }
        v.push(Named {
            file: "formats.svg",
            chart: Chart {
                title: format!(
                    "Number formats: thesis-20 frame 1, {}x{}, against the f64 reference renderer",
                    a.workload.width, a.workload.height
                ),
                x: Axis::linear(if fcpu {
                    "host CPU time of a one-frame run, s (median; user + system)"
                } else {
                    "host wall time of a one-frame run, s (median)"
                }),
                y: Axis::linear("PSNR, dB (identical images at 100)").range(0.0, 105.0),
                series,
                hlines: vec![(40.0, "image-accuracy target: 40 dB".into())],
                footer: footer(input, "accuracy", &a.meta),
            },
        });
        if !a.processors.is_empty() {
            let emu: Vec<(f64, f64)> = a
                .processors
                .iter()
                .map(|p| (p.workers as f64, p.mean_later_seconds))
                .collect();
            let eq5: Vec<(f64, f64)> = (0..=20)
                .map(|k| {
                    let p = 1.0 + k as f64 * 0.1;
                    (p, thesis::equation5(p))
                })
                .collect();
            let mut th = Series::new(
                "thesis: T = 8.5 s on 1, 92 % efficiency on 3 (§6.1.2)",
                vec![
                    (1.0, thesis::T),
                    (3.0, thesis::T / (3.0 * thesis::EFFICIENCY_3)),
                ],
                Style::Points,
                1,
            );
            th.labels = vec!["8.5 s".into(), format!("{:.2} s", thesis::T / (3.0 * 0.92))];
            let mut e = Series::new(
                "emulated, full re-render, C40 (mean of frames 2…)",
                emu,
                Style::LinePoints,
                0,
            );
            let base = a.processors.first().map_or(0.0, |p| p.mean_later_seconds);
            e.labels = a
                .processors
                .iter()
                .map(|p| {
                    format!(
                        "{:.2} s, efficiency {:.0} %",
                        p.mean_later_seconds,
                        100.0 * base / (p.workers as f64 * p.mean_later_seconds.max(1e-12))
                    )
                })
                .collect();
            v.push(Named {
                file: "fig28-processors.svg",
                chart: Chart {
                    title: format!(
                        "Figure 28 re-made: time per frame against workers, thesis-20 {}x{}",
                        a.workload.width, a.workload.height
                    ),
                    x: Axis::linear("worker nodes (the root is extra)").range(0.8, 3.4),
                    y: Axis::linear("average emulated time per frame (frames 2…), s"),
                    series: vec![
                        e,
                        th,
                        Series::new(
                            "thesis Equation 5 with coherence 95 %, S = 0.1209 (Figure 29's model)",
                            eq5,
                            Style::Dashed,
                            2,
                        ),
                    ],
                    hlines: vec![],
                    footer: footer(input, "accuracy", &a.meta),
                },
            });
            let coherent_frames = f
                .coherence
                .as_ref()
                .is_some_and(|c| c.run(coherence::FULL, 1.0).is_some());
            if let Some(p3) = a
                .processors
                .iter()
                .find(|p| p.workers == 3)
                .filter(|_| !coherent_frames)
            {
                let pts: Vec<(f64, f64)> = p3
                    .frame_seconds
                    .iter()
                    .enumerate()
                    .map(|(k, &s)| ((k + 1) as f64, s))
                    .collect();
                let n = pts.len().max(1) as f64;
                v.push(Named {
                    file: "fig26-27-frames.svg",
                    chart: Chart {
                        title: format!(
                            "Figures 26-27 re-made: per-frame time, thesis-20 {}x{}, 3 workers",
                            a.workload.width, a.workload.height
                        ),
                        x: Axis::linear("frame").range(0.5, n + 0.5),
                        y: Axis::linear("emulated time of the frame, s"),
                        series: vec![Series::new(
                            "emulated, full re-render (coherence not in the firmware yet)",
                            pts,
                            Style::LinePoints,
                            0,
                        )],
                        hlines: vec![(
                            thesis::AVERAGE_WITH_COHERENCE,
                            "thesis: about 3 s per frame with coherence, speed 1 (§6.2.1)".into(),
                        )],
                        footer: footer(input, "accuracy", &a.meta),
                    },
                });
            }
        }
    }
    if let Some(c) = &f.coherence {
        v.extend(coherence::charts(c, input));
    }
    if let Some(st) = &f.stability {
        if !st.nr.is_empty() {
            let mut series = Vec::new();
            for (i, op) in ["a/b", "1/b", "sqrt"].iter().enumerate() {
                let rows: Vec<_> = st.nr.iter().filter(|r| r.op == *op).collect();
                series.push(Series::new(
                    format!("{op}, C40"),
                    rows.iter().map(|r| (r.steps as f64, r.c40_bits)).collect(),
                    Style::LinePoints,
                    i,
                ));
                series.push(Series::new(
                    format!("{op}, same iteration in f64"),
                    rows.iter().map(|r| (r.steps as f64, r.f64_bits)).collect(),
                    Style::Dashed,
                    i,
                ));
            }
            v.push(Named {
                file: "newton-raphson.svg",
                chart: Chart {
                    title: "Division and square root: correct bits against Newton-Raphson steps"
                        .into(),
                    x: Axis::linear("Newton-Raphson steps after the 8-bit RCPF/RSQRF seed")
                        .range(-0.2, 3.6),
                    y: Axis::linear("correct bits, -log2(largest relative error)").range(0.0, 56.0),
                    series,
                    hlines: vec![(24.0, "single precision (24 bits)".into())],
                    footer: footer(input, "stability", &st.meta),
                },
            });
        }
        let far: Vec<_> = st.sphere.iter().filter(|r| r.case == "far").collect();
        if !far.is_empty() {
            let mut series = Vec::new();
            for (i, sc) in ["c40", "f32", "f64", "c40 (a = 1)"].iter().enumerate() {
                series.push(Series::new(
                    *sc,
                    far.iter()
                        .filter(|r| r.scalar == *sc)
                        .map(|r| (r.distance, r.max_rel_t_error.max(1e-17)))
                        .collect(),
                    if i == 3 {
                        Style::Dashed
                    } else {
                        Style::LinePoints
                    },
                    i,
                ));
            }
            v.push(Named {
                file: "sphere-far.svg",
                chart: Chart {
                    title: "Ray-sphere intersection far from the origin (radius 1, head-on)".into(),
                    x: Axis::log("distance from the ray origin to the centre, scene units"),
                    y: Axis::log("largest relative error of t"),
                    series,
                    hlines: vec![],
                    footer: footer(input, "stability", &st.meta),
                },
            });
        }
        let graze: Vec<_> = st.sphere.iter().filter(|r| r.case == "grazing").collect();
        if !graze.is_empty() {
            let mut series = Vec::new();
            for (i, sc) in ["c40", "f32", "f64", "c40 (a = 1)"].iter().enumerate() {
                series.push(Series::new(
                    *sc,
                    graze
                        .iter()
                        .filter(|r| r.scalar == *sc)
                        .map(|r| (r.grazing, r.max_t_error.max(1e-17)))
                        .collect(),
                    if i == 3 {
                        Style::Dashed
                    } else {
                        Style::LinePoints
                    },
                    i,
                ));
            }
            v.push(Named {
                file: "sphere-grazing.svg",
                chart: Chart {
                    title: "Ray-sphere intersection at grazing angles (distance 60, radius 1)"
                        .into(),
                    x: Axis::log("1 - offset/radius of the ray (smaller: more grazing)"),
                    y: Axis::log("largest |t - t_exact|, scene units"),
                    series,
                    hlines: vec![(1e-4, "epsilon = 1e-4".into())],
                    footer: footer(input, "stability", &st.meta),
                },
            });
        }
        if !st.acne.is_empty() {
            let mut series = Vec::new();
            for (i, sc) in ["c40", "f32", "f64"].iter().enumerate() {
                series.push(Series::new(
                    *sc,
                    st.acne
                        .iter()
                        .filter(|r| r.scalar == *sc)
                        .map(|r| (r.epsilon.max(1e-9), r.differing as f64 + 1.0))
                        .collect(),
                    Style::LinePoints,
                    i,
                ));
            }
            v.push(Named {
                file: "acne.svg",
                chart: Chart {
                    title: format!(
                        "Shadow acne against epsilon: thesis-20 frame 1, {}x{}",
                        st.acne_size.0, st.acne_size.1
                    ),
                    x: Axis::log("self-intersection epsilon, scene units (0 shown at 1e-9)"),
                    y: Axis::log("pixels differing from the f64 reference at epsilon 1e-4, + 1"),
                    series,
                    hlines: vec![],
                    footer: footer(input, "stability", &st.meta),
                },
            });
        }
    }
    v
}

/// Runs `ppds chart`.
pub fn command(a: &ChartArgs) -> ExitCode {
    match go(a) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ppds: error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn go(a: &ChartArgs) -> Result<(), String> {
    let f = BenchFile::read(&a.input)?;
    std::fs::create_dir_all(&a.out)
        .map_err(|e| format!("{}: cannot create: {e}", a.out.display()))?;
    let list = charts(&f, &a.input);
    for c in &list {
        let path = a.out.join(c.file);
        plot::draw(&c.chart, &path)?;
        eprintln!("ppds chart: {}", path.display());
    }
    if let Some(page) = &a.results {
        let hand = match std::fs::read_to_string(&a.handwritten) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
            Err(e) => return Err(format!("{}: cannot read: {e}", a.handwritten.display())),
        };
        if let Ok(old) = std::fs::read_to_string(page) {
            results::check_kept(&old, &hand).map_err(|e| {
                format!(
                    "{}: {e}; move it into {} (the page is generated) and run again",
                    page.display(),
                    a.handwritten.display()
                )
            })?;
        }
        let rel = relative(page, &a.out);
        let text = results::page(&f, &a.input, &rel, &list, &hand);
        if let Some(dir) = page.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .map_err(|e| format!("{}: cannot create: {e}", dir.display()))?;
        }
        std::fs::write(page, text).map_err(|e| format!("{}: cannot write: {e}", page.display()))?;
        eprintln!("ppds chart: {}", page.display());
    }
    print!("{}", targets::table(&f));
    Ok(())
}

/// The chart directory as the page links it: relative to the page's directory when both
/// are relative paths (`docs/results.md`, `results/charts` → `../results/charts`).
fn relative(page: &Path, charts: &Path) -> String {
    if page.is_absolute() || charts.is_absolute() {
        return charts.display().to_string();
    }
    let depth = page.parent().map_or(0, |p| {
        p.components()
            .filter(|c| matches!(c, std::path::Component::Normal(_)))
            .count()
    });
    let mut s = "../".repeat(depth);
    s += &charts.display().to_string();
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equation5_is_the_thesis_model() {
        // Q(3) = 8.5/3 + 0.1209·20·2·0.05 = 3.075
        assert!((thesis::equation5(3.0) - 3.0751).abs() < 1e-3);
        assert_eq!(thesis::equation5(1.0), 8.5);
    }

    #[test]
    fn chart_links_are_relative_to_the_page() {
        assert_eq!(
            relative(Path::new("docs/results.md"), Path::new("results/charts")),
            "../results/charts"
        );
        assert_eq!(relative(Path::new("r.md"), Path::new("c")), "c");
    }
}
