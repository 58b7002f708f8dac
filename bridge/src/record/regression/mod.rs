//! `hpgr compare RUN.mcap REFERENCE.mcap`: regression of a run against a recorded reference.
//!
//! Every scalar channel and field the two recordings share is compared over a time window, each
//! field within its band ([`tolerance`]; exact, bit for bit, where no rule names it):
//!
//! - **pointwise**, value by value. The two channels must have the same message times in the
//!   window; where they differ, the channel's pointwise fields are refused (they fail, saying
//!   where the times part). Values are not interpolated: the runs compared here step on the same
//!   coupling times unless something changed, and a change of the times is a finding, not
//!   something to smooth over; block means compare runs whose times differ.
//! - **by block means**, for channels driven by the DEM, which is chaotic: the mean of each field
//!   over blocks of `block_s` seconds from the window's start (the messages of each recording
//!   whose time falls in the block) against the reference's block mean and its band. A block
//!   with messages in one recording only fails.
//!
//! Channels and fields that only one recording has are listed as not comparable; they fail the
//! comparison only when asked ([`CompareRequest::require_all`]).

mod plots;
mod text;
pub mod tolerance;

use std::collections::BTreeMap;
use std::ops::Range;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::{read_scalar_channels, RecordError, ScalarSeries};
pub use plots::write_plots;
use tolerance::{Band, Mode, ToleranceError, Tolerances};

/// A recording's scalar channels by topic, as [`read_scalar_channels`] reads them.
pub type Channels = BTreeMap<String, ScalarSeries>;

/// The time window compared, ns of simulated time (both ends included).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    /// Its start, ns; block means count their blocks from here.
    pub from_ns: u64,
    /// Its end, ns (`u64::MAX`: the end of the recordings).
    pub to_ns: u64,
}

impl Window {
    /// The whole of both recordings.
    pub const ALL: Window = Window {
        from_ns: 0,
        to_ns: u64::MAX,
    };

    /// The window from `from_s` (default 0) to `to_s` (default: the end), s; the error says
    /// which bound is wrong.
    pub fn from_seconds(from_s: Option<f64>, to_s: Option<f64>) -> Result<Window, String> {
        let to_ns = |flag: &str, s: f64| {
            if s.is_finite() && s >= 0.0 {
                Ok((s * 1e9).round() as u64)
            } else {
                Err(format!("{flag} must be a time ≥ 0 in seconds, got {s}"))
            }
        };
        let window = Window {
            from_ns: from_s.map_or(Ok(0), |s| to_ns("--from-s", s))?,
            to_ns: to_s.map_or(Ok(u64::MAX), |s| to_ns("--to-s", s))?,
        };
        if window.from_ns > window.to_ns {
            return Err(format!(
                "--from-s {} is after --to-s {}",
                from_s.unwrap_or(0.0),
                to_s.unwrap_or(0.0)
            ));
        }
        Ok(window)
    }

    /// The messages of a channel with times `times_ns` (in time order) inside the window.
    fn range(&self, times_ns: &[u64]) -> Range<usize> {
        times_ns.partition_point(|&t| t < self.from_ns)
            ..times_ns.partition_point(|&t| t <= self.to_ns)
    }
}

/// One field's values in the window: its message times and rows, and its column in the rows.
#[derive(Debug, Clone, Copy)]
struct Column<'a> {
    /// The message times, ns.
    times_ns: &'a [u64],
    /// The rows of those messages.
    rows: &'a [Vec<f64>],
    /// The field's index in each row.
    index: usize,
}

impl<'a> Column<'a> {
    /// Field `index` of `series` in `window`.
    fn new(series: &'a ScalarSeries, index: usize, window: Window) -> Self {
        let range = window.range(&series.times_ns);
        Column {
            times_ns: &series.times_ns[range.clone()],
            rows: &series.rows[range],
            index,
        }
    }

    /// (time in ns, value) of each message.
    fn values(&self) -> impl Iterator<Item = (u64, f64)> + 'a {
        let index = self.index;
        self.times_ns
            .iter()
            .zip(self.rows)
            .map(move |(&t, row)| (t, row[index]))
    }
}

