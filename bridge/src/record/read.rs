//! Reading recordings back: a streaming scan of the records (finished or cut files alike) and
//! [`read_scalar_channels`].

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{ErrorKind, Read, Seek, SeekFrom};
use std::path::Path;

use mcap::records::{AttachmentHeader, Header, MessageHeader, Metadata, Record};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use super::error::{error_chain, RecordError};
use super::scalar::{self, Layout};
use super::writer::{SCALAR_CHANNEL_KIND, SCALAR_CHANNEL_KIND_KEY};

/// What a [`scan`] sees, record by record, in file order (data section only).
pub(crate) trait Visitor {
    /// The header record.
    fn header(&mut self, _header: &Header) {}
    /// A schema record.
    fn schema(
        &mut self,
        _id: u16,
        _name: &str,
        _encoding: &str,
        _data: &[u8],
    ) -> Result<(), RecordError> {
        Ok(())
    }
    /// A channel record.
    fn channel(&mut self, _channel: &mcap::records::Channel) -> Result<(), RecordError> {
        Ok(())
    }
    /// A message record.
    fn message(&mut self, _header: &MessageHeader, _data: &[u8]) -> Result<(), RecordError> {
        Ok(())
    }
    /// A metadata record.
    fn metadata(&mut self, _metadata: Metadata) {}
    /// An attachment record, `size` bytes of data.
    fn attachment(&mut self, _header: &AttachmentHeader, _size: u64) {}
}

/// How a [`scan`] ended.
#[derive(Debug, Default)]
pub(crate) struct ScanEnd {
    /// The file ends with MCAP's magic bytes (it was finished).
    pub has_end_magic: bool,
    /// The data end record was reached.
    pub data_end: bool,
    /// Why reading stopped before the data end record, if it did: the file is cut inside a
    /// record, or a record is damaged or cannot be one (opcode 0).
    pub tail_error: Option<String>,
}

/// The size of the file at `path` and whether it ends with MCAP's magic bytes.
pub(crate) fn size_and_end_magic(path: &Path, file: &mut File) -> Result<(u64, bool), RecordError> {
    let size = file
        .metadata()
        .map_err(|e| RecordError::io(path, "reading the recording's size", e))?
        .len();
    let magic_len = mcap::MAGIC.len() as u64;
    if size < 2 * magic_len {
        return Ok((size, false));
    }
    let tail = read_range(path, file, size - magic_len, magic_len)?;
    Ok((size, tail == mcap::MAGIC))
}

/// Reads `len` bytes at `offset`.
pub(crate) fn read_range(
    path: &Path,
    file: &mut File,
    offset: u64,
    len: u64,
) -> Result<Vec<u8>, RecordError> {
    let len_usize = usize::try_from(len)
        .map_err(|_| RecordError::format(path, format!("a record of {len} bytes is too large")))?;
    let mut buf = vec![0; len_usize];
    file.seek(SeekFrom::Start(offset))
        .and_then(|_| file.read_exact(&mut buf))
        .map_err(|e| {
            RecordError::io(
                path,
                format!("reading {len} bytes at offset {offset} of the recording"),
                e,
            )
        })?;
    Ok(buf)
}

/// Opens a recording, checking its start magic.
pub(crate) fn open(path: &Path) -> Result<File, RecordError> {
    let mut file =
        File::open(path).map_err(|e| RecordError::io(path, "opening the recording", e))?;
    let mut magic = [0u8; 8];
    match file.read_exact(&mut magic) {
        Ok(()) if magic == mcap::MAGIC => {}
        Ok(()) => {
            return Err(RecordError::format(
                path,
                "not an MCAP file (it does not start with MCAP's magic bytes)",
            ))
        }
        Err(e) if e.kind() == ErrorKind::UnexpectedEof => {
            return Err(RecordError::format(
                path,
                "not an MCAP file (shorter than MCAP's magic bytes)",
            ))
        }
        Err(e) => return Err(RecordError::io(path, "reading the recording", e)),
    }
    file.seek(SeekFrom::Start(0))
        .map_err(|e| RecordError::io(path, "reading the recording", e))?;
    Ok(file)
}

