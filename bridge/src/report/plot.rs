//! The line plots of `hpgr report`, drawn as SVG with `plotters`' SVG backend.
//!
//! Text (title, axis labels, tick labels, legend) is written as SVG `<text>` elements in the
//! viewer's sans-serif font: plotters without its `ttf` feature only estimates the text's width
//! for the layout and needs no font file.

use plotters::prelude::*;

/// Width of a plot, px.
const WIDTH_PX: u32 = 900;
/// Height of a plot, px.
const HEIGHT_PX: u32 = 520;
/// Height of the plotting area inside a plot (less title and x axis), px, about.
const PLOT_AREA_PX: f64 = 420.0;
/// Height of one legend entry, px, about.
const LEGEND_ENTRY_PX: usize = 18;
/// The legend's margins and padding, px, about.
const LEGEND_PAD_PX: usize = 20;
/// Most points drawn of one curve (a longer series is thinned to every k-th sample).
pub const MAX_POINTS: usize = 2000;

/// The curves' colours, in order: blue, red, black (the mean or total comes last), green, purple.
const COLOURS: [RGBColor; 5] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(0, 0, 0),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

/// The fill of the shaded window.
const WINDOW_FILL: RGBColor = RGBColor(255, 200, 60);

/// One curve of a plot: its legend label and its points (x, y) in the plot's units. Points with
/// a non-finite coordinate are left out and break the line there.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    /// The legend's label.
    pub label: String,
    /// The points, in the axes' units.
    pub points: Vec<(f64, f64)>,
    /// Its colour: an index into the palette (blue, red, black, green, purple).
    pub colour: usize,
}

/// A line plot: title, axis labels (with units), curves and an optional shaded band of x.
#[derive(Debug, Clone, PartialEq)]
pub struct LinePlot {
    /// The title above the plot.
    pub title: String,
    /// The x axis' label, with its unit, e.g. `time (s)`.
    pub x_label: String,
    /// The y axis' label, with its unit, e.g. `gap (mm)`.
    pub y_label: String,
    /// The curves, drawn in order.
    pub curves: Vec<Curve>,
    /// A band of x shaded behind the curves (from, to, legend label), in the x axis' unit.
    pub shade: Option<(f64, f64, String)>,
    /// Whether the y range includes 0 (for quantities such as power or throughput).
    pub y_from_zero: bool,
    /// Whether each point is marked with a dot (for short series such as profiles).
    pub markers: bool,
}

/// Every `k`-th point of `points` (and the last one) with `k` chosen so that at most
/// [`MAX_POINTS`] remain.
pub fn thin<T: Copy>(points: &[T]) -> Vec<T> {
    if points.len() <= MAX_POINTS {
        return points.to_vec();
    }
    let k = points.len().div_ceil(MAX_POINTS - 1);
    let mut out: Vec<T> = points.iter().step_by(k).copied().collect();
    if (points.len() - 1) % k != 0 {
        out.extend(points.last().copied());
    }
    out
}

/// The range `lo..hi` of the finite values of `values`, widened by 5 % on each side; a single
/// value or none gives a range around it (or 0..1).
fn axis_range(values: impl Iterator<Item = f64>, from_zero: bool, pad: bool) -> (f64, f64) {
    let (mut lo, mut hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        return (0.0, 1.0);
    }
    if from_zero {
        lo = lo.min(0.0);
        hi = hi.max(0.0);
    }
    let width = hi - lo;
    let scale = lo.abs().max(hi.abs());
    if !width.is_finite() || width <= 1e-9 * scale {
        // One value (or too close to tell apart): a band around it.
        let half = if scale > 0.0 && scale.is_finite() {
            0.05 * scale
        } else {
            0.5
        };
        let mid = if width.is_finite() {
            0.5 * (lo + hi)
        } else {
            0.0
        };
        return (mid - half, mid + half);
    }
    if pad {
        let margin = 0.05 * width;
        if !(from_zero && lo == 0.0) {
            lo -= margin;
        }
        if !(from_zero && hi == 0.0) {
            hi += margin;
        }
    }
    (lo, hi)
}

/// The runs of consecutive finite points of `points`.
fn finite_runs(points: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
    let mut runs = Vec::new();
    let mut run = Vec::new();
    for &(x, y) in points {
        if x.is_finite() && y.is_finite() {
            run.push((x, y));
        } else if !run.is_empty() {
            runs.push(std::mem::take(&mut run));
        }
    }
    if !run.is_empty() {
        runs.push(run);
    }
    runs
}

/// Draws `plot` as an SVG document; the error is the drawing library's, as text.
pub fn line_plot_svg(plot: &LinePlot) -> Result<String, String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH_PX, HEIGHT_PX)).into_drawing_area();
        draw(&root, plot).map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}