/// The mean of a column over each block of `block_ns` from `origin_ns`: block number → mean.
fn block_means(column: &Column, origin_ns: u64, block_ns: u64) -> BTreeMap<u64, f64> {
    let mut sums: BTreeMap<u64, (f64, usize)> = BTreeMap::new();
    for (t, v) in column.values() {
        let sum = sums.entry((t - origin_ns) / block_ns).or_default();
        *sum = (sum.0 + v, sum.1 + 1);
    }
    sums.into_iter()
        .map(|(k, (sum, n))| (k, sum / n as f64))
        .collect()
}

/// The length of blocks of `block_s` seconds, ns (at least 1).
fn block_ns(block_s: f64) -> u64 {
    ((block_s * 1e9).round() as u64).max(1)
}

/// One value (or block mean) compared.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Point {
    /// Its message time, or its block's start, ns.
    pub time_ns: u64,
    /// The same, s.
    pub time_s: f64,
    /// The reference's value, in the field's units (NaN, `null` in JSON: a block without
    /// reference messages).
    pub reference: f64,
    /// The run's value, in the field's units (NaN: a block without run messages).
    pub run: f64,
    /// run − reference, in the field's units.
    pub difference: f64,
    /// The largest |run − reference| its band allows, in the field's units.
    pub allowed: f64,
    /// |run − reference| over `allowed` (≤ 1 in band; infinite, `null` in JSON, out of an exact
    /// band or for a NaN).
    pub ratio: f64,
    /// Whether it is in its band.
    pub in_band: bool,
}

impl Point {
    /// `run` against `reference` at `time_ns` in `band`.
    fn new(time_ns: u64, reference: f64, run: f64, band: Band) -> Point {
        Point {
            time_ns,
            time_s: time_ns as f64 / 1e9,
            reference,
            run,
            difference: run - reference,
            allowed: band.allowed(reference),
            ratio: band.ratio(reference, run),
            in_band: band.passes(reference, run),
        }
    }

    /// A block that has messages in one recording only (the other's value is `None`).
    fn unmatched(time_ns: u64, reference: Option<f64>, run: Option<f64>, band: Band) -> Point {
        let reference = reference.unwrap_or(f64::NAN);
        Point {
            in_band: false,
            ratio: f64::INFINITY,
            ..Point::new(time_ns, reference, run.unwrap_or(f64::NAN), band)
        }
    }

    /// Whether it is further out than `other`: a larger ratio, or as large (out of an exact
    /// band, infinite) and a larger relative difference |run − reference| / |reference|, which
    /// compares fields of different units (a NaN the largest).
    fn is_worse_than(&self, other: &Point) -> bool {
        let relative = |p: &Point| {
            let r = (p.difference / p.reference).abs();
            if p.difference == 0.0 {
                0.0
            } else if r.is_nan() {
                f64::INFINITY
            } else {
                r
            }
        };
        self.ratio > other.ratio || (self.ratio == other.ratio && relative(self) > relative(other))
    }
}

/// The points of one field, as they are compared in time order.
#[derive(Debug, Default)]
struct Tally {
    compared: usize,
    out_of_band: usize,
    worst: Option<Point>,
    first_out_of_band: Option<Point>,
}

impl Tally {
    /// Counts `point`.
    fn add(&mut self, point: Point) {
        self.compared += 1;
        if !point.in_band {
            self.out_of_band += 1;
            self.first_out_of_band.get_or_insert(point);
        }
        if self.worst.is_none_or(|w| point.is_worse_than(&w)) {
            self.worst = Some(point);
        }
    }
}

/// One field compared.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FieldReport {
    /// The field's name.
    pub field: String,
    /// Its band.
    pub band: Band,
    /// How it was compared.
    #[serde(flatten)]
    pub mode: Mode,
    /// Values (pointwise) or blocks (block means) compared.
    pub compared: usize,
    /// Of those, out of band.
    pub out_of_band: usize,
    /// The value (or block) with the largest ratio to its band.
    pub worst: Option<Point>,
    /// The first value (or block) out of band.
    pub first_out_of_band: Option<Point>,
    /// Why it was not compared (pointwise on message times that differ); it fails.
    pub refused: Option<String>,
    /// Whether it passes: compared, and every value (or block) in band.
    pub passed: bool,
}

