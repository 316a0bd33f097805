//! Recovering MCAP reading.
//!
//! [`LogReader`] walks the data section record by record, so it reads files without a summary
//! (a recorder killed mid-run) and keeps going past damage: a chunk whose CRC or compression is
//! broken is reported as a [`Problem`] with its byte offset and skipped; a record whose length
//! runs past the end of the file (truncation) is reported and the reader then looks for the next
//! intact chunk after it. Everything readable is yielded, in file order.

use std::borrow::Cow;
use std::collections::HashMap;
use std::sync::Arc;

/// MCAP magic bytes.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
const OP_CHUNK: u8 = 0x06;
const OP_DATA_END: u8 = 0x0F;
const OP_FOOTER: u8 = 0x02;
/// The largest chunk decompressed (feelforce writes chunks of a few MB).
pub const MAX_CHUNK_BYTES: u64 = 512 << 20;

const OP_SCHEMA: u8 = 0x03;
const OP_CHANNEL: u8 = 0x04;
const OP_MESSAGE: u8 = 0x05;

/// The records this reader uses, parsed here with every length checked against the record
/// (the mcap crate's parser reserves what a crafted count claims: gigabytes, an abort).
enum Rec<'a> {
    Schema {
        id: u16,
        name: String,
        encoding: String,
    },
    Channel {
        id: u16,
        schema_id: u16,
        topic: String,
        message_encoding: String,
    },
    Message {
        channel_id: u16,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
        data: &'a [u8],
    },
    Chunk {
        uncompressed_size: u64,
        uncompressed_crc: u32,
        compression: String,
        data: &'a [u8],
    },
    Other,
}

/// A cursor over one record's body.
struct Body<'a> {
    b: &'a [u8],
}

impl<'a> Body<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        if n > self.b.len() {
            return Err(format!(
                "a field of {n} bytes where {} remain in the record",
                self.b.len()
            ));
        }
        let (h, t) = self.b.split_at(n);
        self.b = t;
        Ok(h)
    }
    fn u16(&mut self) -> Result<u16, String> {
        Ok(u16::from_le_bytes(
            self.take(2)?.try_into().unwrap_or_default(),
        ))
    }
    fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().unwrap_or_default(),
        ))
    }
    fn u64(&mut self) -> Result<u64, String> {
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().unwrap_or_default(),
        ))
    }
    fn string(&mut self) -> Result<String, String> {
        let n = self.u32()? as usize;
        Ok(String::from_utf8_lossy(self.take(n)?).into_owned())
    }
}

fn parse(op: u8, body: &[u8]) -> Result<Rec<'_>, String> {
    let mut b = Body { b: body };
    Ok(match op {
        OP_SCHEMA => {
            let id = b.u16()?;
            let name = b.string()?;
            let encoding = b.string()?;
            let n = b.u32()? as usize;
            b.take(n)?;
            Rec::Schema { id, name, encoding }
        }
        OP_CHANNEL => {
            let id = b.u16()?;
            let schema_id = b.u16()?;
            let topic = b.string()?;
            let message_encoding = b.string()?;
            // the metadata map: its byte length, then key/value strings (not used)
            let n = b.u32()? as usize;
            b.take(n)?;
            Rec::Channel {
                id,
                schema_id,
                topic,
                message_encoding,
            }
        }
        OP_MESSAGE => Rec::Message {
            channel_id: b.u16()?,
            sequence: b.u32()?,
            log_time: b.u64()?,
            publish_time: b.u64()?,
            data: b.b,
        },
        OP_CHUNK => {
            b.u64()?; // message start time
            b.u64()?; // message end time
            let uncompressed_size = b.u64()?;
            let uncompressed_crc = b.u32()?;
            let compression = b.string()?;
            let n = usize::try_from(b.u64()?).unwrap_or(usize::MAX);
            let data = b.take(n)?;
            Rec::Chunk {
                uncompressed_size,
                uncompressed_crc,
                compression,
                data,
            }
        }
        _ => Rec::Other,
    })
}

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

