//! # recorder: every input into one MCAP file
//!
//! Pure core of the `ff-recorder` node: [`Recorder`] takes each input message (payload, metadata,
//! receive time, sender time), writes it with [`feelforce_mcap::LogWriter`] on a channel named
//! after the input, and counts what it receives. Losses upstream are made visible: when a
//! sender numbers its messages (`seq` key), every gap is counted and logged, and the counts go
//! into the file as an MCAP metadata record `feelforce.recorder` at a clean stop.
//!
//! Wired to a collection session (`ff-session`'s `control`, no `FF_RECORDER_PATH`), it writes
//! one file per episode ([`session::SessionRecorder`]): the messages *captured* between the
//! episode's start and stop (their `stamp_ns`, whatever order they arrive in), the streams
//! never dropped in between, and reports each episode on `report`.
#![warn(missing_docs)]

pub mod session;

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Duration;

use arrow::array::ArrayRef;
use clap::Parser;
use feelforce_foxglove::{Encoded, Translator};
use feelforce_geometry::Calibration;
use feelforce_mcap::{LogWriter, WriteOptions};
use feelforce_node::{Ctx, Flow, Message, Node, NodeDef, Port, PortKind};
use feelforce_schemas::meta::keys;
use feelforce_schemas::{EpisodeControl, EpisodeReport, Header, InputTally, Meta, MetaValue};

use crate::session::SessionRecorder;

/// Configuration, from the node's `env:` in the dataflow or from the command line.
#[derive(Debug, Clone, Parser)]
#[command(
    name = "ff-recorder",
    about = "Records every dora input into one MCAP file"
)]
pub struct Config {
    /// Output MCAP file (relative paths are relative to the dataflow's working directory).
    /// Unset when a session's `control` input says where each episode goes.
    #[arg(long, env = "FF_RECORDER_PATH")]
    pub path: Option<PathBuf>,
    /// Replace an existing file instead of refusing to start.
    #[arg(long, env = "FF_RECORDER_OVERWRITE", default_value_t = false)]
    pub overwrite: bool,
    /// Also write each input as Foxglove's own messages (`foxglove/...` channels: images,
    /// calibration, transforms, poses, keypoint overlays, 3D points, plottable force and
    /// gripper values; see feelforce-foxglove), next to the lossless Arrow channels, so the
    /// file opens in Foxglove. `false`: Arrow channels only (smaller files: images are not
    /// written twice).
    #[arg(long, env = "FF_RECORDER_FOXGLOVE", default_value_t = true, action = clap::ArgAction::Set)]
    pub foxglove: bool,
    /// The cameras' calibration YAML (`feelforce calibrate`): written once at the start as
    /// `foxglove.CameraCalibration` per camera and the `base` -> camera transforms.
    #[arg(long, env = "FF_RECORDER_CALIBRATION")]
    pub calibration: Option<PathBuf>,
    /// Close a chunk once it holds this many MiB.
    #[arg(long, env = "FF_RECORDER_CHUNK_MB", default_value_t = 4)]
    pub chunk_mb: u64,
    /// Close a chunk at least this often (ms): the most a crash can lose.
    #[arg(long, env = "FF_RECORDER_FLUSH_MS", default_value_t = 500)]
    pub flush_ms: u64,
    /// Make the file durable (fsync, with the counters as metadata) at least this often (ms):
    /// the most a power loss can lose.
    #[arg(long, env = "FF_RECORDER_SYNC_MS", default_value_t = 2000)]
    pub sync_ms: u64,
    /// Disable zstd compression (faster, larger files).
    #[arg(long, env = "FF_RECORDER_NO_COMPRESSION", default_value_t = false)]
    pub no_compression: bool,
    /// Sessions: how long messages wait for an episode's start (captured before it arrives),
    /// seconds.
    #[arg(long, env = "FF_RECORDER_PREROLL_S", default_value_t = 2.0)]
    pub preroll_s: f64,
    /// Sessions: how long a message waits before it goes into the recording episode (a stop
    /// may arrive after messages captured after it), seconds.
    #[arg(long, env = "FF_RECORDER_HOLD_S", default_value_t = 0.25)]
    pub hold_s: f64,
    /// Sessions: how long after a stop the recorder waits for messages captured before it
    /// (an input is done once it sends one captured after), seconds.
    #[arg(long, env = "FF_RECORDER_SETTLE_S", default_value_t = 1.0)]
    pub settle_s: f64,
}