/// The longest record a [`scan`] accepts from a file of `size` bytes: the file's size, or
/// [`MIN_RECORD_LENGTH_LIMIT_BYTES`] when larger, since a message decompressed from a chunk may
/// be longer than the whole compressed file. The limit keeps a damaged length field from
/// allocating without bound.
fn record_length_limit(size: u64) -> usize {
    usize::try_from(size.max(MIN_RECORD_LENGTH_LIMIT_BYTES)).unwrap_or(usize::MAX)
}

/// See [`record_length_limit`]: a snapshot of 16 million particles.
const MIN_RECORD_LENGTH_LIMIT_BYTES: u64 = 256 * 1024 * 1024;

/// Reads the data section of the recording at `path` from its start, chunks decompressed and
/// their CRCs checked, handing each record to `visitor`, up to the data end record or to where the
/// file is cut. Errors of the visitor and I/O errors are returned; a cut or damaged record ends
/// the scan with [`ScanEnd::tail_error`].
pub(crate) fn scan(path: &Path, visitor: &mut impl Visitor) -> Result<ScanEnd, RecordError> {
    let mut file = open(path)?;
    let (size, has_end_magic) = size_and_end_magic(path, &mut file)?;
    file.seek(SeekFrom::Start(0))
        .map_err(|e| RecordError::io(path, "reading the recording", e))?;
    let mut end = ScanEnd {
        has_end_magic,
        ..ScanEnd::default()
    };
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_emit_chunks(false)
            .with_validate_chunk_crcs(true)
            .with_skip_end_magic(true)
            .with_record_length_limit(record_length_limit(size)),
    );
    let mut records: u64 = 0;
    // Bytes of the file read so far.
    let mut position: u64 = 0;
    while let Some(event) = reader.next_event() {
        match event {
            Err(e) => {
                end.tail_error = Some(error_chain(&e));
                break;
            }
            Ok(LinearReadEvent::ReadRequest(need)) => {
                // A record longer than what is left of the file cannot be whole: said now,
                // before a buffer of its length is allocated. (A request of 1 byte is the
                // reader's probe for the file's end.)
                let left = size.saturating_sub(position);
                if need > 1 && need as u64 > left {
                    end.tail_error = Some(format!(
                        "record {} runs past the file's end: it needs {need} more bytes, the \
                         file has {left} left (cut, or its length is damaged)",
                        records + 1
                    ));
                    break;
                }
                let read = loop {
                    match file.read(reader.insert(need)) {
                        Ok(n) => break n,
                        Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                        Err(e) => return Err(RecordError::io(path, "reading the recording", e)),
                    }
                };
                reader.notify_read(read);
                position += read as u64;
            }
            Ok(LinearReadEvent::Record { data, opcode }) => {
                // MCAP has no opcode 0: zeros (a file system's after a crash, or damage). Read
                // on, each 9 zero bytes would be one more record to skip.
                if opcode == 0 {
                    end.tail_error = Some(format!(
                        "record {} has opcode 0, which MCAP does not have (zeros or damage); \
                         nothing from it on was read",
                        records + 1
                    ));
                    break;
                }
                records += 1;
                let record = match mcap::parse_record(opcode, data) {
                    Ok(record) => record,
                    Err(e) => {
                        end.tail_error = Some(error_chain(&e));
                        break;
                    }
                };
                match record {
                    Record::Header(header) => visitor.header(&header),
                    Record::Schema { header, data } => {
                        visitor.schema(header.id, &header.name, &header.encoding, &data)?
                    }
                    Record::Channel(channel) => visitor.channel(&channel)?,
                    Record::Message { header, data } => visitor.message(&header, &data)?,
                    Record::Metadata(metadata) => visitor.metadata(metadata),
                    Record::Attachment { header, data, .. } => {
                        visitor.attachment(&header, data.len() as u64)
                    }
                    Record::DataEnd(_) => {
                        end.data_end = true;
                        break;
                    }
                    _ => {}
                }
            }
        }
    }
    if end.has_end_magic {
        if let Some(error) = &end.tail_error {
            return Err(RecordError::format(
                path,
                format!("the file is finished but a record in it cannot be read: {error}"),
            ));
        }
    }
    Ok(end)
}

