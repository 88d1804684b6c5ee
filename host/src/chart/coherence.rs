//! The coherence charts, from the bench file's coherence section: speed-up against image
//! error per method, the thesis's Figures 26–27 (per-frame time with and without
//! coherence at speed 1 and 5), Figure 30 (time against frame-to-frame coherence) and
//! Figure 31 (time against the number of moving objects).

use super::plot::{Axis, Chart, Series, Style};
use super::{footer, thesis, Named};
use crate::bench::model::{CoherenceRun, CoherenceSection};
use std::path::Path;

/// The full re-render's name in the section.
pub const FULL: &str = "full";
/// The thesis's method.
pub const COHERENCE: &str = "coherence";

/// The modes of the section, full re-render first, then in the order they appear.
pub fn modes(c: &CoherenceSection) -> Vec<&str> {
    let mut v: Vec<&str> = Vec::new();
    if c.runs.iter().any(|r| r.mode == FULL) {
        v.push(FULL);
    }
    for r in &c.runs {
        if !v.contains(&r.mode.as_str()) {
            v.push(&r.mode);
        }
    }
    v
}

/// The speeds of the section, ascending.
pub fn speeds(c: &CoherenceSection) -> Vec<f64> {
    let mut v: Vec<f64> = c.runs.iter().map(|r| r.speed).collect();
    v.sort_by(f64::total_cmp);
    v.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    v
}

/// Speed-up of `run` over the full re-render at the same speed and moving count:
/// emulated seconds of frames 2… of the full run ÷ those of `run`.
pub fn speedup(c: &CoherenceSection, run: &CoherenceRun) -> Option<f64> {
    let full = c
        .runs
        .iter()
        .find(|r| r.mode == FULL && (r.speed - run.speed).abs() < 1e-9 && r.moving == run.moving)?;
    let t = run.later_seconds();
    (t > 0.0).then(|| full.later_seconds() / t)
}

fn label(mode: &str) -> String {
    match mode {
        FULL => "full re-render".into(),
        COHERENCE => "coherence (the thesis's method)".into(),
        "local-first" => "coherence, local-first (the thesis's remote-space shortcut)".into(),
        other => other.to_string(),
    }
}

