//! [`info`]: what a recording holds, for `hpgr info F.mcap`.

use std::collections::{BTreeMap, HashMap};
use std::fmt;
use std::fs::File;
use std::io::{ErrorKind, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use mcap::records::{AttachmentHeader, Header, MessageHeader, Metadata, Record};
use mcap::sans_io::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};

use super::error::RecordError;
use super::read::{open, read_range, scan, size_and_end_magic, Visitor};

/// One channel of a recording.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    /// The channel's id in the file.
    pub id: u16,
    /// Its topic.
    pub topic: String,
    /// Its schema's name, e.g. `foxglove.PointCloud` (empty without schema).
    pub schema_name: String,
    /// Its schema's encoding, e.g. `protobuf`.
    pub schema_encoding: String,
    /// Its messages' encoding, e.g. `protobuf`.
    pub message_encoding: String,
    /// Its number of messages.
    pub message_count: u64,
    /// Log time of its first message, ns (`None` without messages).
    pub first_time_ns: Option<u64>,
    /// Log time of its last message, ns (`None` without messages).
    pub last_time_ns: Option<u64>,
}

/// One Metadata record of a recording.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MetadataInfo {
    /// The record's name, e.g. `run`.
    pub name: String,
    /// Its key/value pairs, complete (the `Display` of [`RecordingInfo`] shortens long values).
    pub entries: BTreeMap<String, String>,
}

/// One attachment of a recording.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AttachmentInfo {
    /// Its name, e.g. `scene.toml`.
    pub name: String,
    /// Its media type, e.g. `application/toml`.
    pub media_type: String,
    /// Its size, bytes.
    pub size_bytes: u64,
    /// Its log time, ns.
    pub log_time_ns: u64,
}

/// What a recording holds: channels with message counts and times, metadata, attachments.
/// Its `Display` is the text of `hpgr info`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordingInfo {
    /// The recording.
    pub path: PathBuf,
    /// Its size, bytes.
    pub file_size_bytes: u64,
    /// Whether the file was finished (it has its footer); `false` for a run that was killed.
    pub finished: bool,
    /// Whether the numbers come from the summary section (else from reading every message).
    pub from_summary: bool,
    /// What a reader should know: the file was not finished, or was cut inside a record.
    pub note: Option<String>,
    /// The MCAP header's profile.
    pub profile: String,
    /// The MCAP header's library, e.g. `hpgr-cosim/0.1.0`.
    pub library: String,
    /// Messages, all channels.
    pub message_count: u64,
    /// Log time of the first message, ns (`None` without messages).
    pub start_time_ns: Option<u64>,
    /// Log time of the last message, ns (`None` without messages).
    pub end_time_ns: Option<u64>,
    /// The channels, by topic.
    pub channels: Vec<ChannelInfo>,
    /// The metadata records, in file order.
    pub metadata: Vec<MetadataInfo>,
    /// The attachments, in file order.
    pub attachments: Vec<AttachmentInfo>,
}

impl RecordingInfo {
    /// The time the messages span, s (`None` without messages).
    pub fn duration_s(&self) -> Option<f64> {
        Some(self.end_time_ns?.saturating_sub(self.start_time_ns?) as f64 * 1e-9)
    }

    /// The channel on `topic`, if any.
    pub fn channel(&self, topic: &str) -> Option<&ChannelInfo> {
        self.channels.iter().find(|c| c.topic == topic)
    }

    /// The metadata record named `name` (the first, if several), if any.
    pub fn metadata_record(&self, name: &str) -> Option<&MetadataInfo> {
        self.metadata.iter().find(|m| m.name == name)
    }
}

/// Reads what the recording at `path` holds. A finished file is described from its summary
/// section (statistics, chunk and message indexes; no chunk is decompressed); a file without
/// summary, such as one from a run that was killed, is read message by message up to where it is
/// cut, and [`RecordingInfo::note`] says so.
pub fn info(path: &Path) -> Result<RecordingInfo, RecordError> {
    let mut file = open(path)?;
    let (size, has_end_magic) = size_and_end_magic(path, &mut file)?;
    if has_end_magic {
        if let Some(info) = from_summary(path, &mut file, size)? {
            return Ok(info);
        }
    }
    from_scan(path, size)
}