impl Config {
    /// The calibration file, when one is named (errors name the file).
    pub fn load_calibration(&self) -> Result<Option<Calibration>, RecorderError> {
        Ok(self
            .calibration
            .as_deref()
            .map(Calibration::load)
            .transpose()?)
    }
}

/// Errors of the recorder.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecorderError {
    /// The output file exists and overwriting was not asked for.
    #[error(
        "{0} already exists: choose another FF_RECORDER_PATH or set FF_RECORDER_OVERWRITE=true"
    )]
    Exists(PathBuf),
    /// The output folder is missing.
    #[error("the folder of FF_RECORDER_PATH={0} does not exist: create it first")]
    NoFolder(PathBuf),
    /// Writing failed.
    #[error(transparent)]
    Log(#[from] feelforce_mcap::LogError),
    /// A session's command the recorder cannot follow.
    #[error("session control: {0}")]
    Session(String),
    /// A setting out of range.
    #[error("{0}")]
    Config(String),
    /// The calibration file (`FF_RECORDER_CALIBRATION`) is missing or invalid.
    #[error("FF_RECORDER_CALIBRATION: {0}")]
    Calibration(#[from] feelforce_geometry::GeometryError),
}

/// What the recorder saw on one input.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct InputCounts {
    /// Messages received and written.
    pub received: u64,
    /// Messages missing according to the sender's `seq` numbers.
    pub missing: u64,
    /// Messages dora reports it dropped before delivering them.
    pub dropped: u64,
    /// Last `seq` seen.
    pub last_seq: Option<i64>,
}

/// Records messages into one file.
pub struct Recorder {
    writer: LogWriter,
    /// Foxglove's view of each message (`FF_RECORDER_FOXGLOVE`).
    foxglove: Option<Translator>,
    foxglove_buf: Vec<Encoded>,
    counts: BTreeMap<String, InputCounts>,
    syncs: u64,
    /// Log time of the first and the last message, ns.
    span_ns: Option<(u64, u64)>,
}

impl Recorder {
    /// Opens the output file (`FF_RECORDER_PATH`).
    pub fn open(cfg: &Config) -> Result<Self, RecorderError> {
        let path = cfg.path.as_ref().ok_or_else(|| {
            RecorderError::Config(
                "FF_RECORDER_PATH is not set: name the output file, or wire a session's `control` input".into(),
            )
        })?;
        Self::open_at(cfg, path)
    }

