//! The cost model's charts (SVG, plotters' SVG backend): measured against predicted frame
//! time over the worker count for both models, and the thesis's Figure 29 (Equation 5
//! with its own S = 0.1209, T = 8.5 s, Z = 20, 95 % coherence; §6.1.2) beside the curve
//! Equation 5 gives with the S fitted here and the measured times.
//!
//! This module draws its own charts; `ppds chart` (`crate::chart`, another module) draws
//! the results page's. They share nothing but the dependency.

use super::{Fit, Point};
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The thesis's figures for Figure 29 (§6.1.2).
pub mod thesis {
    /// S, seconds per object.
    pub const S: f64 = 0.1209;
    /// T, seconds (one processor).
    pub const T: f64 = 8.5;
    /// Objects.
    pub const Z: f64 = 20.0;
    /// Frame-to-frame coherence.
    pub const COHERENCE: f64 = 0.95;

    /// Equation 5 with the thesis's values.
    pub fn q(p: f64) -> f64 {
        T / p + S * Z * (p - 1.0) * (1.0 - COHERENCE)
    }
}

/// The curves reach at least this many workers: the 4×4×4 grid's 63, beyond TI's
/// 27-node network (thesis §6.2.2).
pub const MIN_WORKERS_DRAWN: usize = 63;

/// One line or set of points.
pub struct Series {
    /// Legend text.
    pub name: String,
    /// (x, y) points.
    pub points: Vec<(f64, f64)>,
    /// Drawn as a line (else points).
    pub line: bool,
    /// Colour index.
    pub color: usize,
}

const COLORS: [RGBColor; 6] = [
    RGBColor(0, 0, 0),
    RGBColor(213, 94, 0),
    RGBColor(0, 114, 178),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
];

/// Draws `series` into an SVG at `path`.
///
/// # Errors
/// The file cannot be written.
pub fn draw(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    footer: &str,
) -> Result<(), String> {
    let pts = || series.iter().flat_map(|s| s.points.iter());
    let xmax = pts().map(|p| p.0).fold(1.0, f64::max) * 1.05;
    let ymax = pts()
        .map(|p| p.1)
        .filter(|y| y.is_finite())
        .fold(0.1, f64::max)
        * 1.1;
    let err = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let root = SVGBackend::new(path, (860, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let (main, foot) = root.split_vertically(530);
    foot.draw(&Text::new(
        footer.to_string(),
        (10, 8),
        ("sans-serif", 12).into_font().color(&RGBColor(90, 90, 90)),
    ))
    .map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&main)
        .caption(title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..xmax, 0.0..ymax)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|e| err(&e))?;
    for s in series {
        let c = COLORS[s.color % COLORS.len()];
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .copied()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .collect();
        if s.line {
            chart
                .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
                .map_err(|e| err(&e))?
                .label(s.name.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                });
        } else {
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 4, c.filled())))
                .map_err(|e| err(&e))?
                .label(s.name.clone())
                .legend(move |(x, y)| Circle::new((x + 9, y), 4, c.filled()));
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.9))
        .border_style(RGBColor(200, 200, 200))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

/// Mean over the counted frames (`from_frame` on) per (group, workers).
fn per_workers(
    fit: &Fit,
    pts: &[Point],
    value: impl Fn(&super::Residual, &Point) -> Option<f64>,
) -> BTreeMap<String, BTreeMap<usize, f64>> {
    let mut acc: BTreeMap<String, BTreeMap<usize, (f64, f64)>> = BTreeMap::new();
    for (r, p) in fit.residuals.iter().zip(pts) {
        if r.frame < fit.options.from_frame {
            continue;
        }
        if let Some(v) = value(r, p) {
            let e = acc
                .entry(p.group.clone())
                .or_default()
                .entry(r.workers)
                .or_default();
            e.0 += v;
            e.1 += 1.0;
        }
    }
    acc.into_iter()
        .map(|(g, m)| (g, m.into_iter().map(|(k, (a, n))| (k, a / n)).collect()))
        .collect()
}

/// A group's mean objects and coherence over its counted frames with P > 1.
fn group_z_c(fit: &Fit, pts: &[Point], g: &str) -> (f64, f64) {
    let v: Vec<&Point> = pts
        .iter()
        .filter(|p| p.group == g && p.frame >= fit.options.from_frame)
        .collect();
    if v.is_empty() {
        return (20.0, 0.0);
    }
    let n = v.len() as f64;
    (
        v.iter().map(|p| p.objects as f64).sum::<f64>() / n,
        v.iter().map(|p| p.coherence).sum::<f64>() / n,
    )
}

