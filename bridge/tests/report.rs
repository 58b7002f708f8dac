//! `hpgr report`: plots and summary of a synthetic machine run's recording, with and without its
//! summary, and the refusal of a recording that is not a machine run.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use hpgr_bridge::machine::sensors::PRODUCT_SIEVES_M;
use hpgr_bridge::machine::{MachineSummary, SENSOR_FIELDS};
use hpgr_bridge::record::{Recorder, RunMetadata};
use hpgr_bridge::report::{
    product_field, summary_over_window, write_report, ReportError, MACHINE_LAYOUT_JSON_KEY,
    MACHINE_METADATA_NAME, PRODUCT_TOPIC, REPORT_FILES, SENSORS_TOPIC, SUMMARY_JSON_KEY,
};

/// A fresh folder for one test.
fn test_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("report-tests")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Samples over 0–1 s (every 0.2 ms): more than a plot draws, so the series are thinned.
const SAMPLES: u64 = 5001;

/// The value of sensor field `field` at time `t_s`, SI units.
fn sensor(field: &str, t_s: f64) -> f64 {
    let settle = 1.0 - (-t_s / 0.1).exp();
    match field {
        "gap_ds_m" => 0.030 * settle,
        "gap_nds_m" => 0.034 * settle,
        "gap_m" => 0.032 * settle,
        "throughput_rolls_kg_per_s" => 7.0 * settle,
        "throughput_bypass_kg_per_s" => 0.44 * settle,
        "throughput_total_kg_per_s" => 7.44 * settle,
        "power_fixed_w" => 60e3 * settle,
        "power_floating_w" => 63e3 * settle,
        "power_w" => 123e3 * settle,
        "cylinder_force_n" => 2.5e6 * settle,
        "hopper_mass_kg" => 400.0 - 100.0 * t_s,
        _ => f64::NAN,
    }
}

/// The summary of the synthetic run, values known (SI).
fn summary() -> MachineSummary {
    MachineSummary {
        steady_start_s: 0.4,
        steady_end_s: 0.9,
        steady_detected: true,
        steady_note: "detected".into(),
        roll_diameter_m: 1.4,
        roll_length_m: 0.8,
        speed_m_per_s: 1.5,
        throughput_rolls_kg_per_s: 7.0,
        throughput_bypass_kg_per_s: 0.44,
        throughput_total_kg_per_s: 7.44,
        power_fixed_w: 60e3,
        power_floating_w: 63e3,
        power_w: 123e3,
        gap_ds_m: 0.030,
        gap_nds_m: 0.034,
        gap_m: 0.032,
        cylinder_force_n: 2.5e6,
        specific_throughput_kg_per_m3: 4.4,
        specific_energy_j_per_kg: 16_532.0,
        profile_bin_centres_m: vec![-0.3, -0.1, 0.1, 0.3],
        force_profile_n: vec![1e5, 3e5, 3e5, 1e5],
        force_profile_upper_n: vec![2e4, 5e4, 5e4, 2e4],
        flow_profile_kg_per_s: vec![1.5, 2.2, 2.2, 1.5],
        fed_kg: 10.0,
        discharged_kg: 7.0,
        held_kg: 3.0,
        ..MachineSummary::default()
    }
}

/// Records a synthetic run into `path`: `topic` with `fields` over 0–1 s, and the `machine`
/// metadata with `summary_json` when given.
fn record(path: &Path, topic: &str, fields: &[&str], summary_json: Option<String>) {
    let mut recorder = Recorder::create(path, &RunMetadata::new()).unwrap();
    let channel = recorder.add_scalar_channel(topic, fields).unwrap();
    for i in 0..SAMPLES {
        let t_ns = i * 1_000_000_000 / (SAMPLES - 1);
        let t_s = t_ns as f64 * 1e-9;
        let values: Vec<f64> = fields.iter().map(|f| sensor(f, t_s)).collect();
        recorder.write_scalars(channel, t_ns, &values).unwrap();
    }
    if let Some(json) = summary_json {
        let entries = BTreeMap::from([(SUMMARY_JSON_KEY.to_string(), json)]);
        recorder
            .add_metadata(MACHINE_METADATA_NAME, &entries)
            .unwrap();
    }
    recorder.finish().unwrap();
}

