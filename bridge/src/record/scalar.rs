//! Scalar channels' protobuf schemas, built at run time, and their messages' wire format.
//!
//! A scalar channel's message has one `double` field per variable, numbered 1..n in the order
//! given. The schema is a `FileDescriptorSet` with one proto3 file holding that one message; the
//! message's full name comes from the topic (`/mbd/floating_roll/outputs` →
//! `hpgr.mbd.floating_roll.Outputs`).

use std::collections::HashSet;

use prost::encoding::{decode_key, decode_varint, encode_key, WireType};
use prost::Message as _;
use prost_types::field_descriptor_proto::{Label, Type};
use prost_types::{DescriptorProto, FieldDescriptorProto, FileDescriptorProto, FileDescriptorSet};

/// The package every scalar channel's message lives under.
const ROOT_PACKAGE: &str = "hpgr";

/// A protobuf message name for a topic: its package and its message name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct MessageName {
    /// Dotted package, e.g. `hpgr.mbd.floating_roll`.
    pub package: String,
    /// The message's own name, e.g. `Outputs`.
    pub message: String,
}

impl MessageName {
    /// The full name, `package.Message`.
    pub fn full(&self) -> String {
        format!("{}.{}", self.package, self.message)
    }
}

/// Replaces every character that may not appear in a protobuf identifier with `_`, and puts a
/// `_` before a leading digit.
fn sanitize(segment: &str) -> String {
    let mut out: String = segment
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if out.starts_with(|c: char| c.is_ascii_digit()) {
        out.insert(0, '_');
    }
    out
}

/// `floating_roll` → `FloatingRoll`; a leading digit gets a `_` in front.
fn upper_camel(segment: &str) -> String {
    let mut out = String::new();
    for piece in segment.split('_').filter(|p| !p.is_empty()) {
        let mut chars = piece.chars();
        if let Some(first) = chars.next() {
            out.push(first.to_ascii_uppercase());
            out.extend(chars);
        }
    }
    if out.is_empty() || out.starts_with(|c: char| c.is_ascii_digit()) {
        out.insert(0, '_');
    }
    out
}

/// The message name for a topic: segments between `/` become the (lower-case) package under
/// `hpgr`, the last segment the message name in UpperCamelCase. Characters that a protobuf name
/// cannot hold become `_`.
pub(crate) fn message_name_for_topic(topic: &str) -> Result<MessageName, String> {
    if topic.trim().is_empty() {
        return Err("the topic is empty".into());
    }
    let segments: Vec<String> = topic
        .split('/')
        .filter(|s| !s.is_empty())
        .map(sanitize)
        .collect();
    let Some((last, parents)) = segments.split_last() else {
        return Err("the topic has no name between its slashes".into());
    };
    let mut package = String::from(ROOT_PACKAGE);
    for parent in parents {
        package.push('.');
        package.push_str(&parent.to_ascii_lowercase());
    }
    Ok(MessageName {
        package,
        message: upper_camel(last),
    })
}

