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

use super::{
    info, read_particle_snapshots, read_scalar_channels, ParticleSnapshot, RecordError,
    RecordingInfo, ScalarSeries, RESUMED_FROM_KEY, RUN_METADATA_NAME, SCENE_KEY,
};

/// The recordings of one run's parts, in the order they ran, checked to follow each other.
#[derive(Debug, Clone)]
pub struct RunParts {
    /// Each part's recording.
    infos: Vec<RecordingInfo>,
    /// The time each part after the first takes over from the one before, ns (its first
    /// message's).
    takeover_ns: Vec<u64>,
}

impl RunParts {
    /// Opens the recordings at `paths`, the parts of one run in the order they ran. Each part
    /// after the first must be a resumed run's (`resumed_from` in its run metadata) of the same
    /// scene, taking over after the part before starts and no later than it ends, so that no
    /// stretch of the run is missing.
    pub fn open(paths: &[impl AsRef<Path>]) -> Result<Self, RecordError> {
        if paths.is_empty() {
            return Err(RecordError::format(
                Path::new(""),
                "no recording given: a run needs at least one",
            ));
        }
        let infos = paths
            .iter()
            .map(|p| info(p.as_ref()))
            .collect::<Result<Vec<_>, _>>()?;
        let scene = |i: &RecordingInfo| {
            i.metadata_record(RUN_METADATA_NAME)
                .and_then(|run| run.entries.get(SCENE_KEY))
                .cloned()
        };
        let mut takeover_ns = Vec::with_capacity(infos.len().saturating_sub(1));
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
            if scene(part) != scene(before) {
                return refuse("it records another scene".into());
            }
            let Some(start_ns) = part.start_time_ns else {
                return refuse("it has no messages".into());
            };
            let seconds = |ns: u64| format!("{:.9} s", ns as f64 * 1e-9);
            match (before.start_time_ns, before.end_time_ns) {
                (Some(from), _) if start_ns <= from => {
                    return refuse(format!(
                        "it starts at {}, not after the part before starts ({}); give the \
                         parts in the order they ran",
                        seconds(start_ns),
                        seconds(from)
                    ))
                }
                (Some(_), Some(to)) if to < start_ns => {
                    return refuse(format!(
                        "the part before is recorded to {} only and this one starts at {}: \
                         the steps between are in neither (was a part left out, or was the \
                         process before killed before it recorded them?)",
                        seconds(to),
                        seconds(start_ns)
                    ))
                }
                (None, _) | (_, None) => return refuse("the part before has no messages".into()),
                _ => {}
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

    /// Each part's recording, in the order they ran.
    pub fn parts(&self) -> &[RecordingInfo] {
        &self.infos
    }

    /// The parts' file names, joined by " + " (for titles and messages).
    pub fn name(&self) -> String {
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
                let next_first = next.get(topic).and_then(|s| s.times_ns.first().copied());
                let kept = series
                    .times_ns
                    .iter()
                    .take_while(|&&t| kept_before_takeover(t, takeover_ns, next_first))
                    .count();
                series.times_ns.truncate(kept);
                series.rows.truncate(kept);
            }
            for (topic, series) in next {
                match run.get_mut(&topic) {
                    None => {
                        run.insert(topic, series);
                    }
                    Some(earlier) => {
                        if earlier.message_type != series.message_type
                            || earlier.field_names != series.field_names
                        {
                            return Err(RecordError::Decode {
                                path: part.path.clone(),
                                topic,
                                reason: format!(
                                    "the channel's message type or fields differ from the part \
                                     before's ({} with {} fields, here {} with {})",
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
        let per_part = self
            .infos
            .iter()
            .map(|i| read_particle_snapshots(&i.path, from_ns, to_ns))
            .collect::<Result<Vec<_>, _>>()?;
        let mut run = Vec::new();
        for (k, snapshots) in per_part.iter().enumerate() {
            let takeover = self.takeover_ns.get(k).copied();
            let next_first = per_part
                .get(k + 1)
                .and_then(|s| s.first())
                .map(|s| s.time_ns);
            run.extend(
                snapshots
                    .iter()
                    .filter(|s| {
                        takeover.is_none_or(|t| kept_before_takeover(s.time_ns, t, next_first))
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