impl FieldReport {
    /// Field `field` compared in `mode` within `band` as `tally` counted.
    fn new(field: &str, band: Band, mode: Mode, tally: Tally) -> Self {
        FieldReport {
            field: field.to_string(),
            band,
            mode,
            compared: tally.compared,
            out_of_band: tally.out_of_band,
            worst: tally.worst,
            first_out_of_band: tally.first_out_of_band,
            refused: None,
            passed: tally.out_of_band == 0,
        }
    }

    /// Field `field`, not compared because of `why`.
    fn refused(field: &str, band: Band, mode: Mode, why: &str) -> Self {
        FieldReport {
            refused: Some(why.to_string()),
            passed: false,
            ..FieldReport::new(field, band, mode, Tally::default())
        }
    }
}

/// One channel compared.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ChannelReport {
    /// Its topic.
    pub topic: String,
    /// Where its message times in the window differ between the recordings, if they do.
    pub time_mismatch: Option<String>,
    /// The fields both recordings have, in the reference's order.
    pub fields: Vec<FieldReport>,
}

impl ChannelReport {
    /// Whether every field passes.
    pub fn passed(&self) -> bool {
        self.fields.iter().all(|f| f.passed)
    }
}

/// The recording that has a channel or field the other lacks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    /// Only the run has it.
    Run,
    /// Only the reference has it.
    Reference,
}

/// A channel (`field` is `None`) or a field only one recording has.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct NotComparable {
    /// The channel's topic.
    pub topic: String,
    /// The field, or `None` for the whole channel.
    pub field: Option<String>,
    /// Which recording has it.
    pub only_in: Side,
}

/// The counts of a comparison.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Summary {
    /// Channels both recordings have.
    pub channels_compared: usize,
    /// Fields of those both have.
    pub fields_compared: usize,
    /// Of those, the fields that failed.
    pub fields_failed: usize,
    /// Channels and fields only one recording has.
    pub not_comparable: usize,
}

/// The comparison of a run's channels with a reference's.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// Whether the run passes: no field failed (and, with `require_all`, nothing was not
    /// comparable).
    pub passed: bool,
    /// Whether channels and fields that only one recording has fail the comparison.
    pub require_all: bool,
    /// The window compared.
    #[serde(skip)]
    pub window: Window,
    /// The window's start, s.
    pub from_s: f64,
    /// The window's end, s (`None`, `null` in JSON: the end of the recordings).
    pub to_s: Option<f64>,
    /// The counts.
    pub summary: Summary,
    /// The channels both have, by topic.
    pub channels: Vec<ChannelReport>,
    /// The channels and fields only one has.
    pub not_comparable: Vec<NotComparable>,
}

/// Compares the `run`'s channels with the `reference`'s over `window`, each field within its
/// band from `tolerances`; with `require_all`, a channel or field only one has fails.
pub fn compare_channels(
    run: &Channels,
    reference: &Channels,
    tolerances: &Tolerances,
    window: Window,
    require_all: bool,
) -> Report {
    let mut channels = Vec::new();
    let mut not_comparable = Vec::new();
    for (topic, reference_series) in reference {
        let Some(run_series) = run.get(topic) else {
            not_comparable.push(NotComparable {
                topic: topic.clone(),
                field: None,
                only_in: Side::Reference,
            });
            continue;
        };
        let pair = [run_series, reference_series];
        channels.push(compare_channel(
            topic,
            pair,
            tolerances,
            window,
            &mut not_comparable,
        ));
    }
    for topic in run.keys().filter(|t| !reference.contains_key(*t)) {
        not_comparable.push(NotComparable {
            topic: topic.clone(),
            field: None,
            only_in: Side::Run,
        });
    }
    let summary = Summary {
        channels_compared: channels.len(),
        fields_compared: channels.iter().map(|c| c.fields.len()).sum(),
        fields_failed: channels
            .iter()
            .map(|c| c.fields.iter().filter(|f| !f.passed).count())
            .sum(),
        not_comparable: not_comparable.len(),
    };
    Report {
        passed: summary.fields_failed == 0 && !(require_all && summary.not_comparable > 0),
        require_all,
        window,
        from_s: window.from_ns as f64 / 1e9,
        to_s: (window.to_ns != u64::MAX).then_some(window.to_ns as f64 / 1e9),
        summary,
        channels,
        not_comparable,
    }
}