/// Draws `plot` on `root`.
fn draw(
    root: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    plot: &LinePlot,
) -> Result<(), DrawingAreaErrorKind<std::io::Error>> {
    root.fill(&WHITE)?;
    let xs = plot
        .curves
        .iter()
        .flat_map(|c| c.points.iter().map(|p| p.0));
    let (x_lo, x_hi) = axis_range(xs, false, plot.markers);
    let ys = plot
        .curves
        .iter()
        .flat_map(|c| c.points.iter().map(|p| p.1));
    let (y_lo, mut y_hi) = axis_range(ys, plot.y_from_zero, true);
    // Room above the data for the legend (in the upper right corner), so that it hides no curve.
    let entries = plot.curves.len() + usize::from(plot.shade.is_some());
    let legend_px = (LEGEND_ENTRY_PX * entries + LEGEND_PAD_PX) as f64;
    y_hi += (y_hi - y_lo) * legend_px / (PLOT_AREA_PX - legend_px).max(1.0);

    let mut chart = ChartBuilder::on(root)
        .caption(&plot.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(x_lo..x_hi, y_lo..y_hi)?;
    chart
        .configure_mesh()
        .x_desc(&plot.x_label)
        .y_desc(&plot.y_label)
        .axis_desc_style(("sans-serif", 17))
        .label_style(("sans-serif", 14))
        .light_line_style(RGBColor(238, 238, 238))
        .max_light_lines(4)
        .draw()?;

    if let Some((from, to, label)) = &plot.shade {
        if from.is_finite() && to.is_finite() && from < to {
            let (a, b) = (from.max(x_lo), to.min(x_hi));
            if a < b {
                let fill = WINDOW_FILL.mix(0.25).filled();
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(a, y_lo), (b, y_hi)],
                        fill,
                    )))?
                    .label(label.as_str())
                    .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], fill));
            }
        }
    }

    for curve in &plot.curves {
        let colour = COLOURS[curve.colour % COLOURS.len()];
        let style = colour.stroke_width(2);
        let mut runs = finite_runs(&curve.points);
        if runs.is_empty() {
            // An empty series, so that the curve still has its legend entry.
            runs.push(Vec::new());
        }
        // The first run carries the legend entry.
        let mut labelled = false;
        for run in &runs {
            let series = chart.draw_series(LineSeries::new(run.iter().copied(), style))?;
            if !labelled {
                series
                    .label(curve.label.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
                labelled = true;
            }
            if plot.markers {
                chart.draw_series(run.iter().map(|&p| Circle::new(p, 3, colour.filled())))?;
            }
        }
    }

    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font(("sans-serif", 14))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .draw()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thinning_keeps_at_most_max_points_and_the_ends() {
        let short: Vec<usize> = (0..MAX_POINTS).collect();
        assert_eq!(thin(&short), short);
        for n in [MAX_POINTS + 1, 5001, 100_000, 123_457] {
            let long: Vec<usize> = (0..n).collect();
            let thinned = thin(&long);
            assert!(thinned.len() <= MAX_POINTS, "{n}: {}", thinned.len());
            assert!(thinned.len() >= MAX_POINTS / 2, "{n}: {}", thinned.len());
            assert_eq!(thinned[0], 0);
            assert_eq!(*thinned.last().unwrap(), n - 1);
        }
    }

    #[test]
    fn ranges() {
        assert_eq!(axis_range([].into_iter(), false, true), (0.0, 1.0));
        assert_eq!(axis_range([f64::NAN].into_iter(), true, true), (0.0, 1.0));
        let (lo, hi) = axis_range([2.0, 2.0].into_iter(), false, true);
        assert!(lo < 2.0 && hi > 2.0);
        let (lo, hi) = axis_range([0.0].into_iter(), true, true);
        assert!(lo < hi);
        assert_eq!(axis_range([1.0, 3.0].into_iter(), true, true), (0.0, 3.15));
        let (lo, hi) = axis_range([f64::MAX, -f64::MAX].into_iter(), false, true);
        assert!(lo.is_finite() && hi.is_finite() && lo < hi);
    }

    #[test]
    fn odd_values_draw() {
        let plot = LinePlot {
            title: "odd".into(),
            x_label: "x (m)".into(),
            y_label: "y (m)".into(),
            curves: vec![
                Curve {
                    label: "gaps".into(),
                    points: vec![(0.0, 1.0), (1.0, f64::NAN), (2.0, 3.0), (3.0, 4.0)],
                    colour: 0,
                },
                Curve {
                    label: "empty".into(),
                    points: vec![],
                    colour: 7,
                },
            ],
            shade: Some((5.0, 1.0, "backwards".into())),
            y_from_zero: true,
            markers: true,
        };
        let svg = line_plot_svg(&plot).unwrap();
        assert!(svg.contains("gaps") && svg.contains("empty") && svg.contains("x (m)"));
        assert!(!svg.contains("backwards"));
    }
}
