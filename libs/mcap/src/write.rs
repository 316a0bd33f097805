//! Crash-safe MCAP writing.
//!
//! [`LogWriter`] writes zstd chunks straight to the final path. Every completed chunk is handed
//! to the OS at once ([`mcap::Writer::flush`] closes the chunk and flushes the file), at the
//! latest after [`WriteOptions::flush_interval`] or [`WriteOptions::chunk_bytes`], so a process
//! killed with SIGKILL leaves a file whose completed chunks every MCAP reader can read (the
//! summary and index are missing; [`crate::LogReader`] and `mcap recover` handle that). A clean
//! [`LogWriter::finish`] writes the summary section and index.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::Duration;

use arrow::array::{Array, ArrayRef};
use arrow::datatypes::DataType;
use feelforce_schemas::Meta;
use mcap::records::MessageHeader;

use crate::codec::{self, MESSAGE_ENCODING, SCHEMA_ENCODING};
use crate::{LogError, Result};

/// Options of a [`LogWriter`]. `Default` gives the recorder's defaults.
#[derive(Debug, Clone)]
pub struct WriteOptions {
    /// Compress chunks with zstd (on by default).
    pub zstd: bool,
    /// Close the current chunk once this many message bytes are in it (default 4 MiB).
    pub chunk_bytes: u64,
    /// Close the current chunk at least this often (default 500 ms) in the messages' log time,
    /// bounding what a crash loses (log time, not the host's clock: the same messages give the
    /// same file).
    pub flush_interval: Duration,
    /// Make the file durable (`fsync`) at least this often (default 2 s) in the messages' log
    /// time, when [`LogWriter::sync_due`] says so: the most a power loss can lose.
    pub sync_interval: Duration,
}

impl Default for WriteOptions {
    fn default() -> Self {
        Self {
            zstd: true,
            chunk_bytes: 4 << 20,
            flush_interval: Duration::from_millis(500),
            sync_interval: Duration::from_secs(2),
        }
    }
}

/// A message encoded by someone else, with its channel's description.
#[derive(Debug, Clone, Copy)]
pub struct Encoded<'a> {
    /// Channel topic.
    pub topic: &'a str,
    /// Schema name (`foxglove.RawImage`).
    pub schema_name: &'a str,
    /// Schema encoding (`protobuf`, `jsonschema`).
    pub schema_encoding: &'a str,
    /// Schema data (a protobuf `FileDescriptorSet`, a JSON schema).
    pub schema_data: &'a [u8],
    /// Message encoding (`protobuf`, `json`).
    pub message_encoding: &'a str,
    /// The message.
    pub data: &'a [u8],
}

/// Per-topic counters of a writer.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TopicStats {
    /// Messages written.
    pub messages: u64,
    /// Payload bytes written (encoded).
    pub bytes: u64,
}

/// Writes feelforce messages into one MCAP file.
pub struct LogWriter {
    inner: Option<mcap::Writer<BufWriter<File>>>,
    /// The same open file, for `fsync`.
    sync_file: File,
    path: PathBuf,
    opts: WriteOptions,
    channels: HashMap<(String, DataType), u16>,
    /// Channels of already-encoded messages, by topic and schema name.
    encoded: HashMap<(String, String), u16>,
    sequence: HashMap<u16, u32>,
    stats: BTreeMap<String, TopicStats>,
    bytes_in_chunk: u64,
    /// Log time of the last chunk close (the first message's, before any).
    last_flush_ns: Option<u64>,
    /// Log time of the last `fsync` (the first check's, before any).
    last_sync_ns: Option<u64>,
}

/// A writer's error, with the file it was writing.
fn at(path: &Path, e: LogError) -> LogError {
    match e {
        LogError::Mcap(source) => LogError::Write {
            path: path.to_path_buf(),
            source,
        },
        e => e,
    }
}