/// Every coherence chart the section has data for.
pub fn charts(c: &CoherenceSection, input: &Path) -> Vec<Named> {
    let mut v = Vec::new();
    if c.runs.is_empty() {
        return v;
    }
    let w = &c.workload;
    let pixels = (w.width as f64 * w.height as f64).max(1.0);
    let foot = || footer(input, "coherence", &c.meta);

    // Speed-up against image error: one point per mode and speed (all objects moving).
    let mut series = Vec::new();
    for (i, mode) in modes(c).iter().enumerate() {
        let mut pts = Vec::new();
        let mut labels = Vec::new();
        for s in speeds(c) {
            if let Some(r) = c.run(mode, s) {
                if let Some(x) = speedup(c, r) {
                    pts.push((100.0 * r.mean_later_differing() / pixels, x));
                    labels.push(format!(
                        "speed {s}{}",
                        r.worst_later_psnr()
                            .map_or(String::new(), |p| format!(", worst {p:.1} dB"))
                    ));
                }
            }
        }
        if !pts.is_empty() {
            let mut se = Series::new(label(mode), pts, Style::Points, i);
            se.labels = labels;
            series.push(se);
        }
    }
    if !series.is_empty() {
        v.push(Named {
            file: "coherence.svg",
            chart: Chart {
                title: format!(
                    "Coherence: speed-up against image error, thesis-20 {}x{}, frames 2-{}",
                    w.width, w.height, w.frames
                ),
                x: Axis::linear(format!(
                    "pixels differing from the ground truth, % of the frame (mean of frames 2-{})",
                    w.frames
                )),
                y: Axis::linear(
                    "speed-up: emulated time of frames 2.. full re-render / this method",
                ),
                series,
                hlines: vec![(
                    15.0,
                    "coherence-speedup target: 15x (thesis: 15-20x)".into(),
                )],
                footer: foot(),
            },
        });
    }

    // Figures 26 and 27: per-frame time with and without coherence.
    for (speed, file, fig) in [(1.0, "fig26-speed1.svg", 26), (5.0, "fig27-speed5.svg", 27)] {
        let mut series = Vec::new();
        for (i, mode) in modes(c).iter().enumerate() {
            if let Some(r) = c.run(mode, speed) {
                series.push(Series::new(
                    label(mode),
                    r.frames
                        .iter()
                        .enumerate()
                        .map(|(k, f)| ((k + 1) as f64, f.seconds))
                        .collect(),
                    Style::LinePoints,
                    i,
                ));
            }
        }
        if series.is_empty() {
            continue;
        }
        let n = series.iter().map(|s| s.points.len()).max().unwrap_or(1) as f64;
        let hlines = if speed == 1.0 {
            vec![(
                thesis::AVERAGE_WITH_COHERENCE,
                "thesis: about 3 s per frame with coherence, speed 1 (§6.2.1)".into(),
            )]
        } else {
            vec![]
        };
        v.push(Named {
            file,
            chart: Chart {
                title: format!(
                    "Figure {fig} re-made: per-frame time, speed {speed}, thesis-20 {}x{}, {} workers",
                    w.width, w.height, w.workers
                ),
                x: Axis::linear("frame").range(0.5, n + 0.5),
                y: Axis::linear("emulated time of the frame, s"),
                series,
                hlines,
                footer: foot(),
            },
        });
    }

    // Figure 30: time against frame-to-frame coherence, frames 2.. of the coherence runs.
    let mut series = Vec::new();
    for (i, mode) in modes(c).iter().filter(|m| **m != FULL).enumerate() {
        for s in speeds(c) {
            if let Some(r) = c.run(mode, s) {
                let pts: Vec<(f64, f64)> = r
                    .frames
                    .iter()
                    .skip(1)
                    .map(|f| (100.0 * f.coherence, f.seconds))
                    .collect();
                if !pts.is_empty() {
                    series.push(Series::new(
                        format!("{}, speed {s} (one point per frame)", label(mode)),
                        pts,
                        Style::Points,
                        i + 1,
                    ));
                }
            }
        }
    }
    if !series.is_empty() {
        v.push(Named {
            file: "fig30-coherence.svg",
            chart: Chart {
                title: format!(
                    "Figure 30 re-made: frame time against frame-to-frame coherence, thesis-20 {}x{}",
                    w.width, w.height
                ),
                x: Axis::linear("frame-to-frame coherence: pixels not re-traced, % (§6.1)"),
                y: Axis::linear("emulated time of the frame, s"),
                series,
                hlines: vec![],
                footer: foot(),
            },
        });
    }

    // Figure 31: mean time of frames 2.. against the number of moving objects.
    let mut series = Vec::new();
    for (i, mode) in modes(c).iter().enumerate() {
        let mut pts: Vec<(f64, f64)> = c
            .runs
            .iter()
            .filter(|r| r.mode == *mode && (r.speed - 1.0).abs() < 1e-9)
            .map(|r| (r.moving as f64, r.mean_later_seconds()))
            .collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        pts.dedup_by(|a, b| a.0 == b.0);
        if pts.len() >= 2 {
            series.push(Series::new(label(mode), pts, Style::LinePoints, i));
        }
    }
    if !series.is_empty() {
        v.push(Named {
            file: "fig31-moving.svg",
            chart: Chart {
                title: format!(
                    "Figure 31 re-made: time against moving objects, speed 1, thesis-20 {}x{}",
                    w.width, w.height
                ),
                x: Axis::linear("moving objects (of 20)"),
                y: Axis::linear(format!("mean emulated time of frames 2-{}, s", w.frames)),
                series,
                hlines: vec![],
                footer: foot(),
            },
        });
    }
    v
}