/// Reads `path`, checking that it looks like a whole SVG document.
fn read_svg(path: &Path) -> String {
    let svg = std::fs::read_to_string(path).unwrap();
    let trimmed = svg.trim();
    assert!(
        trimmed.starts_with("<svg") || trimmed.starts_with("<?xml"),
        "{}: {}",
        path.display(),
        &trimmed[..trimmed.len().min(80)]
    );
    assert!(trimmed.ends_with("</svg>"), "{}", path.display());
    assert_eq!(
        svg.matches("<svg").count(),
        1,
        "{}: one <svg> element",
        path.display()
    );
    assert!(
        svg.len() < 400_000,
        "{}: {} bytes, too large",
        path.display(),
        svg.len()
    );
    svg
}

/// The number of points of each polyline of an SVG.
fn polyline_points(svg: &str) -> Vec<usize> {
    svg.split("<polyline")
        .skip(1)
        .filter_map(|element| {
            let start = element.find("points=\"")? + "points=\"".len();
            let end = start + element[start..].find('"')?;
            Some(element[start..end].split_whitespace().count())
        })
        .collect()
}

#[test]
fn report_of_a_machine_run() {
    let dir = test_dir("full");
    let recording = dir.join("machine-run.mcap");
    let json = serde_json::to_string(&summary()).unwrap();
    record(&recording, SENSORS_TOPIC, &SENSOR_FIELDS, Some(json));
    let out = dir.join("report");
    let written = write_report(&[&recording], &out, None).unwrap();
    let expected: Vec<PathBuf> = REPORT_FILES.iter().map(|f| out.join(f)).collect();
    assert_eq!(written, expected);
    for path in &written {
        assert!(path.is_file(), "{} missing", path.display());
    }

    // Axis labels with units, the title, the legend, the window.
    let expect: [(&str, &[&str]); 5] = [
        (
            "gap.svg",
            &[
                "gap (mm)",
                "time (s)",
                "Working gap",
                "drive side (DS)",
                "non-drive side (NDS)",
                "mean",
                "steady window 0.400–0.900 s",
            ],
        ),
        (
            "power.svg",
            &[
                "power (kW)",
                "time (s)",
                "Roll power",
                "fixed roll",
                "floating roll",
                "total",
                "steady window",
            ],
        ),
        (
            "throughput.svg",
            &[
                "throughput (t/h)",
                "time (s)",
                "Throughput",
                "between the rolls",
                "bypass",
                "total",
                "steady window",
            ],
        ),
        (
            "force_profile.svg",
            &[
                "force per bin (kN)",
                "axial position y (mm)",
                "Compressive force",
                "gap to 100 mm above",
                "100–200 mm above",
            ],
        ),
        (
            "flow_profile.svg",
            &[
                "mass flow per bin (t/h)",
                "axial position y (mm)",
                "Mass flow",
                "below the gap",
            ],
        ),
    ];
    for (file, texts) in expect {
        let svg = read_svg(&out.join(file));
        for text in texts {
            assert!(svg.contains(text), "{file} lacks {text:?}");
        }
        assert!(!svg.contains("no machine summary"), "{file}");
        let points = polyline_points(&svg);
        assert!(!points.is_empty(), "{file}: no polyline");
        assert!(
            points.iter().all(|&n| n <= 2000),
            "{file}: a curve of more than 2000 points: {points:?}"
        );
        if file.starts_with("gap") || file.starts_with("power") || file.starts_with("throughput") {
            // Three thinned curves of 5001 samples.
            let long = points.iter().filter(|&&n| n >= 1000).count();
            assert_eq!(long, 3, "{file}: {points:?}");
        } else {
            assert!(points.contains(&4), "{file}: the four bins: {points:?}");
        }
    }

    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.starts_with("# "), "{md}");
    assert!(
        md.lines().next().unwrap().contains("machine-run.mcap"),
        "{md}"
    );
    // The table in the field's units: 7.44 kg/s = 26.78 t/h, 123 kW, 32 mm, 2500 kN.
    for row in [
        "| throughput between the rolls (t/h) | 25.20 |",
        "| throughput bypass (t/h) | 1.58 |",
        "| throughput total (t/h) | 26.78 |",
        "| power, total (kW) | 123.00 |",
        "| working gap, mean (mm) | 32.00 |",
        "| working gap, DS / NDS (mm) | 30.00 / 34.00 |",
        "| cylinder force (kN) | 2500.0 |",
        "| specific energy (kWh/t) | 4.592 |",
    ] {
        assert!(md.contains(row), "summary.md lacks {row:?}:\n{md}");
    }
    assert!(md.contains("steady window 0.400–0.900 s"), "{md}");
    for file in &REPORT_FILES[..6] {
        assert!(md.contains(&format!("]({file})")), "no image {file}:\n{md}");
    }
    assert!(!md.contains("missing"), "{md}");
}

