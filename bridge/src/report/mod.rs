//! `hpgr report F.mcap --out DIR`: the plots and the summary of a machine run, read back from
//! its recording.
//!
//! The recording must hold the machine's sensors on [`SENSORS_TOPIC`] (one `double` field per
//! value, SI units); the summary over the steady window comes from the [`MACHINE_METADATA_NAME`]
//! metadata record (key [`SUMMARY_JSON_KEY`], the JSON of [`MachineSummary`]), which a run that
//! failed may lack. [`write_report`] writes [`REPORT_FILES`] into the output folder. The bed's
//! solid fraction in the nip ([`nip`]) comes from the particle snapshots of the steady window,
//! with the rolls of the scene recorded with the run. [`summary_over_window`] (`hpgr summary`)
//! makes the summary over a window the user chooses.

mod nip;
pub(crate) mod plot;
mod window;

use std::path::{Path, PathBuf};

use crate::machine::MachineSummary;
use crate::record::{
    self, RecordError, RecordingInfo, RunParts, ScalarSeries, RUN_METADATA_NAME, SCENE_KEY,
};
use nip::NipProfile;
use plot::{Curve, LinePlot};
pub use window::summary_over_window;

/// The scalar channel of the machine's sensors (SI units).
pub const SENSORS_TOPIC: &str = "/machine/sensors";
/// The channel of the compressive-force profile from the gap to 100 mm above it (N per bin).
pub const FORCE_PROFILE_TOPIC: &str = "/machine/force_profile";
/// The channel of the compressive-force profile 100–200 mm above the gap (N per bin).
pub const FORCE_PROFILE_UPPER_TOPIC: &str = "/machine/force_profile_upper";
/// The channel of the mass-flow profile just below the gap (kg/s per bin).
pub const FLOW_PROFILE_TOPIC: &str = "/machine/flow_profile";
/// The channel of the product's mass rate per bin and size class (kg/s), with breakage only.
pub const PRODUCT_TOPIC: &str = "/machine/product";

/// The field of [`PRODUCT_TOPIC`] for profile bin `bin` and size class `class` (class 0 below
/// the first of [`crate::machine::sensors::PRODUCT_SIEVES_M`], class k between sieves k − 1
/// and k, the last above the last sieve).
pub fn product_field(bin: usize, class: usize) -> String {
    format!("bin_{bin:03}_class_{class:02}_kg_per_s")
}
/// The name of the metadata record with the machine's summary, written just before the
/// recording is finished.
pub const MACHINE_METADATA_NAME: &str = "machine";
/// The key of that record holding the [`MachineSummary`] as JSON (SI units).
pub const SUMMARY_JSON_KEY: &str = "summary_json";
/// The key, in the run's metadata record ([`RUN_METADATA_NAME`], written when the run starts),
/// of the machine's geometry as JSON (a [`MachineSummary`] without figures), so that the
/// recording of a run that did not finish can still be summarised (`hpgr summary`).
pub const MACHINE_LAYOUT_JSON_KEY: &str = "machine_layout_json";

/// The files [`write_report`] writes, in this order: the gap (mm), the power (kW) and the
/// throughput (t/h) against time (s), the force (kN) and the mass flow (t/h) per bin against the
/// axial position (mm), the bed's solid fraction against the height above the gap (mm), and the
/// Markdown summary.
pub const REPORT_FILES: [&str; 7] = [
    "gap.svg",
    "power.svg",
    "throughput.svg",
    "force_profile.svg",
    "flow_profile.svg",
    "nip_solid_fraction.svg",
    "summary.md",
];

/// Seconds per hour.
const S_PER_H: f64 = 3600.0;
/// kg/s to t/h.
const T_PER_H: f64 = S_PER_H / 1000.0;