    /// Checks that `path` may be written (it exists only with overwrite; its folder exists).
    pub fn check_path(cfg: &Config, path: &std::path::Path) -> Result<(), RecorderError> {
        if path.exists() && !cfg.overwrite {
            return Err(RecorderError::Exists(path.to_owned()));
        }
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty())
            && !dir.is_dir()
        {
            return Err(RecorderError::NoFolder(path.to_owned()));
        }
        Ok(())
    }

    /// Opens `path` with `cfg`'s options.
    pub fn open_at(cfg: &Config, path: &std::path::Path) -> Result<Self, RecorderError> {
        Self::check_path(cfg, path)?;
        let opts = WriteOptions {
            zstd: !cfg.no_compression,
            chunk_bytes: cfg.chunk_mb.max(1) << 20,
            flush_interval: Duration::from_millis(cfg.flush_ms.max(1)),
            sync_interval: Duration::from_millis(cfg.sync_ms.max(1)),
        };
        let foxglove = match cfg.foxglove {
            true => Some(Translator::new(cfg.load_calibration()?)),
            false => None,
        };
        Ok(Self {
            writer: LogWriter::create(path, opts)?,
            foxglove,
            foxglove_buf: Vec::new(),
            counts: BTreeMap::new(),
            syncs: 0,
            span_ns: None,
        })
    }

    /// Writes one input message. Returns the number of messages the sender's `seq` says were
    /// lost just before this one (0 when none, or when the sender does not number messages).
    pub fn record(
        &mut self,
        input: &str,
        array: &ArrayRef,
        meta: &Meta,
        log_time_ns: u64,
        publish_time_ns: u64,
    ) -> Result<u64, RecorderError> {
        self.writer
            .write(input, array, meta, log_time_ns, publish_time_ns)?;
        self.write_foxglove(input, array, meta, log_time_ns, publish_time_ns)?;
        let (first, _) = self.span_ns.unwrap_or((log_time_ns, log_time_ns));
        self.span_ns = Some((first.min(log_time_ns), log_time_ns.max(first)));
        let c = self.counts.entry(input.to_owned()).or_default();
        c.received += 1;
        let mut gap = 0;
        if let Some(MetaValue::Int(seq)) = meta.get(keys::SEQ) {
            if let Some(last) = c.last_seq
                && *seq > last + 1
            {
                gap = (*seq - last - 1) as u64;
                c.missing += gap;
            }
            c.last_seq = Some(*seq);
        }
        Ok(gap)
    }

    /// Foxglove's view of one message, on its `foxglove/...` channels. A message that does not
    /// decode as the kind it declares keeps its Arrow record and gets no view (warned once per
    /// input); a write error is the recording's error.
    fn write_foxglove(
        &mut self,
        input: &str,
        array: &ArrayRef,
        meta: &Meta,
        log_time_ns: u64,
        publish_time_ns: u64,
    ) -> Result<(), RecorderError> {
        let Some(t) = &mut self.foxglove else {
            return Ok(());
        };
        self.foxglove_buf.clear();
        // (a message that does not decode keeps its Arrow record; its view is warned once)
        t.translate_or_warn(input, array.as_ref(), meta, &mut self.foxglove_buf);
        for m in &self.foxglove_buf {
            self.writer.write_encoded(
                &feelforce_mcap::Encoded {
                    topic: &m.topic,
                    schema_name: &m.schema.name,
                    schema_encoding: &m.schema.encoding,
                    schema_data: &m.schema.data,
                    message_encoding: m.message_encoding,
                    data: &m.data,
                },
                log_time_ns,
                publish_time_ns,
            )?;
        }
        Ok(())
    }

    /// Counts messages dora dropped on `input` before they reached the recorder.
    pub fn note_dropped(&mut self, input: &str, dropped: u64) {
        self.counts.entry(input.to_owned()).or_default().dropped += dropped;
    }

    /// Flushes when the chunk is due at log time `now_ns` (call on idle ticks too, so a quiet
    /// input still lands).
    pub fn tick(&mut self, now_ns: u64) -> Result<(), RecorderError> {
        self.writer.maybe_flush_at(now_ns)?;
        if self.writer.sync_due(now_ns) {
            self.sync(now_ns)?;
        }
        Ok(())
    }

    /// Writes the counters so far (metadata `feelforce.recorder`, `final` false) and makes
    /// the file durable: a crash after it loses at most what came since, and the file says how
    /// much it had received until then.
    pub fn sync(&mut self, now_ns: u64) -> Result<(), RecorderError> {
        let mut entries = self.counter_entries();
        entries.insert("final".into(), "false".into());
        entries.insert("synced_log_ns".into(), now_ns.to_string());
        self.writer.write_metadata("feelforce.recorder", entries)?;
        self.syncs += 1;
        Ok(self.writer.sync(now_ns)?)
    }

    /// The counters as a report's tallies (saturated at u32::MAX).
    pub fn tallies(&self) -> BTreeMap<String, InputTally> {
        let n = |v: u64| u32::try_from(v).unwrap_or(u32::MAX);
        self.counts
            .iter()
            .map(|(k, c)| {
                (
                    k.clone(),
                    InputTally {
                        received: n(c.received),
                        missing: n(c.missing),
                        dropped: n(c.dropped),
                    },
                )
            })
            .collect()
    }

    /// The one-file recording's report (`recording` at each sync, `kept` once finished):
    /// episode 0, the first and last message's log time.
    pub fn report(&self, status: &str, now_ns: i64) -> EpisodeReport {
        let (start, end) = self.span_ns.unwrap_or((0, 0));
        let ns = |v: u64| i64::try_from(v).unwrap_or(i64::MAX);
        EpisodeReport {
            header: Header::new(now_ns, "recorder"),
            episode: 0,
            path: self.writer.path().display().to_string(),
            status: status.into(),
            start_ns: ns(start),
            end_ns: ns(end),
            inputs: self.tallies(),
        }
    }

    /// How many times the file was made durable so far.
    pub fn syncs(&self) -> u64 {
        self.syncs
    }

    fn counter_entries(&self) -> BTreeMap<String, String> {
        let mut entries = BTreeMap::new();
        for (input, c) in &self.counts {
            entries.insert(format!("{input}.received"), c.received.to_string());
            entries.insert(format!("{input}.missing"), c.missing.to_string());
            entries.insert(format!("{input}.dropped"), c.dropped.to_string());
        }
        entries
    }

    /// Hands what is written to the OS (closes the chunk).
    pub fn flush(&mut self) -> Result<(), RecorderError> {
        Ok(self.writer.flush()?)
    }

    /// Per-input counters.
    pub fn counts(&self) -> &BTreeMap<String, InputCounts> {
        &self.counts
    }

    /// Writes a metadata record now (a session's `feelforce.episode`).
    pub fn write_metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), RecorderError> {
        Ok(self.writer.write_metadata(name, entries)?)
    }

    /// Writes the counters as metadata (`final` true: the last `feelforce.recorder` record),
    /// the summary and the index; closes the file (synced).
    pub fn finish(self) -> Result<BTreeMap<String, InputCounts>, RecorderError> {
        let mut entries = self.counter_entries();
        entries.insert("final".into(), "true".into());
        let Self {
            mut writer, counts, ..
        } = self;
        writer.write_metadata("feelforce.recorder", entries)?;
        writer.finish()?;
        Ok(counts)
    }
}