fn slug(g: &str) -> String {
    g.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// The resource model over 1..=`maxp` workers for a group: at each P the counted
/// frames of the nearest measured worker count (the larger on a tie) give the pixels,
/// blocks and printer-port bytes; the messages waited for are left out (they are a few
/// per cent of a frame in every measured run).
fn resource_curve(fit: &Fit, pts: &[Point], g: &str, maxp: usize) -> Vec<(f64, f64)> {
    let v: Vec<&Point> = pts
        .iter()
        .filter(|p| p.group == g && p.frame >= fit.options.from_frame)
        .collect();
    let measured: std::collections::BTreeSet<usize> = v.iter().map(|p| p.workers).collect();
    (1..=maxp)
        .filter_map(|p| {
            let near = *measured
                .iter()
                .min_by_key(|&&m| (m.abs_diff(p), std::cmp::Reverse(m)))?;
            let at: Vec<&&Point> = v.iter().filter(|x| x.workers == near).collect();
            let n = at.len() as f64;
            let mean = |f: &dyn Fn(&Point) -> f64| at.iter().map(|x| f(x)).sum::<f64>() / n;
            fit.resource
                .terms(
                    g,
                    p,
                    mean(&|x| x.pixels as f64),
                    mean(&|x| x.blocks as f64),
                    mean(&|x| x.printer_bytes),
                    &super::Counts::new(),
                )
                .map(|t| (p as f64, t.total))
        })
        .collect()
}

/// Writes the charts for `fit` into `dir`: `model-GROUP.svg` (measured and both models
/// against workers, one per group of runs) and `figure29.svg`. Returns the files.
///
/// # Errors
/// A file that cannot be written.
pub fn write_charts(
    fit: &Fit,
    pts: &[Point],
    dir: &Path,
    source: &str,
) -> Result<Vec<PathBuf>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: cannot create: {e}", dir.display()))?;
    let measured = per_workers(fit, pts, |r, _| Some(r.measured));
    let eq5 = per_workers(fit, pts, |r, _| r.eq5);
    let res = per_workers(fit, pts, |r, _| r.resource.map(|t| t.total));
    let printer = per_workers(fit, pts, |r, _| r.resource.map(|t| t.printer));
    let mut files = Vec::new();
    for (g, m) in &measured {
        let line = |x: &BTreeMap<String, BTreeMap<usize, f64>>| -> Vec<(f64, f64)> {
            x.get(g)
                .map(|v| v.iter().map(|(k, y)| (*k as f64, *y)).collect())
                .unwrap_or_default()
        };
        let maxp = m.keys().copied().max().unwrap_or(1).max(MIN_WORKERS_DRAWN);
        let (z, c) = group_z_c(fit, pts, g);
        // Equation 5 as a curve over 1..maxp workers with the fitted S, the group's
        // objects and its mean measured coherence.
        let eq5_curve: Vec<(f64, f64)> = match fit.eq5.t.get(g) {
            Some(&t) => (1..=maxp)
                .map(|p| {
                    let pf = p as f64;
                    (pf, t / pf + fit.eq5.s * z * (pf - 1.0) * (1.0 - c))
                })
                .collect(),
            None => Vec::new(),
        };
        let mut series = vec![
            Series {
                name: format!(
                    "Equation 5, fitted S = {:.5} s (Z = {z:.0}, coherence {:.2})",
                    fit.eq5.s, c
                ),
                points: eq5_curve,
                line: true,
                color: 1,
            },
            Series {
                name: "Equation 5 at the measured frames".into(),
                points: line(&eq5),
                line: false,
                color: 1,
            },
            Series {
                name: "resource model at the measured frames".into(),
                points: line(&res),
                line: false,
                color: 2,
            },
            Series {
                name: "resource model over P (counts of the nearest measured network)".into(),
                points: resource_curve(fit, pts, g, maxp),
                line: true,
                color: 2,
            },
            Series {
                name: "its printer-port term".into(),
                points: line(&printer),
                line: true,
                color: 3,
            },
        ];
        // The measurements last, on top.
        series.push(Series {
            name: format!("measured (mean of frames ≥ {})", fit.options.from_frame),
            points: m.iter().map(|(k, y)| (*k as f64, *y)).collect(),
            line: false,
            color: 0,
        });
        let p = dir.join(format!("model-{}.svg", slug(g)));
        draw(
            &p,
            &format!("Frame time against workers: {g}"),
            "workers P (the root is extra)",
            "seconds per frame",
            &series,
            source,
        )?;
        files.push(p);
    }
    // Figure 29: the thesis's curve; beside it, for each thesis-20 group with a T, the
    // measured curve and both models in units of that group's T (times × 8.5 s ÷ T), so
    // the shapes compare whatever the image size.
    let maxp = measured
        .values()
        .flat_map(|m| m.keys().copied())
        .max()
        .unwrap_or(1)
        .max(MIN_WORKERS_DRAWN);
    let mut series = vec![Series {
        name: "thesis Figure 29: T = 8.5 s, S = 0.1209, Z = 20, coherence 95 %".into(),
        points: (1..=maxp)
            .map(|p| (p as f64, thesis::q(p as f64)))
            .collect(),
        line: true,
        color: 1,
    }];
    let mut k = 0;
    for (g, m) in &measured {
        // The thesis's configuration: thesis-20 at speed 1 (coherence on and off when the
        // results have both).
        if !g.starts_with("thesis-20 ") || !g.contains(" speed 1 ") {
            continue;
        }
        let Some(&t) = fit.eq5.t.get(g) else { continue };
        let scale = thesis::T / t;
        let (z, c) = group_z_c(fit, pts, g);
        series.push(Series {
            name: format!("measured × 8.5 s / T: {g}"),
            points: m.iter().map(|(p, y)| (*p as f64, y * scale)).collect(),
            line: false,
            color: 3 + k,
        });
        series.push(Series {
            name: format!("Equation 5, fitted S (coherence {c:.2}), same scale"),
            points: (1..=maxp)
                .map(|p| {
                    let pf = p as f64;
                    (
                        pf,
                        (t / pf + fit.eq5.s * z * (pf - 1.0) * (1.0 - c)) * scale,
                    )
                })
                .collect(),
            line: true,
            color: 3 + k,
        });
        series.push(Series {
            name: "resource model, same scale".into(),
            points: resource_curve(fit, pts, g, maxp)
                .into_iter()
                .map(|(p, y)| (p, y * scale))
                .collect(),
            line: true,
            color: 2,
        });
        k += 1;
        if k >= 2 {
            break;
        }
    }
    let p = dir.join("figure29.svg");
    draw(
        &p,
        "Figure 29 re-made: Equation 5 as the thesis drew it, and measured",
        "processors P (workers; the root is extra, footnote 15)",
        "seconds per frame (thesis units: × 8.5 s ÷ measured T)",
        &series,
        source,
    )?;
    files.push(p);
    Ok(files)
}
