//! The recorder's error type.

use std::path::{Path, PathBuf};

/// What went wrong while writing or reading a recording. Every variant names the file, and the
/// topic where one is concerned.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// An operating-system I/O error on the file (create, open, read, flush, sync).
    #[error("{path}: {action}: {source}")]
    Io {
        /// The recording.
        path: PathBuf,
        /// What was being done, e.g. "creating the recording".
        action: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The MCAP library refused or failed an operation.
    #[error("{path}: {action}: {detail}")]
    Mcap {
        /// The recording.
        path: PathBuf,
        /// What was being done, e.g. "writing a message on /tf".
        action: String,
        /// The MCAP error with the errors that caused it, joined by ": ".
        detail: String,
        /// The MCAP error.
        #[source]
        source: mcap::McapError,
    },
    /// A message's log time is before the previous message's (on any channel): simulated time
    /// must never decrease in a recording.
    #[error(
        "{path}: topic {topic}: log time {time_ns} ns ({time_s:.9} s) is before the previous \
         message's {previous_ns} ns ({previous_s:.9} s) on topic {previous_topic}; recorded time \
         must never decrease",
        time_s = *.time_ns as f64 * 1e-9,
        previous_s = *.previous_ns as f64 * 1e-9
    )]
    TimeWentBackwards {
        /// The recording.
        path: PathBuf,
        /// The topic of the refused message.
        topic: String,
        /// The refused message's log time, ns.
        time_ns: u64,
        /// The topic of the previous message.
        previous_topic: String,
        /// The previous message's log time, ns.
        previous_ns: u64,
    },
    /// A channel cannot be added: its topic or field names are invalid, or its topic is taken.
    #[error("{path}: topic {topic}: {reason}")]
    InvalidChannel {
        /// The recording.
        path: PathBuf,
        /// The topic asked for.
        topic: String,
        /// Why it was refused.
        reason: String,
    },
    /// A message cannot be written: wrong number of values, mismatched lengths, unknown channel.
    #[error("{path}: topic {topic}: {reason}")]
    InvalidMessage {
        /// The recording.
        path: PathBuf,
        /// The topic of the message.
        topic: String,
        /// Why it was refused.
        reason: String,
    },
    /// Protobuf encoding of a message failed.
    #[error("{path}: topic {topic}: encoding the message failed: {source}")]
    Encode {
        /// The recording.
        path: PathBuf,
        /// The topic of the message.
        topic: String,
        /// The encoder's error.
        #[source]
        source: prost::EncodeError,
    },
    /// The file is not a readable MCAP recording, or it is damaged.
    #[error("{path}: {reason}")]
    Format {
        /// The recording.
        path: PathBuf,
        /// What is wrong, and where.
        reason: String,
    },
    /// A channel's schema or one of its messages cannot be decoded.
    #[error("{path}: topic {topic}: {reason}")]
    Decode {
        /// The recording.
        path: PathBuf,
        /// The channel's topic.
        topic: String,
        /// What could not be decoded.
        reason: String,
    },
}

impl RecordError {
    /// An I/O error on `path` while doing `action`.
    pub(crate) fn io(path: &Path, action: impl Into<String>, source: std::io::Error) -> Self {
        RecordError::Io {
            path: path.to_path_buf(),
            action: action.into(),
            source,
        }
    }

    /// An MCAP error on `path` while doing `action`.
    pub(crate) fn mcap(path: &Path, action: impl Into<String>, source: mcap::McapError) -> Self {
        RecordError::Mcap {
            path: path.to_path_buf(),
            action: action.into(),
            detail: error_chain(&source),
            source,
        }
    }

    /// A damaged or unreadable file.
    pub(crate) fn format(path: &Path, reason: impl Into<String>) -> Self {
        RecordError::Format {
            path: path.to_path_buf(),
            reason: reason.into(),
        }
    }
}

/// An error and its sources, joined by ": " (the MCAP errors' own messages leave out their I/O
/// cause).
pub(crate) fn error_chain(error: &dyn std::error::Error) -> String {
    let mut text = error.to_string();
    let mut source = error.source();
    while let Some(cause) = source {
        let cause_text = cause.to_string();
        if !text.contains(&cause_text) {
            text.push_str(": ");
            text.push_str(&cause_text);
        }
        source = cause.source();
    }
    text
}