/// The recorder as a node: every input (any id, any kind) goes into the file, or, wired to a
/// session's `control`, into one file per episode.
pub struct RecorderNode {
    mode: Mode,
    flush_ms: u64,
}

enum Mode {
    /// One file (`FF_RECORDER_PATH`); `None` once closed.
    File(Option<Box<Recorder>>),
    /// A collection session's episodes.
    Session(Box<SessionRecorder>),
}

fn fatal(e: RecorderError) -> feelforce_node::NodeError {
    feelforce_node::NodeError::fatal(e)
}

fn send_reports(ctx: &mut Ctx, reports: Vec<EpisodeReport>) -> feelforce_node::Result<()> {
    for r in reports {
        tracing::info!(episode = r.episode, status = %r.status, path = %r.path, "episode");
        ctx.send("report", &r)?;
    }
    Ok(())
}

impl RecorderNode {
    /// Flushes and syncs what is due; each sync is reported (`recording`, the counts so far):
    /// a node that watches `report` knows the recording goes on.
    fn tick_file(ctx: &mut Ctx, rec: &mut Recorder, log_ns: u64) -> feelforce_node::Result<()> {
        let before = rec.syncs();
        rec.tick(log_ns).map_err(fatal)?;
        if rec.syncs() != before {
            ctx.send("report", &rec.report("recording", ctx.now_ns()))?;
        }
        Ok(())
    }

    fn rec(&mut self) -> feelforce_node::Result<&mut Recorder> {
        match &mut self.mode {
            Mode::File(Some(rec)) => Ok(rec),
            _ => Err(feelforce_node::NodeError::fatal(
                "the recording is already closed",
            )),
        }
    }
}

impl Node for RecorderNode {
    fn declared_inputs(&mut self, inputs: &[String]) -> feelforce_node::Result<()> {
        let session = inputs.iter().any(|i| i == "control");
        match &mut self.mode {
            Mode::File(_) if session => Err(feelforce_node::NodeError::config(
                Self::NAME,
                "FF_RECORDER_PATH is set but a session's `control` input is wired: the session names each episode's file; unset FF_RECORDER_PATH (or unwire `control`)",
            )),
            Mode::Session(s) => {
                s.declare_inputs(
                    inputs
                        .iter()
                        .map(String::as_str)
                        .filter(|i| *i != "control"),
                );
                Ok(())
            }
            Mode::File(_) => Ok(()),
        }
    }

    fn on_input(
        &mut self,
        ctx: &mut Ctx,
        input: &str,
        msg: &Message,
    ) -> feelforce_node::Result<Flow> {
        let (log_ns, now_ns) = (ctx.log_ns(), ctx.now_ns());
        match &mut self.mode {
            Mode::Session(s) if input == "control" => {
                let c: EpisodeControl = msg.decode(input)?;
                let reports = s.control(&c, now_ns).map_err(fatal)?;
                send_reports(ctx, reports)?;
                return Ok(s.flow());
            }
            Mode::Session(s) => {
                let reports = s
                    .record(input, &msg.data, &msg.meta, (log_ns, msg.sent_ns, now_ns))
                    .map_err(fatal)?;
                send_reports(ctx, reports)?;
                return Ok(s.flow());
            }
            Mode::File(_) if input == "control" => {
                return Err(feelforce_node::NodeError::fatal(
                    "a session's control message, but FF_RECORDER_PATH is set: unset it to record episodes",
                ));
            }
            Mode::File(_) => {}
        }
        let rec = self.rec()?;
        let gap = rec
            .record(input, &msg.data, &msg.meta, log_ns, msg.sent_ns)
            .map_err(fatal)?;
        if gap > 0 {
            tracing::warn!(input, missing = gap, "gap in the sender's seq numbers");
        }
        Self::tick_file(ctx, rec, log_ns)?;
        Ok(Flow::Continue)
    }