/// A time `time_ns` (ns) as `hpgr info` prints it: seconds with 9 decimals, exact.
pub(super) fn seconds(time_ns: u64) -> String {
    format!("{}.{:09}", time_ns / 1_000_000_000, time_ns % 1_000_000_000)
}

/// Reads the summary section; `None` if the file has none, or its chunks have no message
/// indexes (then the messages are scanned).
fn from_summary(
    path: &Path,
    file: &mut File,
    size: u64,
) -> Result<Option<RecordingInfo>, RecordError> {
    let header = read_header(path, file)?;
    let mut reader =
        SummaryReader::new_with_options(SummaryReaderOptions::default().with_file_size(size));
    file.seek(SeekFrom::Start(0))
        .map_err(|e| RecordError::io(path, "reading the recording", e))?;
    while let Some(event) = reader.next_event() {
        match event.map_err(|e| RecordError::mcap(path, "reading the summary section", e))? {
            SummaryReadEvent::ReadRequest(n) => {
                let read = loop {
                    match file.read(reader.insert(n)) {
                        Ok(n) => break n,
                        Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                        Err(e) => {
                            return Err(RecordError::io(path, "reading the summary section", e))
                        }
                    }
                };
                reader.notify_read(read);
            }
            SummaryReadEvent::SeekRequest(to) => {
                let pos = file
                    .seek(to)
                    .map_err(|e| RecordError::io(path, "reading the summary section", e))?;
                reader.notify_seeked(pos);
            }
        }
    }
    let Some(summary) = reader.finish() else {
        return Ok(None);
    };
    let Some(stats) = summary.stats.clone() else {
        return Ok(None);
    };
    if summary
        .chunk_indexes
        .iter()
        .any(|c| c.message_index_offsets.is_empty())
        && stats.message_count > 0
    {
        return Ok(None);
    }

    // Per-channel first and last times from the message indexes after each chunk.
    let mut bounds: HashMap<u16, (u64, u64)> = HashMap::new();
    for chunk in &summary.chunk_indexes {
        if chunk.message_index_length == 0 {
            continue;
        }
        let start = chunk.chunk_start_offset + chunk.chunk_length;
        let bytes = read_range(path, file, start, chunk.message_index_length)?;
        for record in mcap::read::LinearReader::sans_magic(&bytes) {
            let record = record.map_err(|e| {
                RecordError::mcap(
                    path,
                    format!("reading the message indexes at offset {start}"),
                    e,
                )
            })?;
            if let Record::MessageIndex(index) = record {
                for entry in &index.records {
                    let b = bounds
                        .entry(index.channel_id)
                        .or_insert((entry.log_time, entry.log_time));
                    b.0 = b.0.min(entry.log_time);
                    b.1 = b.1.max(entry.log_time);
                }
            }
        }
    }

    let mut channels: Vec<ChannelInfo> = summary
        .channels
        .values()
        .map(|channel| {
            let count = stats
                .channel_message_counts
                .get(&channel.id)
                .copied()
                .unwrap_or(0);
            let b = bounds.get(&channel.id);
            ChannelInfo {
                id: channel.id,
                topic: channel.topic.clone(),
                schema_name: channel
                    .schema
                    .as_ref()
                    .map(|s| s.name.clone())
                    .unwrap_or_default(),
                schema_encoding: channel
                    .schema
                    .as_ref()
                    .map(|s| s.encoding.clone())
                    .unwrap_or_default(),
                message_encoding: channel.message_encoding.clone(),
                message_count: count,
                first_time_ns: b.map(|b| b.0),
                last_time_ns: b.map(|b| b.1),
            }
        })
        .collect();
    channels.sort_by(|a, b| a.topic.cmp(&b.topic).then(a.id.cmp(&b.id)));

    let mut metadata = Vec::with_capacity(summary.metadata_indexes.len());
    for index in &summary.metadata_indexes {
        let bytes = read_range(path, file, index.offset, index.length)?;
        let record = mcap::read::LinearReader::sans_magic(&bytes)
            .next()
            .ok_or_else(|| {
                RecordError::format(
                    path,
                    format!("no metadata record at offset {}", index.offset),
                )
            })?
            .map_err(|e| {
                RecordError::mcap(
                    path,
                    format!("reading the metadata record at offset {}", index.offset),
                    e,
                )
            })?;
        match record {
            Record::Metadata(m) => metadata.push(MetadataInfo {
                name: m.name,
                entries: m.metadata,
            }),
            _ => {
                return Err(RecordError::format(
                    path,
                    format!(
                        "the metadata index points at offset {} where there is no metadata record",
                        index.offset
                    ),
                ))
            }
        }
    }
    let attachments = summary
        .attachment_indexes
        .iter()
        .map(|a| AttachmentInfo {
            name: a.name.clone(),
            media_type: a.media_type.clone(),
            size_bytes: a.data_size,
            log_time_ns: a.log_time,
        })
        .collect();
    let has_messages = stats.message_count > 0;
    Ok(Some(RecordingInfo {
        path: path.to_path_buf(),
        file_size_bytes: size,
        finished: true,
        from_summary: true,
        note: None,
        profile: header.profile,
        library: header.library,
        message_count: stats.message_count,
        start_time_ns: has_messages.then_some(stats.message_start_time),
        end_time_ns: has_messages.then_some(stats.message_end_time),
        channels,
        metadata,
        attachments,
    }))
}

