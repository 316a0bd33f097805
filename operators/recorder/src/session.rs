//! The recorder in a collection session: one file per episode, cut by capture time.
//!
//! The session (`ff-session`) sends [`EpisodeControl`]s on `control`; dora keeps the order
//! within one input, not across inputs, so a camera frame captured just before a stop may
//! arrive after it. The cut is therefore by each message's `stamp_ns` (its capture time on
//! the graph's clock; a message without one counts at its arrival):
//! - before a start arrives, messages wait in a pre-roll (`FF_RECORDER_PREROLL_S`); the start
//!   takes those captured from its stamp on (all of them for an episode `from_start`);
//! - while recording, a message waits `FF_RECORDER_HOLD_S` before it is written (a stop may
//!   arrive after messages captured after it, which then go to the next episode's pre-roll);
//! - after a stop, messages captured before it still go into the episode's file; an input is
//!   done with the episode once it delivers one captured after the stop (each input arrives
//!   in order). When every input is done, or `FF_RECORDER_SETTLE_S` after the stop, the
//!   episode is reported `recorded` with its counts;
//! - the file stays open until the next start or the end, so the operator can still mark it
//!   (`failed`) or discard it (re-record); then the MCAP metadata record `feelforce.episode`
//!   (task, episode, marks, boundaries, the session's entries) is written and it is `kept`.

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::path::PathBuf;

use arrow::array::ArrayRef;
use feelforce_schemas::meta::keys;
use feelforce_schemas::{EpisodeCommand, EpisodeControl, EpisodeReport, Header, Meta, MetaValue};

use crate::{Config, Recorder, RecorderError};

struct Pending {
    input: String,
    data: ArrayRef,
    meta: Meta,
    log_ns: u64,
    publish_ns: u64,
    /// Capture time, or arrival.
    at_ns: i64,
}

struct Episode {
    rec: Recorder,
    index: u32,
    path: PathBuf,
    task: String,
    start_ns: i64,
    from_start: bool,
    stop_ns: Option<i64>,
    /// When the stop arrived (graph clock).
    stop_seen_ns: i64,
    /// Inputs that delivered a message captured after the stop.
    passed: BTreeSet<String>,
    reported: bool,
    marks: Vec<String>,
    metadata: BTreeMap<String, String>,
    first_ns: Option<i64>,
    last_ns: Option<i64>,
}

impl Episode {
    fn report(&self, status: &str, now_ns: i64) -> EpisodeReport {
        EpisodeReport {
            header: Header::new(now_ns, "recorder"),
            episode: self.index,
            path: self.path.display().to_string(),
            status: status.into(),
            start_ns: if self.from_start {
                self.first_ns.unwrap_or(self.start_ns)
            } else {
                self.start_ns
            },
            end_ns: self.stop_ns.or(self.last_ns).unwrap_or(self.start_ns),
            inputs: self.rec.tallies(),
        }
    }

    fn write(&mut self, p: Pending) -> Result<(), RecorderError> {
        self.first_ns.get_or_insert(p.at_ns);
        self.last_ns = Some(self.last_ns.map_or(p.at_ns, |l| l.max(p.at_ns)));
        let gap = self
            .rec
            .record(&p.input, &p.data, &p.meta, p.log_ns, p.publish_ns)?;
        if gap > 0 {
            tracing::warn!(input = %p.input, missing = gap, episode = self.index, "gap in the sender's seq numbers");
        }
        Ok(())
    }
}

/// The recorder's session state: the open episodes (the one recording, and stopped ones held
/// for marks and stragglers) and the pre-roll.
pub struct SessionRecorder {
    cfg: Config,
    /// Open episodes, oldest first; at most one without a stop.
    open: Vec<Episode>,
    /// Episodes whose marks window is over (a later start, or the end): closed once complete.
    closing: BTreeSet<u32>,
    preroll: VecDeque<Pending>,
    /// Inputs recorded in this session (not `control`), and whether they are still open.
    inputs: BTreeMap<String, bool>,
    /// Messages captured outside every episode that arrived while one was recording (the
    /// reset between episodes, stragglers of a closed one).
    late: u64,
    /// `end` came: the recorder is done once every episode is closed.
    ending: bool,
}

