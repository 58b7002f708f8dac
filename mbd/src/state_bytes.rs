//! The one encoding of serialized states: the MBD units' (`serialize_state`), the bed's and
//! the co-simulation's, and the checkpoint files that hold them. It is bincode with
//! little-endian fixed-width integers: every bit of every number is kept, so a state read back
//! continues bit for bit.

use serde::de::DeserializeOwned;
use serde::Serialize;

/// `value` as bytes.
pub fn to_bytes<T: Serialize>(value: &T) -> Result<Vec<u8>, String> {
    bincode::serialize(value).map_err(|e| e.to_string())
}

/// Writes `value` to `writer`, as [`to_bytes`] would give it.
pub fn write_to<T: Serialize>(writer: impl std::io::Write, value: &T) -> Result<(), String> {
    bincode::serialize_into(writer, value).map_err(|e| e.to_string())
}

/// The `T` that [`to_bytes`] turned into `bytes`. Read from a slice, a damaged length cannot
/// make it allocate more than the slice holds.
pub fn from_bytes<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, String> {
    bincode::deserialize(bytes).map_err(|e| e.to_string())
}
