//! The MCAP recorder.