impl LogWriter {
    /// Creates `path` and writes the MCAP header. A regular file already there is replaced,
    /// not truncated: it is unlinked first, so a reader of the old file keeps its bytes.
    pub fn create(path: impl AsRef<Path>, opts: WriteOptions) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        let io = |source| LogError::Io {
            path: path.clone(),
            source,
        };
        if std::fs::symlink_metadata(&path).is_ok_and(|m| m.file_type().is_file()) {
            std::fs::remove_file(&path).map_err(io)?;
        }
        let file = File::options()
            .write(true)
            .create(true)
            .truncate(true)
            .open(&path)
            .map_err(io)?;
        let sync_file = file.try_clone().map_err(io)?;
        let mcap_opts = mcap::WriteOptions::new()
            .compression(if opts.zstd {
                Some(mcap::Compression::Zstd)
            } else {
                None
            })
            .profile("feelforce")
            .library(concat!("feelforce-mcap ", env!("CARGO_PKG_VERSION")))
            // Chunks are closed by `maybe_flush`, which also flushes the file.
            .chunk_size(Some(u64::MAX));
        let inner = mcap::Writer::with_options(BufWriter::with_capacity(1 << 20, file), mcap_opts)?;
        Ok(Self {
            inner: Some(inner),
            sync_file,
            path,
            opts,
            channels: HashMap::new(),
            encoded: HashMap::new(),
            sequence: HashMap::new(),
            stats: BTreeMap::new(),
            bytes_in_chunk: 0,
            last_flush_ns: None,
            last_sync_ns: None,
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Counters per topic.
    pub fn stats(&self) -> &BTreeMap<String, TopicStats> {
        &self.stats
    }

    fn writer(&mut self) -> &mut mcap::Writer<BufWriter<File>> {
        // `inner` is only `None` after `finish`, which consumes `self`.
        self.inner.as_mut().expect("writer used after finish")
    }

    fn channel(&mut self, topic: &str, dt: &DataType) -> Result<u16> {
        if let Some(id) = self.channels.get(&(topic.to_owned(), dt.clone())) {
            return Ok(*id);
        }
        let schema = codec::schema_bytes(dt)?;
        let name = dt.to_string();
        let w = self.writer();
        let schema_id = w.add_schema(&name, SCHEMA_ENCODING, &schema)?;
        let mut md = BTreeMap::new();
        md.insert("arrow_type".to_owned(), name);
        let id = w.add_channel(schema_id, topic, MESSAGE_ENCODING, &md)?;
        self.channels.insert((topic.to_owned(), dt.clone()), id);
        Ok(id)
    }

    fn next_seq(&mut self, channel: u16) -> u32 {
        let s = self.sequence.entry(channel).or_insert(0);
        let v = *s;
        *s = s.wrapping_add(1);
        v
    }

    /// Writes one message. `log_time_ns` is the receive time, `publish_time_ns` the sender's
    /// timestamp; both are kept.
    pub fn write(
        &mut self,
        topic: &str,
        array: &ArrayRef,
        meta: &Meta,
        log_time_ns: u64,
        publish_time_ns: u64,
    ) -> Result<()> {
        let r = self.write_inner(topic, array, meta, log_time_ns, publish_time_ns);
        r.map_err(|e| at(&self.path, e))
    }

    fn write_inner(
        &mut self,
        topic: &str,
        array: &ArrayRef,
        meta: &Meta,
        log_time_ns: u64,
        publish_time_ns: u64,
    ) -> Result<()> {
        let channel_id = self.channel(topic, array.data_type())?;
        let bytes = codec::encode(array, meta)?;
        let sequence = self.next_seq(channel_id);
        self.writer().write_to_known_channel(
            &MessageHeader {
                channel_id,
                sequence,
                log_time: log_time_ns,
                publish_time: publish_time_ns,
            },
            &bytes,
        )?;
        let st = self.stats.entry(topic.to_owned()).or_default();
        st.messages += 1;
        st.bytes += bytes.len() as u64;
        self.bytes_in_chunk += bytes.len() as u64;
        self.maybe_flush_at(log_time_ns)
    }

    /// Writes one message that is already encoded (e.g. a Foxglove protobuf or JSON message)
    /// on its own channel: one channel per topic and schema, registered on first use.
    pub fn write_encoded(
        &mut self,
        msg: &Encoded<'_>,
        log_time_ns: u64,
        publish_time_ns: u64,
    ) -> Result<()> {
        let r = self.write_encoded_inner(msg, log_time_ns, publish_time_ns);
        r.map_err(|e| at(&self.path, e))
    }

    fn write_encoded_inner(
        &mut self,
        msg: &Encoded<'_>,
        log_time_ns: u64,
        publish_time_ns: u64,
    ) -> Result<()> {
        let key = (msg.topic.to_owned(), msg.schema_name.to_owned());
        let channel_id = match self.encoded.get(&key) {
            Some(id) => *id,
            None => {
                let w = self.writer();
                let sid = w.add_schema(msg.schema_name, msg.schema_encoding, msg.schema_data)?;
                let id = w.add_channel(sid, msg.topic, msg.message_encoding, &BTreeMap::new())?;
                self.encoded.insert(key, id);
                id
            }
        };
        let sequence = self.next_seq(channel_id);
        self.writer().write_to_known_channel(
            &MessageHeader {
                channel_id,
                sequence,
                log_time: log_time_ns,
                publish_time: publish_time_ns,
            },
            msg.data,
        )?;
        let st = self.stats.entry(msg.topic.to_owned()).or_default();
        st.messages += 1;
        st.bytes += msg.data.len() as u64;
        self.bytes_in_chunk += msg.data.len() as u64;
        self.maybe_flush_at_inner(log_time_ns)
    }

    /// Closes the chunk and flushes when it is full.
    pub fn maybe_flush(&mut self) -> Result<()> {
        if self.bytes_in_chunk >= self.opts.chunk_bytes {
            self.flush()?;
        }
        Ok(())
    }

    /// Closes the chunk and flushes when it is full or, at log time `now_ns`, older than the
    /// flush interval (call it on quiet inputs too, so the last messages still land).
    pub fn maybe_flush_at(&mut self, now_ns: u64) -> Result<()> {
        let r = self.maybe_flush_at_inner(now_ns);
        r.map_err(|e| at(&self.path, e))
    }

    fn maybe_flush_at_inner(&mut self, now_ns: u64) -> Result<()> {
        let since = *self.last_flush_ns.get_or_insert(now_ns);
        let old = now_ns.saturating_sub(since) >= self.opts.flush_interval.as_nanos() as u64;
        if self.bytes_in_chunk >= self.opts.chunk_bytes || old {
            self.flush()?;
            self.last_flush_ns = Some(now_ns);
        }
        Ok(())
    }

    /// Closes the current chunk and hands everything written so far to the OS.
    pub fn flush(&mut self) -> Result<()> {
        let r = self.flush_inner();
        r.map_err(|e| at(&self.path, e))
    }

    fn flush_inner(&mut self) -> Result<()> {
        if self.bytes_in_chunk > 0 {
            self.writer().flush()?;
        }
        self.bytes_in_chunk = 0;
        Ok(())
    }

    /// Whether a [`LogWriter::sync`] is due at log time `now_ns` (the sync interval passed
    /// since the last one; the first call starts the count).
    pub fn sync_due(&mut self, now_ns: u64) -> bool {
        let since = *self.last_sync_ns.get_or_insert(now_ns);
        now_ns.saturating_sub(since) >= self.opts.sync_interval.as_nanos() as u64
    }

    /// Closes the chunk, hands everything to the OS and waits until it is on the disk
    /// (`fsync`), at log time `now_ns`.
    pub fn sync(&mut self, now_ns: u64) -> Result<()> {
        let r = self.sync_inner(now_ns);
        r.map_err(|e| at(&self.path, e))
    }

    fn sync_inner(&mut self, now_ns: u64) -> Result<()> {
        self.writer().flush()?;
        self.bytes_in_chunk = 0;
        self.last_flush_ns = Some(now_ns);
        self.sync_file.sync_data().map_err(|source| LogError::Io {
            path: self.path.clone(),
            source,
        })?;
        self.last_sync_ns = Some(now_ns);
        Ok(())
    }

    /// Writes an MCAP metadata record (a named string map), e.g. the recorder's counters.
    pub fn write_metadata(&mut self, name: &str, entries: BTreeMap<String, String>) -> Result<()> {
        let r = self.write_metadata_inner(name, entries);
        r.map_err(|e| at(&self.path, e))
    }

    fn write_metadata_inner(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<()> {
        self.writer().write_metadata(&mcap::records::Metadata {
            name: name.to_owned(),
            metadata: entries,
        })?;
        Ok(())
    }

    /// Writes the summary section and index, and closes the file.
    pub fn finish(mut self) -> Result<BTreeMap<String, TopicStats>> {
        let mut w = self.inner.take().expect("finish called once");
        w.finish().map_err(|e| at(&self.path, e.into()))?;
        let file = w.into_inner();
        let file = file.into_inner().map_err(|e| LogError::Io {
            path: self.path.clone(),
            source: e.into_error(),
        })?;
        file.sync_all().map_err(|source| LogError::Io {
            path: self.path.clone(),
            source,
        })?;
        Ok(std::mem::take(&mut self.stats))
    }
}