/// What went wrong while writing a report. Every variant names the file concerned.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The recording cannot be read (the error names it and what was being read).
    #[error(transparent)]
    Record(#[from] RecordError),
    /// The recording has no machine sensors: it is not the recording of a machine run.
    #[error("{path}: not a machine run (the recording has no scalar channel {SENSORS_TOPIC})")]
    NotAMachineRun {
        /// The recording.
        path: PathBuf,
    },
    /// The machine summary in the recording's metadata is there but cannot be read.
    #[error(
        "{path}: the {MACHINE_METADATA_NAME:?} metadata's {SUMMARY_JSON_KEY} is not a machine \
         summary: {reason}"
    )]
    BadSummary {
        /// The recording.
        path: PathBuf,
        /// Why it cannot be read.
        reason: String,
    },
    /// The summary over a chosen window cannot be made (no machine summary, no sensor blocks in
    /// the window, a channel missing).
    #[error("{path}: no summary over the window: {reason}")]
    Window {
        /// The recording.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// A plot cannot be drawn.
    #[error("{path}: drawing the plot failed: {reason}")]
    Plot {
        /// The plot's file.
        path: PathBuf,
        /// The drawing library's error.
        reason: String,
    },
    /// An I/O error on the output folder or one of its files.
    #[error("{path}: {action}: {source}")]
    Io {
        /// The folder or file.
        path: PathBuf,
        /// What was being done, e.g. "creating the output folder".
        action: &'static str,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
}

/// Reads the machine run recorded in `recordings` and writes its report into `out_dir` (created
/// if needed, files of an earlier report replaced): the plots and `summary.md` of
/// [`REPORT_FILES`]. Returns the paths written, in that order.
///
/// `recordings` is the run's recording or, for a run resumed from checkpoints, its parts' in the
/// order they ran ([`RunParts`]): the time series and snapshots are the whole run's, the summary
/// the last part's (a resumed run's summary is the whole run's).
///
/// With `window_s = Some((from_s, to_s))` the summary, the profiles and the bed in the nip are
/// over that window of simulated time instead of the steady window (to the end of the
/// recording when `to_s` is `None`), s, as `hpgr summary` gives it ([`summary_over_window`]):
/// so a run still going, or killed, gets a whole report.
///
/// A recording without the machine summary (a run that failed) and no window chosen still gets
/// its time series plotted, unshaded, empty profile plots, and a `summary.md` saying that the
/// summary is missing. Sensor fields that are missing are left out of the plots.
pub fn write_report(
    recordings: &[impl AsRef<Path>],
    out_dir: &Path,
    window_s: Option<(f64, Option<f64>)>,
) -> Result<Vec<PathBuf>, ReportError> {
    let run = RunParts::open(recordings)?;
    let info = run.last();
    let recording = info.path.as_path();
    let not_a_machine_run = || ReportError::NotAMachineRun {
        path: recording.to_path_buf(),
    };
    if info.channel(SENSORS_TOPIC).is_none() {
        return Err(not_a_machine_run());
    }
    let channels = run.scalar_channels()?;
    let sensors = channels.get(SENSORS_TOPIC).ok_or_else(not_a_machine_run)?;
    let (summary, window_name) = match window_s {
        Some((from_s, to_s)) => (
            Ok(window::window_summary(&run, &channels, from_s, to_s)?),
            "chosen window",
        ),
        None => (machine_summary(recording, info)?, "steady window"),
    };

    std::fs::create_dir_all(out_dir).map_err(|source| ReportError::Io {
        path: out_dir.to_path_buf(),
        action: "creating the output folder",
        source,
    })?;
    let nip = nip_measurement(&run, sensors, summary.as_ref().ok(), window_name)?;
    let plots = plots(
        sensors,
        summary.as_ref().ok(),
        nip.as_ref().ok(),
        window_name,
    );
    let mut written = Vec::with_capacity(REPORT_FILES.len());
    for (name, plot) in REPORT_FILES.iter().zip(&plots) {
        let path = out_dir.join(name);
        let svg = plot::line_plot_svg(plot).map_err(|reason| ReportError::Plot {
            path: path.clone(),
            reason,
        })?;
        write(&path, &svg)?;
        written.push(path);
    }
    let path = out_dir.join(REPORT_FILES[6]);
    write(&path, &summary_markdown(&run, &summary, &nip, window_name))?;
    written.push(path);
    Ok(written)
}

/// Writes `text` to `path`.
fn write(path: &Path, text: &str) -> Result<(), ReportError> {
    std::fs::write(path, text).map_err(|source| ReportError::Io {
        path: path.to_path_buf(),
        action: "writing the report file",
        source,
    })
}

/// The machine summary from the recording's metadata; `Err` with the reason it is missing.
fn machine_summary(
    recording: &Path,
    info: &RecordingInfo,
) -> Result<Result<MachineSummary, String>, ReportError> {
    let Some(record) = info.metadata_record(MACHINE_METADATA_NAME) else {
        return Ok(Err(format!(
            "the recording has no {MACHINE_METADATA_NAME:?} metadata record (a run that failed \
             or was stopped before its end does not write it)"
        )));
    };
    let Some(json) = record.entries.get(SUMMARY_JSON_KEY) else {
        return Ok(Err(format!(
            "the recording's {MACHINE_METADATA_NAME:?} metadata record has no {SUMMARY_JSON_KEY}"
        )));
    };
    parse_summary(recording, json).map(Ok)
}

/// The [`MachineSummary`] in `json`, read from `recording`'s metadata.
fn parse_summary(recording: &Path, json: &str) -> Result<MachineSummary, ReportError> {
    serde_json::from_str(json).map_err(|e| ReportError::BadSummary {
        path: recording.to_path_buf(),
        reason: e.to_string(),
    })
}

/// The bed in the nip over the steady window (or the window chosen).
struct NipMeasurement {
    /// The solid fraction per band from the particle snapshots.
    profile: NipProfile,
    /// The solid fraction that the throughput between the rolls implies at the gap.
    implied_gap_fill: f64,
}

/// The bed in the nip, from the particle snapshots of the summary's window (`window_name`:
/// the steady window or the one chosen) and the rolls of the
/// recorded scene; `Err` with the reason it cannot be measured.
fn nip_measurement(
    parts: &RunParts,
    sensors: &ScalarSeries,
    summary: Option<&MachineSummary>,
    window_name: &str,
) -> Result<Result<NipMeasurement, String>, ReportError> {
    let Some(summary) = summary else {
        return Ok(Err(
            "there is no machine summary, so no steady window".into()
        ));
    };
    let run = parts.last().metadata_record(RUN_METADATA_NAME);
    let Some(scene_text) = run.and_then(|r| r.entries.get(SCENE_KEY)) else {
        return Ok(Err(format!(
            "the recording's {RUN_METADATA_NAME:?} metadata has no scene"
        )));
    };
    let scene_name = run
        .and_then(|r| r.entries.get("scene_file"))
        .map_or("the recorded scene", String::as_str);
    let (geometry, density) =
        match nip::geometry_from_scene(scene_text, scene_name, summary.roll_length_m) {
            Ok(g) => g,
            Err(reason) => return Ok(Err(reason)),
        };
    let Some(gaps_m) = sensors.column("gap_m") else {
        return Ok(Err(format!("the sensors on {SENSORS_TOPIC} have no gap_m")));
    };
    let ns = |t_s: f64| (t_s * 1e9).round().max(0.0) as u64;
    let snapshots =
        parts.particle_snapshots(ns(summary.steady_start_s), ns(summary.steady_end_s))?;
    if snapshots.is_empty() || gaps_m.is_empty() {
        return Ok(Err(format!(
            "the recording has no particle snapshots in the {window_name} (see \
             `recording.particles_interval_s`)"
        )));
    }
    // Each snapshot with the gap of the sensor block nearest in time.
    let with_gaps: Vec<(f64, &record::ParticleSnapshot)> = snapshots
        .iter()
        .map(|s| {
            let nearest = sensors
                .times_ns
                .iter()
                .enumerate()
                .min_by_key(|(_, &t)| t.abs_diff(s.time_ns))
                .map(|(i, _)| i)
                .expect("the sensors have blocks");
            (gaps_m[nearest], s)
        })
        .collect();
    Ok(Ok(NipMeasurement {
        profile: nip::nip_profile(&geometry, &with_gaps),
        implied_gap_fill: nip::implied_gap_fill(
            &geometry,
            density,
            summary.speed_m_per_s,
            summary.gap_m,
            summary.throughput_rolls_kg_per_s,
        ),
    }))
}

/// The curve of sensor field `field` against time (s), scaled by `factor`; `None` when the
/// channel has no such field.
fn time_curve(
    sensors: &ScalarSeries,
    field: &str,
    factor: f64,
    label: &str,
    colour: usize,
) -> Option<Curve> {
    let values = sensors.column(field)?;
    let points: Vec<(f64, f64)> = sensors
        .times_ns
        .iter()
        .zip(&values)
        .map(|(&t, &v)| (t as f64 * 1e-9, v * factor))
        .collect();
    Some(Curve {
        label: label.to_string(),
        points: plot::thin(&points),
        colour,
    })
}

/// The profile `values × factor` against the bin centres (mm).
fn profile_curve(
    centres_m: &[f64],
    values: &[f64],
    factor: f64,
    label: &str,
    colour: usize,
) -> Curve {
    Curve {
        label: label.to_string(),
        points: centres_m
            .iter()
            .zip(values)
            .map(|(&y, &v)| (y * 1000.0, v * factor))
            .collect(),
        colour,
    }
}

/// The six plots, in the order of [`REPORT_FILES`].
fn plots(
    sensors: &ScalarSeries,
    summary: Option<&MachineSummary>,
    nip: Option<&NipMeasurement>,
    window_name: &str,
) -> [LinePlot; 6] {
    let shade = summary.map(|s| {
        (
            s.steady_start_s,
            s.steady_end_s,
            format!(
                "{window_name} {:.3}–{:.3} s",
                s.steady_start_s, s.steady_end_s
            ),
        )
    });
    let series =
        |title: &str, y_label: &str, from_zero: bool, fields: [(&str, f64, &str); 3]| LinePlot {
            title: title.to_string(),
            x_label: "time (s)".to_string(),
            y_label: y_label.to_string(),
            curves: fields
                .iter()
                .enumerate()
                .filter_map(|(i, (field, factor, label))| {
                    time_curve(sensors, field, *factor, label, i)
                })
                .collect(),
            shade: shade.clone(),
            y_from_zero: from_zero,
            markers: false,
        };
    let title_end = if summary.is_some() {
        format!(", {window_name}")
    } else {
        ": no data (no machine summary in the recording)".into()
    };
    let profile = |title: &str, y_label: &str, curves: Vec<Curve>| LinePlot {
        title: format!("{title}{title_end}"),
        x_label: "axial position y (mm)".to_string(),
        y_label: y_label.to_string(),
        curves,
        shade: None,
        y_from_zero: true,
        markers: true,
    };
    let empty = MachineSummary::default();
    let s = summary.unwrap_or(&empty);
    let centres = &s.profile_bin_centres_m;
    [
        series(
            "Working gap",
            "gap (mm)",
            false,
            [
                ("gap_ds_m", 1000.0, "drive side (DS)"),
                ("gap_nds_m", 1000.0, "non-drive side (NDS)"),
                ("gap_m", 1000.0, "mean"),
            ],
        ),
        series(
            "Roll power",
            "power (kW)",
            true,
            [
                ("power_fixed_w", 1e-3, "fixed roll"),
                ("power_floating_w", 1e-3, "floating roll"),
                ("power_w", 1e-3, "total"),
            ],
        ),
        series(
            "Throughput",
            "throughput (t/h)",
            true,
            [
                ("throughput_rolls_kg_per_s", T_PER_H, "between the rolls"),
                ("throughput_bypass_kg_per_s", T_PER_H, "bypass"),
                ("throughput_total_kg_per_s", T_PER_H, "total"),
            ],
        ),
        profile(
            "Compressive force across the roll",
            "force per bin (kN)",
            vec![
                profile_curve(centres, &s.force_profile_n, 1e-3, "gap to 100 mm above", 0),
                profile_curve(
                    centres,
                    &s.force_profile_upper_n,
                    1e-3,
                    "100–200 mm above",
                    1,
                ),
            ],
        ),
        profile(
            "Mass flow below the gap across the roll",
            "mass flow per bin (t/h)",
            vec![profile_curve(
                centres,
                &s.flow_profile_kg_per_s,
                T_PER_H,
                "below the gap",
                0,
            )],
        ),
        LinePlot {
            title: match nip {
                Some(n) => format!(
                    "Solid fraction of the bed between the rolls, {} snapshots of the steady \
                     window",
                    n.profile.snapshots
                ),
                None => "Solid fraction of the bed between the rolls: not measured".into(),
            },
            x_label: "height above the gap (mm)".to_string(),
            y_label: "solid fraction of the free volume".to_string(),
            curves: nip
                .map(|n| {
                    let p = &n.profile;
                    let curve = |label: &str, fractions: &[f64], colour: usize| Curve {
                        label: label.to_string(),
                        points: p
                            .band_centres_m
                            .iter()
                            .zip(fractions)
                            .map(|(&z, &phi)| (z * 1000.0, phi))
                            .collect(),
                        colour,
                    };
                    vec![
                        curve("between the stud tips", &p.core_solid_fraction, 0),
                        curve("in the pockets", &p.pocket_solid_fraction, 1),
                        curve("between the bases", &p.solid_fraction, 2),
                    ]
                })
                .unwrap_or_default(),
            shade: None,
            y_from_zero: true,
            markers: true,
        },
    ]
}

/// The text of `summary.md`.
fn summary_markdown(
    parts: &RunParts,
    summary: &Result<MachineSummary, String>,
    nip: &Result<NipMeasurement, String>,
    window_name: &str,
) -> String {
    let mut md = format!("# HPGR machine run: `{}`\n\n", parts.file_names());
    if parts.part_count() > 1 {
        md.push_str(&format!(
            "Recorded in {} parts, each after the first resumed from a checkpoint of the one \
             before.\n\n",
            parts.part_count()
        ));
    }
    let info = parts.last();
    if !info.finished {
        if let Some(note) = &info.note {
            md.push_str(&format!("Note: {note}.\n\n"));
        }
    }
    md.push_str(&format!("## Summary over the {window_name}\n\n"));
    match summary {
        Ok(s) => md.push_str(&s.table_markdown()),
        Err(reason) => md.push_str(&format!(
            "**The machine summary is missing**: {reason}. There is no steady window and there \
             are no axial profiles; the time series below are plotted whole.\n"
        )),
    }
    md.push_str("\n## The bed in the nip\n\n");
    match nip {
        Ok(n) => md.push_str(&nip_markdown(n, window_name)),
        Err(reason) => md.push_str(&format!("Not measured: {reason}.\n")),
    }
    md.push_str("\n## Plots\n\n");
    let captions = [
        "working gap (mm) against time (s)",
        "roll power (kW) against time (s)",
        "throughput (t/h) against time (s)",
        "compressive force per bin (kN) against the axial position (mm)",
        "mass flow per bin (t/h) against the axial position (mm)",
        "solid fraction of the bed between the rolls against the height above the gap (mm)",
    ];
    for (file, caption) in REPORT_FILES.iter().zip(captions) {
        md.push_str(&format!("![{caption}]({file})\n\n"));
    }
    md
}

/// The nip's section of `summary.md`.
fn nip_markdown(n: &NipMeasurement, window_name: &str) -> String {
    let mut md = format!(
        "The solid fraction of the bed between the rolls: in bands {:.0} mm high, the volume of \
         the particles whose centres lie between the rolls' bases within the roll length, over \
         the free volume there (between the bases, less the studs' share of the stud layers), \
         over {} particle snapshots of the {window_name}. Passing the gap at the roll speed, \
         the throughput between the rolls implies a solid fraction of **{:.3}** at the gap; \
         the snapshots give **{:.3}**. The same split by where the particles' centres lie: \
         between the stud tips' circles (the core), and in the pockets (the stud layers less \
         the studs).\n\n",
        nip::BAND_HEIGHT_M * 1000.0,
        n.profile.snapshots,
        n.implied_gap_fill,
        n.profile.at_gap(),
    );
    md.push_str(
        "| height above the gap (mm) | solid fraction | between the stud tips | in the pockets \
         |\n|---|---|---|---|\n",
    );
    let p = &n.profile;
    for (k, z) in p.band_centres_m.iter().enumerate() {
        md.push_str(&format!(
            "| {:.0} | {:.3} | {:.3} | {:.3} |\n",
            z * 1000.0,
            p.solid_fraction[k],
            p.core_solid_fraction[k],
            p.pocket_solid_fraction[k]
        ));
    }
    md
}