#[test]
fn a_recording_without_machine_sensors_is_refused() {
    let dir = test_dir("not-machine");
    let recording = dir.join("press-bed.mcap");
    record(&recording, "/mbd/outputs", &["gap_m"], None);
    let out = dir.join("report");
    let err = write_report(&[&recording], &out, None).unwrap_err();
    assert!(
        matches!(&err, ReportError::NotAMachineRun { path } if path == &recording),
        "{err:?}"
    );
    let text = err.to_string();
    assert!(text.contains("press-bed.mcap"), "{text}");
    assert!(text.contains("not a machine run"), "{text}");
    assert!(text.contains(SENSORS_TOPIC), "{text}");
    assert!(!out.exists(), "nothing is written for a refused recording");

    // Not a recording at all, or none there: the error names the file.
    let text_file = dir.join("notes.mcap");
    std::fs::write(&text_file, "not an MCAP file").unwrap();
    for path in [text_file, dir.join("absent.mcap")] {
        let err = write_report(&[&path], &out, None).unwrap_err();
        assert!(matches!(err, ReportError::Record(_)), "{err:?}");
        assert!(
            err.to_string().contains(&path.display().to_string()),
            "{err}"
        );
    }
}

#[test]
fn a_failed_run_without_summary_still_gets_its_plots() {
    let dir = test_dir("no-summary");
    let recording = dir.join("failed-run.mcap");
    // The floating roll's power is missing too: its curve is left out.
    let fields: Vec<&str> = SENSOR_FIELDS
        .iter()
        .copied()
        .filter(|f| *f != "power_floating_w")
        .collect();
    record(&recording, SENSORS_TOPIC, &fields, None);
    let out = dir.join("report");
    let written = write_report(&[&recording], &out, None).unwrap();
    assert_eq!(written.len(), 7);
    for path in &written[..3] {
        let svg = read_svg(path);
        assert!(
            !svg.contains("steady window"),
            "no window: {}",
            path.display()
        );
    }
    for path in &written[3..6] {
        read_svg(path);
    }
    let gap = read_svg(&out.join("gap.svg"));
    assert!(gap.contains("gap (mm)") && gap.contains("mean"));
    let power = read_svg(&out.join("power.svg"));
    assert!(power.contains("fixed roll") && power.contains("total"));
    assert!(
        !power.contains("floating roll"),
        "a missing field is left out"
    );
    let force = read_svg(&out.join("force_profile.svg"));
    assert!(force.contains("no machine summary"));
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("failed-run.mcap"), "{md}");
    assert!(md.contains("summary is missing"), "{md}");
    assert!(md.contains(&format!("{MACHINE_METADATA_NAME:?}")), "{md}");
    assert!(md.contains("](gap.svg)"), "{md}");
}

#[test]
fn a_damaged_summary_is_an_error() {
    let dir = test_dir("bad-summary");
    let recording = dir.join("run.mcap");
    record(
        &recording,
        SENSORS_TOPIC,
        &SENSOR_FIELDS,
        Some("{\"steady_start_s\": 0.4".into()),
    );
    let err = write_report(&[&recording], &dir.join("report"), None).unwrap_err();
    assert!(matches!(err, ReportError::BadSummary { .. }), "{err:?}");
    assert!(err.to_string().contains("run.mcap"), "{err}");
}

