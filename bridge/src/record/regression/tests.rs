use std::path::Path;

use super::tolerance::{parse_tol, Tolerances};
use super::*;
use crate::record::compare::tests::series;
use crate::record::first_difference;

/// Two channels: `/a` with fields x and y every 10 ns, `/b` with z every 5 ns.
fn channels() -> Channels {
    let a: Vec<(u64, Vec<f64>)> = (0..10)
        .map(|i| (10 * i, vec![i as f64, 1.0 + 0.5 * i as f64]))
        .collect();
    let b: Vec<(u64, Vec<f64>)> = (0..20).map(|i| (5 * i, vec![-(i as f64)])).collect();
    Channels::from([
        ("/a".to_string(), series(&["x", "y"], &a)),
        ("/b".to_string(), series(&["z"], &b)),
    ])
}

fn tolerances(tol: &[&str], blocks_s: Option<f64>) -> Tolerances {
    let rules = tol.iter().map(|t| parse_tol(t).unwrap()).collect();
    Tolerances::new(vec![], rules, blocks_s).unwrap()
}

fn field<'r>(report: &'r Report, topic: &str, name: &str) -> &'r FieldReport {
    let channel = report.channels.iter().find(|c| c.topic == topic).unwrap();
    channel.fields.iter().find(|f| f.field == name).unwrap()
}

fn press_bed() -> Channels {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../recordings/press-bed/press-bed.mcap");
    read_scalar_channels(&path).unwrap()
}

#[test]
fn a_recording_passes_against_itself() {
    let reference = press_bed();
    let report = compare_channels(
        &reference,
        &reference,
        &Tolerances::exact(),
        Window::ALL,
        true,
    );
    assert!(report.passed);
    assert_eq!(report.summary.channels_compared, reference.len());
    assert_eq!(report.summary.not_comparable, 0);
    let fields: usize = reference.values().map(|s| s.field_names.len()).sum();
    assert_eq!(report.summary.fields_compared, fields);
    let outputs = &report.channels.iter().find(|c| c.topic == "/mbd/outputs");
    assert!(outputs.unwrap().fields.iter().all(|f| f.compared > 100));
}

#[test]
fn a_nudged_value_fails_where_it_leaves_its_band() {
    let reference = channels();
    let mut run = reference.clone();
    // x at 30 ns and 70 ns: 3 → 3.01 (in a band of 0.02), 7 → 7.5 (out of it).
    run.get_mut("/a").unwrap().rows[3][0] = 3.01;
    run.get_mut("/a").unwrap().rows[7][0] = 7.5;
    let exact = compare_channels(&run, &reference, &Tolerances::exact(), Window::ALL, false);
    let x = field(&exact, "/a", "x");
    assert!(!exact.passed && !x.passed && x.out_of_band == 2);
    assert_eq!(x.first_out_of_band.unwrap().time_ns, 30);
    assert_eq!(x.worst.unwrap().time_ns, 70, "the larger difference");
    assert!(field(&exact, "/a", "y").passed && field(&exact, "/b", "z").passed);
    assert_eq!(exact.summary.fields_failed, 1);
    // The exact band is first_difference's.
    assert_eq!(
        first_difference(&reference, &run).unwrap().time_ns,
        Some(30)
    );

    let banded = tolerances(&["/a.x=abs:0.02"], None);
    let report = compare_channels(&run, &reference, &banded, Window::ALL, false);
    let x = field(&report, "/a", "x");
    assert_eq!(x.out_of_band, 1);
    let first = x.first_out_of_band.unwrap();
    assert_eq!((first.time_ns, first.reference, first.run), (70, 7.0, 7.5));
    assert!((first.ratio - 25.0).abs() < 1e-9, "{}", first.ratio);
    // Relative: 0.1 of |7| = 0.7 holds 0.5.
    let relative = tolerances(&["/a=rel:0.1"], None);
    assert!(compare_channels(&run, &reference, &relative, Window::ALL, false).passed);
    // Outside the window it is not looked at.
    let window = Window::from_seconds(None, Some(60e-9)).unwrap();
    assert!(compare_channels(&run, &reference, &banded, window, false).passed);
}

