//! `hpgr report`: plots and summary of a synthetic machine run's recording, with and without its
//! summary, and the refusal of a recording that is not a machine run.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use hpgr_bridge::machine::{MachineSummary, SENSOR_FIELDS};
use hpgr_bridge::record::{Recorder, RunMetadata};
use hpgr_bridge::report::{
    write_report, ReportError, MACHINE_METADATA_NAME, REPORT_FILES, SENSORS_TOPIC, SUMMARY_JSON_KEY,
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
    let written = write_report(&recording, &out).unwrap();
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
    for file in &REPORT_FILES[..5] {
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
    let err = write_report(&recording, &out).unwrap_err();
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
        let err = write_report(&path, &out).unwrap_err();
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
    let written = write_report(&recording, &out).unwrap();
    assert_eq!(written.len(), 6);
    for path in &written[..3] {
        let svg = read_svg(path);
        assert!(
            !svg.contains("steady window"),
            "no window: {}",
            path.display()
        );
    }
    for path in &written[3..5] {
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
    let err = write_report(&recording, &dir.join("report")).unwrap_err();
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
