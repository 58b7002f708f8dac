//! The MCAP recorder: write a recording of every kind of channel, read it back bit for bit, list
//! it, compare it, cut it, and have the reference Python readers check it.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use hpgr_bridge::record::{
    first_difference, info, read_particle_snapshots, read_scalar_channels, scene, DifferenceKind,
    LogLevel, RecordError, Recorder, RunMetadata, ScalarChannel, Transform, TOPIC_LOG,
    TOPIC_PARTICLES, TOPIC_SCENE, TOPIC_TF,
};

/// A fresh path for a test's recording.
fn out_path(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("record-tests");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{name}.mcap"));
    let _ = std::fs::remove_file(&path);
    path
}

const SCENE_TOML: &str = "# HPGR test scene\n[rolls]\ndiameter_mm = 1400\nwidth_mm = 800\n\n\
                          [feed]\nspeed_m_per_s = 1.5\n";

/// The scalar channels of the test recording: topic and field names.
fn scalar_layout() -> Vec<(&'static str, Vec<String>)> {
    vec![
        (
            "/mbd/floating_roll/outputs",
            ["gap_m", "force_n", "speed_m_per_s", "zero"]
                .map(String::from)
                .into(),
        ),
        // 20 fields: field numbers from 16 on take a two-byte key.
        ("/dem/forces", (0..20).map(|i| format!("f{i}_n")).collect()),
        ("/sensors/load_cell", vec!["load_n".to_string()]),
    ]
}

/// Special values that must survive bit for bit.
const SPECIAL: [f64; 10] = [
    0.0,
    -0.0,
    -1.5,
    5e-324,
    f64::MIN_POSITIVE,
    1e-300,
    f64::MAX,
    -1e300,
    f64::INFINITY,
    f64::NAN,
];

/// The value of field `field` of channel `channel` at step `step`.
fn value(channel: usize, step: usize, field: usize) -> f64 {
    if (step + field + channel) % 7 == 0 {
        SPECIAL[(step / 7 + field) % SPECIAL.len()]
    } else if field == 3 && channel == 0 {
        0.0
    } else {
        (step as f64 * 1e-3 - 0.05) * (field as f64 + 1.0) * 10f64.powi(channel as i32 * 3 - 3)
    }
}

const STEPS: usize = 200;
const DT_NS: u64 = 1_000_000;
const PARTICLES: usize = 1000;

fn time(step: usize) -> u64 {
    step as u64 * DT_NS
}

fn metadata() -> RunMetadata {
    let mut metadata = RunMetadata::new();
    metadata
        .insert("scene", SCENE_TOML)
        .insert("command_line", "hpgr run scenes/test.toml --out test.mcap")
        .insert("hpgr_version", "0.1.0")
        .attach("test.toml", "application/toml", SCENE_TOML.as_bytes());
    metadata
}

/// Expected scalar channels: topic → (field names, times in ns, rows).
type Expected = BTreeMap<String, (Vec<String>, Vec<u64>, Vec<Vec<f64>>)>;

