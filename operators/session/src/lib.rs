//! # session: a collection session split into episodes
//!
//! Pure core of the `ff-session` node. A [`Session`] runs a whole collection session on the
//! graph's clock while the cameras and the glove stay open: a countdown (the glove's force
//! baseline is re-taken at its start, when the hand is off the object: the paper's rule),
//! an episode of `episode_s` (or until the operator says next), a reset of `reset_s`, and so on
//! until `episodes` episodes are kept that are not marked failed. It tells the recorder where
//! each episode starts and stops ([`EpisodeControl`]); the recorder cuts by capture time.
//!
//! Keys ([`Key`]), from the operator's terminal, a serial foot pedal or button, or as messages
//! on the `keys` input: `space`/`enter`/`s`/right arrow = next (stop the episode, or start the
//! next one now), `r`/left arrow = re-record (discard the current or the last episode and take
//! it again), `f` = mark the current or last episode failed (kept, not counted), `p` = pause or
//! resume the reset, `q` = quit (the episode being recorded is kept; the session ends cleanly).
//!
//! [`SessionFile`] is `<out>/session.yml`: every session recorded into the folder, with each
//! episode's file, status, marks and counts; `feelforce preprocess <out>` reads it.
#![warn(missing_docs)]

pub mod node;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use clap::Parser;
use feelforce_schemas::{EpisodeCommand, EpisodeControl, EpisodeReport, Header, InputTally};
use serde::{Deserialize, Serialize};

/// Configuration, from the node's `env:` or the command line (`feelforce collect` sets the
/// session's variables from its flags).
#[derive(Debug, Clone, Parser)]
#[command(
    name = "ff-session",
    about = "A collection session split into episodes"
)]
pub struct Config {
    /// The task, in the episodes' file names (`<task>_<NNNN>.mcap`, spaces as `_`) and metadata.
    #[arg(long, env = "FF_SESSION_TASK", default_value = "demonstration")]
    pub task: String,
    /// Folder of the episodes and `session.yml` (created; episodes already there are kept and
    /// numbering goes on after them).
    #[arg(long, env = "FF_SESSION_OUT", default_value = "out/session")]
    pub out: PathBuf,
    /// Episodes to keep (not marked failed).
    #[arg(long, env = "FF_SESSION_EPISODES", default_value_t = 10)]
    pub episodes: u32,
    /// Length of an episode, seconds (0: until the operator says next or the streams end).
    #[arg(long, env = "FF_SESSION_EPISODE_S", default_value_t = 30.0)]
    pub episode_s: f64,
    /// Time between episodes to reset the scene, seconds.
    #[arg(long, env = "FF_SESSION_RESET_S", default_value_t = 10.0)]
    pub reset_s: f64,
    /// Countdown before each episode, seconds; the glove's baseline is taken at its start
    /// (hand off the object). 0: the first episode begins with the streams.
    #[arg(long, env = "FF_SESSION_COUNTDOWN_S", default_value_t = 3.0)]
    pub countdown_s: f64,
    /// A terminal for the keys and the feedback (`feelforce collect` passes its own).
    #[arg(long, env = "FF_SESSION_TERMINAL")]
    pub terminal: Option<PathBuf>,
    /// A serial foot pedal or button: the bytes it sends are keys (`s`, `r`, `f`, `q`...).
    #[arg(long, env = "FF_SESSION_PEDAL")]
    pub pedal: Option<PathBuf>,
    /// The pedal's baud rate.
    #[arg(long, env = "FF_SESSION_PEDAL_BAUD", default_value_t = 9600)]
    pub pedal_baud: u32,
    /// Spoken cues with espeak-ng: auto (when installed), on, off.
    #[arg(long, env = "FF_SESSION_SPEAK", default_value = "auto")]
    pub speak: Speak,
    /// The camera calibration in use: its SHA-256 goes into every episode's metadata.
    #[arg(long, env = "FF_SESSION_CALIBRATION")]
    pub calibration: Option<PathBuf>,
}

/// Spoken cues.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Speak {
    /// When `espeak-ng` is on PATH.
    Auto,
    /// Always (an error when `espeak-ng` is missing).
    On,
    /// Never.
    Off,
}