/// Channel `topic` of the run and of the reference (`[run, reference]`): its shared fields
/// compared, those only one has added to `not_comparable`.
fn compare_channel(
    topic: &str,
    [run, reference]: [&ScalarSeries; 2],
    tolerances: &Tolerances,
    window: Window,
    not_comparable: &mut Vec<NotComparable>,
) -> ChannelReport {
    let time_mismatch = time_mismatch(
        &reference.times_ns[window.range(&reference.times_ns)],
        &run.times_ns[window.range(&run.times_ns)],
    );
    let mut fields = Vec::new();
    for (j, field) in reference.field_names.iter().enumerate() {
        let Some(k) = run.field_names.iter().position(|f| f == field) else {
            not_comparable.push(NotComparable {
                topic: topic.to_string(),
                field: Some(field.clone()),
                only_in: Side::Reference,
            });
            continue;
        };
        let (band, mode) = tolerances.for_field(topic, field);
        let columns = [
            Column::new(run, k, window),
            Column::new(reference, j, window),
        ];
        fields.push(match (mode, &time_mismatch) {
            (Mode::Pointwise, Some(why)) => FieldReport::refused(field, band, mode, why),
            (Mode::Pointwise, None) => compare_pointwise(field, band, columns),
            (Mode::BlockMean { block_s }, _) => {
                compare_blocks(field, band, block_s, window.from_ns, columns)
            }
        });
    }
    for field in run.field_names.iter() {
        if !reference.field_names.contains(field) {
            not_comparable.push(NotComparable {
                topic: topic.to_string(),
                field: Some(field.clone()),
                only_in: Side::Run,
            });
        }
    }
    ChannelReport {
        topic: topic.to_string(),
        time_mismatch,
        fields,
    }
}

/// Where the message times `reference_ns` and `run_ns` (of one channel in the window) part, or
/// `None` if they are the same.
fn time_mismatch(reference_ns: &[u64], run_ns: &[u64]) -> Option<String> {
    let seconds = |ns: u64| format!("{} s", super::info::seconds(ns));
    if let Some(i) =
        (0..reference_ns.len().min(run_ns.len())).find(|&i| reference_ns[i] != run_ns[i])
    {
        return Some(format!(
            "message times differ: message {i} of the window is at {} in the reference, at {} \
             in the run",
            seconds(reference_ns[i]),
            seconds(run_ns[i])
        ));
    }
    (reference_ns.len() != run_ns.len()).then(|| {
        format!(
            "message times differ: the reference has {} messages in the window, the run {}",
            reference_ns.len(),
            run_ns.len()
        )
    })
}

/// A field value by value (`[run, reference]` have the same message times).
fn compare_pointwise(field: &str, band: Band, [run, reference]: [Column; 2]) -> FieldReport {
    let mut tally = Tally::default();
    for ((t, r), (_, n)) in reference.values().zip(run.values()) {
        tally.add(Point::new(t, r, n, band));
    }
    FieldReport::new(field, band, Mode::Pointwise, tally)
}

/// A field's means over blocks of `block_s` seconds from `origin_ns`, of `[run, reference]`.
fn compare_blocks(
    field: &str,
    band: Band,
    block_s: f64,
    origin_ns: u64,
    [run, reference]: [Column; 2],
) -> FieldReport {
    let length_ns = block_ns(block_s);
    let (run_means, reference_means) = (
        block_means(&run, origin_ns, length_ns),
        block_means(&reference, origin_ns, length_ns),
    );
    let mut blocks: Vec<u64> = run_means
        .keys()
        .chain(reference_means.keys())
        .copied()
        .collect();
    blocks.sort_unstable();
    blocks.dedup();
    let mut tally = Tally::default();
    for k in blocks {
        let t = origin_ns + k * length_ns;
        tally.add(match (reference_means.get(&k), run_means.get(&k)) {
            (Some(&r), Some(&n)) => Point::new(t, r, n, band),
            (r, n) => Point::unmatched(t, r.copied(), n.copied(), band),
        });
    }
    FieldReport::new(field, band, Mode::BlockMean { block_s }, tally)
}