/// Writes the test recording: `change` optionally alters one scalar value
/// (channel, step, field, new value). Returns the expected scalar rows per topic.
fn write_recording(
    path: &Path,
    change: Option<(usize, usize, usize, f64)>,
    finish: bool,
) -> Expected {
    let mut recorder = Recorder::create(path, &metadata()).unwrap();
    let layout = scalar_layout();
    let channels: Vec<ScalarChannel> = layout
        .iter()
        .map(|(topic, fields)| recorder.add_scalar_channel(topic, fields).unwrap())
        .collect();
    let mut expected = BTreeMap::new();
    for (topic, fields) in &layout {
        expected.insert(topic.to_string(), (fields.clone(), Vec::new(), Vec::new()));
    }
    recorder
        .write_log(0, LogLevel::Info, "run started")
        .unwrap();
    let roll = scene::entity("floating_roll", "roll", true)
        .with_cylinder(scene::cylinder(
            scene::identity(),
            1.4,
            0.8,
            scene::color(0.6, 0.6, 0.65, 1.0),
        ))
        .build();
    let frame = scene::entity("world", "frame", false)
        .with_cube(scene::cube(
            scene::pose([0.0, -1.0, 0.0], [0.0, 0.0, 0.0, 1.0]),
            [3.0, 0.2, 1.0],
            scene::color(0.3, 0.3, 0.3, 1.0),
        ))
        .with_triangles(scene::triangles(
            scene::identity(),
            &[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            &[0, 1, 2],
            scene::color(1.0, 0.5, 0.0, 0.5),
        ))
        .build();
    recorder
        .write_scene(0, scene::update(vec![roll, frame]))
        .unwrap();
    for step in 0..STEPS {
        let t = time(step);
        for (c, ((topic, fields), channel)) in layout.iter().zip(&channels).enumerate() {
            let mut row: Vec<f64> = (0..fields.len()).map(|f| value(c, step, f)).collect();
            if let Some((cc, s, f, v)) = change {
                if (cc, s) == (c, step) {
                    row[f] = v;
                }
            }
            recorder.write_scalars(*channel, t, &row).unwrap();
            let e = expected.get_mut(*topic).unwrap();
            e.1.push(t);
            e.2.push(row);
        }
        let angle = step as f64 * 1e-2;
        recorder
            .write_transforms(
                t,
                &[
                    Transform {
                        parent: "world".into(),
                        child: "floating_roll".into(),
                        translation_m: [0.71 + 1e-6 * step as f64, 0.0, 0.0],
                        rotation_xyzw: [0.0, 0.0, (angle / 2.0).sin(), (angle / 2.0).cos()],
                    },
                    Transform {
                        parent: "world".into(),
                        child: "fixed_roll".into(),
                        translation_m: [-0.71, 0.0, 0.0],
                        rotation_xyzw: [0.0, 0.0, 0.0, 1.0],
                    },
                ],
            )
            .unwrap();
        if step % 10 == 0 {
            let positions: Vec<[f64; 3]> = (0..PARTICLES)
                .map(|i| {
                    let i = i as f64;
                    [i * 1e-3, (i * 0.37).sin(), step as f64 * 1e-3]
                })
                .collect();
            let radii = vec![0.004; PARTICLES];
            recorder
                .write_particles(t, "world", &positions, &radii)
                .unwrap();
        }
    }
    recorder
        .write_log(time(STEPS - 1), LogLevel::Warning, "run ended")
        .unwrap();
    if finish {
        let summary = recorder.finish().unwrap();
        assert_eq!(
            summary.messages_per_topic["/sensors/load_cell"],
            STEPS as u64
        );
        assert_eq!(summary.start_time_ns, Some(0));
        assert_eq!(summary.end_time_ns, Some(time(STEPS - 1)));
        assert!(summary.chunk_count > 1, "{summary:?}");
    } else {
        recorder.flush().unwrap();
        // The process "dies": no finish, no drop.
        std::mem::forget(recorder);
    }
    expected
}

fn bits(rows: &[Vec<f64>]) -> Vec<Vec<u64>> {
    rows.iter()
        .map(|r| r.iter().map(|v| v.to_bits()).collect())
        .collect()
}

#[test]
fn scalars_read_back_bit_for_bit() {
    let path = out_path("bit_for_bit");
    let expected = write_recording(&path, None, true);
    let read = read_scalar_channels(&path).unwrap();
    assert_eq!(
        read.keys().collect::<Vec<_>>(),
        expected.keys().collect::<Vec<_>>()
    );
    for (topic, (fields, times, rows)) in &expected {
        let series = &read[topic];
        assert_eq!(&series.field_names, fields, "{topic}");
        assert_eq!(&series.times_ns, times, "{topic}");
        assert_eq!(bits(&series.rows), bits(rows), "{topic}");
    }
    assert_eq!(
        read["/mbd/floating_roll/outputs"].message_type,
        "hpgr.mbd.floating_roll.Outputs"
    );
    let zero = read["/mbd/floating_roll/outputs"].column("zero").unwrap();
    assert!(zero.iter().any(|v| v.to_bits() == 0));

    // The metadata and the attachment come right after the header, before any schema (the
    // schemas are in the chunks), and the chunks are zstd-compressed.
    let bytes = std::fs::read(&path).unwrap();
    let records: Vec<mcap::records::Record> = mcap::read::LinearReader::new(&bytes)
        .unwrap()
        .map(Result::unwrap)
        .collect();
    assert!(matches!(records[0], mcap::records::Record::Header(_)));
    assert!(matches!(&records[1], mcap::records::Record::Metadata(m) if m.name == "run"));
    assert!(matches!(
        records[2],
        mcap::records::Record::Attachment { .. }
    ));
    match &records[3] {
        mcap::records::Record::Chunk { header, .. } => assert_eq!(header.compression, "zstd"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn info_lists_channels_metadata_and_attachments() {
    let path = out_path("info");
    write_recording(&path, None, true);
    let info = info(&path).unwrap();
    assert!(info.finished && info.from_summary && info.note.is_none());
    let scalar_messages = STEPS as u64;
    let expected: [(&str, &str, u64, u64); 7] = [
        ("/dem/forces", "hpgr.dem.Forces", scalar_messages, time(0)),
        (
            "/mbd/floating_roll/outputs",
            "hpgr.mbd.floating_roll.Outputs",
            scalar_messages,
            time(0),
        ),
        (
            "/sensors/load_cell",
            "hpgr.sensors.LoadCell",
            scalar_messages,
            time(0),
        ),
        (TOPIC_PARTICLES, "foxglove.PointCloud", 20, time(0)),
        (TOPIC_LOG, "foxglove.Log", 2, time(0)),
        (TOPIC_SCENE, "foxglove.SceneUpdate", 1, time(0)),
        (TOPIC_TF, "foxglove.FrameTransforms", STEPS as u64, time(0)),
    ];
    assert_eq!(info.channels.len(), expected.len(), "{info}");
    for (topic, schema, count, first) in expected {
        let c = info
            .channel(topic)
            .unwrap_or_else(|| panic!("{topic} in {info}"));
        assert_eq!(c.schema_name, schema);
        assert_eq!(
            (c.schema_encoding.as_str(), c.message_encoding.as_str()),
            ("protobuf", "protobuf")
        );
        assert_eq!(c.message_count, count, "{topic}");
        assert_eq!(c.first_time_ns, Some(first), "{topic}");
    }
    assert_eq!(info.channel(TOPIC_SCENE).unwrap().last_time_ns, Some(0));
    assert_eq!(
        info.channel(TOPIC_TF).unwrap().last_time_ns,
        Some(time(STEPS - 1))
    );
    assert_eq!(info.message_count, 3 * 200 + 20 + 2 + 1 + 200);
    assert_eq!(
        (info.start_time_ns, info.end_time_ns),
        (Some(0), Some(time(STEPS - 1)))
    );
    assert!((info.duration_s().unwrap() - 0.199).abs() < 1e-12);
    let run = info.metadata_record("run").unwrap();
    assert_eq!(run.entries["scene"], SCENE_TOML);
    assert_eq!(run.entries["hpgr_version"], "0.1.0");
    assert_eq!(info.attachments.len(), 1);
    assert_eq!(info.attachments[0].name, "test.toml");
    assert_eq!(info.attachments[0].media_type, "application/toml");
    assert_eq!(info.attachments[0].size_bytes, SCENE_TOML.len() as u64);

    let text = info.to_string();
    println!("{text}");
    for topic in [
        "/dem/forces",
        TOPIC_TF,
        TOPIC_PARTICLES,
        "hpgr.sensors.LoadCell",
    ] {
        assert!(text.contains(topic), "{topic} in\n{text}");
    }
    assert!(text.contains("0.000000000 s to 0.199000000 s"), "{text}");
    // The scene text is shortened to its first line and its length.
    assert!(
        text.contains(&format!(
            "scene: # HPGR test scene … (7 lines, {} bytes)",
            SCENE_TOML.len()
        )),
        "{text}"
    );
    assert!(text.contains("test.toml (application/toml"), "{text}");
}

#[test]
fn first_difference_finds_the_changed_value() {
    let a = out_path("compare_a");
    let b = out_path("compare_b");
    let c = out_path("compare_c");
    write_recording(&a, None, true);
    write_recording(&b, None, true);
    // Channel 1 (/dem/forces), step 123, field 17: a value one ulp away.
    let old = value(1, 123, 17);
    write_recording(
        &c,
        Some((1, 123, 17, f64::from_bits(old.to_bits() + 1))),
        true,
    );
    let (ra, rb, rc) = (
        read_scalar_channels(&a).unwrap(),
        read_scalar_channels(&b).unwrap(),
        read_scalar_channels(&c).unwrap(),
    );
    assert_eq!(first_difference(&ra, &rb), None);
    let d = first_difference(&ra, &rc).expect("a difference");
    println!("{d}");
    assert_eq!(d.topic, "/dem/forces");
    assert_eq!(d.kind, DifferenceKind::Value);
    assert_eq!(d.field.as_deref(), Some("f17_n"));
    assert_eq!(d.time_ns, Some(time(123)));
    assert_eq!(d.message_index, Some(123));
    assert_eq!(d.recorded_value.map(f64::to_bits), Some(old.to_bits()));
    assert_eq!(d.new_value.map(f64::to_bits), Some(old.to_bits() + 1));
    assert!(
        d.to_string().contains("/dem/forces.f17_n at 0.123000000 s"),
        "{d}"
    );

    // A missing channel and a shorter channel.
    let mut missing = ra.clone();
    missing.remove("/sensors/load_cell");
    let d = first_difference(&ra, &missing).unwrap();
    assert_eq!(
        (d.topic.as_str(), d.kind),
        ("/sensors/load_cell", DifferenceKind::MissingChannel)
    );
    let d = first_difference(&missing, &ra).unwrap();
    assert_eq!(d.kind, DifferenceKind::ExtraChannel);
    let mut shorter = ra.clone();
    let s = shorter.get_mut("/sensors/load_cell").unwrap();
    s.times_ns.pop();
    s.rows.pop();
    let d = first_difference(&ra, &shorter).unwrap();
    assert_eq!(
        d.kind,
        DifferenceKind::MessageCount {
            recorded: STEPS,
            new: STEPS - 1
        }
    );
    assert_eq!(d.time_ns, Some(time(STEPS - 1)));
    let mut renamed = ra.clone();
    renamed.get_mut("/dem/forces").unwrap().field_names[3] = "other".into();
    let d = first_difference(&ra, &renamed).unwrap();
    assert_eq!(
        (d.kind, d.field.as_deref()),
        (DifferenceKind::MissingField, Some("f3_n"))
    );
}

#[test]
fn time_going_backwards_is_refused() {
    let path = out_path("backwards");
    let mut recorder = Recorder::create(&path, &RunMetadata::new()).unwrap();
    let ch = recorder.add_scalar_channel("/a/b", &["x"]).unwrap();
    recorder.write_scalars(ch, 10, &[1.0]).unwrap();
    let error = recorder
        .write_transforms(9, &[])
        .expect_err("a time before the previous message's");
    match &error {
        RecordError::TimeWentBackwards {
            topic,
            time_ns,
            previous_topic,
            previous_ns,
            ..
        } => {
            assert_eq!((topic.as_str(), *time_ns), (TOPIC_TF, 9));
            assert_eq!((previous_topic.as_str(), *previous_ns), ("/a/b", 10));
        }
        other => panic!("{other}"),
    }
    let text = error.to_string();
    assert!(
        text.contains("/tf")
            && text.contains("/a/b")
            && text.contains("9 ns")
            && text.contains("10 ns"),
        "{text}"
    );
    assert!(text.contains("backwards.mcap"), "{text}");
    let error = recorder.write_scalars(ch, 3, &[1.0]).unwrap_err();
    assert!(
        matches!(error, RecordError::TimeWentBackwards { .. }),
        "{error}"
    );
    // Equal times are fine, and the recorder goes on.
    recorder.write_scalars(ch, 10, &[2.0]).unwrap();
    recorder
        .write_log(10, LogLevel::Error, "failed: test")
        .unwrap();
    let summary = recorder.finish().unwrap();
    assert_eq!(summary.message_count, 3);
    // The refused /tf message registered nothing with a message.
    let read = read_scalar_channels(&path).unwrap();
    assert_eq!(read["/a/b"].times_ns, vec![10, 10]);
}

#[test]
fn invalid_channels_and_messages_are_refused() {
    let path = out_path("invalid");
    let mut recorder = Recorder::create(&path, &RunMetadata::new()).unwrap();
    let bad: [(&str, &[&str]); 8] = [
        ("/a", &["1x"]),
        ("/a", &["a b"]),
        ("/a", &["x", "x"]),
        ("/a", &["gap_m", "gapM"]),
        ("/a", &[]),
        ("///", &["x"]),
        (TOPIC_TF, &["x"]),
        (TOPIC_LOG, &["x"]),
    ];
    for (topic, fields) in bad {
        let error = recorder.add_scalar_channel(topic, fields).unwrap_err();
        assert!(
            matches!(error, RecordError::InvalidChannel { .. }),
            "{error}"
        );
        assert!(error.to_string().contains(topic), "{error}");
    }
    let ch = recorder.add_scalar_channel("/a", &["x", "y"]).unwrap();
    let error = recorder.add_scalar_channel("/a", &["z"]).unwrap_err();
    assert!(error.to_string().contains("already used"), "{error}");
    // Same protobuf name from another topic: made unique.
    let other = recorder
        .add_scalar_channel("/A-", &["z".to_string()])
        .unwrap();
    let error = recorder.write_scalars(ch, 0, &[1.0]).unwrap_err();
    assert!(
        error.to_string().contains("1 values given for 2 fields"),
        "{error}"
    );
    let error = recorder
        .write_particles(0, "world", &[[0.0; 3]; 2], &[0.1])
        .unwrap_err();
    assert!(error.to_string().contains(TOPIC_PARTICLES), "{error}");
    recorder.write_scalars(other, 0, &[1.0]).unwrap();
    recorder.finish().unwrap();
    let read = read_scalar_channels(&path).unwrap();
    assert_eq!(read["/a"].message_type, "hpgr.A");
    assert_eq!(read["/A-"].message_type, "hpgr.A_2");
    assert!(read["/a"].times_ns.is_empty());
}

/// Every message of a (possibly cut) file that mcap's streaming reader reads before the cut:
/// (topic, log time).
fn stream_messages(bytes: &[u8]) -> (Vec<(String, u64)>, bool) {
    let mut messages = Vec::new();
    let mut complete = true;
    for message in mcap::MessageStream::new(bytes).unwrap() {
        match message {
            Ok(m) => messages.push((m.channel.topic.clone(), m.log_time)),
            Err(_) => {
                complete = false;
                break;
            }
        }
    }
    (messages, complete)
}

#[test]
fn an_unfinished_file_is_readable_up_to_the_cut() {
    // A finished file, cut at several lengths.
    let path = out_path("full_for_cut");
    let expected = write_recording(&path, None, true);
    let bytes = std::fs::read(&path).unwrap();
    let (all, complete) = stream_messages(&bytes);
    assert!(complete);
    assert_eq!(all.len(), 3 * 200 + 20 + 2 + 1 + 200);
    // Cut inside the first chunk, just after it, inside the last chunk, just after it, and
    // inside the summary section.
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let chunks = &summary.chunk_indexes;
    assert!(chunks.len() >= 2, "{chunks:?}");
    let (first, last) = (&chunks[0], &chunks[chunks.len() - 1]);
    let end_of = |c: &mcap::records::ChunkIndex| (c.chunk_start_offset + c.chunk_length) as usize;
    let cuts = [
        (first.chunk_start_offset as usize + 100, Some(0)),
        (end_of(first) + 5, None),
        (last.chunk_start_offset as usize + 100, None),
        (end_of(last) + 5, Some(all.len())),
        (bytes.len() - 10, Some(all.len())),
    ];
    let mut previous_count = 0;
    for (i, (cut_len, count)) in cuts.into_iter().enumerate() {
        let cut = out_path(&format!("cut_{i}"));
        std::fs::write(&cut, &bytes[..cut_len]).unwrap();
        let (messages, complete) = stream_messages(&bytes[..cut_len]);
        assert!(!complete);
        if let Some(count) = count {
            assert_eq!(messages.len(), count, "cut {i} at {cut_len}");
        } else {
            // The first chunk is whole; a chunk that is cut is lost whole.
            assert!(
                !messages.is_empty() && messages.len() >= previous_count,
                "cut {i} at {cut_len}"
            );
        }
        previous_count = messages.len();
        assert_eq!(&all[..messages.len()], &messages[..], "a prefix");

        let info = info(&cut).unwrap();
        assert!(!info.finished && !info.from_summary, "{info}");
        assert_eq!(info.message_count as usize, messages.len(), "{info}");
        assert!(
            info.note.as_deref().unwrap().contains("not finished"),
            "{info}"
        );
        assert!(info.to_string().contains("NOT FINISHED"));
        assert_eq!(
            info.metadata_record("run").unwrap().entries["scene"],
            SCENE_TOML
        );
        assert_eq!(info.attachments.len(), 1);

        let read = read_scalar_channels(&cut).unwrap();
        for (topic, (_, times, rows)) in &expected {
            let Some(series) = read.get(topic) else {
                continue;
            };
            let n = series.times_ns.len();
            assert_eq!(&series.times_ns[..], &times[..n]);
            assert_eq!(bits(&series.rows), bits(&rows[..n]));
        }
    }

    // A recorder that is flushed and then abandoned (the process dies): no summary, every
    // message before the flush readable.
    let path = out_path("abandoned");
    write_recording(&path, None, false);
    let bytes = std::fs::read(&path).unwrap();
    let (messages, complete) = stream_messages(&bytes);
    assert!(!complete, "no footer");
    assert_eq!(messages, all);
    let info = info(&path).unwrap();
    assert!(!info.finished);
    assert_eq!(info.message_count as usize, all.len());
    assert_eq!(
        read_scalar_channels(&path).unwrap()["/dem/forces"]
            .times_ns
            .len(),
        STEPS
    );
}

#[test]
fn a_dropped_recorder_still_finishes_its_file() {
    let path = out_path("dropped");
    {
        let mut recorder = Recorder::create(&path, &metadata()).unwrap();
        recorder.write_log(5, LogLevel::Fatal, "panic").unwrap();
    }
    let info = info(&path).unwrap();
    assert!(info.finished && info.from_summary, "{info}");
    assert_eq!(info.channel(TOPIC_LOG).unwrap().message_count, 1);
}

#[test]
fn the_python_readers_accept_the_recording() {
    let path = out_path("python");
    write_recording(&path, None, true);
    let path_str = path.to_str().unwrap();
    let mut args = vec![path_str];
    let topics: Vec<&str> = scalar_layout().iter().map(|(t, _)| *t).collect();
    for topic in topics
        .iter()
        .copied()
        .chain([TOPIC_TF, TOPIC_SCENE, TOPIC_PARTICLES, TOPIC_LOG])
    {
        args.push("--expect-topic");
        args.push(topic);
    }
    let Some(output) = common::run_python_checker(&args) else {
        return;
    };
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    println!("{stdout}{stderr}");
    assert!(
        output.status.success(),
        "check_mcap.py failed:\n{stdout}\n{stderr}"
    );
    assert!(stdout.contains("check_mcap: OK"), "{stdout}");
    assert!(
        stdout.contains("/dem/particles: foxglove.PointCloud, 20 messages"),
        "{stdout}"
    );

    // And it refuses a cut file and a missing topic.
    let bytes = std::fs::read(&path).unwrap();
    let cut = out_path("python_cut");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let output = common::run_python_checker(&[cut.to_str().unwrap()]).unwrap();
    assert_eq!(output.status.code(), Some(1), "{output:?}");
    let output = common::run_python_checker(&[path_str, "--expect-topic", "/nothing"]).unwrap();
    assert_eq!(output.status.code(), Some(1), "{output:?}");
    assert!(String::from_utf8_lossy(&output.stderr).contains("/nothing"));
}

#[test]
fn the_python_checker_catches_bad_files() {
    use foxglove::Encode;
    // A file written with the raw MCAP writer, wrong on purpose: a log time going back, a publish
    // time that is not the log time, a foxglove.Log that does not parse, and a scalar message
    // without its second field.
    let path = out_path("python_bad");
    let mut writer = mcap::Writer::new(std::io::BufWriter::new(
        std::fs::File::create(&path).unwrap(),
    ))
    .unwrap();
    let schema = foxglove::messages::Log::get_schema().unwrap();
    let log_schema = writer
        .add_schema(&schema.name, &schema.encoding, &schema.data)
        .unwrap();
    let log = writer
        .add_channel(log_schema, "/log", "protobuf", &BTreeMap::new())
        .unwrap();
    // A good scalar schema, from a real recording.
    let good = out_path("python_bad_source");
    let mut recorder = Recorder::create(&good, &RunMetadata::new()).unwrap();
    recorder.add_scalar_channel("/s", &["a", "b"]).unwrap();
    recorder.finish().unwrap();
    let good_bytes = std::fs::read(&good).unwrap();
    let summary = mcap::Summary::read(&good_bytes).unwrap().unwrap();
    let s = summary.channels.values().next().unwrap();
    let scalar_schema = s.schema.as_ref().unwrap();
    let scalar_schema = writer
        .add_schema(&scalar_schema.name, "protobuf", &scalar_schema.data)
        .unwrap();
    let scalars = writer
        .add_channel(scalar_schema, "/s", "protobuf", &s.metadata)
        .unwrap();
    let header = |channel_id, sequence, log_time, publish_time| mcap::records::MessageHeader {
        channel_id,
        sequence,
        log_time,
        publish_time,
    };
    let mut field_a = vec![0x09];
    field_a.extend_from_slice(&1.0f64.to_le_bytes());
    writer
        .write_to_known_channel(&header(scalars, 0, 10, 10), &field_a)
        .unwrap();
    writer
        .write_to_known_channel(&header(log, 0, 5, 6), &[0x0a, 0xff, 0x01])
        .unwrap();
    writer.finish().unwrap();
    drop(writer);

    let Some(output) = common::run_python_checker(&[path.to_str().unwrap()]) else {
        return;
    };
    let stderr = String::from_utf8_lossy(&output.stderr);
    println!("{stderr}");
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    for expected in [
        "log time 5 ns is before 10 ns",
        "publish time 6 ns is not the log time 5 ns",
        "/log message 0",
        "/s message 0",
    ] {
        assert!(stderr.contains(expected), "{expected:?} in\n{stderr}");
    }
}

/// Particle snapshots read back as written (to `float32`), those in the time range only.
#[test]
fn particle_snapshots_read_back() {
    let path = out_path("particles");
    let mut recorder = Recorder::create(&path, &metadata()).unwrap();
    let snapshot = |k: u64| -> (Vec<[f64; 3]>, Vec<f64>) {
        let centres = (0..1000)
            .map(|i| [i as f64 * 1e-3, k as f64 * 0.1, -(i as f64) * 2e-4])
            .collect();
        (centres, (0..1000).map(|i| 1e-3 + i as f64 * 1e-6).collect())
    };
    for k in 0..4u64 {
        let (c, r) = snapshot(k);
        recorder
            .write_particles(k * 50_000_000, "world", &c, &r)
            .unwrap();
    }
    recorder.finish().unwrap();
    let read = read_particle_snapshots(&path, 50_000_000, 100_000_000).unwrap();
    assert_eq!(read.len(), 2);
    for (s, k) in read.iter().zip(1..) {
        assert_eq!(s.time_ns, k * 50_000_000);
        let (c, r) = snapshot(k);
        let as_f32 = |v: f64| f64::from(v as f32);
        assert_eq!(
            s.centres_m,
            c.iter().map(|p| p.map(as_f32)).collect::<Vec<_>>()
        );
        assert_eq!(s.radii_m, r.iter().map(|&v| as_f32(v)).collect::<Vec<_>>());
    }
}