    fn on_input_closed(&mut self, ctx: &mut Ctx, input: &str) -> feelforce_node::Result<Flow> {
        let Mode::Session(s) = &mut self.mode else {
            return Ok(Flow::Continue);
        };
        let now = ctx.now_ns();
        if input == "control" {
            // the session is gone: what is open is kept, and nothing more can start
            let reports = s.close(now).map_err(fatal)?;
            send_reports(ctx, reports)?;
            return Ok(Flow::Stop);
        }
        let reports = s.input_closed(input, now).map_err(fatal)?;
        send_reports(ctx, reports)?;
        if s.all_inputs_closed() {
            let reports = s.close(now).map_err(fatal)?;
            send_reports(ctx, reports)?;
            tracing::info!("every recorded input closed: the session's recording ends");
            return Ok(Flow::Stop);
        }
        Ok(Flow::Continue)
    }

    fn on_dropped(&mut self, input: &str, count: u64) {
        match &mut self.mode {
            Mode::File(Some(rec)) => rec.note_dropped(input, count),
            Mode::Session(s) => s.dropped(input, count),
            Mode::File(None) => {}
        }
        tracing::error!(
            input,
            dropped = count,
            "messages dropped before the recorder saw them (its input queue was full: a slow disk or a stalled recorder); counted in the feelforce.recorder metadata; a larger queue_size or queue_policy: backpressure keeps them"
        );
    }

    fn on_idle(&mut self, ctx: &mut Ctx) -> feelforce_node::Result<Flow> {
        let now = ctx.log_ns();
        if let Mode::Session(s) = &mut self.mode {
            let reports = s.tick(ctx.now_ns()).map_err(fatal)?;
            send_reports(ctx, reports)?;
            return Ok(s.flow());
        }
        let rec = self.rec()?;
        Self::tick_file(ctx, rec, now)?;
        Ok(Flow::Continue)
    }

    fn idle_ms(&self) -> Option<u64> {
        Some(self.flush_ms.clamp(10, 1000))
    }

    fn finish(&mut self, ctx: &mut Ctx) -> feelforce_node::Result<()> {
        match &mut self.mode {
            Mode::File(rec) => {
                if let Some(rec) = rec.take() {
                    let mut report = rec.report("kept", ctx.now_ns());
                    let counts = rec.finish().map_err(fatal)?;
                    report.header.stamp_ns = ctx.now_ns();
                    // the file is closed and synced: a node watching `report` may let the
                    // recording's end pass
                    ctx.send("report", &report)?;
                    for (input, c) in &counts {
                        tracing::info!(%input, received = c.received, missing = c.missing, dropped = c.dropped, "recorded");
                    }
                }
            }
            Mode::Session(s) => {
                let reports = s.close(ctx.now_ns()).map_err(fatal)?;
                send_reports(ctx, reports)?;
                if s.late() > 0 {
                    tracing::info!(
                        late = s.late(),
                        "messages captured outside every episode arrived during one (not recorded)"
                    );
                }
            }
        }
        Ok(())
    }
}

impl NodeDef for RecorderNode {
    type Config = Config;
    const NAME: &'static str = "ff-recorder";
    const ABOUT: &'static str = "records every input into one MCAP file, or one file per episode of a session (give inputs queue_policy: backpressure)";

