//! Recovering MCAP reading.
//!
//! [`LogReader`] walks the data section record by record, so it reads files without a summary
//! (a recorder killed mid-run) and keeps going past damage: a chunk whose CRC or compression is
//! broken is reported as a [`Problem`] with its byte offset and skipped; a record whose length
//! runs past the end of the file (truncation) is reported and the reader then looks for the next
//! intact chunk after it. Everything readable is yielded, in file order.

use std::collections::HashMap;
use std::sync::Arc;

use mcap::records::{ChunkHeader, Record};

/// MCAP magic bytes.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
const OP_CHUNK: u8 = 0x06;
const OP_DATA_END: u8 = 0x0F;
const OP_FOOTER: u8 = 0x02;

/// A channel as declared in the file.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelInfo {
    /// Channel id.
    pub id: u16,
    /// Topic (the recorder uses the dora input id).
    pub topic: String,
    /// Message encoding (`arrow.ipc` for feelforce channels).
    pub message_encoding: String,
    /// Schema name (the Arrow type for feelforce channels), empty without a schema.
    pub schema_name: String,
    /// Schema encoding.
    pub schema_encoding: String,
}

/// One message read from the file.
#[derive(Debug, Clone)]
pub struct LoggedMessage {
    /// Its channel.
    pub channel: Arc<ChannelInfo>,
    /// Per-channel sequence number.
    pub sequence: u32,
    /// Receive time, ns.
    pub log_time: u64,
    /// Sender time, ns.
    pub publish_time: u64,
    /// Message bytes.
    pub data: Vec<u8>,
    /// Byte offset of the record holding it (the message, or its chunk).
    pub offset: u64,
}

/// Damage found while reading.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// Byte offset of the damaged record in the file.
    pub offset: u64,
    /// What is wrong.
    pub what: String,
}

impl std::fmt::Display for Problem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "at byte offset {}: {}", self.offset, self.what)
    }
}

/// An item of a [`LogReader`].
#[derive(Debug, Clone)]
pub enum ReadItem {
    /// A message.
    Message(LoggedMessage),
    /// Damage; reading goes on after it.
    Problem(Problem),
}

/// Iterates over the messages of an MCAP file held in memory (or memory-mapped).
pub struct LogReader<'a> {
    buf: &'a [u8],
    pos: usize,
    done: bool,
    schemas: HashMap<u16, (String, String)>,
    channels: HashMap<u16, Arc<ChannelInfo>>,
    pending: std::collections::VecDeque<ReadItem>,
}

impl<'a> LogReader<'a> {
    /// Starts reading; fails only when the file does not start with the MCAP magic.
    pub fn new(buf: &'a [u8]) -> crate::Result<Self> {
        if buf.len() < MAGIC.len() || &buf[..MAGIC.len()] != MAGIC {
            return Err(crate::LogError::NotMcap(format!(
                "the first bytes are {:02x?}, expected the MCAP magic {:02x?}",
                &buf[..buf.len().min(8)],
                MAGIC
            )));
        }
        Ok(Self {
            buf,
            pos: MAGIC.len(),
            done: false,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            pending: Default::default(),
        })
    }

    /// Channels seen so far.
    pub fn channels(&self) -> impl Iterator<Item = &Arc<ChannelInfo>> {
        self.channels.values()
    }

    fn problem(&mut self, offset: usize, what: String) {
        self.pending.push_back(ReadItem::Problem(Problem {
            offset: offset as u64,
            what,
        }));
    }

    /// Looks for the next offset after `from` that holds a complete, parseable chunk record.
    fn resync(&self, from: usize) -> Option<usize> {
        let buf = self.buf;
        (from..buf.len().saturating_sub(9)).find(|&p| {
            if buf[p] != OP_CHUNK {
                return false;
            }
            let len = u64::from_le_bytes(buf[p + 1..p + 9].try_into().unwrap_or([0xff; 8]));
            let Some(end) = (p + 9).checked_add(len as usize) else {
                return false;
            };
            // A chunk header is at least 8+8+8+4+4+8 bytes.
            len >= 40
                && end <= buf.len()
                && matches!(
                    mcap::parse_record(OP_CHUNK, &buf[p + 9..end]),
                    Ok(Record::Chunk { .. })
                )
        })
    }