/// Whether `name` is a protobuf identifier: an ASCII letter or `_`, then letters, digits or `_`.
pub(crate) fn is_identifier(name: &str) -> bool {
    let mut chars = name.chars();
    match chars.next() {
        Some(c) if c.is_ascii_alphabetic() || c == '_' => {}
        _ => return false,
    }
    chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// The JSON name protoc gives a field: underscores dropped, the letter after each one upper-cased.
fn json_name(field: &str) -> String {
    let mut out = String::with_capacity(field.len());
    let mut capitalize_next = false;
    for c in field.chars() {
        if c == '_' {
            capitalize_next = true;
        } else if capitalize_next {
            out.push(c.to_ascii_uppercase());
            capitalize_next = false;
        } else {
            out.push(c);
        }
    }
    out
}

/// Checks a scalar channel's field names: at least one, each a protobuf identifier, no two equal,
/// and no two with the same JSON name (`gap_m` and `gapM`), which protobuf refuses too.
pub(crate) fn validate_field_names(fields: &[String]) -> Result<(), String> {
    if fields.is_empty() {
        return Err("a scalar channel needs at least one field".into());
    }
    let mut names = HashSet::new();
    let mut json_names = std::collections::HashMap::new();
    for field in fields {
        if !is_identifier(field) {
            return Err(format!(
                "field name {field:?} is not a protobuf identifier (an ASCII letter or `_`, then \
                 letters, digits or `_`)"
            ));
        }
        if !names.insert(field.as_str()) {
            return Err(format!("field name {field:?} appears twice"));
        }
        if let Some(other) = json_names.insert(json_name(field), field.as_str()) {
            return Err(format!(
                "field names {other:?} and {field:?} have the same protobuf JSON name {:?}",
                json_name(field)
            ));
        }
    }
    Ok(())
}

/// The encoded `FileDescriptorSet` of a scalar channel: one proto3 file with one message of one
/// `double` field per name, numbered from 1.
pub(crate) fn descriptor_set(name: &MessageName, fields: &[String]) -> Vec<u8> {
    let field = fields
        .iter()
        .zip(1..)
        .map(|(field, number)| FieldDescriptorProto {
            name: Some(field.clone()),
            number: Some(number),
            label: Some(Label::Optional as i32),
            r#type: Some(Type::Double as i32),
            json_name: Some(json_name(field)),
            ..Default::default()
        })
        .collect();
    let file = FileDescriptorProto {
        name: Some(format!(
            "{}/{}.proto",
            name.package.replace('.', "/"),
            name.message
        )),
        package: Some(name.package.clone()),
        message_type: vec![DescriptorProto {
            name: Some(name.message.clone()),
            field,
            ..Default::default()
        }],
        syntax: Some("proto3".into()),
        ..Default::default()
    };
    FileDescriptorSet { file: vec![file] }.encode_to_vec()
}

/// Appends a scalar message to `buf`: every value as field `i + 1`, wire type 64-bit, little-endian
/// IEEE 754, zeros included.
pub(crate) fn encode_values(values: &[f64], buf: &mut Vec<u8>) {
    for (value, number) in values.iter().zip(1u32..) {
        encode_key(number, WireType::SixtyFourBit, buf);
        buf.extend_from_slice(&value.to_le_bytes());
    }
}

/// A scalar message layout read back from a file's schema: field names and numbers, in the
/// descriptor's order.
#[derive(Debug, Clone)]
pub(crate) struct Layout {
    pub fields: Vec<(String, u32)>,
}

/// Reads the layout of message `full_name` from an encoded `FileDescriptorSet`, requiring every
/// field to be a singular `double`.
pub(crate) fn layout_from_descriptor(full_name: &str, data: &[u8]) -> Result<Layout, String> {
    let set = FileDescriptorSet::decode(data)
        .map_err(|e| format!("the schema is not a protobuf FileDescriptorSet: {e}"))?;
    let wanted = full_name.strip_prefix('.').unwrap_or(full_name);
    for file in &set.file {
        let package = file.package.as_deref().unwrap_or("");
        for message in &file.message_type {
            let name = message.name.as_deref().unwrap_or("");
            let full = if package.is_empty() {
                name.to_string()
            } else {
                format!("{package}.{name}")
            };
            if full != wanted {
                continue;
            }
            let mut fields = Vec::with_capacity(message.field.len());
            for field in &message.field {
                let field_name = field.name.clone().unwrap_or_default();
                if field.r#type != Some(Type::Double as i32) {
                    return Err(format!(
                        "field {field_name:?} of {wanted} is not a double (type {:?})",
                        field.r#type
                    ));
                }
                if field.label == Some(Label::Repeated as i32) {
                    return Err(format!("field {field_name:?} of {wanted} is repeated"));
                }
                let number = field
                    .number
                    .and_then(|n| u32::try_from(n).ok())
                    .filter(|&n| n > 0)
                    .ok_or_else(|| {
                        format!("field {field_name:?} of {wanted} has no valid number")
                    })?;
                fields.push((field_name, number));
            }
            return Ok(Layout { fields });
        }
    }
    Err(format!(
        "the schema's FileDescriptorSet holds no message {wanted}"
    ))
}