#[test]
fn the_command_line_prints_the_files() {
    let dir = test_dir("cli");
    let recording = dir.join("run.mcap");
    let json = serde_json::to_string(&summary()).unwrap();
    record(&recording, SENSORS_TOPIC, &SENSOR_FIELDS, Some(json));
    let out = dir.join("report");
    let output = Command::new(env!("CARGO_BIN_EXE_hpgr"))
        .arg("report")
        .arg(&recording)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(output.status.success(), "{output:?}");
    let stdout = String::from_utf8(output.stdout).unwrap();
    let lines: Vec<&str> = stdout.lines().collect();
    let expected: Vec<String> = REPORT_FILES
        .iter()
        .map(|f| out.join(f).display().to_string())
        .collect();
    assert_eq!(lines, expected);

    let output = Command::new(env!("CARGO_BIN_EXE_hpgr"))
        .arg("report")
        .arg(dir.join("absent.mcap"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(!output.status.success());
    let stderr = String::from_utf8(output.stderr).unwrap();
    assert!(stderr.contains("absent.mcap"), "{stderr}");
}

/// The profile channels a machine run records, with the synthetic run's per-bin values at time
/// `t_s` (4 bins, SI).
const PROFILES: [(&str, &str, [f64; 4]); 3] = [
    ("/machine/force_profile", "n", [1e5, 3e5, 3e5, 1e5]),
    ("/machine/force_profile_upper", "n", [2e4, 5e4, 5e4, 2e4]),
    ("/machine/flow_profile", "kg_per_s", [1.5, 2.2, 2.2, 1.5]),
];

/// Records a synthetic machine run as `hpgr run` does: one message per 10 ms sensor block on
/// the sensors and the profile channels, logged at the block's end (0.01 s to `blocks` × 0.01 s;
/// the tests' runs have 100), and the summary.
/// With `product`, also the product channel: in bin 0, 1 kg/s below 45 µm and 3 kg/s above
/// the top sieve, nothing elsewhere. The machine's layout goes with the run's metadata; the
/// summary is written only when `finished`.
fn record_blocks(path: &Path, product: bool, finished: bool, blocks: u64) {
    let geometry = MachineSummary {
        roll_diameter_m: 1.4,
        roll_length_m: 0.8,
        speed_m_per_s: 1.5,
        profile_bin_centres_m: summary().profile_bin_centres_m,
        ..MachineSummary::default()
    };
    let mut metadata = RunMetadata::new();
    metadata.insert(
        MACHINE_LAYOUT_JSON_KEY,
        serde_json::to_string(&geometry).unwrap(),
    );
    let mut recorder = Recorder::create(path, &metadata).unwrap();
    let sensors = recorder
        .add_scalar_channel(SENSORS_TOPIC, &SENSOR_FIELDS)
        .unwrap();
    let bins: Vec<Vec<String>> = PROFILES
        .iter()
        .map(|(_, unit, _)| (0..4).map(|k| format!("bin_{k:03}_{unit}")).collect())
        .collect();
    let profiles: Vec<_> = PROFILES
        .iter()
        .zip(&bins)
        .map(|((topic, _, _), names)| {
            let names: Vec<&str> = names.iter().map(String::as_str).collect();
            recorder.add_scalar_channel(topic, &names).unwrap()
        })
        .collect();
    let classes = PRODUCT_SIEVES_M.len() + 1;
    let product_channel = product.then(|| {
        let fields: Vec<String> = (0..4)
            .flat_map(|bin| (0..classes).map(move |class| product_field(bin, class)))
            .collect();
        recorder.add_scalar_channel(PRODUCT_TOPIC, &fields).unwrap()
    });
    let mut rates = vec![0.0; 4 * classes];
    (rates[0], rates[classes - 1]) = (1.0, 3.0);
    for k in 1..=blocks {
        let t_ns = k * 10_000_000;
        let t_s = t_ns as f64 * 1e-9;
        let values: Vec<f64> = SENSOR_FIELDS.iter().map(|f| sensor(f, t_s)).collect();
        recorder.write_scalars(sensors, t_ns, &values).unwrap();
        for (&channel, (_, _, bins)) in profiles.iter().zip(&PROFILES) {
            let settle = sensor("gap_m", t_s) / 0.032;
            let values: Vec<f64> = bins.iter().map(|v| v * settle).collect();
            recorder.write_scalars(channel, t_ns, &values).unwrap();
        }
        if let Some(channel) = product_channel {
            recorder.write_scalars(channel, t_ns, &rates).unwrap();
        }
    }
    if finished {
        let entries = BTreeMap::from([(
            SUMMARY_JSON_KEY.to_string(),
            serde_json::to_string(&summary()).unwrap(),
        )]);
        recorder
            .add_metadata(MACHINE_METADATA_NAME, &entries)
            .unwrap();
    }
    recorder.finish().unwrap();
}

/// The mean of the synthetic run's blocks `first..=last` (the k-th ends at k × 10 ms) of
/// sensor `field`.
fn block_mean(field: &str, first: u64, last: u64) -> f64 {
    (first..=last)
        .map(|k| sensor(field, 0.01 * k as f64))
        .sum::<f64>()
        / (last - first + 1) as f64
}

#[test]
fn a_window_of_the_recording_is_summarised_from_its_blocks() {
    let dir = test_dir("window");
    let recording = dir.join("run.mcap");
    record_blocks(&recording, false, true, 100);
    // Blocks 41–90: 0.40–0.90 s.
    let whole = summary_over_window(&[&recording], 0.4, Some(0.9)).unwrap();
    assert!((whole.steady_start_s - 0.4).abs() < 1e-9);
    assert!((whole.steady_end_s - 0.9).abs() < 1e-9);
    assert!(!whole.steady_detected);
    assert!(
        whole.steady_note.contains("50 blocks"),
        "{}",
        whole.steady_note
    );
    for (field, value) in [
        ("gap_m", whole.gap_m),
        ("power_w", whole.power_w),
        ("throughput_total_kg_per_s", whole.throughput_total_kg_per_s),
        ("cylinder_force_n", whole.cylinder_force_n),
    ] {
        let expected = block_mean(field, 41, 90);
        assert!(
            (value - expected).abs() <= 1e-12 * expected,
            "{field}: {value} against {expected}"
        );
    }
    let settle = block_mean("gap_m", 41, 90) / 0.032;
    assert!((whole.flow_profile_kg_per_s[1] - 2.2 * settle).abs() < 1e-12);
    assert!((whole.force_profile_n[0] - 1e5 * settle).abs() < 1e-6);
    assert!(
        (whole.specific_energy_j_per_kg - whole.power_w / whole.throughput_total_kg_per_s).abs()
            < 1e-9
    );
    // The machine and the whole run's masses are the recorded summary's.
    assert_eq!(whole.roll_length_m, 0.8);
    assert_eq!(whole.fed_kg, 10.0);
    assert_eq!(whole.profile_bin_centres_m, summary().profile_bin_centres_m);

    // Its halves make it up; to the end of the recording by default.
    let first = summary_over_window(&[&recording], 0.4, Some(0.65)).unwrap();
    let second = summary_over_window(&[&recording], 0.65, Some(0.9)).unwrap();
    assert!((0.5 * (first.power_w + second.power_w) - whole.power_w).abs() < 1e-9);
    let tail = summary_over_window(&[&recording], 0.907, None).unwrap();
    assert!((tail.steady_start_s - 0.91).abs() < 1e-9);
    assert!((tail.steady_end_s - 1.0).abs() < 1e-9);

    // Times rounded off by less than half a block pick the same blocks.
    let rounded = summary_over_window(&[&recording], 0.403, Some(0.898)).unwrap();
    assert_eq!(rounded, whole);
    // A window without a block, or reversed, is refused with the file and the range.
    let err = summary_over_window(&[&recording], 1.2, Some(1.5)).unwrap_err();
    assert!(matches!(err, ReportError::Window { .. }), "{err:?}");
    let text = err.to_string();
    assert!(
        text.contains("run.mcap") && text.contains("0.0000–1.0000 s"),
        "{text}"
    );
    let err = summary_over_window(&[&recording], 0.6, Some(0.5)).unwrap_err();
    assert!(err.to_string().contains("its end must be later"), "{err}");
    // A run that did not finish: the machine from its layout, the figures from its blocks, the
    // whole-run masses unknown.
    let unfinished = dir.join("unfinished.mcap");
    record_blocks(&unfinished, false, false, 100);
    let partial = summary_over_window(&[&unfinished], 0.4, Some(0.9)).unwrap();
    assert_eq!(partial.power_w, whole.power_w);
    assert_eq!(partial.force_profile_n, whole.force_profile_n);
    assert!(partial.fed_kg.is_nan() && partial.mass_balance_error().is_nan());
    assert!(
        partial.steady_note.contains("did not finish"),
        "{}",
        partial.steady_note
    );
    let json = serde_json::to_string(&partial).unwrap();
    let back: MachineSummary = serde_json::from_str(&json).unwrap();
    assert!(back.held_kg.is_nan(), "{json}");
    // A run killed after its first block: that block's length is unknown.
    let first_block = dir.join("first-block.mcap");
    record_blocks(&first_block, false, false, 1);
    let err = summary_over_window(&[&first_block], 0.0, None).unwrap_err();
    assert!(err.to_string().contains("single block"), "{err}");
    // Without even the layout (not a run's recording), it cannot be summarised.
    let bare = dir.join("bare.mcap");
    record(&bare, SENSORS_TOPIC, &SENSOR_FIELDS, None);
    let err = summary_over_window(&[&bare], 0.4, None).unwrap_err();
    assert!(err.to_string().contains("bare.mcap"), "{err}");
    assert_eq!(whole.product_passing_45um_percent, None);

    // With the product channel (a run with breakage), the window's product is its blocks'.
    let with_product = dir.join("product.mcap");
    record_blocks(&with_product, true, true, 100);
    let late = summary_over_window(&[&with_product], 0.5, None).unwrap();
    assert!((late.product_passing_45um_percent.unwrap() - 25.0).abs() < 1e-12);
    assert_eq!(late.product_passing_45um_percent_by_bin[0], Some(25.0));
    assert_eq!(late.product_passing_45um_percent_by_bin[1], None);
    assert!((late.product_passing_percent[PRODUCT_SIEVES_M.len() - 1] - 25.0).abs() < 1e-12);
}

#[test]
fn a_report_over_a_chosen_window_is_whole_for_a_run_that_did_not_finish() {
    let dir = test_dir("report-window");
    let unfinished = dir.join("unfinished.mcap");
    record_blocks(&unfinished, true, false, 100);
    let out = dir.join("report");
    write_report(&[&unfinished], &out, Some((0.4, Some(0.9)))).unwrap();
    let window = summary_over_window(&[&unfinished], 0.4, Some(0.9)).unwrap();
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("## Summary over the chosen window"), "{md}");
    assert!(md.contains(&window.table_markdown()), "{md}");
    let gap = read_svg(&out.join("gap.svg"));
    assert!(
        gap.contains("chosen window 0.400–0.900 s"),
        "the window is shaded"
    );
    let force = read_svg(&out.join("force_profile.svg"));
    assert!(
        force.contains("chosen window") && !force.contains("no machine summary"),
        "the profiles are the window's"
    );
    // Without a window it has no summary, and the window's errors are the summary's.
    write_report(&[&unfinished], &out, None).unwrap();
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("summary is missing"), "{md}");
    let err = write_report(&[&unfinished], &out, Some((1.2, None))).unwrap_err();
    assert!(matches!(err, ReportError::Window { .. }), "{err:?}");
    // On the command line, --to-s needs --from-s.
    let output = Command::new(env!("CARGO_BIN_EXE_hpgr"))
        .args(["report", unfinished.to_str().unwrap(), "--out"])
        .arg(&out)
        .args(["--to-s", "0.9"])
        .output()
        .unwrap();
    assert!(!output.status.success());
    assert!(String::from_utf8_lossy(&output.stderr).contains("--from-s"));
}