/// Where a [`LogReader`] reads from: bytes in memory, or a file read record by record (never
/// memory-mapped: a file truncated under a map faults the process with SIGBUS; read with
/// `pread`, a truncation is a short read, reported as a problem).
enum Source<'a> {
    Mem(&'a [u8]),
    File { file: std::fs::File, len: usize },
}

impl<'a> Source<'a> {
    fn len(&self) -> usize {
        match self {
            Source::Mem(b) => b.len(),
            Source::File { len, .. } => *len,
        }
    }

    /// `n` bytes at `pos` (the caller checked that they lie within `len`).
    fn read(&self, pos: usize, n: usize) -> Result<Cow<'a, [u8]>, String> {
        match self {
            Source::Mem(b) => b
                .get(pos..pos.saturating_add(n))
                .map(Cow::Borrowed)
                .ok_or_else(|| format!("{n} bytes at {pos} lie past the end")),
            Source::File { file, .. } => {
                use std::os::unix::fs::FileExt;
                let mut v = Vec::new();
                v.try_reserve_exact(n)
                    .map_err(|e| format!("cannot hold a record of {n} bytes: {e}"))?;
                v.resize(n, 0);
                file.read_exact_at(&mut v, pos as u64).map_err(|e| {
                    format!("reading {n} bytes at {pos}: {e} (was the file truncated while it was read?)")
                })?;
                Ok(Cow::Owned(v))
            }
        }
    }
}