/// Decodes one scalar message into `out` (one value per layout field; a field absent from the
/// message is 0.0, as in proto3; a repeated occurrence overrides, as in protobuf). Unknown fields
/// are skipped.
pub(crate) fn decode_values(
    layout: &Layout,
    data: &[u8],
    out: &mut Vec<f64>,
) -> Result<(), String> {
    out.clear();
    out.resize(layout.fields.len(), 0.0);
    let mut buf = data;
    while !buf.is_empty() {
        let (number, wire_type) =
            decode_key(&mut buf).map_err(|e| format!("bad field key: {e}"))?;
        let slot = layout.fields.iter().position(|(_, n)| *n == number);
        match wire_type {
            WireType::SixtyFourBit => {
                if buf.len() < 8 {
                    return Err(format!("field {number} ends early"));
                }
                let (bytes, rest) = buf.split_at(8);
                buf = rest;
                if let Some(i) = slot {
                    let bytes: [u8; 8] = bytes.try_into().expect("split at 8 bytes");
                    out[i] = f64::from_le_bytes(bytes);
                }
            }
            other => {
                if let Some(i) = slot {
                    return Err(format!(
                        "field {:?} (number {number}) has wire type {other:?}, not 64-bit",
                        layout.fields[i].0
                    ));
                }
                skip(other, &mut buf).map_err(|e| format!("field {number}: {e}"))?;
            }
        }
    }
    Ok(())
}

/// Skips an unknown field's value.
fn skip(wire_type: WireType, buf: &mut &[u8]) -> Result<(), String> {
    let len = match wire_type {
        WireType::Varint => {
            decode_varint(buf).map_err(|e| e.to_string())?;
            0
        }
        WireType::ThirtyTwoBit => 4,
        WireType::SixtyFourBit => 8,
        WireType::LengthDelimited => {
            usize::try_from(decode_varint(buf).map_err(|e| e.to_string())?)
                .map_err(|_| "length too large".to_string())?
        }
        WireType::StartGroup | WireType::EndGroup => {
            return Err("groups are not supported".into());
        }
    };
    if buf.len() < len {
        return Err("value ends early".into());
    }
    *buf = &buf[len..];
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topic_names() {
        let name = message_name_for_topic("/mbd/floating_roll/outputs").unwrap();
        assert_eq!(name.full(), "hpgr.mbd.floating_roll.Outputs");
        let name = message_name_for_topic("/DEM/contact-forces/2nd").unwrap();
        assert_eq!(name.full(), "hpgr.dem.contact_forces._2nd");
        assert_eq!(message_name_for_topic("x").unwrap().full(), "hpgr.X");
        assert!(message_name_for_topic("///").is_err());
        assert!(message_name_for_topic("").is_err());
    }

    #[test]
    fn field_names() {
        let ok: Vec<String> = ["a", "_b", "gap_m", "F2"].map(String::from).into();
        assert!(validate_field_names(&ok).is_ok());
        for bad in [
            vec!["1a"],
            vec!["a b"],
            vec![""],
            vec!["a", "a"],
            vec!["gap_m", "gapM"],
            vec![],
        ] {
            let bad: Vec<String> = bad.into_iter().map(String::from).collect();
            assert!(validate_field_names(&bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn round_trip() {
        let name = message_name_for_topic("/a/b").unwrap();
        let fields: Vec<String> = (0..20).map(|i| format!("f{i}")).collect();
        let layout = layout_from_descriptor(&name.full(), &descriptor_set(&name, &fields)).unwrap();
        assert_eq!(layout.fields.len(), 20);
        let values: Vec<f64> = (0..20).map(|i| i as f64 * -1.5e-300).collect();
        let mut buf = Vec::new();
        encode_values(&values, &mut buf);
        let mut out = Vec::new();
        decode_values(&layout, &buf, &mut out).unwrap();
        assert_eq!(
            values.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            out.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
    }
}
