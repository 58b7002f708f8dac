//! `hpgr compare --plot DIR`: each failing field drawn with its reference and band (SVG), one
//! file per field, with the plots of `hpgr report`.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use super::tolerance::{Band, Mode};
use super::{block_means, block_ns, Column, Comparison, FieldReport, RegressionError, Window};
use crate::record::ScalarSeries;
use crate::report::plot::{line_plot_svg, thin, Curve, LinePlot};

/// The curves' colours in the palette of [`LinePlot`]: the run blue, the band red, the
/// reference black.
const RUN_COLOUR: usize = 0;
const BAND_COLOUR: usize = 1;
const REFERENCE_COLOUR: usize = 2;

/// Writes the plot of every failing field of `comparison` into `dir` (created if needed),
/// named from its topic and field ([`file_name`]); returns the files written.
pub fn write_plots(dir: &Path, comparison: &Comparison) -> Result<Vec<PathBuf>, RegressionError> {
    let error = |path: &Path, reason: String| RegressionError::Plot {
        path: path.to_path_buf(),
        reason,
    };
    std::fs::create_dir_all(dir).map_err(|e| error(dir, e.to_string()))?;
    let mut names = BTreeSet::new();
    let mut written = Vec::new();
    for channel in &comparison.report.channels {
        let series = [
            &comparison.run_channels[&channel.topic],
            &comparison.reference_channels[&channel.topic],
        ];
        for field in channel.fields.iter().filter(|f| !f.passed) {
            let plot = field_plot(&channel.topic, field, series, comparison.report.window);
            let path = dir.join(file_name(&channel.topic, &field.field, &mut names));
            let svg = line_plot_svg(&plot).map_err(|e| error(&path, e))?;
            std::fs::write(&path, svg).map_err(|e| error(&path, e.to_string()))?;
            written.push(path);
        }
    }
    Ok(written)
}

/// A file name for field `field` of channel `topic`, `TOPIC.FIELD.svg` with every character
/// other than a letter, a digit, `-` and `_` made `_` (`/mbd/outputs`, `gap_ds_m` →
/// `mbd_outputs.gap_ds_m.svg`), and `-2`, `-3`… added when `taken` already has it.
fn file_name(topic: &str, field: &str, taken: &mut BTreeSet<String>) -> String {
    let safe = |s: &str| -> String {
        s.chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                    c
                } else {
                    '_'
                }
            })
            .collect()
    };
    let stem = format!("{}.{}", safe(topic.trim_start_matches('/')), safe(field));
    let mut name = format!("{stem}.svg");
    let mut k = 2;
    while !taken.insert(name.clone()) {
        name = format!("{stem}-{k}.svg");
        k += 1;
    }
    name
}

/// The points (time in s, value) of a column, or of its block means (at the blocks' middles).
fn points(column: &Column, mode: Mode, window: Window) -> Vec<(f64, f64)> {
    match mode {
        Mode::Pointwise => column.values().map(|(t, v)| (t as f64 * 1e-9, v)).collect(),
        Mode::BlockMean { block_s } => {
            let length_ns = block_ns(block_s);
            block_means(column, window.from_ns, length_ns)
                .into_iter()
                .map(|(k, v)| {
                    let start_ns = window.from_ns + k * length_ns;
                    ((start_ns as f64 + 0.5 * length_ns as f64) * 1e-9, v)
                })
                .collect()
        }
    }
}

/// The band's edges around the reference's points.
fn band_edges(reference: &[(f64, f64)], band: Band) -> [Vec<(f64, f64)>; 2] {
    let edge = |sign: f64| {
        reference
            .iter()
            .map(|&(t, r)| (t, r + sign * band.allowed(r)))
            .collect()
    };
    [edge(-1.0), edge(1.0)]
}

/// The plot of `field` of channel `topic` (`[run, reference]` its series) over `window`.
fn field_plot(
    topic: &str,
    field: &FieldReport,
    [run, reference]: [&ScalarSeries; 2],
    window: Window,
) -> LinePlot {
    let index = |series: &ScalarSeries| {
        let index = series.field_names.iter().position(|f| *f == field.field);
        index.expect("a field both have")
    };
    let run_points = points(&Column::new(run, index(run), window), field.mode, window);
    let reference_column = Column::new(reference, index(reference), window);
    let reference_points = points(&reference_column, field.mode, window);
    let [low, high] = band_edges(&reference_points, field.band);
    let curve = |label: &str, points: &[(f64, f64)], colour| Curve {
        label: label.into(),
        points: thin(points),
        colour,
    };
    let how = match field.mode {
        Mode::Pointwise => String::new(),
        Mode::BlockMean { block_s } => format!(" ({block_s} s block means)"),
    };
    LinePlot {
        title: format!("{topic}.{}: run against reference{how}", field.field),
        x_label: "time (s)".into(),
        y_label: format!("{} (its units)", field.field),
        curves: vec![
            curve("band low", &low, BAND_COLOUR),
            curve("band high", &high, BAND_COLOUR),
            curve("reference", &reference_points, REFERENCE_COLOUR),
            curve("run", &run_points, RUN_COLOUR),
        ],
        shade: None,
        y_from_zero: false,
        markers: matches!(field.mode, Mode::BlockMean { .. }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn file_names_are_safe_and_distinct() {
        let mut taken = BTreeSet::new();
        assert_eq!(
            file_name("/mbd/outputs", "gap_ds_m", &mut taken),
            "mbd_outputs.gap_ds_m.svg"
        );
        assert_eq!(
            file_name("/mbd_outputs", "gap_ds_m", &mut taken),
            "mbd_outputs.gap_ds_m-2.svg"
        );
        assert_eq!(file_name("/../a b", "x/y", &mut taken), "___a_b.x_y.svg");
    }
}