/// Iterates over the messages of an MCAP file, held in memory ([`LogReader::new`]) or read
/// from disk as it goes ([`LogReader::open`]).
pub struct LogReader<'a> {
    src: Source<'a>,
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
            src: Source::Mem(buf),
            pos: MAGIC.len(),
            done: false,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            pending: Default::default(),
        })
    }

    /// Reads the file at `path` record by record from disk (the length it has now: what is
    /// appended later is not read; a truncation while reading is a problem, never a fault).
    pub fn open(path: &std::path::Path) -> crate::Result<LogReader<'static>> {
        let io = |source| crate::LogError::Io {
            path: path.to_path_buf(),
            source,
        };
        let file = std::fs::File::open(path).map_err(io)?;
        let len = file.metadata().map_err(io)?.len();
        let len = usize::try_from(len).map_err(|_| {
            crate::LogError::NotMcap(format!("{}: {len} bytes is too large", path.display()))
        })?;
        let src = Source::File { file, len };
        let head = src
            .read(0, MAGIC.len().min(len))
            .map_err(|e| crate::LogError::NotMcap(format!("{}: {e}", path.display())))?;
        if head.as_ref() != MAGIC {
            return Err(crate::LogError::NotMcap(format!(
                "{}: the first bytes are {:02x?}, expected the MCAP magic {:02x?}",
                path.display(),
                head.as_ref(),
                MAGIC
            )));
        }
        Ok(LogReader {
            src,
            pos: MAGIC.len(),
            done: false,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            pending: Default::default(),
        })
    }

    /// Log time of the first and last message, ns, from the statistics in the file's summary
    /// section (`None` for a file without one, e.g. one cut short by a crash, or with no
    /// messages).
    pub fn time_range_ns(&self) -> Option<(u64, u64)> {
        const FOOTER: usize = 1 + 8 + 20 + 8;
        const OP_STATISTICS: u8 = 0x0B;
        let total = self.src.len();
        let tail = self.src.read(total.checked_sub(FOOTER)?, FOOTER).ok()?;
        if &tail[29..] != MAGIC || tail[0] != OP_FOOTER {
            return None;
        }
        let summary_start =
            usize::try_from(u64::from_le_bytes(tail[9..17].try_into().ok()?)).ok()?;
        let summary_end = total - FOOTER;
        if summary_start == 0
            || summary_start > summary_end
            || summary_end - summary_start > 64 << 20
        {
            return None;
        }
        let summary = self
            .src
            .read(summary_start, summary_end - summary_start)
            .ok()?;
        let mut pos = 0usize;
        while pos + 9 <= summary.len() {
            let op = summary[pos];
            let len = usize::try_from(u64::from_le_bytes(
                summary[pos + 1..pos + 9].try_into().ok()?,
            ))
            .ok()?;
            let body = summary.get(pos + 9..(pos + 9).checked_add(len)?)?;
            if op == OP_STATISTICS {
                let mut b = Body { b: body };
                let count = b.u64().ok()?;
                b.take(2 + 4 + 4 + 4 + 4).ok()?;
                let (first, last) = (b.u64().ok()?, b.u64().ok()?);
                return (count > 0).then_some((first, last));
            }
            pos += 9 + len;
        }
        None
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
        const BLOCK: usize = 1 << 20;
        let total = self.src.len();
        let mut at = from;
        while at + 9 <= total {
            // a block plus the 8 length bytes of a candidate at its end
            let n = (BLOCK + 8).min(total - at);
            let block = self.src.read(at, n).ok()?;
            let scan = n - 8;
            for k in 0..scan {
                if block[k] != OP_CHUNK {
                    continue;
                }
                let len = u64::from_le_bytes(block[k + 1..k + 9].try_into().unwrap_or([0xff; 8]));
                let p = at + k;
                let Some(end) = usize::try_from(len)
                    .ok()
                    .and_then(|l| (p + 9).checked_add(l))
                else {
                    continue;
                };
                // A chunk header is at least 8+8+8+4+4+8 bytes.
                if len < 40 || end > total {
                    continue;
                }
                if let Ok(body) = self.src.read(p + 9, end - p - 9)
                    && matches!(parse(OP_CHUNK, &body), Ok(Rec::Chunk { .. }))
                {
                    return Some(p);
                }
            }
            at += scan;
        }
        None
    }

    fn handle(&mut self, offset: usize, record: Rec<'_>) {
        match record {
            Rec::Schema { id, name, encoding } => {
                self.schemas.insert(id, (name, encoding));
            }
            Rec::Channel {
                id,
                schema_id,
                topic,
                message_encoding,
            } => {
                let (schema_name, schema_encoding) =
                    self.schemas.get(&schema_id).cloned().unwrap_or_default();
                self.channels.entry(id).or_insert_with(|| {
                    Arc::new(ChannelInfo {
                        id,
                        topic,
                        message_encoding,
                        schema_name,
                        schema_encoding,
                    })
                });
            }
            Rec::Message {
                channel_id,
                sequence,
                log_time,
                publish_time,
                data,
            } => match self.channels.get(&channel_id) {
                Some(ch) => self.pending.push_back(ReadItem::Message(LoggedMessage {
                    channel: ch.clone(),
                    sequence,
                    log_time,
                    publish_time,
                    data: data.to_vec(),
                    offset: offset as u64,
                })),
                None => self.problem(
                    offset,
                    format!(
                        "message on channel {channel_id} whose channel record is missing (lost with a damaged chunk?)"
                    ),
                ),
            },
            Rec::Chunk {
                uncompressed_size,
                uncompressed_crc,
                compression,
                data,
            } => self.handle_chunk(offset, uncompressed_size, uncompressed_crc, &compression, data),
            Rec::Other => {}
        }
    }

    fn handle_chunk(
        &mut self,
        offset: usize,
        uncompressed_size: u64,
        uncompressed_crc: u32,
        compression: &str,
        data: &[u8],
    ) {
        // the decompressor is given the size the chunk declares: a crafted size (2^40) would
        // be allocated before anything is read
        if uncompressed_size > MAX_CHUNK_BYTES {
            return self.problem(
                offset,
                format!(
                    "chunk declares {} uncompressed bytes (at most {MAX_CHUNK_BYTES} are read): skipped",
                    uncompressed_size
                ),
            );
        }
        if compression.is_empty() && uncompressed_size != data.len() as u64 {
            return self.problem(
                offset,
                format!(
                    "uncompressed chunk declares {} bytes but holds {}: skipped",
                    uncompressed_size,
                    data.len()
                ),
            );
        }
        // decompressed here, into at most the declared size (the mcap crate's chunk reader
        // reserves what a record inside claims, unbounded)
        let raw: Cow<'_, [u8]> = match compression {
            "" => Cow::Borrowed(data),
            "zstd" => match zstd::bulk::decompress(data, uncompressed_size as usize) {
                Ok(v) => Cow::Owned(v),
                Err(e) => {
                    return self.problem(
                        offset,
                        format!(
                            "damaged chunk: zstd: {e} (declared {} bytes); its records skipped",
                            uncompressed_size
                        ),
                    );
                }
            },
            other => {
                return self.problem(
                    offset,
                    format!(
                        "chunk compressed with {other:?}: only zstd and none are read; skipped"
                    ),
                );
            }
        };
        if raw.len() as u64 != uncompressed_size {
            return self.problem(
                offset,
                format!(
                    "damaged chunk: {} bytes decompressed, {} declared; its records skipped",
                    raw.len(),
                    uncompressed_size
                ),
            );
        }
        if uncompressed_crc != 0 {
            let crc = crc32fast::hash(&raw);
            if crc != uncompressed_crc {
                return self.problem(
                    offset,
                    format!(
                        "damaged chunk: CRC {crc:08x}, {:08x} saved; its records skipped",
                        uncompressed_crc
                    ),
                );
            }
        }
        let mut records = Vec::new();
        let mut pos = 0usize;
        while pos < raw.len() {
            let Some(head) = raw.get(pos..pos + 9) else {
                return self.problem(
                    offset,
                    format!("damaged chunk: a record header cut at byte {pos} of the chunk; its records skipped"),
                );
            };
            let op = head[0];
            let len = u64::from_le_bytes(head[1..9].try_into().unwrap_or([0xff; 8]));
            let end = usize::try_from(len)
                .ok()
                .and_then(|l| (pos + 9).checked_add(l))
                .filter(|&e| e <= raw.len());
            let Some(end) = end else {
                return self.problem(
                    offset,
                    format!(
                        "damaged chunk: a record (opcode 0x{op:02x}) at byte {pos} of the chunk claims {len} bytes, {} remain; its records skipped",
                        raw.len() - pos - 9
                    ),
                );
            };
            match parse(op, &raw[pos + 9..end]) {
                Ok(rec) => records.push(rec),
                Err(e) => {
                    return self.problem(
                        offset,
                        format!(
                            "damaged chunk: record (opcode 0x{op:02x}) at byte {pos} of the chunk: {e}; its records skipped"
                        ),
                    );
                }
            }
            pos = end;
        }
        for rec in records {
            self.handle(offset, rec);
        }
    }

    fn step(&mut self) {
        let total = self.src.len();
        let start = self.pos;
        let rest = total - start;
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
        let head = match self.src.read(start, 9) {
            Ok(h) => h,
            Err(e) => {
                self.problem(start, e);
                self.done = true;
                return;
            }
        };
        let op = head[0];
        let len = u64::from_le_bytes(head[1..9].try_into().unwrap_or([0; 8]));
        let body_start = start + 9;
        let end = body_start.checked_add(usize::try_from(len).unwrap_or(usize::MAX));
        let Some(end) = end.filter(|&e| e <= total) else {
            self.problem(
                start,
                if op == OP_CHUNK && len == u64::MAX {
                    // the writer fills a chunk's length in when it closes the chunk
                    format!(
                        "file cut short: the chunk being written when the recording stopped ({} bytes) was never closed; its messages are lost",
                        total - body_start
                    )
                } else {
                    format!(
                        "record (opcode 0x{op:02x}) claims {len} bytes but only {} remain: file truncated or corrupt",
                        total - body_start
                    )
                },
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
            OP_SCHEMA | OP_CHANNEL | OP_MESSAGE | OP_CHUNK => {
                let body = match self.src.read(body_start, end - body_start) {
                    Ok(b) => b,
                    Err(e) => {
                        self.problem(start, e);
                        self.done = true;
                        return;
                    }
                };
                match parse(op, &body) {
                    Ok(record) => self.handle(start, record),
                    Err(e) => {
                        self.problem(start, format!("record (opcode 0x{op:02x}) unreadable: {e}"))
                    }
                }
            }
            // the records this reader does not use are skipped unread
            _ => {}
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