/// Reads the header record right after the start magic.
fn read_header(path: &Path, file: &mut File) -> Result<Header, RecordError> {
    let prefix = read_range(path, file, mcap::MAGIC.len() as u64, 9)?;
    let opcode = prefix[0];
    let len = u64::from_le_bytes(prefix[1..9].try_into().expect("8 bytes"));
    if opcode != mcap::records::op::HEADER || len > 1 << 20 {
        return Err(RecordError::format(
            path,
            "the file does not start with an MCAP header record",
        ));
    }
    let body = read_range(path, file, mcap::MAGIC.len() as u64 + 9, len)?;
    match mcap::parse_record(opcode, &body) {
        Ok(Record::Header(header)) => Ok(header),
        Ok(_) => Err(RecordError::format(path, "bad MCAP header record")),
        Err(e) => Err(RecordError::mcap(path, "reading the MCAP header record", e)),
    }
}

/// Reads every record of the data section.
fn from_scan(path: &Path, size: u64) -> Result<RecordingInfo, RecordError> {
    #[derive(Default)]
    struct Collect {
        header: Option<Header>,
        schemas: HashMap<u16, (String, String)>,
        channels: BTreeMap<u16, ChannelInfo>,
        metadata: Vec<MetadataInfo>,
        attachments: Vec<AttachmentInfo>,
        message_count: u64,
        bounds: Option<(u64, u64)>,
        orphans: u64,
    }
    impl Visitor for Collect {
        fn header(&mut self, header: &Header) {
            self.header = Some(header.clone());
        }
        fn schema(
            &mut self,
            id: u16,
            name: &str,
            encoding: &str,
            _data: &[u8],
        ) -> Result<(), RecordError> {
            self.schemas
                .entry(id)
                .or_insert_with(|| (name.to_string(), encoding.to_string()));
            Ok(())
        }
        fn channel(&mut self, channel: &mcap::records::Channel) -> Result<(), RecordError> {
            let (schema_name, schema_encoding) = self
                .schemas
                .get(&channel.schema_id)
                .cloned()
                .unwrap_or_default();
            self.channels.entry(channel.id).or_insert(ChannelInfo {
                id: channel.id,
                topic: channel.topic.clone(),
                schema_name,
                schema_encoding,
                message_encoding: channel.message_encoding.clone(),
                message_count: 0,
                first_time_ns: None,
                last_time_ns: None,
            });
            Ok(())
        }
        fn message(&mut self, header: &MessageHeader, _data: &[u8]) -> Result<(), RecordError> {
            let t = header.log_time;
            self.message_count += 1;
            let b = self.bounds.get_or_insert((t, t));
            b.0 = b.0.min(t);
            b.1 = b.1.max(t);
            match self.channels.get_mut(&header.channel_id) {
                Some(c) => {
                    c.message_count += 1;
                    c.first_time_ns = Some(c.first_time_ns.map_or(t, |f| f.min(t)));
                    c.last_time_ns = Some(c.last_time_ns.map_or(t, |l| l.max(t)));
                }
                None => self.orphans += 1,
            }
            Ok(())
        }
        fn metadata(&mut self, metadata: Metadata) {
            self.metadata.push(MetadataInfo {
                name: metadata.name,
                entries: metadata.metadata,
            });
        }
        fn attachment(&mut self, header: &AttachmentHeader, size: u64) {
            self.attachments.push(AttachmentInfo {
                name: header.name.clone(),
                media_type: header.media_type.clone(),
                size_bytes: size,
                log_time_ns: header.log_time,
            });
        }
    }

    let mut collect = Collect::default();
    let end = scan(path, &mut collect)?;
    let mut notes = Vec::new();
    if !end.has_end_magic {
        notes.push(format!(
            "the file was not finished (no summary section or footer: the run was interrupted, \
             or is still running); {} messages could be read",
            collect.message_count
        ));
        if let Some(error) = &end.tail_error {
            notes.push(format!(
                "the rest of the file cannot be read as records, and was left out ({error})"
            ));
        }
    } else {
        notes
            .push("the file was finished without a summary section; every message was read".into());
    }
    if collect.orphans > 0 {
        notes.push(format!(
            "{} messages name a channel that is not in the file",
            collect.orphans
        ));
    }
    let header = collect.header.unwrap_or(Header {
        profile: String::new(),
        library: String::new(),
    });
    let mut channels: Vec<ChannelInfo> = collect.channels.into_values().collect();
    channels.sort_by(|a, b| a.topic.cmp(&b.topic).then(a.id.cmp(&b.id)));
    Ok(RecordingInfo {
        path: path.to_path_buf(),
        file_size_bytes: size,
        finished: end.has_end_magic,
        from_summary: false,
        note: Some(notes.join("; ")),
        profile: header.profile,
        library: header.library,
        message_count: collect.message_count,
        start_time_ns: collect.bounds.map(|b| b.0),
        end_time_ns: collect.bounds.map(|b| b.1),
        channels,
        metadata: collect.metadata,
        attachments: collect.attachments,
    })
}