#[test]
fn missing_fields_and_channels_are_not_comparable() {
    let reference = channels();
    let mut run = reference.clone();
    run.remove("/b");
    run.insert("/c".into(), series(&["w"], &[(0, vec![1.0])]));
    let a = run.get_mut("/a").unwrap();
    a.field_names[1] = "y2".into();
    let report = compare_channels(&run, &reference, &Tolerances::exact(), Window::ALL, false);
    assert!(report.passed, "what is compared passes");
    let listed: Vec<(&str, Option<&str>, Side)> = report
        .not_comparable
        .iter()
        .map(|n| (n.topic.as_str(), n.field.as_deref(), n.only_in))
        .collect();
    assert_eq!(
        listed,
        [
            ("/a", Some("y"), Side::Reference),
            ("/a", Some("y2"), Side::Run),
            ("/b", None, Side::Reference),
            ("/c", None, Side::Run),
        ]
    );
    assert_eq!(report.summary.fields_compared, 1);
    let strict = compare_channels(&run, &reference, &Tolerances::exact(), Window::ALL, true);
    assert!(!strict.passed);
}

#[test]
fn pointwise_is_refused_on_other_times_and_block_means_compare_them() {
    let reference = channels();
    // /b every 4 ns instead of 5, its values a little off: block means of 50 ns.
    let rows: Vec<(u64, Vec<f64>)> = (0..25)
        .map(|i| (4 * i, vec![-0.8 * i as f64 + 0.01]))
        .collect();
    let mut run = reference.clone();
    run.insert("/b".into(), series(&["z"], &rows));
    let exact = compare_channels(&run, &reference, &Tolerances::exact(), Window::ALL, false);
    let z = field(&exact, "/b", "z");
    assert!(!z.passed && z.compared == 0);
    assert!(z
        .refused
        .as_deref()
        .unwrap()
        .contains("message 1 of the window is at"));
    assert!(field(&exact, "/a", "x").passed);

    // Blocks [0, 50) and [50, 100) ns: reference means −4.5 and −14.5; run −4.79 and −14.79.
    let blocks = tolerances(&["/b=abs:0.3,block_s:50e-9"], None);
    let report = compare_channels(&run, &reference, &blocks, Window::ALL, false);
    let z = field(&report, "/b", "z");
    assert!(z.passed && z.compared == 2, "{z:?}");
    assert!((z.worst.unwrap().difference - -0.29).abs() < 1e-9);
    let tight = tolerances(&["/b=abs:0.2,mode:block_mean"], Some(50e-9));
    let report = compare_channels(&run, &reference, &tight, Window::ALL, false);
    assert_eq!(field(&report, "/b", "z").out_of_band, 2);
    // A block the run has no messages in fails.
    run.get_mut("/b").unwrap().times_ns.truncate(12);
    run.get_mut("/b").unwrap().rows.truncate(12);
    let report = compare_channels(&run, &reference, &blocks, Window::ALL, false);
    let first = field(&report, "/b", "z").first_out_of_band.unwrap();
    assert!(first.time_ns == 50 && first.run.is_nan() && !first.in_band);
}

#[test]
fn the_report_prints_and_writes_json() {
    let reference = channels();
    let mut run = reference.clone();
    run.get_mut("/a").unwrap().rows[7][0] = 7.5;
    run.remove("/b");
    let report = compare_channels(&run, &reference, &Tolerances::exact(), Window::ALL, false);
    let comparison = Comparison {
        run: "run.mcap".into(),
        reference: "ref.mcap".into(),
        tolerance_file: None,
        tolerance_file_beside_reference: false,
        tol: vec![],
        blocks_s: None,
        report,
        run_channels: run,
        reference_channels: reference,
    };
    let text = comparison.to_string();
    assert!(
        text.contains("tolerances: none given, every field exact"),
        "{text}"
    );
    assert!(
        text.contains("FAIL /a: 1 of 2 fields fail; worst x at 0.000000070 s: run 7.5e0"),
        "{text}"
    );
    assert!(
        text.contains("first out of band at 0.000000070 s (x)"),
        "{text}"
    );
    assert!(text.contains("NOT COMPARABLE (not compared"), "{text}");
    assert!(
        text.ends_with("FAIL: 1 channels compared, 2 fields compared, 1 failed, 1 not comparable")
    );
    let json: serde_json::Value = serde_json::to_value(&comparison).unwrap();
    assert_eq!(json["passed"], false);
    let x = &json["channels"][0]["fields"][0];
    assert_eq!(
        (&x["field"], &x["mode"]),
        (&"x".into(), &"pointwise".into())
    );
    assert!(x["worst"]["ratio"].is_null(), "infinite: {x}");
    assert_eq!(json["summary"]["not_comparable"], 1);

    let dir = std::env::temp_dir().join(format!("hpgr-compare-plots-{}", std::process::id()));
    let written = write_plots(&dir, &comparison).unwrap();
    assert_eq!(written, [dir.join("a.x.svg")]);
    let svg = std::fs::read_to_string(&written[0]).unwrap();
    assert!(svg.contains("band high") && svg.contains("reference"));
    std::fs::remove_dir_all(&dir).unwrap();
}
