//! A run recorded in parts: the recordings of a run and of each resumption of it from a
//! checkpoint (`hpgr run --resume`), read back as the one run they record.
//!
//! Part k + 1 takes over at its first message's time, the checkpoint's (a resumed run records
//! the scene, the transforms and a particle snapshot when it starts). What part k recorded from
//! then on is left out: a part whose process was killed after its last checkpoint recorded
//! steps that the next part ran again. At the seam itself the later part's message wins where
//! both have one on a channel.

use std::collections::BTreeMap;
use std::path::Path;

use super::info::seconds;
use super::{
    info, read_particle_snapshots, read_scalar_channels, ParticleSnapshot, RecordError,
    RecordingInfo, ScalarSeries, RESUMED_FROM_KEY, RUN_METADATA_NAME, SCENE_KEY,
};
use crate::scene::SceneDifference;

/// The recordings of one run's parts, in the order they ran, checked to follow each other.
#[derive(Debug, Clone)]
pub struct RunParts {
    /// Each part's recording.
    infos: Vec<RecordingInfo>,
    /// The time each part after the first takes over from the one before (its first
    /// message's), ns.
    takeover_ns: Vec<u64>,
}

impl RunParts {
    /// Opens the recordings at `paths`, the parts of one run in the order they ran; one
    /// recording is a run in one part. Each part after the first must be a resumed run's
    /// (`resumed_from` in its run metadata) of the same scene (as TOML), starting after the
    /// part before starts and no later than it ends, so that no stretch of the run is missing.
    /// A part that was not finished (its process killed) holds every step up to its last
    /// checkpoint, since a run flushes its recording before each checkpoint it writes.
    ///
    /// # Panics
    ///
    /// If `paths` is empty.
    pub fn open(paths: &[impl AsRef<Path>]) -> Result<Self, RecordError> {
        assert!(!paths.is_empty(), "a run has at least one part");
        let infos = paths
            .iter()
            .map(|p| info(p.as_ref()))
            .collect::<Result<Vec<_>, _>>()?;
        let scene = |i: &RecordingInfo| {
            i.metadata_record(RUN_METADATA_NAME)
                .and_then(|run| run.entries.get(SCENE_KEY))
                .cloned()
                .unwrap_or_default()
        };
        let mut takeover_ns = Vec::with_capacity(infos.len() - 1);
        for pair in infos.windows(2) {
            let (before, part) = (&pair[0], &pair[1]);
            let refuse = |reason: String| {
                Err(RecordError::format(
                    &part.path,
                    format!(
                        "cannot follow {} as the next part of its run: {reason}",
                        before.path.display()
                    ),
                ))
            };
            let resumed = part
                .metadata_record(RUN_METADATA_NAME)
                .is_some_and(|run| run.entries.contains_key(RESUMED_FROM_KEY));
            if !resumed {
                return refuse(format!(
                    "it is not a resumed run's recording (its {RUN_METADATA_NAME:?} metadata has \
                     no {RESUMED_FROM_KEY}); give the parts in the order they ran"
                ));
            }
            if let Some(d) = SceneDifference::between(&scene(before), &scene(part)) {
                return refuse(format!(
                    "it records another scene: line {} of the scenes written as TOML is {} \
                     there and {} here",
                    d.line,
                    d.first_line(),
                    d.second_line()
                ));
            }
            let Some(start_ns) = part.start_time_ns else {
                return refuse("it has no messages".into());
            };
            let (Some(before_start_ns), Some(before_end_ns)) =
                (before.start_time_ns, before.end_time_ns)
            else {
                return refuse("the part before has no messages".into());
            };
            if start_ns <= before_start_ns {
                return refuse(format!(
                    "it starts at {} s, not after the part before starts ({} s); give the parts \
                     in the order they ran",
                    seconds(start_ns),
                    seconds(before_start_ns)
                ));
            }
            if before_end_ns < start_ns {
                let (cut, why) = if before.finished {
                    ("", "")
                } else {
                    (
                        " (it was not finished)",
                        ", or was its process killed before it recorded them, by a build that \
                         did not flush its recording at each checkpoint",
                    )
                };
                return refuse(format!(
                    "the part before is recorded to {} s{cut} and this one starts at {} s: the \
                     steps between are in neither (was a part left out{why}?)",
                    seconds(before_end_ns),
                    seconds(start_ns),
                ));
            }
            takeover_ns.push(start_ns);
        }
        Ok(RunParts { infos, takeover_ns })
    }

    /// The last part's recording: with the run finished, its machine summary is the whole
    /// run's.
    pub fn last(&self) -> &RecordingInfo {
        self.infos.last().expect("a run has at least one part")
    }

    /// How many parts the run was recorded in.
    pub fn part_count(&self) -> usize {
        self.infos.len()
    }

    /// The parts' file names, joined by " + " (for titles and messages).
    pub fn file_names(&self) -> String {
        let names: Vec<String> = self
            .infos
            .iter()
            .map(|i| {
                i.path.file_name().map_or_else(
                    || i.path.display().to_string(),
                    |n| n.to_string_lossy().into_owned(),
                )
            })
            .collect();
        names.join(" + ")
    }