/// The messages of one scalar channel read back from a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct ScalarSeries {
    /// The protobuf message type, e.g. `hpgr.mbd.floating_roll.Outputs`.
    pub message_type: String,
    /// The field names, in the schema's order.
    pub field_names: Vec<String>,
    /// The log time of each message, ns (simulated time).
    pub times_ns: Vec<u64>,
    /// One row per message, one value per field (in `field_names` order), in the units the
    /// fields were written in.
    pub rows: Vec<Vec<f64>>,
}

impl ScalarSeries {
    /// The values of field `name` over time, or `None` if the channel has no such field.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let i = self.field_names.iter().position(|f| f == name)?;
        Some(self.rows.iter().map(|row| row[i]).collect())
    }
}

/// Reads every scalar channel (channels marked `hpgr.channel_kind = scalars`) of the recording at
/// `path`, keyed by topic, decoding the messages with the layout in each channel's schema (its
/// `FileDescriptorSet`), not with an assumed layout. Channels without messages are included,
/// empty.
///
/// A finished file must read completely; a file that was not finished (its run was killed) is
/// read up to where it was cut.
pub fn read_scalar_channels(path: &Path) -> Result<BTreeMap<String, ScalarSeries>, RecordError> {
    struct Reader<'p> {
        path: &'p Path,
        schemas: HashMap<u16, (String, String, Vec<u8>)>,
        channels: HashMap<u16, (String, Layout)>,
        series: BTreeMap<String, ScalarSeries>,
        row: Vec<f64>,
    }
    impl Visitor for Reader<'_> {
        fn schema(
            &mut self,
            id: u16,
            name: &str,
            encoding: &str,
            data: &[u8],
        ) -> Result<(), RecordError> {
            self.schemas
                .entry(id)
                .or_insert_with(|| (name.to_string(), encoding.to_string(), data.to_vec()));
            Ok(())
        }

        fn channel(&mut self, channel: &mcap::records::Channel) -> Result<(), RecordError> {
            let is_scalar = channel
                .metadata
                .get(SCALAR_CHANNEL_KIND_KEY)
                .map(String::as_str)
                == Some(SCALAR_CHANNEL_KIND);
            if !is_scalar || self.channels.contains_key(&channel.id) {
                return Ok(());
            }
            let decode_error = |reason: String| RecordError::Decode {
                path: self.path.to_path_buf(),
                topic: channel.topic.clone(),
                reason,
            };
            let Some((name, encoding, data)) = self.schemas.get(&channel.schema_id) else {
                return Err(decode_error(format!(
                    "the channel's schema {} is not in the file before it",
                    channel.schema_id
                )));
            };
            if encoding != "protobuf" || channel.message_encoding != "protobuf" {
                return Err(decode_error(format!(
                    "a scalar channel must be protobuf, this one has schema encoding {encoding:?} \
                     and message encoding {:?}",
                    channel.message_encoding
                )));
            }
            let layout = scalar::layout_from_descriptor(name, data)
                .map_err(|reason| decode_error(format!("schema {name}: {reason}")))?;
            if self.series.contains_key(&channel.topic) {
                return Err(decode_error("two scalar channels have this topic".into()));
            }
            self.series.insert(
                channel.topic.clone(),
                ScalarSeries {
                    message_type: name.clone(),
                    field_names: layout.fields.iter().map(|(n, _)| n.clone()).collect(),
                    times_ns: Vec::new(),
                    rows: Vec::new(),
                },
            );
            self.channels
                .insert(channel.id, (channel.topic.clone(), layout));
            Ok(())
        }

        fn message(&mut self, header: &MessageHeader, data: &[u8]) -> Result<(), RecordError> {
            let Some((topic, layout)) = self.channels.get(&header.channel_id) else {
                return Ok(());
            };
            scalar::decode_values(layout, data, &mut self.row).map_err(|reason| {
                RecordError::Decode {
                    path: self.path.to_path_buf(),
                    topic: topic.clone(),
                    reason: format!(
                        "message {} at {} ns: {reason}",
                        header.sequence, header.log_time
                    ),
                }
            })?;
            let series = self
                .series
                .get_mut(topic)
                .expect("every scalar channel has its series");
            series.times_ns.push(header.log_time);
            series.rows.push(self.row.clone());
            Ok(())
        }
    }

    let mut reader = Reader {
        path,
        schemas: HashMap::new(),
        channels: HashMap::new(),
        series: BTreeMap::new(),
        row: Vec::new(),
    };
    scan(path, &mut reader)?;
    Ok(reader.series)
}