    fn inputs() -> Vec<Port> {
        vec![Port::of::<EpisodeControl>(
            "control",
            "a collection session's episodes (ff-session): one file per episode; FF_RECORDER_PATH unset",
        )]
    }
    fn any_inputs() -> Option<PortKind> {
        Some(PortKind::Any)
    }
    fn outputs() -> Vec<Port> {
        vec![Port::of::<EpisodeReport>(
            "report",
            "each episode's counts once recorded, then kept or discarded (sessions); with FF_RECORDER_PATH, `recording` with the counts at each sync and `kept` once the file is closed (a watcher that sees it close without `kept` knows the recorder failed)",
        )]
    }
    fn build(cfg: Config) -> feelforce_node::Result<Self> {
        // a bad calibration file is a configuration error before any episode starts
        cfg.load_calibration()
            .map_err(|e| feelforce_node::NodeError::config(Self::NAME, e))?;
        let mode = match &cfg.path {
            Some(path) => {
                let rec = Recorder::open(&cfg)
                    .map_err(|e| feelforce_node::NodeError::config(Self::NAME, e))?;
                tracing::info!(path = %path.display(), "recording");
                Mode::File(Some(Box::new(rec)))
            }
            None => Mode::Session(Box::new(
                SessionRecorder::new(&cfg)
                    .map_err(|e| feelforce_node::NodeError::config(Self::NAME, e))?,
            )),
        };
        Ok(RecorderNode {
            mode,
            flush_ms: cfg.flush_ms,
        })
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use arrow::array::Float64Array;
    use clap::Parser;

    use super::*;

    #[test]
    fn gaps_and_drops_are_counted_and_written_into_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.mcap");
        let cfg = Config::parse_from(["x", "--path", path.to_str().unwrap()]);
        let mut rec = Recorder::open(&cfg).unwrap();
        let a: ArrayRef = Arc::new(Float64Array::from(vec![1.0]));
        for seq in [0, 1, 4] {
            let mut meta = Meta::new();
            meta.insert(keys::SEQ.into(), MetaValue::Int(seq));
            let gap = rec.record("force", &a, &meta, 1, 1).unwrap();
            assert_eq!(gap, if seq == 4 { 2 } else { 0 });
        }
        rec.note_dropped("force", 3);
        let counts = rec.finish().unwrap();
        assert_eq!(
            (
                counts["force"].received,
                counts["force"].missing,
                counts["force"].dropped
            ),
            (3, 2, 3)
        );
        let bytes = std::fs::read(&path).unwrap();
        let md = mcap::read::LinearReader::new(&bytes)
            .unwrap()
            .flatten()
            .find_map(|r| match r {
                mcap::records::Record::Metadata(m) if m.name == "feelforce.recorder" => {
                    Some(m.metadata)
                }
                _ => None,
            })
            .unwrap();
        assert_eq!(md["force.missing"], "2");
        assert_eq!(md["force.dropped"], "3");
    }

    /// The last `feelforce.recorder` record of a file (finished or not).
    fn last_counters(path: &std::path::Path) -> Option<BTreeMap<String, String>> {
        let bytes = std::fs::read(path).unwrap();
        mcap::read::LinearReader::new(&bytes)
            .unwrap()
            .map_while(Result::ok)
            .filter_map(|r| match r {
                mcap::records::Record::Metadata(m) if m.name == "feelforce.recorder" => {
                    Some(m.metadata)
                }
                _ => None,
            })
            .last()
    }

    /// The child of [`a_recorder_killed_at_any_point_leaves_a_readable_file`]: records numbered
    /// messages at about 2 kHz, syncing every 100 ms, and prints the count at each sync.
    fn record_until_killed(path: &std::path::Path) {
        let cfg = Config::parse_from([
            "x",
            "--path",
            path.to_str().unwrap(),
            "--sync-ms",
            "100",
            "--flush-ms",
            "50",
        ]);
        let mut rec = Recorder::open(&cfg).unwrap();
        let t0 = std::time::Instant::now();
        for seq in 0i64.. {
            let a: ArrayRef = Arc::new(Float64Array::from(vec![seq as f64; 64]));
            let mut meta = Meta::new();
            meta.insert(keys::SEQ.into(), MetaValue::Int(seq));
            let now = t0.elapsed().as_nanos() as u64;
            rec.record("force", &a, &meta, now, now).unwrap();
            let before = rec.syncs();
            rec.tick(now).unwrap();
            if rec.syncs() != before {
                println!("synced {}", seq + 1);
            }
            std::thread::sleep(std::time::Duration::from_micros(500));
        }
    }