#[test]
fn the_command_line_writes_a_window_summary_that_the_pbm_takes() {
    let dir = test_dir("window-cli");
    let recording = dir.join("run.mcap");
    record_blocks(&recording, true, true, 100);
    let json = dir.join("late.json");
    let hpgr = || Command::new(env!("CARGO_BIN_EXE_hpgr"));
    let output = hpgr()
        .args(["summary", recording.to_str().unwrap(), "--from-s", "0.5"])
        .args(["--to-s", "1.0", "--summary", json.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(output.status.success(), "{output:?}");
    let stdout = String::from_utf8(output.stdout).unwrap();
    assert!(stdout.contains("steady window 0.500–1.000 s"), "{stdout}");
    let value: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let power_w = value["machine"]["power_w"].as_f64().unwrap();
    assert!(
        (power_w - block_mean("power_w", 51, 100)).abs() < 1e-9,
        "{power_w}"
    );
    let feed = concat!(env!("CARGO_MANIFEST_DIR"), "/../data/pellet-feed.csv");
    let output = hpgr()
        .args(["pbm", json.to_str().unwrap(), "--feed", feed])
        .output()
        .unwrap();
    assert!(output.status.success(), "{output:?}");
    assert!(String::from_utf8(output.stdout)
        .unwrap()
        .contains("| product |"));
}

/// The pilot's rolls (scenes/pilot-base.toml: R 500 mm to the stud tips, studs 5 mm high
/// covering 35 %, g0 5 mm) at a 6 mm gap: the width particles may fill at height `z_m`, less
/// (`free`) or with (`!free`) the studs' share of the stud layers taken out, m.
fn pilot_width_m(z_m: f64, free: bool) -> f64 {
    let (r, rb, gap) = (0.5f64, 0.495f64, 0.006);
    let base = gap + 2.0 * (r - (rb * rb - z_m * z_m).sqrt());
    let layer = (r * r - z_m * z_m).sqrt() - (rb * rb - z_m * z_m).sqrt();
    if free {
        base - 0.7 * layer
    } else {
        base
    }
}

/// Spheres of diameter `a_m` on a lattice filling the space between the pilot's roll bases
/// (pitch `a_m`, stretched along x to a whole number per row) for z in [−30, 80] mm and
/// |y| < `half_length_m`, shifted along y by `y_shift_m`.
fn pilot_lattice(a_m: f64, half_length_m: f64, y_shift_m: f64) -> (Vec<[f64; 3]>, Vec<f64>) {
    let mut centres = Vec::new();
    let rows = (0.11 / a_m).round() as usize;
    for iz in 0..rows {
        let z = -0.03 + (iz as f64 + 0.5) * a_m;
        let width = pilot_width_m(z, false);
        // The fixed roll's base at x = −(R + g0/2) + √(Rb² − z²).
        let x0 = -0.5025 + (0.495f64.powi(2) - z * z).sqrt();
        let nx = (width / a_m).round() as usize;
        for ix in 0..nx {
            for iy in 0..(2.0 * half_length_m / a_m).round() as usize {
                let y = -half_length_m + (iy as f64 + 0.5) * a_m + y_shift_m;
                centres.push([x0 + (ix as f64 + 0.5) * width / nx as f64, y, z]);
            }
        }
    }
    let radii = vec![0.5 * a_m; centres.len()];
    (centres, radii)
}

/// The nip's solid fraction through `hpgr report`'s whole path: the recorded scene's rolls, the
/// snapshots of the steady window only, particles beyond the roll length left out.
#[test]
fn the_bed_in_the_nip_of_a_recorded_lattice() {
    let dir = test_dir("nip");
    let recording = dir.join("run.mcap");
    let scene = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenes/pilot-base.toml"
    ))
    .unwrap();
    let (length, a) = (0.004, 0.5e-3);
    // The throughput between the rolls that a bed of solid fraction 0.5 passing the 6 mm gap at
    // 0.5 m/s carries: ρ U L (g + 2 h (1 − 0.35)) / 2.
    let throughput = 0.5 * 3011.0 * 0.5 * length * (0.006 + 2.0 * 0.005 * 0.65);
    let summary = MachineSummary {
        roll_diameter_m: 1.0,
        roll_length_m: length,
        speed_m_per_s: 0.5,
        throughput_rolls_kg_per_s: throughput,
        gap_m: 0.006,
        ..summary()
    };
    let mut metadata = RunMetadata::new();
    metadata
        .insert("scene", scene)
        .insert("scene_file", "pilot-base.toml");
    let mut recorder = Recorder::create(&recording, &metadata).unwrap();
    let channel = recorder
        .add_scalar_channel(SENSORS_TOPIC, &SENSOR_FIELDS)
        .unwrap();
    let (inside, inside_radii) = pilot_lattice(a, 0.5 * length, 0.0);
    // The same lattice beyond the roll length, and a denser one before the window.
    let (mut both, mut both_radii) = pilot_lattice(a, 0.5 * length, length);
    both.extend_from_slice(&inside);
    both_radii.extend_from_slice(&inside_radii);
    let (dense, dense_radii) = pilot_lattice(0.5 * a, 0.5 * length, 0.0);
    let dense_radii: Vec<f64> = dense_radii.iter().map(|r| 2.0 * r).collect();
    for i in 0..=100u64 {
        let t_ns = i * 10_000_000;
        let values: Vec<f64> = SENSOR_FIELDS
            .iter()
            .map(|&f| if f == "gap_m" { 0.006 } else { 1.0 })
            .collect();
        recorder.write_scalars(channel, t_ns, &values).unwrap();
        match i {
            20 => recorder
                .write_particles(t_ns, "world", &dense, &dense_radii)
                .unwrap(),
            50 | 70 => recorder
                .write_particles(t_ns, "world", &both, &both_radii)
                .unwrap(),
            _ => {}
        }
    }
    let entries = BTreeMap::from([(
        SUMMARY_JSON_KEY.to_string(),
        serde_json::to_string(&summary).unwrap(),
    )]);
    recorder
        .add_metadata(MACHINE_METADATA_NAME, &entries)
        .unwrap();
    recorder.finish().unwrap();

    let out = dir.join("report");
    write_report(&[&recording], &out, None).unwrap();
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("over 2 particle snapshots"), "{md}");
    assert!(
        md.contains("implies a solid fraction of **0.500** at the gap"),
        "{md}"
    );
    // The band at the gap: π/6 of the volume between the bases, over the free volume (midpoint
    // sums of the closed forms). The lattice's rows hold whole spheres: ≤ a/(2 × 16 mm) = 1.6 %.
    let (mut between_bases, mut free) = (0.0, 0.0);
    for i in 0..1000 {
        let z = -0.005 + (i as f64 + 0.5) * 1e-5;
        between_bases += pilot_width_m(z, false);
        free += pilot_width_m(z, true);
    }
    let expected = std::f64::consts::PI / 6.0 * between_bases / free;
    let row = md
        .lines()
        .find(|l| l.starts_with("| 0 |"))
        .expect("the table has the band at the gap");
    let column = |k: usize| -> f64 {
        row.trim_matches('|')
            .split('|')
            .nth(k)
            .unwrap()
            .trim()
            .parse()
            .unwrap()
    };
    let at_gap = column(1);
    assert!(
        (at_gap / expected - 1.0).abs() < 0.02,
        "{at_gap} against {expected}"
    );
    // Between the stud tips the lattice fills π/6 of the volume; in the pockets π/6 of the stud
    // layers, which the studs cover by 35 %.
    let pi_6 = std::f64::consts::PI / 6.0;
    assert!((column(2) / pi_6 - 1.0).abs() < 0.02, "{row}");
    assert!((column(3) * 0.65 / pi_6 - 1.0).abs() < 0.03, "{row}");
    // Nothing above the lattice (80 mm): the band at 160 mm is empty.
    assert!(md.contains("| 160 | 0.000 | 0.000 | 0.000 |"), "{md}");
    let svg = read_svg(&out.join("nip_solid_fraction.svg"));
    assert!(
        polyline_points(&svg).iter().filter(|&&n| n == 21).count() >= 3,
        "three curves of the 21 bands (core, pockets, all): {svg}"
    );
}