/// Longest value `hpgr info` shows whole, characters.
const SHORT_VALUE_CHARS: usize = 100;

/// A metadata value as `hpgr info` shows it: whole if it is one short line, else its first line
/// (cut to [`SHORT_VALUE_CHARS`]) and its length.
fn shorten(value: &str) -> String {
    let lines = value.lines().count();
    let first = value.lines().next().unwrap_or("");
    if lines <= 1 && value.chars().count() <= SHORT_VALUE_CHARS {
        return value.to_string();
    }
    let mut shown: String = first.chars().take(SHORT_VALUE_CHARS).collect();
    if shown.len() < first.len() {
        shown.push('…');
    }
    let noun = if lines == 1 { "line" } else { "lines" };
    format!("{shown} … ({lines} {noun}, {} bytes)", value.len())
}

/// A size in bytes, KiB or MiB.
fn size(bytes: u64) -> String {
    if bytes < 10 * 1024 {
        format!("{bytes} bytes")
    } else if bytes < 10 * 1024 * 1024 {
        format!("{:.1} KiB", bytes as f64 / 1024.0)
    } else {
        format!("{:.1} MiB", bytes as f64 / (1024.0 * 1024.0))
    }
}

impl fmt::Display for RecordingInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{}: {}, {}, written by {}{}",
            self.path.display(),
            size(self.file_size_bytes),
            if self.finished {
                "finished"
            } else {
                "NOT FINISHED"
            },
            if self.library.is_empty() {
                "an unknown library"
            } else {
                &self.library
            },
            if self.profile.is_empty() {
                String::new()
            } else {
                format!(", profile {:?}", self.profile)
            }
        )?;
        if let Some(note) = &self.note {
            writeln!(f, "note: {note}")?;
        }
        match (self.start_time_ns, self.end_time_ns) {
            (Some(start), Some(end)) => writeln!(
                f,
                "time: {} s to {} s ({} s), {} messages on {} channels",
                seconds(start),
                seconds(end),
                seconds(end.saturating_sub(start)),
                self.message_count,
                self.channels.len()
            )?,
            _ => writeln!(f, "time: no messages, {} channels", self.channels.len())?,
        }
        writeln!(f, "channels:")?;
        let headings = [
            "topic",
            "schema",
            "encoding",
            "messages",
            "first [s]",
            "last [s]",
        ];
        let rows: Vec<[String; 6]> = self
            .channels
            .iter()
            .map(|c| {
                [
                    c.topic.clone(),
                    if c.schema_name.is_empty() {
                        "(no schema)".to_string()
                    } else {
                        c.schema_name.clone()
                    },
                    c.message_encoding.clone(),
                    c.message_count.to_string(),
                    c.first_time_ns.map_or("-".into(), seconds),
                    c.last_time_ns.map_or("-".into(), seconds),
                ]
            })
            .collect();
        let mut widths = headings.map(|h| h.chars().count());
        for row in &rows {
            for (w, cell) in widths.iter_mut().zip(row) {
                *w = (*w).max(cell.chars().count());
            }
        }
        let line = |f: &mut fmt::Formatter<'_>, cells: [&str; 6]| {
            writeln!(
                f,
                "  {:<w0$}  {:<w1$}  {:<w2$}  {:>w3$}  {:>w4$}  {:>w5$}",
                cells[0],
                cells[1],
                cells[2],
                cells[3],
                cells[4],
                cells[5],
                w0 = widths[0],
                w1 = widths[1],
                w2 = widths[2],
                w3 = widths[3],
                w4 = widths[4],
                w5 = widths[5],
            )
        };
        line(f, headings)?;
        for row in &rows {
            line(f, row.each_ref().map(String::as_str))?;
        }
        if self.metadata.is_empty() {
            writeln!(f, "metadata: none")?;
        } else {
            writeln!(f, "metadata:")?;
            for m in &self.metadata {
                writeln!(f, "  {} ({} entries)", m.name, m.entries.len())?;
                for (key, value) in &m.entries {
                    writeln!(f, "    {key}: {}", shorten(value))?;
                }
            }
        }
        if self.attachments.is_empty() {
            writeln!(f, "attachments: none")?;
        } else {
            writeln!(f, "attachments:")?;
            for a in &self.attachments {
                writeln!(
                    f,
                    "  {} ({}, {} bytes)",
                    a.name,
                    if a.media_type.is_empty() {
                        "no media type"
                    } else {
                        &a.media_type
                    },
                    a.size_bytes
                )?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shortening() {
        assert_eq!(shorten("hpgr run a.toml"), "hpgr run a.toml");
        let scene = "[rolls]\ndiameter_mm = 1400\n";
        assert_eq!(shorten(scene), "[rolls] … (2 lines, 27 bytes)");
        let long = "x".repeat(150);
        assert!(shorten(&long).starts_with(&"x".repeat(100)));
        assert!(shorten(&long).ends_with("(1 line, 150 bytes)"));
        assert_eq!(seconds(1_500_000_000), "1.500000000");
    }

    /// A header followed by zeros (what a file system may leave after a crash) is read up to
    /// the zeros, not 9 bytes at a time through them as records of opcode 0.
    #[test]
    fn zeros_after_the_header_end_the_scan_at_once() {
        let dir = std::env::temp_dir().join(format!("hpgr-info-zeros-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("zeros.mcap");
        let mut bytes = mcap::MAGIC.to_vec();
        // The header record: opcode 1, its length, then its profile and library strings.
        let body = [0u32.to_le_bytes(), 0u32.to_le_bytes()].concat();
        bytes.push(mcap::records::op::HEADER);
        bytes.extend((body.len() as u64).to_le_bytes());
        bytes.extend(&body);
        bytes.resize(bytes.len() + 20_000_000, 0);
        std::fs::write(&path, &bytes).unwrap();
        let clock = std::time::Instant::now();
        let read = info(&path).unwrap();
        let took_s = clock.elapsed().as_secs_f64();
        assert!(!read.finished && read.message_count == 0);
        let note = read.note.unwrap_or_default();
        assert!(note.contains("record 2 has opcode 0"), "{note}");
        // 2.2 million zero records took 4.7 s before.
        assert!(took_s < 1.0, "{took_s} s");
        // A record whose length runs past the file's end (200 MB in a file of 10 MB) is said to,
        // before a buffer of that length is allocated.
        bytes.truncate(bytes.len() - 20_000_000);
        bytes.push(mcap::records::op::CHANNEL);
        bytes.extend(200_000_000u64.to_le_bytes());
        bytes.resize(bytes.len() + 10_000_000, 0);
        std::fs::write(&path, &bytes).unwrap();
        let note = info(&path).unwrap().note.unwrap_or_default();
        assert!(note.contains("record 2 runs past the file's end"), "{note}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
