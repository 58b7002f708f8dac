//! The MCAP recorder: one file per run, written while the co-simulation runs, and the readers
//! behind `hpgr info` and the regression comparison ([`first_difference`], exact, and
//! [`regression`], `hpgr compare` with tolerances).
//!
//! # The file
//!
//! - One [MCAP](https://mcap.dev) file per run with zstd-compressed chunks of at most
//!   [`CHUNK_SIZE_BYTES`] (uncompressed), so that a run that is killed loses at most the chunk in
//!   progress.
//! - **Time.** Log time = publish time = simulated time in integer nanoseconds. The recorder
//!   refuses a message whose time is before the previous message's time on *any* channel
//!   ([`RecordError::TimeWentBackwards`] names both topics and both times); equal times are fine.
//! - **Metadata.** A Metadata record named [`RUN_METADATA_NAME`] (`"run"`) holds the
//!   [`RunMetadata`] key/value pairs (the resolved scene, the versions, the command line…) and its
//!   attachments (the scene file) follow; both are written right after the header, before the first
//!   schema. More metadata records can be added just before [`Recorder::finish`] with
//!   [`Recorder::add_metadata`] (for example the outcome of the run).
//! - **Scalar channels** ([`Recorder::add_scalar_channel`]): every variable of every unit and
//!   every sensor, as protobuf messages with one named `double` field per variable, so Foxglove's
//!   Plot panel plots them by name (`/mbd/floating_roll/outputs.gap_m`). Their schemas are
//!   `FileDescriptorSet`s built **at run time** with `prost-types`, because the fields come from
//!   each unit's model description (its variables), not from a fixed `.proto` file known when the
//!   crate is compiled. Every field is written, zeros included, so each message carries all its
//!   values. The channels carry the metadata `hpgr.channel_kind = scalars`
//!   ([`SCALAR_CHANNEL_KIND`]).
//! - **3D replay** uses Foxglove's well-known schemas from the `foxglove` crate:
//!   `foxglove.FrameTransforms` on [`TOPIC_TF`], `foxglove.SceneUpdate` on [`TOPIC_SCENE`],
//!   `foxglove.PointCloud` on [`TOPIC_PARTICLES`] and `foxglove.Log` on [`TOPIC_LOG`]. Each of
//!   these schemas and channels is registered on first use.
//!
//! # Failures
//!
//! - A run that fails calls [`Recorder::write_log`] with the error and then
//!   [`Recorder::finish`], so its file is complete (summary, indexes, footer) and ends with the
//!   reason.
//! - A recorder dropped without `finish()` (a panic unwinding through the co-simulation) is still
//!   finished by the MCAP writer's `Drop`, errors ignored.
//! - A process that dies without either leaves a file without summary whose complete chunks are
//!   readable: [`info`] reports it as not finished and lists what it could read,
//!   [`read_scalar_channels`] returns the messages up to the cut, and MCAP's streaming readers
//!   (`mcap::MessageStream`, `mcap recover`) read it up to the cut. A run that writes
//!   checkpoints flushes its recording ([`Recorder::flush`]) before each, so the cut is never
//!   before the checkpoint the run resumes from ([`RunParts`]).
//! - A write that fails (disk full) leaves the writer failed; every later call, `finish()`
//!   included, returns an error naming the file, and the file stays readable up to the failure.

mod compare;
mod error;
mod info;
mod parts;
mod read;
pub mod regression;
mod scalar;
pub mod scene;
mod writer;

pub use compare::{first_difference, Difference, DifferenceKind};
pub use error::RecordError;
pub use info::{info, AttachmentInfo, ChannelInfo, MetadataInfo, RecordingInfo};
pub use parts::RunParts;
pub use read::{read_particle_snapshots, read_scalar_channels, ParticleSnapshot, ScalarSeries};
pub use writer::{
    LogLevel, RecordSummary, Recorder, RunAttachment, RunMetadata, ScalarChannel, Transform,
    CHUNK_SIZE_BYTES, RESUMED_FROM_KEY, RUN_METADATA_NAME, SCALAR_CHANNEL_KIND,
    SCALAR_CHANNEL_KIND_KEY, SCENE_KEY, TOPIC_LOG, TOPIC_PARTICLES, TOPIC_SCENE, TOPIC_TF,
};

/// Foxglove's well-known message types (`SceneUpdate`, `SceneEntity`, `CubePrimitive`, …), as
/// accepted by [`Recorder::write_scene`].
pub use foxglove::messages as foxglove_messages;
