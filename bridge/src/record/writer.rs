//! [`Recorder`]: writes one run's MCAP file.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use foxglove::messages::{
    packed_element_field::NumericType, FrameTransform, FrameTransforms, Log, PackedElementField,
    PointCloud, Pose, Quaternion, SceneUpdate, Timestamp, Vector3,
};
use foxglove::Encode;
use mcap::records::MessageHeader;

use super::error::RecordError;
use super::scalar;

/// Target uncompressed size of one chunk, bytes. Small, so that a killed run loses little: the
/// chunk in progress is only in memory until it is full (or [`Recorder::flush`] is called).
pub const CHUNK_SIZE_BYTES: u64 = 256 * 1024;

/// Name of the MCAP Metadata record that holds [`RunMetadata::entries`].
pub const RUN_METADATA_NAME: &str = "run";

/// The key, in the [`RUN_METADATA_NAME`] record, of the scene as it ran (TOML, overrides
/// applied).
pub const SCENE_KEY: &str = "scene";

/// The key, in the [`RUN_METADATA_NAME`] record of a run resumed from a checkpoint, of the
/// checkpoint and its time (`FILE at t = T s`); the run's first message is at that time.
pub const RESUMED_FROM_KEY: &str = "resumed_from";

/// Topic of the `foxglove.FrameTransforms` messages written by [`Recorder::write_transforms`].
pub const TOPIC_TF: &str = "/tf";
/// Topic of the `foxglove.SceneUpdate` messages written by [`Recorder::write_scene`].
pub const TOPIC_SCENE: &str = "/scene";
/// Topic of the `foxglove.PointCloud` messages written by [`Recorder::write_particles`].
pub const TOPIC_PARTICLES: &str = "/dem/particles";
/// Topic of the `foxglove.Log` messages written by [`Recorder::write_log`].
pub const TOPIC_LOG: &str = "/log";

/// Channel metadata key that marks the recorder's scalar channels.
pub const SCALAR_CHANNEL_KIND_KEY: &str = "hpgr.channel_kind";
/// Value of [`SCALAR_CHANNEL_KIND_KEY`] on scalar channels.
pub const SCALAR_CHANNEL_KIND: &str = "scalars";

/// The severity of a [`Recorder::write_log`] message (Foxglove's `foxglove.Log.Level`).
pub use foxglove::messages::log::Level as LogLevel;

/// Name written into the MCAP header's `library` field.
const LIBRARY: &str = concat!("hpgr-cosim/", env!("CARGO_PKG_VERSION"));

/// What a run records about itself at the start of its file.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RunMetadata {
    /// Key/value pairs of the Metadata record named [`RUN_METADATA_NAME`]: the resolved scene, the
    /// versions, the command line… (text, any length).
    pub entries: BTreeMap<String, String>,
    /// Files attached to the recording, e.g. the scene file.
    pub attachments: Vec<RunAttachment>,
}

impl RunMetadata {
    /// Empty metadata.
    pub fn new() -> Self {
        Self::default()
    }

    /// Sets the entry `key` to `value` (replacing an earlier value).
    pub fn insert(&mut self, key: impl Into<String>, value: impl Into<String>) -> &mut Self {
        self.entries.insert(key.into(), value.into());
        self
    }

    /// Adds an attachment: its `name` (e.g. the scene's file name), its media type (e.g.
    /// `application/toml`) and its bytes.
    pub fn attach(
        &mut self,
        name: impl Into<String>,
        media_type: impl Into<String>,
        data: impl Into<Vec<u8>>,
    ) -> &mut Self {
        self.attachments.push(RunAttachment {
            name: name.into(),
            media_type: media_type.into(),
            data: data.into(),
        });
        self
    }
}

/// A file attached to a recording (an MCAP Attachment record).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunAttachment {
    /// The attachment's name, e.g. `scene.toml`.
    pub name: String,
    /// Its media type, e.g. `application/toml`.
    pub media_type: String,
    /// Its content.
    pub data: Vec<u8>,
}

/// A handle to a scalar channel of one [`Recorder`], returned by
/// [`Recorder::add_scalar_channel`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ScalarChannel(usize);

