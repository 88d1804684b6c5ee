//! One kind of chart, drawn with plotters' SVG backend: points and lines on linear or
//! logarithmic axes (a logarithmic axis plots `log10` of the values and labels its ticks
//! as powers of ten), with a legend, optional labels beside points, horizontal
//! reference lines, and a footer that names the data source.

use plotters::prelude::*;
use std::path::Path;

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    /// Points only.
    Points,
    /// A line through the points, and the points.
    LinePoints,
    /// A dashed line (thesis values and models).
    Dashed,
}

/// A named series.
#[derive(Clone, Debug)]
pub struct Series {
    /// The legend's name.
    pub name: String,
    /// The points (`x`, `y`) in data units.
    pub points: Vec<(f64, f64)>,
    /// How to draw it.
    pub style: Style,
    /// Palette index.
    pub color: usize,
    /// A label beside each point, if any.
    pub labels: Vec<String>,
}

impl Series {
    /// A series without point labels.
    pub fn new(
        name: impl Into<String>,
        points: Vec<(f64, f64)>,
        style: Style,
        color: usize,
    ) -> Self {
        Series {
            name: name.into(),
            points,
            style,
            color,
            labels: Vec::new(),
        }
    }
}

/// An axis.
#[derive(Clone, Debug)]
pub struct Axis {
    /// The label, with units.
    pub label: String,
    /// Logarithmic.
    pub log: bool,
    /// Forced range in data units (else from the data, with a margin).
    pub range: Option<(f64, f64)>,
}

impl Axis {
    /// A linear axis.
    pub fn linear(label: impl Into<String>) -> Axis {
        Axis {
            label: label.into(),
            log: false,
            range: None,
        }
    }
    /// A logarithmic axis.
    pub fn log(label: impl Into<String>) -> Axis {
        Axis {
            label: label.into(),
            log: true,
            range: None,
        }
    }
    /// With a range.
    pub fn range(mut self, lo: f64, hi: f64) -> Axis {
        self.range = Some((lo, hi));
        self
    }
}

/// A chart.
#[derive(Clone, Debug)]
pub struct Chart {
    /// The title.
    pub title: String,
    /// The x axis.
    pub x: Axis,
    /// The y axis.
    pub y: Axis,
    /// The series.
    pub series: Vec<Series>,
    /// Horizontal reference lines: `(y, label)`.
    pub hlines: Vec<(f64, String)>,
    /// The footer lines: data source, command, machine.
    pub footer: Vec<String>,
}

const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(90, 90, 90),
];

fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

fn tr(v: f64, log: bool) -> Option<f64> {
    if log {
        (v > 0.0 && v.is_finite()).then(|| v.log10())
    } else {
        v.is_finite().then_some(v)
    }
}

fn range(axis: &Axis, values: impl Iterator<Item = f64>) -> (f64, f64) {
    if let Some((lo, hi)) = axis.range {
        let (a, b) = (tr(lo, axis.log), tr(hi, axis.log));
        if let (Some(a), Some(b)) = (a, b) {
            if b > a {
                return (a, b);
            }
        }
    }
    let v: Vec<f64> = values.filter_map(|x| tr(x, axis.log)).collect();
    let (mut lo, mut hi) = v
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if axis.log {
        lo = lo.floor();
        hi = hi.ceil();
        if hi <= lo {
            hi = lo + 1.0;
        }
        return (lo, hi);
    }
    if hi <= lo {
        hi = lo + 1.0;
        lo -= 1.0;
    }
    let m = (hi - lo) * 0.08;
    let lo = if lo >= 0.0 && lo - m < 0.0 {
        0.0
    } else {
        lo - m
    };
    (lo, hi + m)
}

fn tick(v: f64, log: bool) -> String {
    if log {
        let e = v.round();
        if (v - e).abs() < 1e-9 {
            match e as i32 {
                0 => "1".into(),
                1 => "10".into(),
                2 => "100".into(),
                3 => "1000".into(),
                k => format!("1e{k}"),
            }
        } else {
            String::new()
        }
    } else if v.abs() >= 1e4 || (v != 0.0 && v.abs() < 1e-2) {
        format!("{v:.1e}")
    } else {
        let s = format!("{v:.3}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        if s.is_empty() || s == "-" {
            "0".into()
        } else {
            s.to_string()
        }
    }
}

/// The corner of the plot where the legend covers the fewest points and point labels
/// (upper right when there is a tie), judged in the plotted (log10 where logarithmic)
/// coordinates: the legend takes about the outer 55 % of the width and, per entry, 6 %
/// of the height.
pub fn legend_corner(c: &Chart, xr: (f64, f64), yr: (f64, f64)) -> SeriesLabelPosition {
    let entries = c.series.iter().filter(|s| !s.points.is_empty()).count() as f64;
    let h = (0.06 * entries + 0.04).min(0.6);
    let pts: Vec<(f64, f64)> = c
        .series
        .iter()
        .flat_map(|s| s.points.iter())
        .filter_map(|&(x, y)| {
            let x = tr(x, c.x.log)?;
            let y = tr(y, c.y.log)?;
            Some((
                (x - xr.0) / (xr.1 - xr.0).max(1e-300),
                (y - yr.0) / (yr.1 - yr.0).max(1e-300),
            ))
        })
        .collect();
    let count = |right: bool, upper: bool| {
        pts.iter()
            .filter(|&&(x, y)| {
                (if right { x > 0.4 } else { x < 0.6 })
                    && (if upper {
                        y > 1.0 - h - 0.03
                    } else {
                        y < h + 0.03
                    })
            })
            .count()
    };
    [
        (SeriesLabelPosition::UpperRight, count(true, true)),
        (SeriesLabelPosition::UpperLeft, count(false, true)),
        (SeriesLabelPosition::LowerRight, count(true, false)),
        (SeriesLabelPosition::LowerLeft, count(false, false)),
    ]
    .into_iter()
    .min_by_key(|&(_, n)| n)
    .map_or(SeriesLabelPosition::UpperRight, |(p, _)| p)
}