/// What `hpgr compare` is asked besides its two recordings.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CompareRequest {
    /// `--tolerances FILE.toml` (default: `REFERENCE.tolerances.toml` beside the reference, if
    /// it is there; else every field exact).
    pub tolerance_file: Option<PathBuf>,
    /// The `--tol PATTERN=KEY:VALUE,…` arguments, in order.
    pub tol: Vec<String>,
    /// `--blocks`: compare the fields whose rule sets no mode by block means of this length, s.
    pub blocks_s: Option<f64>,
    /// `--from-s`: the window's start, s (default 0).
    pub from_s: Option<f64>,
    /// `--to-s`: the window's end, s (default: the end of the recordings).
    pub to_s: Option<f64>,
    /// `--require-all`: a channel or field that only one recording has fails.
    pub require_all: bool,
}

/// A comparison of two recordings: what was compared, with what, and the [`Report`] (the JSON
/// of `hpgr compare --json`).
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// The run's recording, as given.
    pub run: String,
    /// The reference recording, as given.
    pub reference: String,
    /// The tolerance file used, if one was.
    pub tolerance_file: Option<String>,
    /// Whether that file was found beside the reference (not named by `--tolerances`).
    pub tolerance_file_beside_reference: bool,
    /// The `--tol` arguments.
    pub tol: Vec<String>,
    /// `--blocks`, s.
    pub blocks_s: Option<f64>,
    /// The comparison.
    #[serde(flatten)]
    pub report: Report,
    /// The run's channels, for the plots.
    #[serde(skip)]
    run_channels: Channels,
    /// The reference's channels, for the plots.
    #[serde(skip)]
    reference_channels: Channels,
}

/// What went wrong in `hpgr compare` (not a difference: an error). Each names the file.
#[derive(Debug, thiserror::Error)]
pub enum RegressionError {
    /// A recording cannot be read.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// A tolerance is bad, or its file cannot be read.
    #[error(transparent)]
    Tolerance(#[from] ToleranceError),
    /// The window is not one.
    #[error("{0}")]
    Window(String),
    /// A plot cannot be drawn or written.
    #[error("--plot `{}`: {reason}", path.display())]
    Plot {
        /// The file or folder.
        path: PathBuf,
        /// Why.
        reason: String,
    },
}

/// The tolerances `request` asks for with the `reference` recording, and the file they came
/// from (and whether it was found beside the reference).
fn tolerances_of(
    request: &CompareRequest,
    reference: &Path,
) -> Result<(Tolerances, Option<(PathBuf, bool)>), RegressionError> {
    let beside = tolerance::tolerance_file_beside(reference);
    let file = match &request.tolerance_file {
        Some(path) => Some((path.clone(), false)),
        None => beside.is_file().then_some((beside, true)),
    };
    let file_rules = match &file {
        Some((path, _)) => tolerance::read_tolerance_file(path)?,
        None => Vec::new(),
    };
    let cli_rules = request
        .tol
        .iter()
        .map(|t| tolerance::parse_tol(t))
        .collect::<Result<Vec<_>, _>>()?;
    let tolerances = Tolerances::new(file_rules, cli_rules, request.blocks_s)?;
    Ok((tolerances, file))
}

/// Compares the recording `run` with the recording `reference` as `request` asks.
pub fn compare_files(
    run: &Path,
    reference: &Path,
    request: &CompareRequest,
) -> Result<Comparison, RegressionError> {
    let (tolerances, file) = tolerances_of(request, reference)?;
    let window =
        Window::from_seconds(request.from_s, request.to_s).map_err(RegressionError::Window)?;
    let run_channels = read_scalar_channels(run)?;
    let reference_channels = read_scalar_channels(reference)?;
    let report = compare_channels(
        &run_channels,
        &reference_channels,
        &tolerances,
        window,
        request.require_all,
    );
    Ok(Comparison {
        run: run.display().to_string(),
        reference: reference.display().to_string(),
        tolerance_file: file.as_ref().map(|(p, _)| p.display().to_string()),
        tolerance_file_beside_reference: file.is_some_and(|(_, beside)| beside),
        tol: request.tol.clone(),
        blocks_s: request.blocks_s,
        report,
        run_channels,
        reference_channels,
    })
}

#[cfg(test)]
mod tests;