/// One coordinate frame's pose relative to its parent, for [`Recorder::write_transforms`].
#[derive(Debug, Clone, PartialEq)]
pub struct Transform {
    /// The parent frame's id, e.g. `world`.
    pub parent: String,
    /// The child frame's id, e.g. `floating_roll`.
    pub child: String,
    /// Position of the child frame's origin in the parent frame, m.
    pub translation_m: [f64; 3],
    /// Orientation of the child frame in the parent frame, unit quaternion (x, y, z, w).
    pub rotation_xyzw: [f64; 4],
}

/// What [`Recorder::finish`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordSummary {
    /// The recording.
    pub path: PathBuf,
    /// Messages written, all channels.
    pub message_count: u64,
    /// Messages written per topic (topics with no message are listed with 0).
    pub messages_per_topic: BTreeMap<String, u64>,
    /// Chunks written.
    pub chunk_count: u32,
    /// Log time of the first message, ns; `None` without messages.
    pub start_time_ns: Option<u64>,
    /// Log time of the last message, ns; `None` without messages.
    pub end_time_ns: Option<u64>,
    /// Size of the finished file, bytes.
    pub file_size_bytes: u64,
}

/// A registered scalar channel.
#[derive(Debug)]
struct ScalarState {
    channel_id: u16,
    topic: String,
    field_count: usize,
}

/// A lazily registered well-known channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum WellKnown {
    Tf,
    Scene,
    Particles,
    Log,
}

impl WellKnown {
    const ALL: [WellKnown; 4] = [Self::Tf, Self::Scene, Self::Particles, Self::Log];

    fn topic(self) -> &'static str {
        match self {
            Self::Tf => TOPIC_TF,
            Self::Scene => TOPIC_SCENE,
            Self::Particles => TOPIC_PARTICLES,
            Self::Log => TOPIC_LOG,
        }
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// Writes one run's MCAP file: scalar channels, Foxglove transforms, scene, particles and log.
///
/// Times are simulated time in integer nanoseconds and must never decrease across channels.
/// Call [`Recorder::finish`] at the end of every run, failed runs included (after
/// [`Recorder::write_log`] with the error); see the [module docs](super) for what is left when it
/// is not called.
pub struct Recorder {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    /// Topic of each channel id.
    topics: HashMap<u16, String>,
    /// Topics taken, scalar and well-known.
    used_topics: HashSet<String>,
    /// Full protobuf names of the scalar messages, kept unique.
    used_message_names: HashSet<String>,
    scalars: Vec<ScalarState>,
    well_known: [Option<u16>; 4],
    /// Next sequence number per channel id.
    sequences: HashMap<u16, u32>,
    /// Log time and channel id of the last message written.
    last: Option<(u64, u16)>,
    buf: Vec<u8>,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("path", &self.path)
            .field("topics", &self.used_topics)
            .field("last", &self.last)
            .finish_non_exhaustive()
    }
}