impl SessionRecorder {
    /// A session recorder with `cfg`'s file options (`FF_RECORDER_PATH` must be unset).
    pub fn new(cfg: &Config) -> Result<Self, RecorderError> {
        if cfg.path.is_some() {
            return Err(RecorderError::Config(
                "FF_RECORDER_PATH is set but a session's `control` input is wired: the session names each episode's file; unset FF_RECORDER_PATH (or unwire `control`)".into(),
            ));
        }
        for (name, v) in [
            ("FF_RECORDER_PREROLL_S", cfg.preroll_s),
            ("FF_RECORDER_SETTLE_S", cfg.settle_s),
            ("FF_RECORDER_HOLD_S", cfg.hold_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(RecorderError::Config(format!(
                    "{name}={v}: must be a finite number of seconds >= 0"
                )));
            }
        }
        Ok(SessionRecorder {
            cfg: cfg.clone(),
            open: Vec::new(),
            closing: BTreeSet::new(),
            preroll: VecDeque::new(),
            inputs: BTreeMap::new(),
            late: 0,
            ending: false,
        })
    }

    /// The inputs the dataflow wires (besides `control`): a stopped episode is complete once
    /// each has passed its stop.
    pub fn declare_inputs<'a>(&mut self, inputs: impl IntoIterator<Item = &'a str>) {
        for i in inputs {
            self.inputs.entry(i.to_owned()).or_insert(true);
        }
    }

    /// Messages not in any episode that arrived late (see the module's doc).
    pub fn late(&self) -> u64 {
        self.late
    }

    /// Whether the session ended (`end`) and every episode is closed: the recorder is done.
    pub fn is_finished(&self) -> bool {
        self.ending && self.open.is_empty()
    }

    fn ns(s: f64) -> i64 {
        (s * 1e9) as i64
    }

    /// [`Flow::Stop`](feelforce_node::Flow) once finished.
    pub fn flow(&self) -> feelforce_node::Flow {
        if self.is_finished() {
            feelforce_node::Flow::Stop
        } else {
            feelforce_node::Flow::Continue
        }
    }

    /// One recorded input's message at `now_ns` (graph clock); returns reports due.
    pub fn record(
        &mut self,
        input: &str,
        data: &ArrayRef,
        meta: &Meta,
        (log_ns, publish_ns, now_ns): (u64, u64, i64),
    ) -> Result<Vec<EpisodeReport>, RecorderError> {
        self.inputs.entry(input.to_owned()).or_insert(true);
        let at_ns = match meta.get(keys::STAMP_NS) {
            Some(MetaValue::Int(t)) => *t,
            _ => now_ns,
        };
        let p = Pending {
            input: input.to_owned(),
            data: data.clone(),
            meta: meta.clone(),
            log_ns,
            publish_ns,
            at_ns,
        };
        for ep in self.open.iter_mut() {
            if ep.stop_ns.is_some_and(|stop| at_ns >= stop) {
                ep.passed.insert(p.input.clone());
            }
        }
        // a straggler of a stopped episode goes straight into it; anything else waits in the
        // pre-roll: for the next start, or (recording) until it is older than the hold, since
        // the stop may arrive after messages captured after it
        let straggler = self.open.iter_mut().find(|ep| {
            ep.stop_ns.is_some_and(|stop| at_ns < stop) && (ep.from_start || at_ns >= ep.start_ns)
        });
        match straggler {
            Some(ep) => ep.write(p)?,
            None => self.preroll.push_back(p),
        }
        self.tick(now_ns)
    }

    fn recording(&self) -> Option<usize> {
        self.open.iter().position(|e| e.stop_ns.is_none())
    }

    /// Moves what waits in the pre-roll and was captured before `before` into episode `i`
    /// (or drops it when captured before the episode's start).
    fn assign(&mut self, i: usize, before: i64) -> Result<(), RecorderError> {
        let ep = &mut self.open[i];
        let mut rest = VecDeque::with_capacity(self.preroll.len());
        for p in std::mem::take(&mut self.preroll) {
            if p.at_ns >= before {
                rest.push_back(p);
            } else if ep.from_start || p.at_ns >= ep.start_ns {
                ep.write(p)?;
            } else {
                self.late += 1;
            }
        }
        self.preroll = rest;
        Ok(())
    }

    /// Stops the recording episode `i` at `stop_ns` (seen at `now_ns`): what waits and was
    /// captured before goes in.
    fn stop_at(&mut self, i: usize, stop_ns: i64, now_ns: i64) -> Result<(), RecorderError> {
        self.open[i].stop_ns = Some(stop_ns);
        self.open[i].stop_seen_ns = now_ns;
        self.assign(i, stop_ns)?;
        // what waits now was captured after the stop: those inputs are done with it
        let ep = &mut self.open[i];
        for p in &self.preroll {
            ep.passed.insert(p.input.clone());
        }
        Ok(())
    }

    /// `input` closed: it counts as done with any stop.
    pub fn input_closed(
        &mut self,
        input: &str,
        now_ns: i64,
    ) -> Result<Vec<EpisodeReport>, RecorderError> {
        self.inputs.insert(input.to_owned(), false);
        self.due(now_ns)
    }

    /// Whether every recorded input has closed.
    pub fn all_inputs_closed(&self) -> bool {
        !self.inputs.is_empty() && self.inputs.values().all(|open| !open)
    }

    /// Dora dropped `n` messages of `input` (counted in the episode recording).
    pub fn dropped(&mut self, input: &str, n: u64) {
        if let Some(ep) = self.open.iter_mut().find(|e| e.stop_ns.is_none()) {
            ep.rec.note_dropped(input, n);
        }
    }

    /// Reports stopped episodes that are complete (every input passed the stop, or the
    /// settle time is over); closes those whose marks window is over.
    fn due(&mut self, now_ns: i64) -> Result<Vec<EpisodeReport>, RecorderError> {
        let settle = Self::ns(self.cfg.settle_s);
        let mut reports = Vec::new();
        let inputs = &self.inputs;
        for ep in self.open.iter_mut() {
            if ep.reported || ep.stop_ns.is_none() {
                continue;
            }
            let all_passed = inputs
                .iter()
                .all(|(i, open)| !open || ep.passed.contains(i));
            if all_passed || now_ns.saturating_sub(ep.stop_seen_ns) >= settle {
                ep.reported = true;
                if let Err(e) = ep.rec.flush() {
                    tracing::error!("flushing episode {}: {e}", ep.index);
                }
                reports.push(ep.report("recorded", now_ns));
            }
        }
        let mut i = 0;
        while i < self.open.len() {
            if self.open[i].reported && self.closing.contains(&self.open[i].index) {
                let ep = self.open.remove(i);
                self.closing.remove(&ep.index);
                reports.push(Self::close_one(ep, now_ns)?);
            } else {
                i += 1;
            }
        }
        Ok(reports)
    }

    /// Time passes (call on every message and when idle): flushes chunks, forgets pre-roll
    /// older than `FF_RECORDER_PREROLL_S`, reports and closes episodes that are complete.
    pub fn tick(&mut self, now_ns: i64) -> Result<Vec<EpisodeReport>, RecorderError> {
        match self.recording() {
            Some(i) => self.assign(i, now_ns.saturating_sub(Self::ns(self.cfg.hold_s)))?,
            None => {
                let keep_from = now_ns.saturating_sub(Self::ns(self.cfg.preroll_s));
                self.preroll.retain(|p| p.at_ns >= keep_from);
            }
        }
        for ep in self.open.iter_mut() {
            ep.rec.tick(now_ns.max(0) as u64)?;
        }
        self.due(now_ns)
    }

    /// The session's command at `now_ns`; returns reports.
    pub fn control(
        &mut self,
        c: &EpisodeControl,
        now_ns: i64,
    ) -> Result<Vec<EpisodeReport>, RecorderError> {
        match c.command {
            EpisodeCommand::Start => {
                if let Some(i) = self.recording() {
                    tracing::warn!(
                        episode = self.open[i].index,
                        "a start while an episode records: it stops there"
                    );
                    self.stop_at(i, c.header.stamp_ns, now_ns)?;
                }
                // the marks window of the earlier episodes is over
                self.closing.extend(self.open.iter().map(|e| e.index));
                if c.path.is_empty() {
                    return Err(RecorderError::Session(format!(
                        "start of episode {} names no file",
                        c.episode
                    )));
                }
                if self.open.iter().any(|e| e.index == c.episode) {
                    return Err(RecorderError::Session(format!(
                        "start of episode {}, which is still open",
                        c.episode
                    )));
                }
                let path = PathBuf::from(&c.path);
                let rec = Recorder::open_at(&self.cfg, &path)?;
                tracing::info!(path = %path.display(), episode = c.episode, "episode started");
                let ep = Episode {
                    rec,
                    index: c.episode,
                    path,
                    task: c.task.clone(),
                    start_ns: c.header.stamp_ns,
                    from_start: c.from_start,
                    stop_ns: None,
                    stop_seen_ns: now_ns,
                    passed: BTreeSet::new(),
                    reported: false,
                    marks: Vec::new(),
                    metadata: c.metadata.clone(),
                    first_ns: None,
                    last_ns: None,
                };
                // captured before the start: between episodes (the pre-roll keeps the rest
                // until it is older than the hold)
                if !c.from_start {
                    self.preroll.retain(|p| p.at_ns >= c.header.stamp_ns);
                }
                self.open.push(ep);
            }
            EpisodeCommand::Stop => {
                self.episode(c)?;
                if let Some(i) = self
                    .recording()
                    .filter(|i| self.open[*i].index == c.episode)
                {
                    self.stop_at(i, c.header.stamp_ns, now_ns)?;
                }
            }
            EpisodeCommand::Mark => {
                let ep = self.episode(c)?;
                if !c.mark.is_empty() && !ep.marks.contains(&c.mark) {
                    ep.marks.push(c.mark.clone());
                }
            }
            EpisodeCommand::Discard => {
                self.episode(c)?;
                let i = self
                    .open
                    .iter()
                    .position(|e| e.index == c.episode)
                    .expect("checked");
                let ep = self.open.remove(i);
                self.closing.remove(&ep.index);
                let report = ep.report("discarded", now_ns);
                let Episode { rec, path, .. } = ep;
                drop(rec.finish());
                if let Err(e) = std::fs::remove_file(&path) {
                    tracing::error!(path = %path.display(), "discarding the episode: {e}");
                }
                tracing::info!(path = %path.display(), "episode discarded");
                return Ok(vec![report]);
            }
            EpisodeCommand::End => {
                if let Some(i) = self.recording() {
                    self.stop_at(i, c.header.stamp_ns, now_ns)?;
                }
                self.closing.extend(self.open.iter().map(|e| e.index));
                self.ending = true;
            }
        }
        self.due(now_ns)
    }

    fn episode(&mut self, c: &EpisodeControl) -> Result<&mut Episode, RecorderError> {
        let open: Vec<u32> = self.open.iter().map(|e| e.index).collect();
        self.open
            .iter_mut()
            .find(|e| e.index == c.episode)
            .ok_or_else(|| {
                RecorderError::Session(if open.is_empty() {
                    format!(
                        "{} of episode {}, but no episode is open",
                        c.command.as_str(),
                        c.episode
                    )
                } else {
                    format!(
                        "{} of episode {}, but the open episodes are {open:?}",
                        c.command.as_str(),
                        c.episode
                    )
                })
            })
    }

    /// Writes a stopped episode's metadata and closes its file (`kept`).
    fn close_one(mut ep: Episode, now_ns: i64) -> Result<EpisodeReport, RecorderError> {
        let kept = ep.report("kept", now_ns);
        let mut md = ep.metadata.clone();
        md.insert("task".into(), ep.task.clone());
        md.insert("episode".into(), ep.index.to_string());
        md.insert("marks".into(), ep.marks.join(","));
        md.insert("start_ns".into(), kept.start_ns.to_string());
        md.insert("end_ns".into(), kept.end_ns.to_string());
        md.insert("from_start".into(), ep.from_start.to_string());
        ep.rec.write_metadata("feelforce.episode", md)?;
        let path = ep.path.clone();
        ep.rec.finish()?;
        tracing::info!(path = %path.display(), "episode kept");
        Ok(kept)
    }

    /// Closes every open episode now (the dataflow stops, the streams or the session ended):
    /// `recorded` for those not reported yet, then `kept`.
    pub fn close(&mut self, now_ns: i64) -> Result<Vec<EpisodeReport>, RecorderError> {
        if let Some(i) = self.recording() {
            self.assign(i, i64::MAX)?;
        }
        let mut reports = Vec::new();
        for mut ep in std::mem::take(&mut self.open) {
            if ep.stop_ns.is_none() {
                ep.stop_ns = Some(ep.last_ns.map_or(now_ns, |l| l.saturating_add(1)));
            }
            if !ep.reported {
                reports.push(ep.report("recorded", now_ns));
            }
            reports.push(Self::close_one(ep, now_ns)?);
        }
        self.closing.clear();
        Ok(reports)
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use arrow::array::Float64Array;
    use clap::Parser;

    use super::*;

    fn cfg() -> Config {
        Config::parse_from(["x", "--settle-s", "0.5", "--preroll-s", "1"])
    }

    fn msg(stamp: i64, seq: i64) -> (ArrayRef, Meta) {
        let mut meta = Meta::new();
        meta.insert(keys::STAMP_NS.into(), MetaValue::Int(stamp));
        meta.insert(keys::SEQ.into(), MetaValue::Int(seq));
        (Arc::new(Float64Array::from(vec![seq as f64])), meta)
    }

    fn ctl(cmd: EpisodeCommand, ep: u32, stamp: i64, path: &std::path::Path) -> EpisodeControl {
        let mut c = EpisodeControl::new(Header::new(stamp, "session"), cmd, ep, "pick");
        c.path = path.display().to_string();
        c
    }

    fn seqs(path: &std::path::Path, topic: &str) -> Vec<i64> {
        let bytes = std::fs::read(path).unwrap();
        mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| m.unwrap())
            .filter(|m| m.channel.topic == topic)
            .map(|m| {
                let (_, meta) = feelforce_mcap::codec::decode(topic, &m.data).unwrap();
                match meta[keys::SEQ] {
                    MetaValue::Int(s) => s,
                    _ => unreachable!(),
                }
            })
            .collect()
    }

    fn metadata(path: &std::path::Path) -> BTreeMap<String, String> {
        let bytes = std::fs::read(path).unwrap();
        mcap::read::LinearReader::new(&bytes)
            .unwrap()
            .flatten()
            .find_map(|r| match r {
                mcap::records::Record::Metadata(m) if m.name == "feelforce.episode" => {
                    Some(m.metadata)
                }
                _ => None,
            })
            .unwrap()
    }

    /// Frames captured every 10 ns-units (here ms) arrive late and out of order with the
    /// controls; each episode holds exactly the frames captured inside its bounds.
    #[test]
    fn episodes_are_cut_by_capture_time_whatever_the_arrival_order() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (
            dir.path().join("pick_0000.mcap"),
            dir.path().join("pick_0001.mcap"),
        );
        let mut s = SessionRecorder::new(&cfg()).unwrap();
        s.declare_inputs(["camera_1", "force"]);
        let ms = 1_000_000i64;
        let mut reports = Vec::new();
        // frames 0..5 captured at 0..50 ms before the start (at 25 ms) arrives
        for seq in 0..5 {
            let (d, m) = msg(seq * 10 * ms, seq);
            reports.extend(s.record("camera_1", &d, &m, (1, 1, seq * 10 * ms)).unwrap());
        }
        reports.extend(
            s.control(&ctl(EpisodeCommand::Start, 0, 25 * ms, &a), 50 * ms)
                .unwrap(),
        );
        for seq in 5..10 {
            let (d, m) = msg(seq * 10 * ms, seq);
            reports.extend(s.record("camera_1", &d, &m, (1, 1, seq * 10 * ms)).unwrap());
        }
        // stop at 95 ms arrives while frames 9.. are still queued
        reports.extend(
            s.control(&ctl(EpisodeCommand::Stop, 0, 95 * ms, &a), 96 * ms)
                .unwrap(),
        );
        assert!(reports.is_empty(), "force has not passed the stop yet");
        for seq in 10..12 {
            let (d, m) = msg(seq * 10 * ms, seq);
            reports.extend(s.record("camera_1", &d, &m, (1, 1, seq * 10 * ms)).unwrap());
        }
        assert!(reports.is_empty(), "force has not passed the stop yet");
        let (d, m) = msg(97 * ms, 0);
        reports.extend(s.record("force", &d, &m, (1, 1, 120 * ms)).unwrap());
        assert_eq!(reports.len(), 1, "every input passed the stop");
        assert_eq!(reports[0].status, "recorded");
        assert_eq!(reports[0].inputs["camera_1"].received, 7, "frames 3..=9");
        assert!(!reports[0].inputs.contains_key("force"));
        // marks while held; then the next start closes it
        s.control(
            &EpisodeControl {
                mark: "failed".into(),
                ..ctl(EpisodeCommand::Mark, 0, 130 * ms, &a)
            },
            130 * ms,
        )
        .unwrap();
        let r = s
            .control(&ctl(EpisodeCommand::Start, 1, 105 * ms, &b), 140 * ms)
            .unwrap();
        assert_eq!(
            r.last().unwrap().status,
            "kept",
            "episode 0 was complete: closed"
        );
        // the end stops episode 1 at 150 ms; a frame captured before it arrives after the end
        let r = s
            .control(&ctl(EpisodeCommand::End, 1, 150 * ms, &b), 150 * ms)
            .unwrap();
        assert!(
            r.is_empty() && !s.is_finished(),
            "waits for what was captured before the end"
        );
        let (d, m) = msg(120 * ms, 12);
        s.record("camera_1", &d, &m, (1, 1, 151 * ms)).unwrap();
        let (d, m) = msg(155 * ms, 13);
        s.record("camera_1", &d, &m, (1, 1, 156 * ms)).unwrap();
        let (d, m) = msg(156 * ms, 1);
        let r = s.record("force", &d, &m, (1, 1, 157 * ms)).unwrap();
        assert_eq!(
            r.iter().map(|r| r.status.as_str()).collect::<Vec<_>>(),
            ["recorded", "kept"]
        );
        assert!(s.is_finished());
        assert_eq!(seqs(&a, "camera_1"), (3..10).collect::<Vec<_>>());
        assert_eq!(
            seqs(&b, "camera_1"),
            vec![11, 12],
            "frame 10 was captured between the episodes"
        );
        let md = metadata(&a);
        assert_eq!(
            (
                md["task"].as_str(),
                md["episode"].as_str(),
                md["marks"].as_str()
            ),
            ("pick", "0", "failed")
        );
        assert_eq!(md["start_ns"], (25 * ms).to_string());
        assert_eq!(md["end_ns"], (95 * ms).to_string());
    }

    #[test]
    fn a_discarded_episode_leaves_no_file_and_the_settle_time_bounds_the_wait() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("pick_0000.mcap");
        let mut s = SessionRecorder::new(&cfg()).unwrap();
        s.declare_inputs(["camera_1", "glove"]);
        let mut c = ctl(EpisodeCommand::Start, 0, 0, &a);
        c.from_start = true;
        let (d, m) = msg(-5, 0);
        s.record("camera_1", &d, &m, (1, 1, 0)).unwrap();
        s.control(&c, 1).unwrap();
        assert!(
            s.control(&ctl(EpisodeCommand::Stop, 0, 10, &a), 10)
                .unwrap()
                .is_empty()
        );
        // glove never sends again: the settle time reports it
        assert!(s.tick(400_000_000).unwrap().is_empty());
        let r = s.tick(600_000_000).unwrap();
        assert_eq!(
            r[0].inputs["camera_1"].received, 1,
            "from_start keeps the pre-roll"
        );
        let r = s
            .control(&ctl(EpisodeCommand::Discard, 0, 700, &a), 700)
            .unwrap();
        assert_eq!(r[0].status, "discarded");
        assert!(!a.exists());
        // a mark for an episode that is not open is an error naming both
        let e = s
            .control(&ctl(EpisodeCommand::Mark, 3, 800, &a), 800)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("episode 3") && e.contains("no episode is open"),
            "{e}"
        );
    }

    /// A frame captured just after the stop can arrive before the stop does: the hold keeps it
    /// out of the episode (it goes to the next one's pre-roll).
    #[test]
    fn a_frame_captured_after_the_stop_that_arrives_first_stays_out() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("pick_0000.mcap");
        let mut s = SessionRecorder::new(&cfg()).unwrap();
        s.declare_inputs(["camera_1"]);
        let ms = 1_000_000i64;
        s.control(&ctl(EpisodeCommand::Start, 0, 0, &a), 0).unwrap();
        for seq in 0..4 {
            let (d, m) = msg(seq * 33 * ms, seq);
            s.record("camera_1", &d, &m, (1, 1, seq * 33 * ms + ms))
                .unwrap();
        }
        // frame 3 (99 ms) arrived at 100 ms; the stop at 90 ms arrives at 101 ms
        let r = s
            .control(&ctl(EpisodeCommand::Stop, 0, 90 * ms, &a), 101 * ms)
            .unwrap();
        assert_eq!(r[0].inputs["camera_1"].received, 3, "frames 0, 1, 2");
        s.close(200 * ms).unwrap();
        assert_eq!(seqs(&a, "camera_1"), [0, 1, 2]);
    }

    #[test]
    fn a_recorder_path_next_to_a_session_is_refused() {
        let e = SessionRecorder::new(&Config::parse_from(["x", "--path", "a.mcap"]))
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("FF_RECORDER_PATH") && e.contains("control"),
            "{e}"
        );
    }
}