    /// Every scalar channel of the run, each part's messages up to where the next part takes
    /// over, keyed by topic (see [`read_scalar_channels`]). A channel must have the same
    /// message type and fields in every part that records it.
    pub fn scalar_channels(&self) -> Result<BTreeMap<String, ScalarSeries>, RecordError> {
        let mut run = read_scalar_channels(&self.infos[0].path)?;
        for (part, &takeover_ns) in self.infos[1..].iter().zip(&self.takeover_ns) {
            let next = read_scalar_channels(&part.path)?;
            for (topic, series) in &mut run {
                let next_first_ns = next.get(topic).and_then(|s| s.times_ns.first().copied());
                let kept = series
                    .times_ns
                    .iter()
                    .take_while(|&&t| kept_before_takeover(t, takeover_ns, next_first_ns))
                    .count();
                series.times_ns.truncate(kept);
                series.rows.truncate(kept);
            }
            for (topic, series) in next {
                let Some(earlier) = run.get_mut(&topic) else {
                    run.insert(topic, series);
                    continue;
                };
                if earlier.message_type != series.message_type
                    || earlier.field_names != series.field_names
                {
                    return Err(RecordError::Decode {
                        path: part.path.clone(),
                        topic,
                        reason: format!(
                            "the channel's message type or fields differ from the part before's \
                             ({} with {} fields there, {} with {} here)",
                            earlier.message_type,
                            earlier.field_names.len(),
                            series.message_type,
                            series.field_names.len()
                        ),
                    });
                }
                earlier.times_ns.extend(series.times_ns);
                earlier.rows.extend(series.rows);
            }
        }
        Ok(run)
    }

    /// The run's particle snapshots whose log time lies in `[from_ns, to_ns]`, each part's up
    /// to where the next part takes over (see [`read_particle_snapshots`]). They include the
    /// snapshot that each resumed part records when it starts.
    pub fn particle_snapshots(
        &self,
        from_ns: u64,
        to_ns: u64,
    ) -> Result<Vec<ParticleSnapshot>, RecordError> {
        // Each part's up to its successor's takeover only, so that what the next part ran
        // again is not decoded.
        let per_part = self
            .infos
            .iter()
            .enumerate()
            .map(|(k, i)| {
                let until_ns = self.takeover_ns.get(k).map_or(to_ns, |&t| t.min(to_ns));
                read_particle_snapshots(&i.path, from_ns, until_ns)
            })
            .collect::<Result<Vec<_>, _>>()?;
        let mut run = Vec::new();
        for (k, snapshots) in per_part.iter().enumerate() {
            let takeover_ns = self.takeover_ns.get(k).copied();
            let next_first_ns = per_part
                .get(k + 1)
                .and_then(|s| s.first())
                .map(|s| s.time_ns);
            run.extend(
                snapshots
                    .iter()
                    .filter(|s| {
                        takeover_ns
                            .is_none_or(|t| kept_before_takeover(s.time_ns, t, next_first_ns))
                    })
                    .cloned(),
            );
        }
        Ok(run)
    }
}

/// Whether a part keeps its message at `time_ns` on a channel when the next part takes over at
/// `takeover_ns` and records its first message on that channel at `next_first_ns`: before the
/// takeover always, at it only when the next part has none there.
fn kept_before_takeover(time_ns: u64, takeover_ns: u64, next_first_ns: Option<u64>) -> bool {
    time_ns < takeover_ns || (time_ns == takeover_ns && next_first_ns != Some(takeover_ns))
}

#[cfg(test)]
mod tests {
    use std::path::PathBuf;

    use super::*;
    use crate::record::{Recorder, RunMetadata};

    const SCENE: &str = "# the scene\n[simulation]\nduration_s = 1.0\n";