impl Config {
    /// Checks every value before the session folder or a device is touched: an error names
    /// the variable, the value given and the allowed range (times up to
    /// [`feelforce_node::check::MAX_SECONDS`]: a longer one overflowed the stamps).
    pub fn validate(&self) -> Result<(), SessionError> {
        use feelforce_node::check;
        if task_stem(&self.task).is_empty() {
            return Err(SessionError::Config(
                "FF_SESSION_TASK is empty: name the task (it names the files)".into(),
            ));
        }
        let baud = feelforce_console::baud_constant(self.pedal_baud)
            .map(|_| ())
            .map_err(|_| {
                format!(
                    "FF_SESSION_PEDAL_BAUD={}: use one of 1200, 2400, 4800, 9600, 19200, 38400, 57600, 115200",
                    self.pedal_baud
                )
            });
        check::int_in_range("FF_SESSION_EPISODES", self.episodes, 1, 100_000)
            .and(check::seconds_or_zero(
                "FF_SESSION_EPISODE_S",
                self.episode_s,
            ))
            .and(check::seconds_or_zero("FF_SESSION_RESET_S", self.reset_s))
            .and(check::seconds_or_zero(
                "FF_SESSION_COUNTDOWN_S",
                self.countdown_s,
            ))
            .and(baud)
            .map_err(SessionError::Config)
    }
}

/// Errors of the session.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SessionError {
    /// A setting out of range.
    #[error("{0}")]
    Config(String),
    /// A file or device.
    #[error("{what} {path}: {source}")]
    Io {
        /// What it is.
        what: &'static str,
        /// Its path.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// `session.yml` could not be read or written.
    #[error("{path}: {reason}")]
    File {
        /// Its path.
        path: PathBuf,
        /// Why.
        reason: String,
    },
}

/// What the operator can say.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Key {
    /// Stop the episode, or start the next one now.
    Next,
    /// Discard the current or last episode and take it again.
    Rerecord,
    /// Mark the current or last episode failed.
    Fail,
    /// Pause or resume the reset.
    Pause,
    /// End the session.
    Quit,
}

impl Key {
    /// A key's name as the `keys` input carries it (`next`, `rerecord`, `fail`, `pause`,
    /// `quit`), or one key's character (`s`, ` `, `r`, `f`, `p`, `q`).
    pub fn parse(s: &str) -> Option<Key> {
        Some(match s.trim_matches(|c: char| c == '\r' || c == '\n') {
            "next" | "s" | " " | "" => Key::Next,
            "rerecord" | "r" => Key::Rerecord,
            "fail" | "failed" | "f" => Key::Fail,
            "pause" | "p" => Key::Pause,
            "quit" | "q" => Key::Quit,
            _ => return None,
        })
    }
}

/// Bytes from a terminal or a pedal -> keys (arrow keys' escape sequences included); other
/// bytes are ignored.
#[derive(Debug, Default)]
pub struct KeyParser {
    esc: Vec<u8>,
}

impl KeyParser {
    /// Feeds bytes; returns the keys they complete.
    pub fn push(&mut self, bytes: &[u8]) -> Vec<Key> {
        let mut keys = Vec::new();
        for &b in bytes {
            if !self.esc.is_empty() {
                self.esc.push(b);
                match self.esc.as_slice() {
                    [0x1b, b'['] | [0x1b, b'O'] => continue,
                    [0x1b, _, b'C'] => keys.push(Key::Next),
                    [0x1b, _, b'D'] => keys.push(Key::Rerecord),
                    _ => {}
                }
                self.esc.clear();
                continue;
            }
            match b {
                0x1b => self.esc.push(b),
                b' ' | b'\r' | b'\n' | b's' | b'S' => keys.push(Key::Next),
                b'r' | b'R' => keys.push(Key::Rerecord),
                b'f' | b'F' => keys.push(Key::Fail),
                b'p' | b'P' => keys.push(Key::Pause),
                b'q' | b'Q' | 0x03 | 0x04 => keys.push(Key::Quit),
                _ => {}
            }
        }
        keys
    }
}

/// What the session wants done.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    /// To the recorder.
    Control(EpisodeControl),
    /// Re-take the glove's baseline now.
    Rezero,
    /// A cue: printed and spoken.
    Say(String),
    /// Printed only.
    Line(String),
    /// The session is over: the sources may stop.
    Stop,
}

/// How an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EndedBy {
    /// `episode_s` ran out.
    Time,
    /// The operator said next.
    Key,
    /// The operator quit during it.
    Quit,
    /// The streams or the dataflow ended during it.
    Stop,
}