/// Draws `c` into an SVG file.
///
/// # Errors
/// The file cannot be written, or plotters refused the drawing.
pub fn draw(c: &Chart, path: &Path) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let height = 520 + 18 * c.footer.len() as u32;
    let root = SVGBackend::new(path, (820, height)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let (main, foot) = root.split_vertically(500);
    let (x0, x1) = range(
        &c.x,
        c.series.iter().flat_map(|s| s.points.iter().map(|p| p.0)),
    );
    let (y0, y1) = range(
        &c.y,
        c.series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.1))
            .chain(c.hlines.iter().map(|h| h.0)),
    );
    let mut chart = ChartBuilder::on(&main)
        .caption(&c.title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(&e))?;
    let (xl, yl) = (c.x.log, c.y.log);
    let xf = move |v: &f64| tick(*v, xl);
    let yf = move |v: &f64| tick(*v, yl);
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(c.x.label.as_str())
        .y_desc(c.y.label.as_str())
        .x_label_formatter(&xf)
        .y_label_formatter(&yf)
        .light_line_style(WHITE.mix(0.0));
    if xl {
        mesh.x_labels(((x1 - x0).round() as usize + 1).max(2));
    }
    if yl {
        mesh.y_labels(((y1 - y0).round() as usize + 1).max(2));
    }
    mesh.draw().map_err(|e| err(&e))?;
    for (y, label) in &c.hlines {
        let Some(y) = tr(*y, yl) else { continue };
        let grey = RGBColor(120, 120, 120);
        chart
            .draw_series(DashedLineSeries::new(
                vec![(x0, y), (x1, y)],
                6,
                4,
                grey.stroke_width(1),
            ))
            .map_err(|e| err(&e))?;
        chart
            .draw_series(std::iter::once(Text::new(
                label.clone(),
                (x0 + (x1 - x0) * 0.01, y),
                ("sans-serif", 12).into_font().color(&grey),
            )))
            .map_err(|e| err(&e))?;
    }
    let mut any_legend = false;
    for s in &c.series {
        let col = color(s.color);
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .filter_map(|&(x, y)| Some((tr(x, xl)?, tr(y, yl)?)))
            .collect();
        if pts.is_empty() {
            continue;
        }
        any_legend = true;
        match s.style {
            Style::Dashed => {
                chart
                    .draw_series(DashedLineSeries::new(
                        pts.clone(),
                        8,
                        5,
                        col.stroke_width(2),
                    ))
                    .map_err(|e| err(&e))?
                    .label(s.name.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col));
                if pts.len() <= 8 {
                    chart
                        .draw_series(pts.iter().map(|&p| TriangleMarker::new(p, 6, col.filled())))
                        .map_err(|e| err(&e))?;
                }
            }
            Style::LinePoints => {
                chart
                    .draw_series(LineSeries::new(pts.clone(), col.stroke_width(2)))
                    .map_err(|e| err(&e))?
                    .label(s.name.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col));
                chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 4, col.filled())))
                    .map_err(|e| err(&e))?;
            }
            Style::Points => {
                chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 5, col.filled())))
                    .map_err(|e| err(&e))?
                    .label(s.name.as_str())
                    .legend(move |(x, y)| Circle::new((x + 10, y), 5, col.filled()));
            }
        }
        if !s.labels.is_empty() {
            // About 720 px of plot width and 6.5 px per character: a label that would run
            // past the right edge goes to the left of its point.
            let per_px = (x1 - x0) / 720.0;
            chart
                .draw_series(pts.iter().zip(&s.labels).map(|(&(x, y), l)| {
                    let w = l.chars().count() as f64 * 6.5 * per_px;
                    let px = if x + 10.0 * per_px + w > x1 {
                        x - 10.0 * per_px - w
                    } else {
                        x + 10.0 * per_px
                    };
                    Text::new(l.clone(), (px, y), ("sans-serif", 12).into_font())
                }))
                .map_err(|e| err(&e))?;
        }
    }
    if any_legend {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(legend_corner(c, (x0, x1), (y0, y1)))
            .draw()
            .map_err(|e| err(&e))?;
    }
    for (i, line) in c.footer.iter().enumerate() {
        foot.draw(&Text::new(
            line.clone(),
            (14, 2 + 18 * i as i32),
            ("sans-serif", 12).into_font().color(&RGBColor(60, 60, 60)),
        ))
        .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_and_ranges() {
        assert_eq!(tick(2.0, true), "100");
        assert_eq!(tick(-3.0, true), "1e-3");
        assert_eq!(tick(0.5, true), "");
        assert_eq!(tick(2.5, false), "2.5");
        assert_eq!(tick(0.0, false), "0");
        let a = Axis::log("x");
        assert_eq!(range(&a, [0.5, 30.0].into_iter()), (-1.0, 2.0));
        let l = Axis::linear("y");
        let (lo, hi) = range(&l, [1.0, 3.0].into_iter());
        assert!((lo - 0.84).abs() < 1e-9 && hi > 3.0, "{lo} {hi}");
        let (lo, _) = range(&l, [0.1, 3.0].into_iter());
        assert_eq!(lo, 0.0);
        assert_eq!(range(&l, std::iter::empty()), (0.0, 1.0));
    }
}