    /// A fresh folder for one test.
    fn test_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("hpgr-parts-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// The recording, finished, as a run that completed or was stopped leaves it.
    fn finished((path, recorder): (PathBuf, Recorder)) -> PathBuf {
        recorder.finish().unwrap();
        path
    }

    /// The recording as a killed run leaves it: flushed as at a checkpoint, never finished.
    fn killed((path, mut recorder): (PathBuf, Recorder)) -> PathBuf {
        recorder.flush().unwrap();
        // Not dropped: its drop would finish the file.
        std::mem::forget(recorder);
        path
    }

    /// Starts recording `file` in `dir`: the run metadata with `scene` (and `resumed_from` when
    /// `resumed`), and on channel `/x` with `fields` one message per ms over `from_ms..to_ms`,
    /// its values the time in ms plus 1000 × the place of the file name's first letter in the
    /// alphabet (a: 0, b: 1000…), to tell the parts apart.
    fn recording(
        dir: &Path,
        file: &str,
        scene: &str,
        resumed: bool,
        fields: &[&str],
        from_ms: u64,
        to_ms: u64,
    ) -> (PathBuf, Recorder) {
        let path = dir.join(file);
        let mut metadata = RunMetadata::new();
        metadata.insert(SCENE_KEY, scene);
        if resumed {
            metadata.insert(
                RESUMED_FROM_KEY,
                format!("c.ckpt at t = {} s", from_ms as f64 * 1e-3),
            );
        }
        let mut recorder = Recorder::create(&path, &metadata).unwrap();
        let channel = recorder.add_scalar_channel("/x", fields).unwrap();
        let tag = f64::from(file.as_bytes()[0] - b'a') * 1000.0;
        for ms in from_ms..to_ms {
            let values = vec![tag + ms as f64; fields.len()];
            recorder
                .write_scalars(channel, ms * 1_000_000, &values)
                .unwrap();
        }
        (path, recorder)
    }

    #[test]
    fn parts_join_at_each_takeover_the_later_part_winning_at_the_seam() {
        let dir = test_dir("join");
        let a = finished(recording(&dir, "a.mcap", SCENE, false, &["v"], 0, 10));
        // Resumed at 6 ms (a ran on to 9 ms, as a process killed after its checkpoint).
        let b = finished(recording(&dir, "b.mcap", SCENE, true, &["v"], 6, 12));
        // Resumed at 11 ms, b's last message: c's wins. Its scene has another comment, the
        // same TOML.
        let c = finished(recording(
            &dir,
            "c.mcap",
            &SCENE.replace("the scene", "same"),
            true,
            &["v"],
            11,
            15,
        ));
        let run = RunParts::open(&[&a, &b, &c]).unwrap();
        assert_eq!(run.part_count(), 3);
        assert_eq!(run.file_names(), "a.mcap + b.mcap + c.mcap");
        let x = &run.scalar_channels().unwrap()["/x"];
        let ms: Vec<u64> = (0..15).collect();
        assert_eq!(
            x.times_ns,
            ms.iter().map(|m| m * 1_000_000).collect::<Vec<_>>()
        );
        let part_tag = |m: u64| match m {
            0..6 => 0.0,
            6..11 => 1000.0,
            _ => 2000.0,
        };
        let expected: Vec<f64> = ms.iter().map(|&m| part_tag(m) + m as f64).collect();
        assert_eq!(x.column("v").unwrap(), expected);
        // One part is the recording as it is.
        let alone = RunParts::open(&[&a]).unwrap().scalar_channels().unwrap();
        assert_eq!(alone, read_scalar_channels(&a).unwrap());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_killed_part_flushed_at_its_checkpoint_is_followed_by_its_resumption() {
        let dir = test_dir("killed");
        // Killed after its checkpoint at 6 ms, its messages to 6 ms flushed.
        let a = killed(recording(&dir, "a.mcap", SCENE, false, &["v"], 0, 7));
        let b = finished(recording(&dir, "b.mcap", SCENE, true, &["v"], 6, 12));
        assert!(!info(&a).unwrap().finished);
        let x = &RunParts::open(&[&a, &b])
            .unwrap()
            .scalar_channels()
            .unwrap()["/x"];
        let expected: Vec<f64> = (0..12)
            .map(|m| if m < 6 { m } else { 1000 + m } as f64)
            .collect();
        assert_eq!(x.column("v").unwrap(), expected);
        // Killed at 5 ms, before its flush at the checkpoint that b resumed from.
        let cut = killed(recording(&dir, "cut.mcap", SCENE, false, &["v"], 0, 6));
        let e = RunParts::open(&[&cut, &b]).unwrap_err().to_string();
        assert!(
            e.contains("recorded to 0.005000000 s (it was not finished)") && e.contains("killed"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn parts_that_do_not_follow_each_other_are_refused_saying_why() {
        let dir = test_dir("refused");
        let a = finished(recording(&dir, "a.mcap", SCENE, false, &["v"], 0, 10));
        let b = finished(recording(&dir, "b.mcap", SCENE, true, &["v"], 6, 12));
        let refused = |paths: &[&PathBuf]| RunParts::open(paths).unwrap_err().to_string();
        let e = refused(&[&b, &a]);
        assert!(
            e.contains("a.mcap") && e.contains("not a resumed run's"),
            "{e}"
        );
        let e = refused(&[&b, &b]);
        assert!(e.contains("not after the part before starts"), "{e}");
        let late = finished(recording(&dir, "late.mcap", SCENE, true, &["v"], 11, 20));
        let e = refused(&[&a, &late]);
        assert!(
            e.contains("late.mcap") && e.contains("a.mcap") && e.contains("in neither"),
            "{e}"
        );
        let other = finished(recording(
            &dir,
            "other.mcap",
            &SCENE.replace("1.0", "2.0"),
            true,
            &["v"],
            6,
            12,
        ));
        let e = refused(&[&a, &other]);
        assert!(
            e.contains("another scene") && e.contains("`duration_s = 2.0`"),
            "{e}"
        );
        // A channel with other fields in a later part.
        let fields = finished(recording(
            &dir,
            "fields.mcap",
            SCENE,
            true,
            &["v", "w"],
            6,
            12,
        ));
        let run = RunParts::open(&[&a, &fields]).unwrap();
        let e = run.scalar_channels().unwrap_err().to_string();
        assert!(
            e.contains("fields.mcap") && e.contains("/x") && e.contains("differ"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