/// One episode in `session.yml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRow {
    /// Its index in the folder.
    pub index: u32,
    /// Its file, relative to the folder.
    pub file: String,
    /// `kept`, `failed` (kept, marked failed), `discarded` (re-recorded; no file), or
    /// `recording` while it lasts.
    pub status: String,
    /// The operator's marks.
    #[serde(default)]
    pub marks: Vec<String>,
    /// How it ended.
    pub ended_by: Option<EndedBy>,
    /// Its length by its boundaries, seconds.
    pub duration_s: f64,
    /// Messages recorded per input.
    #[serde(default)]
    pub received: BTreeMap<String, u32>,
    /// Messages lost by the senders' numbers per input (0 everywhere in a good episode).
    #[serde(default)]
    pub missing: BTreeMap<String, u32>,
    /// Messages dora dropped per input.
    #[serde(default)]
    pub dropped: BTreeMap<String, u32>,
    /// Glove frames the parser rejected during the episode.
    pub glove_rejected: Option<i64>,
    /// Largest force during the episode (its unit below).
    pub peak_force: Option<f64>,
    /// The force's unit (`raw_norm`, `N`).
    pub force_unit: Option<String>,
    /// Per camera: frames the hand detector looked at during the episode, and those with a
    /// hand (empty: no detector wired).
    #[serde(default)]
    pub hand_frames: BTreeMap<String, [u32; 2]>,
}

impl EpisodeRow {
    /// Whether the operator marked it failed.
    pub fn is_failed(&self) -> bool {
        self.marks.iter().any(|m| m == FAILED)
    }

    /// Its status once its file is closed: `failed` when marked so, else `kept`.
    fn closed_status(&self) -> String {
        if self.is_failed() { FAILED } else { "kept" }.into()
    }

    /// Messages recorded per camera input (`camera*`).
    fn camera_frames(&self) -> impl Iterator<Item = (&String, &u32)> {
        self.received
            .iter()
            .filter(|(k, _)| k.starts_with("camera"))
    }

    /// Whether a hand was seen in at least two cameras (`None`: no detector wired).
    pub fn hand_in_both(&self) -> Option<bool> {
        (!self.hand_frames.is_empty()).then(|| {
            self.hand_frames
                .values()
                .filter(|[_, seen]| *seen > 0)
                .count()
                >= 2
        })
    }
}

/// One session in `session.yml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionRow {
    /// The task.
    pub task: String,
    /// When it started, seconds since the UNIX epoch.
    pub started_unix_s: f64,
    /// When it ended (`None`: it is running, or it was killed).
    pub finished_unix_s: Option<f64>,
    /// Episodes wanted.
    pub episodes_wanted: u32,
    /// The calibration file and its SHA-256, when given.
    pub calibration: Option<String>,
    /// Its SHA-256.
    pub calibration_sha256: Option<String>,
    /// Its episodes, in order.
    pub episodes: Vec<EpisodeRow>,
}

/// `<out>/session.yml`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SessionFile {
    /// Every session recorded into the folder, oldest first.
    pub sessions: Vec<SessionRow>,
}

/// The operator's mark of a failed demonstration.
const FAILED: &str = "failed";

/// How long the session waits for the recorder's last reports after its end, seconds.
const ENDING_S: f64 = 3.0;

/// The summary's file name in a session folder.
pub const SESSION_FILE: &str = "session.yml";