    fn handle(&mut self, offset: usize, record: Record<'_>) {
        match record {
            Record::Schema { header, .. } => {
                self.schemas
                    .insert(header.id, (header.name.clone(), header.encoding.clone()));
            }
            Record::Channel(c) => {
                let (schema_name, schema_encoding) =
                    self.schemas.get(&c.schema_id).cloned().unwrap_or_default();
                self.channels.entry(c.id).or_insert_with(|| {
                    Arc::new(ChannelInfo {
                        id: c.id,
                        topic: c.topic.clone(),
                        message_encoding: c.message_encoding.clone(),
                        schema_name,
                        schema_encoding,
                    })
                });
            }
            Record::Message { header, data } => match self.channels.get(&header.channel_id) {
                Some(ch) => self.pending.push_back(ReadItem::Message(LoggedMessage {
                    channel: ch.clone(),
                    sequence: header.sequence,
                    log_time: header.log_time,
                    publish_time: header.publish_time,
                    data: data.into_owned(),
                    offset: offset as u64,
                })),
                None => self.problem(
                    offset,
                    format!(
                        "message on channel {} whose channel record is missing (lost with a damaged chunk?)",
                        header.channel_id
                    ),
                ),
            },
            Record::Chunk { header, data } => self.handle_chunk(offset, header, &data),
            _ => {}
        }
    }

    fn handle_chunk(&mut self, offset: usize, header: ChunkHeader, data: &[u8]) {
        let reader = match mcap::read::ChunkReader::new(header, data) {
            Ok(r) => r,
            Err(e) => return self.problem(offset, format!("chunk unreadable: {e}")),
        };
        let mut records = Vec::new();
        for r in reader {
            match r {
                Ok(rec) => records.push(rec),
                Err(e) => {
                    self.problem(
                        offset,
                        format!("damaged chunk: {e}; its other records skipped"),
                    );
                    return;
                }
            }
        }
        for rec in records {
            self.handle(offset, rec);
        }
    }

    fn step(&mut self) {
        let buf = self.buf;
        let start = self.pos;
        let rest = buf.len() - start;
        if rest == 0 {
            self.problem(
                start,
                "file ends without a footer (recording was not finished)".into(),
            );
            self.done = true;
            return;
        }
        if rest < 9 {
            self.problem(start, format!("file truncated: {rest} trailing bytes"));
            self.done = true;
            return;
        }
        let op = buf[start];
        let len = u64::from_le_bytes(buf[start + 1..start + 9].try_into().unwrap_or([0; 8]));
        let body_start = start + 9;
        let end = body_start.checked_add(usize::try_from(len).unwrap_or(usize::MAX));
        let Some(end) = end.filter(|&e| e <= buf.len()) else {
            self.problem(
                start,
                format!(
                    "record (opcode 0x{op:02x}) claims {len} bytes but only {} remain: file truncated or corrupt",
                    buf.len() - body_start
                ),
            );
            match self.resync(start + 1) {
                Some(p) => {
                    self.problem(
                        p,
                        format!(
                            "resumed reading at the next intact chunk ({} bytes skipped)",
                            p - start
                        ),
                    );
                    self.pos = p;
                }
                None => self.done = true,
            }
            return;
        };
        self.pos = end;
        match op {
            OP_DATA_END | OP_FOOTER => {
                self.done = true;
            }
            _ => match mcap::parse_record(op, &buf[body_start..end]) {
                Ok(record) => self.handle(start, record),
                Err(e) => {
                    self.problem(start, format!("record (opcode 0x{op:02x}) unreadable: {e}"))
                }
            },
        }
    }
}

impl Iterator for LogReader<'_> {
    type Item = ReadItem;

    fn next(&mut self) -> Option<ReadItem> {
        loop {
            if let Some(item) = self.pending.pop_front() {
                return Some(item);
            }
            if self.done {
                return None;
            }
            self.step();
        }
    }
}