    /// SIGKILL at 20 points of a recording (a child process): the file reads back without
    /// fault, its messages are a gap-free prefix holding at least everything up to the last
    /// sync, and its last counters record (written with each sync) counts no more than it holds.
    #[test]
    fn a_recorder_killed_at_any_point_leaves_a_readable_file() {
        if let Ok(path) = std::env::var("FF_TEST_RECORDER_PATH") {
            record_until_killed(std::path::Path::new(&path));
            return;
        }
        use std::io::BufRead;
        let dir = tempfile::tempdir().unwrap();
        let mut x = 0x2545_f491_u64;
        for k in 0..20 {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let at_ms = 150 + (x >> 33) % 900;
            let path = dir.path().join(format!("r{k}.mcap"));
            let mut c = std::process::Command::new(std::env::current_exe().unwrap())
                .args([
                    "tests::a_recorder_killed_at_any_point_leaves_a_readable_file",
                    "--exact",
                    "--nocapture",
                    "--test-threads=1",
                ])
                .env("FF_TEST_RECORDER_PATH", &path)
                .stdout(std::process::Stdio::piped())
                .spawn()
                .unwrap();
            let out = c.stdout.take().unwrap();
            let synced = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
            let s = synced.clone();
            let reader = std::thread::spawn(move || {
                for line in std::io::BufReader::new(out).lines().map_while(Result::ok) {
                    if let Some(n) = line.strip_prefix("synced ") {
                        s.store(n.parse().unwrap(), std::sync::atomic::Ordering::SeqCst);
                    }
                }
            });
            std::thread::sleep(std::time::Duration::from_millis(at_ms));
            // what was synced before the kill (a line read after it only raises the bound)
            let before = synced.load(std::sync::atomic::Ordering::SeqCst);
            c.kill().unwrap();
            c.wait().unwrap();
            reader.join().unwrap();
            let mut seqs = Vec::new();
            for item in feelforce_mcap::LogReader::open(&path).unwrap() {
                if let feelforce_mcap::ReadItem::Message(m) = item {
                    let (_, meta) = feelforce_mcap::codec::decode("force", &m.data).unwrap();
                    let Some(MetaValue::Int(s)) = meta.get(keys::SEQ) else {
                        panic!("no seq")
                    };
                    seqs.push(*s);
                }
            }
            assert_eq!(
                seqs,
                (0..seqs.len() as i64).collect::<Vec<_>>(),
                "kill {k} at {at_ms} ms: not a gap-free prefix"
            );
            assert!(
                seqs.len() as u64 >= before,
                "kill {k} at {at_ms} ms: {} messages, {before} were synced",
                seqs.len()
            );
            if let Some(c) = last_counters(&path) {
                assert_eq!(c["final"], "false");
                let n: usize = c["force.received"].parse().unwrap();
                assert!(
                    n <= seqs.len(),
                    "kill {k}: counters say {n}, file holds {}",
                    seqs.len()
                );
            }
            eprintln!(
                "kill {k} at {at_ms} ms: {} messages, {before} synced",
                seqs.len()
            );
        }
    }

    /// A full disk (`/dev/full`: every write fails with ENOSPC) is an error from the first
    /// flush, naming the file, never silently nothing recorded.
    #[test]
    fn a_full_disk_is_an_error_naming_the_file() {
        if !std::path::Path::new("/dev/full").exists() {
            return;
        }
        let cfg = Config::parse_from(["x", "--path", "/dev/full", "--overwrite"]);
        let mut rec = Recorder::open(&cfg).unwrap();
        assert!(
            std::path::Path::new("/dev/full").exists(),
            "a device is not unlinked"
        );
        let a: ArrayRef = Arc::new(Float64Array::from(vec![1.0; 1000]));
        let mut err = None;
        for k in 0..2000u64 {
            let now = k * 10_000_000;
            if let Err(e) = rec
                .record("force", &a, &Meta::new(), now, now)
                .and_then(|_| rec.tick(now))
            {
                err = Some(e.to_string());
                break;
            }
        }
        let err = err.expect("writes to a full disk failed");
        assert!(err.contains("/dev/full") || err.contains("space"), "{err}");
    }

    #[test]
    fn an_existing_file_is_not_overwritten_unless_asked() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.mcap");
        std::fs::write(&path, b"keep").unwrap();
        let cfg = Config::parse_from(["x", "--path", path.to_str().unwrap()]);
        let err = Recorder::open(&cfg).err().unwrap().to_string();
        assert!(err.contains("FF_RECORDER_OVERWRITE"), "{err}");
        assert_eq!(std::fs::read(&path).unwrap(), b"keep");
    }
}