impl SessionFile {
    /// Reads `<dir>/session.yml` (an empty file when there is none).
    pub fn load(dir: &Path) -> Result<Self, SessionError> {
        let path = dir.join(SESSION_FILE);
        match std::fs::read_to_string(&path) {
            Ok(text) => serde_yaml::from_str(&text).map_err(|e| SessionError::File {
                path,
                reason: format!("not a session summary ({e}): move it away or fix it"),
            }),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Self::default()),
            Err(source) => Err(SessionError::Io {
                what: "reading",
                path,
                source,
            }),
        }
    }

    /// Writes it (a temporary file renamed over the old one: a crash leaves one or the other).
    pub fn save(&self, dir: &Path) -> Result<(), SessionError> {
        let path = dir.join(SESSION_FILE);
        let tmp = dir.join(format!(".{SESSION_FILE}.tmp"));
        let text = serde_yaml::to_string(self).map_err(|e| SessionError::File {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        let io = |source| SessionError::Io {
            what: "writing",
            path: path.clone(),
            source,
        };
        {
            use std::io::Write;
            let mut f = std::fs::File::create(&tmp).map_err(io)?;
            f.write_all(text.as_bytes()).map_err(io)?;
            f.sync_all().map_err(io)?;
        }
        std::fs::rename(&tmp, &path).map_err(io)
    }

    /// The files of the episodes to train on (kept, not failed), in order, absolute.
    pub fn kept_files(&self, dir: &Path) -> Vec<PathBuf> {
        self.sessions
            .iter()
            .flat_map(|s| &s.episodes)
            .filter(|e| e.status == "kept")
            .map(|e| dir.join(&e.file))
            .collect()
    }

    /// The tasks of its sessions, in order, without repeats.
    pub fn tasks(&self) -> Vec<String> {
        let mut t: Vec<String> = Vec::new();
        for s in &self.sessions {
            if !t.contains(&s.task) {
                t.push(s.task.clone());
            }
        }
        t
    }
}

/// The file stem of `task`: spaces and path separators as `_`.
pub fn task_stem(task: &str) -> String {
    task.trim()
        .chars()
        .map(|c| {
            if c.is_alphanumeric() || c == '-' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// The first free episode index of `task` in `dir` (after every `<task>_NNNN.mcap` there).
pub fn next_index(dir: &Path, task: &str) -> u32 {
    let prefix = format!("{}_", task_stem(task));
    std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().into_string().ok()?;
            let n = name.strip_prefix(&prefix)?.strip_suffix(".mcap")?;
            n.parse::<u32>().ok()
        })
        .max()
        .map_or(0, |m| m + 1)
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// Not started yet.
    Idle,
    /// Counting down to the episode's start.
    Countdown { until: i64, cue: i64 },
    /// Recording since `since`, until `until` (none: until next).
    Recording { since: i64, until: Option<i64> },
    /// Between episodes, until `until` (none: paused).
    Reset { until: Option<i64> },
    /// Waiting for the recorder's last reports.
    Ending { since: i64 },
    /// Over.
    Done,
}

/// The session's state machine (see the crate's doc). Times are ns of the graph's clock.
pub struct Session {
    cfg: Config,
    out: PathBuf,
    phase: Phase,
    /// The next episode's index.
    index: u32,
    /// Rows of this session.
    row: SessionRow,
    /// The episode whose file is open at the recorder (recording or held for marks).
    open: Option<usize>,
    calibration_sha256: Option<String>,
    peak: Option<f64>,
    unit: Option<String>,
    rejected_at_start: Option<i64>,
    rejected_now: Option<i64>,
    hand_frames: BTreeMap<String, [u32; 2]>,
    /// Previous sessions in the folder (kept in `session.yml`).
    earlier: SessionFile,
    dirty: bool,
}

const S: f64 = 1e9;

fn ns(s: f64) -> i64 {
    (s * S) as i64
}

impl Session {
    /// A session: checks the settings, creates the folder, reads its `session.yml`, hashes
    /// the calibration. `started_unix_s` is written into the summary.
    pub fn new(cfg: &Config, started_unix_s: f64) -> Result<Self, SessionError> {
        cfg.validate()?;
        std::fs::create_dir_all(&cfg.out).map_err(|source| SessionError::Io {
            what: "creating the session folder",
            path: cfg.out.clone(),
            source,
        })?;
        let out = cfg.out.canonicalize().map_err(|source| SessionError::Io {
            what: "resolving",
            path: cfg.out.clone(),
            source,
        })?;
        let earlier = SessionFile::load(&out)?;
        let calibration_sha256 = match &cfg.calibration {
            Some(p) => {
                let bytes = std::fs::read(p).map_err(|source| SessionError::Io {
                    what: "reading the calibration (FF_SESSION_CALIBRATION)",
                    path: p.clone(),
                    source,
                })?;
                use sha2::Digest;
                Some(format!("{:x}", sha2::Sha256::digest(&bytes)))
            }
            None => None,
        };
        Ok(Session {
            index: next_index(&out, &cfg.task),
            row: SessionRow {
                task: cfg.task.clone(),
                started_unix_s,
                finished_unix_s: None,
                episodes_wanted: cfg.episodes,
                calibration: cfg.calibration.as_ref().map(|p| p.display().to_string()),
                calibration_sha256: calibration_sha256.clone(),
                episodes: Vec::new(),
            },
            cfg: cfg.clone(),
            out,
            phase: Phase::Idle,
            open: None,
            calibration_sha256,
            peak: None,
            unit: None,
            rejected_at_start: None,
            rejected_now: None,
            hand_frames: BTreeMap::new(),
            earlier,
            dirty: true,
        })
    }

    /// The session folder (absolute).
    pub fn out(&self) -> &Path {
        &self.out
    }

    /// Whether the session is over.
    pub fn is_done(&self) -> bool {
        self.phase == Phase::Done
    }

    /// This session's episodes so far.
    pub fn episodes(&self) -> &[EpisodeRow] {
        &self.row.episodes
    }

    fn good(&self) -> u32 {
        self.row
            .episodes
            .iter()
            .filter(|e| e.status == "kept" || e.status == "recording")
            .filter(|e| !e.is_failed())
            .count() as u32
    }

    fn control(&self, cmd: EpisodeCommand, episode: u32, now: i64) -> EpisodeControl {
        EpisodeControl::new(Header::new(now, "session"), cmd, episode, &self.cfg.task)
    }

    /// When the session wants to be called again without input (ns), if at a set time.
    pub fn next_due(&self) -> Option<i64> {
        match self.phase {
            Phase::Idle => Some(i64::MIN),
            Phase::Countdown { until, cue } => Some(cue.min(until)),
            Phase::Recording { until, .. } => until,
            Phase::Reset { until } => until,
            Phase::Ending { since } => Some(since + ns(ENDING_S)),
            Phase::Done => None,
        }
    }

    fn keys_line() -> String {
        "keys: space = next  r = re-record  f = failed  p = pause  q = quit".into()
    }

    fn begin_countdown(&mut self, now: i64, out: &mut Vec<Action>) {
        let n = self.good() + 1;
        if self.cfg.countdown_s <= 0.0 {
            out.push(Action::Rezero);
            self.start_episode(now, false, out);
            return;
        }
        out.push(Action::Rezero);
        out.push(Action::Say(format!(
            "Hands off. Episode {n} of {} in {}",
            self.cfg.episodes,
            self.cfg.countdown_s.ceil() as i64
        )));
        let until = now + ns(self.cfg.countdown_s);
        // a cue at each whole second left
        let left = self.cfg.countdown_s.ceil() as i64 - 1;
        self.phase = Phase::Countdown {
            until,
            cue: if left >= 1 {
                until - left * S as i64
            } else {
                until
            },
        };
    }

    fn start_episode(&mut self, now: i64, from_start: bool, out: &mut Vec<Action>) {
        let file = format!("{}_{:04}.mcap", task_stem(&self.cfg.task), self.index);
        let mut c = self.control(EpisodeCommand::Start, self.index, now);
        c.path = self.out.join(&file).display().to_string();
        c.from_start = from_start;
        if let Some(h) = &self.calibration_sha256 {
            c.metadata.insert("calibration_sha256".into(), h.clone());
        }
        if let Some(p) = &self.row.calibration {
            c.metadata.insert("calibration".into(), p.clone());
        }
        c.metadata.insert(
            "session_started_unix_s".into(),
            format!("{:.3}", self.row.started_unix_s),
        );
        out.push(Action::Control(c));
        self.row.episodes.push(EpisodeRow {
            index: self.index,
            file,
            status: "recording".into(),
            marks: Vec::new(),
            ended_by: None,
            duration_s: 0.0,
            received: BTreeMap::new(),
            missing: BTreeMap::new(),
            dropped: BTreeMap::new(),
            glove_rejected: None,
            peak_force: None,
            force_unit: None,
            hand_frames: BTreeMap::new(),
        });
        self.open = Some(self.row.episodes.len() - 1);
        self.peak = None;
        self.hand_frames.clear();
        self.rejected_at_start = self.rejected_now;
        let until = (self.cfg.episode_s > 0.0).then(|| now + ns(self.cfg.episode_s));
        self.phase = Phase::Recording { since: now, until };
        out.push(Action::Say(format!("Go: episode {}", self.good())));
        self.dirty = true;
    }

    fn stop_episode(&mut self, now: i64, by: EndedBy, out: &mut Vec<Action>) {
        let Some(i) = self.open else { return };
        let index = self.row.episodes[i].index;
        out.push(Action::Control(self.control(
            EpisodeCommand::Stop,
            index,
            now,
        )));
        let e = &mut self.row.episodes[i];
        e.ended_by = Some(by);
        e.peak_force = self.peak;
        e.force_unit = self.unit.clone();
        e.hand_frames = std::mem::take(&mut self.hand_frames);
        e.glove_rejected = match (self.rejected_at_start, self.rejected_now) {
            (Some(a), Some(b)) => Some(b - a),
            (None, Some(b)) => Some(b),
            _ => None,
        };
        self.index = index + 1;
        self.dirty = true;
    }

    fn discard_open(&mut self, now: i64, out: &mut Vec<Action>) {
        let Some(i) = self.open.take() else {
            out.push(Action::Line("nothing to re-record".into()));
            return;
        };
        let index = self.row.episodes[i].index;
        out.push(Action::Control(self.control(
            EpisodeCommand::Discard,
            index,
            now,
        )));
        self.row.episodes[i].status = "discarded".into();
        self.index = index;
        out.push(Action::Say("Discarded. Taking it again".into()));
        self.dirty = true;
    }

    fn mark_open(&mut self, now: i64, out: &mut Vec<Action>) {
        let Some(i) = self.open else {
            out.push(Action::Line("no episode to mark".into()));
            return;
        };
        let e = &mut self.row.episodes[i];
        if !e.is_failed() {
            e.marks.push(FAILED.into());
        }
        let index = e.index;
        let mut c = self.control(EpisodeCommand::Mark, index, now);
        c.mark = FAILED.into();
        out.push(Action::Control(c));
        out.push(Action::Say("Marked failed".into()));
        self.dirty = true;
    }

    fn end(&mut self, now: i64, out: &mut Vec<Action>) {
        out.push(Action::Control(self.control(
            EpisodeCommand::End,
            self.index,
            now,
        )));
        self.phase = Phase::Ending { since: now };
    }

    fn begin_reset(&mut self, now: i64, out: &mut Vec<Action>) {
        let done = self.good() >= self.cfg.episodes;
        let left = self.cfg.episodes.saturating_sub(self.good());
        out.push(Action::Say(if done {
            "Stop. That was the last one".into()
        } else {
            format!("Stop. Reset the scene. {left} to go")
        }));
        self.phase = Phase::Reset {
            until: Some(now + ns(self.cfg.reset_s)),
        };
    }

    /// Time passes: returns what is due at `now`.
    pub fn tick(&mut self, now: i64) -> Vec<Action> {
        let mut out = Vec::new();
        match self.phase {
            Phase::Idle => {
                out.push(Action::Line(format!(
                    "session: {} episodes of {} into {}",
                    self.cfg.episodes,
                    if self.cfg.episode_s > 0.0 {
                        format!("{} s", self.cfg.episode_s)
                    } else {
                        "any length".into()
                    },
                    self.out.display()
                )));
                out.push(Action::Line(Self::keys_line()));
                if self.cfg.countdown_s <= 0.0 {
                    // the first episode begins with the streams (the glove's first frames
                    // are its baseline)
                    self.start_episode(now, true, &mut out);
                } else {
                    self.begin_countdown(now, &mut out);
                }
            }
            Phase::Countdown { until, cue } => {
                if now >= until {
                    self.start_episode(now, false, &mut out);
                } else if now >= cue {
                    let left = ((until - now) as f64 / S).round() as i64;
                    out.push(Action::Say(format!("{left}")));
                    self.phase = Phase::Countdown {
                        until,
                        cue: (cue + S as i64).min(until),
                    };
                }
            }
            Phase::Recording {
                until: Some(until), ..
            } if now >= until => {
                self.stop_episode(now, EndedBy::Time, &mut out);
                self.begin_reset(now, &mut out);
            }
            Phase::Reset { until: Some(until) } if now >= until => {
                self.close_held();
                if self.good() >= self.cfg.episodes {
                    self.end(now, &mut out);
                } else {
                    self.begin_countdown(now, &mut out);
                }
            }
            Phase::Ending { since } if now >= since + ns(ENDING_S) => self.finish(&mut out),
            _ => {}
        }
        out
    }

    /// The held episode counts as kept from now on (its file closes at the next start).
    fn close_held(&mut self) {
        if let Some(i) = self.open.take() {
            let e = &mut self.row.episodes[i];
            if e.status == "recording" {
                e.status = e.closed_status();
            }
            self.dirty = true;
        }
    }

    fn finish(&mut self, out: &mut Vec<Action>) {
        self.close_held();
        self.phase = Phase::Done;
        for l in self.table() {
            out.push(Action::Line(l));
        }
        out.push(Action::Say(format!(
            "Session over: {} episodes kept",
            self.good()
        )));
        out.push(Action::Stop);
        self.dirty = true;
    }

    /// The operator's key at `now`.
    pub fn key(&mut self, key: Key, now: i64) -> Vec<Action> {
        let mut out = Vec::new();
        match (self.phase, key) {
            (Phase::Done | Phase::Ending { .. } | Phase::Idle, _) => {}
            (_, Key::Quit) => {
                if matches!(self.phase, Phase::Recording { .. }) {
                    self.stop_episode(now, EndedBy::Quit, &mut out);
                }
                out.push(Action::Say("Quitting".into()));
                self.close_held();
                self.end(now, &mut out);
            }
            (Phase::Recording { .. }, Key::Next) => {
                self.stop_episode(now, EndedBy::Key, &mut out);
                self.begin_reset(now, &mut out);
            }
            (Phase::Recording { .. }, Key::Rerecord) => {
                self.stop_episode(now, EndedBy::Key, &mut out);
                self.discard_open(now, &mut out);
                self.begin_reset(now, &mut out);
            }
            (Phase::Recording { .. } | Phase::Reset { .. }, Key::Fail) => {
                self.mark_open(now, &mut out)
            }
            (Phase::Reset { .. }, Key::Rerecord) => {
                self.discard_open(now, &mut out);
            }
            (Phase::Reset { .. }, Key::Next) => {
                self.close_held();
                if self.good() >= self.cfg.episodes {
                    self.end(now, &mut out);
                } else {
                    self.begin_countdown(now, &mut out);
                }
            }
            (Phase::Reset { until }, Key::Pause) => {
                self.phase = Phase::Reset {
                    until: match until {
                        Some(_) => {
                            out.push(Action::Say("Paused".into()));
                            None
                        }
                        None => {
                            out.push(Action::Say("Resumed".into()));
                            Some(now + ns(self.cfg.reset_s))
                        }
                    },
                };
            }
            (Phase::Countdown { .. }, Key::Rerecord | Key::Pause) => {
                out.push(Action::Say("Paused".into()));
                self.phase = Phase::Reset { until: None };
            }
            (Phase::Countdown { .. }, Key::Next) => self.start_episode(now, false, &mut out),
            (_, _) => {}
        }
        out
    }

    /// A force sample (peak force of the episode being recorded).
    pub fn force(&mut self, value: f64, unit: &str) {
        if matches!(self.phase, Phase::Recording { .. }) && value.is_finite() {
            self.peak = Some(self.peak.map_or(value, |p: f64| p.max(value)));
            self.unit = Some(unit.to_owned());
        }
    }

    /// The hand detector's result on one frame of `camera` (counted while recording).
    pub fn hand(&mut self, camera: &str, seen: bool) {
        if matches!(self.phase, Phase::Recording { .. }) {
            let c = self.hand_frames.entry(camera.to_owned()).or_default();
            c[0] += 1;
            c[1] += u32::from(seen);
        }
    }

    /// The glove's cumulative count of rejected frames.
    pub fn glove_rejected(&mut self, total: i64) {
        self.rejected_now = Some(total);
    }

    /// The recorder's account of an episode.
    pub fn report(&mut self, r: &EpisodeReport, _now: i64) -> Vec<Action> {
        let mut out = Vec::new();
        let Some(e) = self
            .row
            .episodes
            .iter_mut()
            .rev()
            .find(|e| e.index == r.episode)
        else {
            return out;
        };
        let counts = |f: fn(&InputTally) -> u32| -> BTreeMap<String, u32> {
            r.inputs.iter().map(|(k, t)| (k.clone(), f(t))).collect()
        };
        match r.status.as_str() {
            "recorded" | "kept" if e.status != "discarded" => {
                e.received = counts(|t| t.received);
                e.missing = counts(|t| t.missing);
                e.dropped = counts(|t| t.dropped);
                e.duration_s = r.end_ns.saturating_sub(r.start_ns).max(0) as f64 / S;
                if e.ended_by.is_none() {
                    // the recorder closed it first: the streams ended
                    e.ended_by = Some(EndedBy::Stop);
                }
                if r.status == "recorded" {
                    out.push(Action::Line(Self::line(e)));
                } else if e.status == "recording" {
                    e.status = e.closed_status();
                }
            }
            _ => {}
        }
        self.dirty = true;
        out
    }

    /// The recorder is gone (its `report` closed): the session cannot go on.
    pub fn recorder_gone(&mut self, now: i64) -> Vec<Action> {
        let mut out = Vec::new();
        if self.phase == Phase::Done {
            return out;
        }
        if matches!(self.phase, Phase::Recording { .. }) {
            self.stop_episode(now, EndedBy::Stop, &mut out);
            out.retain(|a| !matches!(a, Action::Control(_)));
        }
        out.push(Action::Line(
            "the recorder ended (its streams closed): the session ends".into(),
        ));
        self.finish(&mut out);
        out
    }

    /// The dataflow stops: what is recording is kept (ended by the stop).
    pub fn stop(&mut self, now: i64) -> Vec<Action> {
        let mut out = Vec::new();
        if matches!(self.phase, Phase::Recording { .. }) {
            self.stop_episode(now, EndedBy::Stop, &mut out);
        }
        if self.phase != Phase::Done {
            self.finish(&mut out);
        }
        out
    }

    /// One episode's feedback line.
    pub fn line(e: &EpisodeRow) -> String {
        let frames: Vec<String> = e.camera_frames().map(|(k, n)| format!("{k} {n}")).collect();
        let missing: u32 = e.missing.values().sum();
        let dropped: u32 = e.dropped.values().sum();
        let hands: Vec<String> = e
            .hand_frames
            .iter()
            .map(|(k, [looked, seen])| format!("{k} {seen}/{looked}"))
            .collect();
        format!(
            "episode {:04} recorded: {:.1} s · frames {} · missing {missing} · dropped {dropped} · glove rejected {} · peak force {} · hand {}",
            e.index,
            e.duration_s,
            if frames.is_empty() {
                "-".into()
            } else {
                frames.join(", ")
            },
            e.glove_rejected.map_or("-".into(), |n| n.to_string()),
            match (e.peak_force, &e.force_unit) {
                (Some(p), Some(u)) => format!("{p:.1} {u}"),
                _ => "-".into(),
            },
            match e.hand_in_both() {
                None => "- (no detector wired)".into(),
                Some(both) => format!(
                    "{} ({})",
                    hands.join(", "),
                    if both {
                        "seen in both cameras"
                    } else {
                        "NOT seen in both cameras"
                    }
                ),
            }
        )
    }

    /// The summary table.
    pub fn table(&self) -> Vec<String> {
        let mut t = vec![format!(
            "{:<24} {:<10} {:>7} {:>8} {:>8} {:>8} {:>9} {:>10}",
            "episode", "status", "s", "frames", "missing", "dropped", "rejected", "peak force"
        )];
        for e in &self.row.episodes {
            let frames: u32 = e.camera_frames().map(|(_, n)| n).sum();
            t.push(format!(
                "{:<24} {:<10} {:>7.1} {:>8} {:>8} {:>8} {:>9} {:>10}",
                e.file,
                e.status,
                e.duration_s,
                frames,
                e.missing.values().sum::<u32>(),
                e.dropped.values().sum::<u32>(),
                e.glove_rejected.map_or("-".into(), |n| n.to_string()),
                e.peak_force.map_or("-".into(), |p| format!("{p:.1}")),
            ));
        }
        t.push(format!(
            "{} kept, {} failed, {} discarded: {}",
            self.row
                .episodes
                .iter()
                .filter(|e| e.status == "kept")
                .count(),
            self.row
                .episodes
                .iter()
                .filter(|e| e.status == FAILED)
                .count(),
            self.row
                .episodes
                .iter()
                .filter(|e| e.status == "discarded")
                .count(),
            self.out.join(SESSION_FILE).display()
        ));
        t
    }

    /// Writes `session.yml` when something changed (`finished_unix_s` once done).
    pub fn save(&mut self, now_unix_s: f64) -> Result<(), SessionError> {
        if !self.dirty {
            return Ok(());
        }
        if self.phase == Phase::Done {
            self.row.finished_unix_s = Some(now_unix_s);
        }
        let mut file = self.earlier.clone();
        file.sessions.push(self.row.clone());
        file.save(&self.out)?;
        self.dirty = false;
        Ok(())
    }
}

#[cfg(test)]
mod tests;