impl Recorder {
    /// Creates (or truncates) the recording at `path` and writes the header, the Metadata record
    /// [`RUN_METADATA_NAME`] with `metadata.entries` and the attachments, before any schema.
    /// Chunks are zstd-compressed, [`CHUNK_SIZE_BYTES`] each (uncompressed); the profile is empty.
    pub fn create(path: &Path, metadata: &RunMetadata) -> Result<Recorder, RecordError> {
        let file =
            File::create(path).map_err(|e| RecordError::io(path, "creating the recording", e))?;
        let options = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(CHUNK_SIZE_BYTES))
            // Chunks are built in memory and written whole, so a killed run leaves no half-written
            // chunk (with placeholder lengths) in the file, only complete records and at most one
            // cut record at its end.
            .disable_seeking(true)
            // The co-simulation has the cores; one compression thread keeps the output the same
            // from machine to machine.
            .compression_threads(0)
            .profile("")
            .library(LIBRARY);
        let mut writer = options
            .create(BufWriter::new(file))
            .map_err(|e| RecordError::mcap(path, "writing the MCAP header", e))?;
        writer
            .write_metadata(&mcap::records::Metadata {
                name: RUN_METADATA_NAME.to_string(),
                metadata: metadata.entries.clone(),
            })
            .map_err(|e| RecordError::mcap(path, "writing the run metadata", e))?;
        for attachment in &metadata.attachments {
            writer
                .attach(&mcap::Attachment {
                    log_time: 0,
                    create_time: 0,
                    name: attachment.name.clone(),
                    media_type: attachment.media_type.clone(),
                    data: std::borrow::Cow::Borrowed(&attachment.data),
                })
                .map_err(|e| {
                    RecordError::mcap(
                        path,
                        format!("writing the attachment {:?}", attachment.name),
                        e,
                    )
                })?;
        }
        Ok(Recorder {
            path: path.to_path_buf(),
            writer,
            topics: HashMap::new(),
            used_topics: HashSet::new(),
            used_message_names: HashSet::new(),
            scalars: Vec::new(),
            well_known: [None; 4],
            sequences: HashMap::new(),
            last: None,
            buf: Vec::with_capacity(1024),
        })
    }

    /// The recording's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Adds a scalar channel on `topic` with one `double` field per name in `field_names`
    /// (numbered 1..n in this order), plottable by name in Foxglove. The message type's full
    /// name comes from the topic (`/mbd/floating_roll/outputs` → `hpgr.mbd.floating_roll.Outputs`;
    /// characters a protobuf name cannot hold become `_`, package segments are lower-cased, and a
    /// name already used gets `_2`, `_3`… appended).
    ///
    /// Errors: a topic already used (by a scalar channel or by [`TOPIC_TF`], [`TOPIC_SCENE`],
    /// [`TOPIC_PARTICLES`], [`TOPIC_LOG`]), a topic without a name, no field, a field name that
    /// is not a protobuf identifier, or two fields with the same name (or the same protobuf JSON
    /// name, like `gap_m` and `gapM`).
    pub fn add_scalar_channel<S: AsRef<str>>(
        &mut self,
        topic: &str,
        field_names: &[S],
    ) -> Result<ScalarChannel, RecordError> {
        let invalid = |reason: String| RecordError::InvalidChannel {
            path: self.path.clone(),
            topic: topic.to_string(),
            reason,
        };
        if self.used_topics.contains(topic) || WellKnown::ALL.iter().any(|w| w.topic() == topic) {
            return Err(invalid(
                "the topic is already used in this recording".into(),
            ));
        }
        let fields: Vec<String> = field_names.iter().map(|f| f.as_ref().to_string()).collect();
        scalar::validate_field_names(&fields).map_err(invalid)?;
        let mut name = scalar::message_name_for_topic(topic).map_err(invalid)?;
        let base = name.message.clone();
        let mut n = 1;
        while self.used_message_names.contains(&name.full()) {
            n += 1;
            name.message = format!("{base}_{n}");
        }
        let descriptor = scalar::descriptor_set(&name, &fields);
        let full_name = name.full();
        let schema_id = self
            .writer
            .add_schema(&full_name, "protobuf", &descriptor)
            .map_err(|e| {
                RecordError::mcap(&self.path, format!("adding the schema of {topic}"), e)
            })?;
        let metadata = BTreeMap::from([(
            SCALAR_CHANNEL_KIND_KEY.to_string(),
            SCALAR_CHANNEL_KIND.to_string(),
        )]);
        let channel_id = self
            .writer
            .add_channel(schema_id, topic, "protobuf", &metadata)
            .map_err(|e| RecordError::mcap(&self.path, format!("adding the channel {topic}"), e))?;
        self.used_message_names.insert(full_name);
        self.used_topics.insert(topic.to_string());
        self.topics.insert(channel_id, topic.to_string());
        self.scalars.push(ScalarState {
            channel_id,
            topic: topic.to_string(),
            field_count: fields.len(),
        });
        Ok(ScalarChannel(self.scalars.len() - 1))
    }

    /// Writes one message on a scalar channel at simulated time `log_time_ns` (ns): `values` in
    /// the order (and units) of the channel's field names. Errors on a count that does not match
    /// the fields, a handle from another recorder, or a time before the previous message's.
    pub fn write_scalars(
        &mut self,
        channel: ScalarChannel,
        log_time_ns: u64,
        values: &[f64],
    ) -> Result<(), RecordError> {
        let Some(state) = self.scalars.get(channel.0) else {
            return Err(RecordError::InvalidMessage {
                path: self.path.clone(),
                topic: format!("<scalar channel #{}>", channel.0),
                reason: "no such scalar channel in this recording".into(),
            });
        };
        if values.len() != state.field_count {
            return Err(RecordError::InvalidMessage {
                path: self.path.clone(),
                topic: state.topic.clone(),
                reason: format!(
                    "{} values given for {} fields",
                    values.len(),
                    state.field_count
                ),
            });
        }
        let channel_id = state.channel_id;
        self.check_time(&state.topic, log_time_ns)?;
        let mut buf = std::mem::take(&mut self.buf);
        buf.clear();
        scalar::encode_values(values, &mut buf);
        let result = self.write_message(channel_id, log_time_ns, &buf);
        self.buf = buf;
        result
    }

    /// Writes the poses of coordinate frames at simulated time `log_time_ns` (ns) as one
    /// `foxglove.FrameTransforms` message on [`TOPIC_TF`]; each transform's timestamp is the log
    /// time.
    pub fn write_transforms(
        &mut self,
        log_time_ns: u64,
        transforms: &[Transform],
    ) -> Result<(), RecordError> {
        let timestamp = timestamp(log_time_ns);
        let message = FrameTransforms {
            transforms: transforms
                .iter()
                .map(|t| FrameTransform {
                    timestamp: Some(timestamp),
                    parent_frame_id: t.parent.clone(),
                    child_frame_id: t.child.clone(),
                    translation: Some(vector3(t.translation_m)),
                    rotation: Some(quaternion(t.rotation_xyzw)),
                })
                .collect(),
        };
        self.write_well_known(WellKnown::Tf, log_time_ns, &message)
    }

    /// Writes a `foxglove.SceneUpdate` on [`TOPIC_SCENE`] at simulated time `log_time_ns` (ns).
    /// Entities and deletions without a timestamp get the log time. See [`super::scene`] for
    /// helpers that build entities (lengths in m).
    pub fn write_scene(
        &mut self,
        log_time_ns: u64,
        mut update: SceneUpdate,
    ) -> Result<(), RecordError> {
        let stamp = timestamp(log_time_ns);
        for entity in &mut update.entities {
            entity.timestamp.get_or_insert(stamp);
        }
        for deletion in &mut update.deletions {
            deletion.timestamp.get_or_insert(stamp);
        }
        self.write_well_known(WellKnown::Scene, log_time_ns, &update)
    }

    /// Writes the particles at simulated time `log_time_ns` (ns) as a `foxglove.PointCloud` on
    /// [`TOPIC_PARTICLES`] in frame `frame_id`: positions of the centres in m, radii in m, stored
    /// as `float32` fields `x`, `y`, `z`, `radius` (offsets 0, 4, 8, 12; point stride 16 bytes).
    /// Errors if the slices differ in length.
    pub fn write_particles(
        &mut self,
        log_time_ns: u64,
        frame_id: &str,
        positions_m: &[[f64; 3]],
        radii_m: &[f64],
    ) -> Result<(), RecordError> {
        if positions_m.len() != radii_m.len() {
            return Err(RecordError::InvalidMessage {
                path: self.path.clone(),
                topic: TOPIC_PARTICLES.to_string(),
                reason: format!(
                    "{} particle positions but {} radii",
                    positions_m.len(),
                    radii_m.len()
                ),
            });
        }
        let mut data = Vec::with_capacity(positions_m.len() * 16);
        for (p, r) in positions_m.iter().zip(radii_m) {
            for v in [p[0], p[1], p[2], *r] {
                data.extend_from_slice(&(v as f32).to_le_bytes());
            }
        }
        let field = |name: &str, offset: u32| PackedElementField {
            name: name.to_string(),
            offset,
            r#type: NumericType::Float32 as i32,
        };
        let message = PointCloud {
            timestamp: Some(timestamp(log_time_ns)),
            frame_id: frame_id.to_string(),
            pose: Some(Pose {
                position: Some(vector3([0.0; 3])),
                orientation: Some(quaternion([0.0, 0.0, 0.0, 1.0])),
            }),
            point_stride: 16,
            fields: vec![
                field("x", 0),
                field("y", 4),
                field("z", 8),
                field("radius", 12),
            ],
            data: data.into(),
        };
        self.write_well_known(WellKnown::Particles, log_time_ns, &message)
    }

    /// Writes a `foxglove.Log` message (name `hpgr`) on [`TOPIC_LOG`] at simulated time
    /// `log_time_ns` (ns).
    pub fn write_log(
        &mut self,
        log_time_ns: u64,
        level: LogLevel,
        message: &str,
    ) -> Result<(), RecordError> {
        let message = Log {
            timestamp: Some(timestamp(log_time_ns)),
            level: level as i32,
            message: message.to_string(),
            name: "hpgr".to_string(),
            file: String::new(),
            line: 0,
        };
        self.write_well_known(WellKnown::Log, log_time_ns, &message)
    }

    /// Writes a further Metadata record `name` (any name, e.g. `outcome`); meant for just before
    /// [`Recorder::finish`] (it closes the chunk in progress).
    pub fn add_metadata(
        &mut self,
        name: &str,
        entries: &BTreeMap<String, String>,
    ) -> Result<(), RecordError> {
        self.writer
            .write_metadata(&mcap::records::Metadata {
                name: name.to_string(),
                metadata: entries.clone(),
            })
            .map_err(|e| RecordError::mcap(&self.path, format!("writing the metadata {name:?}"), e))
    }

    /// Closes the chunk in progress and hands everything written so far to the operating system,
    /// so that it survives the process being killed. Costs a small chunk; call it now and then
    /// (a run calls it before each checkpoint), not for every message.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.writer
            .flush()
            .map_err(|e| RecordError::mcap(&self.path, "flushing the recording", e))
    }

    /// Finishes the file (last chunk, summary section with statistics and indexes, footer),
    /// flushes it and syncs it to disk, checking every step. Call it at the end of every run,
    /// failed runs included. On an error the file is still readable up to the last complete chunk
    /// (see the [module docs](super)).
    pub fn finish(self) -> Result<RecordSummary, RecordError> {
        let Recorder {
            path,
            mut writer,
            topics,
            ..
        } = self;
        let summary = writer
            .finish()
            .map_err(|e| RecordError::mcap(&path, "finishing the recording", e))?;
        let file = writer
            .into_inner()
            .into_inner()
            .map_err(|e| RecordError::io(&path, "flushing the recording", e.into_error()))?;
        file.sync_all()
            .map_err(|e| RecordError::io(&path, "syncing the recording to disk", e))?;
        let file_size_bytes = file
            .metadata()
            .map_err(|e| RecordError::io(&path, "reading the recording's size", e))?
            .len();
        let stats = summary.stats.unwrap_or_default();
        let mut messages_per_topic: BTreeMap<String, u64> =
            topics.values().map(|t| (t.clone(), 0)).collect();
        for (id, count) in &stats.channel_message_counts {
            if let Some(topic) = topics.get(id) {
                *messages_per_topic.entry(topic.clone()).or_default() += count;
            }
        }
        let has_messages = stats.message_count > 0;
        Ok(RecordSummary {
            path,
            message_count: stats.message_count,
            messages_per_topic,
            chunk_count: stats.chunk_count,
            start_time_ns: has_messages.then_some(stats.message_start_time),
            end_time_ns: has_messages.then_some(stats.message_end_time),
            file_size_bytes,
        })
    }

    /// Refuses `log_time_ns` on `topic` if it is before the previous message's.
    fn check_time(&self, topic: &str, log_time_ns: u64) -> Result<(), RecordError> {
        match self.last {
            Some((previous_ns, previous_channel)) if log_time_ns < previous_ns => {
                Err(RecordError::TimeWentBackwards {
                    path: self.path.clone(),
                    topic: topic.to_string(),
                    time_ns: log_time_ns,
                    previous_topic: self
                        .topics
                        .get(&previous_channel)
                        .cloned()
                        .unwrap_or_else(|| format!("<channel {previous_channel}>")),
                    previous_ns,
                })
            }
            _ => Ok(()),
        }
    }

    /// Writes an already checked and encoded message.
    fn write_message(
        &mut self,
        channel_id: u16,
        log_time_ns: u64,
        data: &[u8],
    ) -> Result<(), RecordError> {
        let sequence = self.sequences.entry(channel_id).or_insert(0);
        let header = MessageHeader {
            channel_id,
            sequence: *sequence,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        *sequence = sequence.wrapping_add(1);
        self.writer
            .write_to_known_channel(&header, data)
            .map_err(|e| {
                let topic = self.topics.get(&channel_id).map_or("?", String::as_str);
                RecordError::mcap(&self.path, format!("writing a message on {topic}"), e)
            })?;
        self.last = Some((log_time_ns, channel_id));
        Ok(())
    }

    /// Checks the time, registers the well-known channel on first use, encodes and writes.
    fn write_well_known<T: Encode<Error = prost::EncodeError>>(
        &mut self,
        which: WellKnown,
        log_time_ns: u64,
        message: &T,
    ) -> Result<(), RecordError> {
        let topic = which.topic();
        // Check before registering, so a refused first message registers nothing.
        self.check_time(topic, log_time_ns)?;
        let channel_id = match self.well_known[which.index()] {
            Some(id) => id,
            None => self.register_well_known::<T>(which)?,
        };
        let mut buf = std::mem::take(&mut self.buf);
        buf.clear();
        let encoded = message
            .encode(&mut buf)
            .map_err(|source| RecordError::Encode {
                path: self.path.clone(),
                topic: topic.to_string(),
                source,
            });
        let result = encoded.and_then(|()| self.write_message(channel_id, log_time_ns, &buf));
        self.buf = buf;
        result
    }

    /// Adds the schema and channel of a well-known topic.
    fn register_well_known<T: Encode>(&mut self, which: WellKnown) -> Result<u16, RecordError> {
        let topic = which.topic();
        let schema = T::get_schema().ok_or_else(|| RecordError::InvalidChannel {
            path: self.path.clone(),
            topic: topic.to_string(),
            reason: "the foxglove crate gives no schema for this message type".into(),
        })?;
        let schema_id = self
            .writer
            .add_schema(&schema.name, &schema.encoding, &schema.data)
            .map_err(|e| {
                RecordError::mcap(&self.path, format!("adding the schema of {topic}"), e)
            })?;
        let channel_id = self
            .writer
            .add_channel(
                schema_id,
                topic,
                &T::get_message_encoding(),
                &BTreeMap::new(),
            )
            .map_err(|e| RecordError::mcap(&self.path, format!("adding the channel {topic}"), e))?;
        self.well_known[which.index()] = Some(channel_id);
        self.used_topics.insert(topic.to_string());
        self.topics.insert(channel_id, topic.to_string());
        Ok(channel_id)
    }
}

/// Simulated time in ns as a Foxglove timestamp (seconds since the start of the run; saturates
/// after 136 years).
pub(crate) fn timestamp(time_ns: u64) -> Timestamp {
    let sec = u32::try_from(time_ns / 1_000_000_000).unwrap_or(u32::MAX);
    let nsec = (time_ns % 1_000_000_000) as u32;
    Timestamp::new_checked(sec, nsec).unwrap_or(Timestamp::MAX)
}

/// A Foxglove vector, m.
pub(crate) fn vector3(v: [f64; 3]) -> Vector3 {
    Vector3 {
        x: v[0],
        y: v[1],
        z: v[2],
    }
}

/// A Foxglove quaternion from (x, y, z, w).
pub(crate) fn quaternion(q: [f64; 4]) -> Quaternion {
    Quaternion {
        x: q[0],
        y: q[1],
        z: q[2],
        w: q[3],
    }
}