/// One particle snapshot read back from [`TOPIC_PARTICLES`](super::TOPIC_PARTICLES).
#[derive(Debug, Clone, PartialEq)]
pub struct ParticleSnapshot {
    /// Its log time, ns (simulated time).
    pub time_ns: u64,
    /// The particles' centres, m (as recorded: `float32`).
    pub centres_m: Vec<[f64; 3]>,
    /// Their radii, m.
    pub radii_m: Vec<f64>,
}

/// Reads the particle snapshots whose log time lies in `[from_ns, to_ns]` from the recording at
/// `path` (finished or cut), in file order. Each `foxglove.PointCloud` must have the `float32`
/// fields `x`, `y`, `z` and `radius` that [`Recorder::write_particles`](super::Recorder)
/// writes; the fields are found by name in each message.
pub fn read_particle_snapshots(
    path: &Path,
    from_ns: u64,
    to_ns: u64,
) -> Result<Vec<ParticleSnapshot>, RecordError> {
    struct Reader<'p> {
        path: &'p Path,
        from_ns: u64,
        to_ns: u64,
        channel_id: Option<u16>,
        snapshots: Vec<ParticleSnapshot>,
    }
    impl Visitor for Reader<'_> {
        fn channel(&mut self, channel: &mcap::records::Channel) -> Result<(), RecordError> {
            if channel.topic == super::TOPIC_PARTICLES {
                self.channel_id = Some(channel.id);
            }
            Ok(())
        }

        fn message(&mut self, header: &MessageHeader, data: &[u8]) -> Result<(), RecordError> {
            if Some(header.channel_id) != self.channel_id
                || !(self.from_ns..=self.to_ns).contains(&header.log_time)
            {
                return Ok(());
            }
            let snapshot =
                decode_particles(header.log_time, data).map_err(|reason| RecordError::Decode {
                    path: self.path.to_path_buf(),
                    topic: super::TOPIC_PARTICLES.to_string(),
                    reason: format!("message at {} ns: {reason}", header.log_time),
                })?;
            self.snapshots.push(snapshot);
            Ok(())
        }
    }

    let mut reader = Reader {
        path,
        from_ns,
        to_ns,
        channel_id: None,
        snapshots: Vec::new(),
    };
    scan(path, &mut reader)?;
    Ok(reader.snapshots)
}

/// One `foxglove.PointCloud` of particles decoded.
fn decode_particles(time_ns: u64, data: &[u8]) -> Result<ParticleSnapshot, String> {
    use foxglove::messages::{packed_element_field::NumericType, PointCloud};
    use prost::Message;

    let cloud = PointCloud::decode(data).map_err(|e| e.to_string())?;
    let stride = cloud.point_stride as usize;
    if stride == 0 {
        return Err("the point stride is 0".into());
    }
    let offset = |name: &str| -> Result<usize, String> {
        let field = cloud
            .fields
            .iter()
            .find(|f| f.name == name)
            .ok_or_else(|| format!("the point cloud has no field {name:?}"))?;
        if field.r#type != NumericType::Float32 as i32 {
            return Err(format!("field {name:?} is not float32"));
        }
        let offset = field.offset as usize;
        if offset + 4 > stride {
            return Err(format!(
                "field {name:?} at offset {offset} does not fit the point stride {stride}"
            ));
        }
        Ok(offset)
    };
    let [x, y, z, radius] = [offset("x")?, offset("y")?, offset("z")?, offset("radius")?];
    if cloud.data.len() % stride != 0 {
        return Err(format!(
            "{} bytes of point data are not a whole number of {stride}-byte points",
            cloud.data.len()
        ));
    }
    let points = cloud.data.chunks_exact(stride);
    let f32_at = |point: &[u8], offset: usize| {
        f64::from(f32::from_le_bytes(
            point[offset..offset + 4].try_into().expect("4 bytes"),
        ))
    };
    Ok(ParticleSnapshot {
        time_ns,
        centres_m: points
            .clone()
            .map(|p| [f32_at(p, x), f32_at(p, y), f32_at(p, z)])
            .collect(),
        radii_m: points.map(|p| f32_at(p, radius)).collect(),
    })
}
