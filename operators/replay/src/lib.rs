//! # replay: an MCAP recording back onto dora edges
//!
//! Pure core of the `ff-replay` node. [`Replay`] walks a recording with
//! [`feelforce_mcap::LogReader`] (so truncated or damaged files replay everything readable,
//! with every problem reported by byte offset), decodes each feelforce message to its Arrow
//! payload and metadata, and [`Pacer`] spaces them as recorded (scaled by a speed factor) or not
//! at all.
#![warn(missing_docs)]

use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};

use arrow::array::ArrayRef;
use clap::Parser;
use feelforce_mcap::{LogReader, Problem, ReadItem, codec};
use feelforce_schemas::Meta;

/// Configuration, from the node's `env:` in the dataflow or from the command line.
#[derive(Debug, Clone, Parser)]
#[command(
    name = "ff-replay",
    about = "Replays an MCAP recording as dora outputs"
)]
pub struct Config {
    /// Recording to replay.
    #[arg(long, env = "FF_REPLAY_PATH")]
    pub path: PathBuf,
    /// Timing: 1 = as recorded, 2 = twice as fast, 0 = no pacing (as fast as the graph takes).
    #[arg(long, env = "FF_REPLAY_SPEED", default_value_t = 1.0)]
    pub speed: f64,
    /// Comma-separated topics to replay (default: all feelforce channels).
    #[arg(long, env = "FF_REPLAY_TOPICS", value_delimiter = ',')]
    pub topics: Option<Vec<String>>,
    /// Exit with an error when the file is damaged (after replaying what is readable).
    #[arg(long, env = "FF_REPLAY_STRICT", default_value_t = false)]
    pub strict: bool,
    /// Stamp every message with the graph's clock when it is sent, instead of its recorded
    /// stamp: recorded commands replayed into a live sink (which refuses commands older than
    /// FF_SINK_MAX_COMMAND_AGE_S by their stamp) or a live policy.
    #[arg(long, env = "FF_REPLAY_RESTAMP", default_value_t = false, action = clap::ArgAction::Set)]
    pub restamp: bool,
    /// Progress for a supervising tool (`feelforce preprocess`): the file holds
    /// `<replayed s> <total s>`, rewritten every 200 ms.
    #[arg(long, env = "FF_REPLAY_PROGRESS_FILE")]
    pub progress_file: Option<PathBuf>,
}

/// Errors of the replay.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReplayError {
    /// The recording cannot be opened.
    #[error("cannot open recording FF_REPLAY_PATH={path}: {source}")]
    Open {
        /// The path.
        path: PathBuf,
        /// OS error.
        source: std::io::Error,
    },
    /// The speed factor is negative or not a number.
    #[error("FF_REPLAY_SPEED must be >= 0 (0 = no pacing), got {0}")]
    BadSpeed(f64),
    /// The file is not MCAP.
    #[error("{path}: {source}")]
    NotMcap {
        /// The path.
        path: PathBuf,
        /// Reader error.
        source: feelforce_mcap::LogError,
    },
}

impl Config {
    /// Checks values clap cannot.
    pub fn validate(&self) -> Result<(), ReplayError> {
        if !(self.speed >= 0.0 && self.speed.is_finite()) {
            return Err(ReplayError::BadSpeed(self.speed));
        }
        Ok(())
    }
}

/// A recording on disk, read record by record as it replays (never memory-mapped: a file
/// truncated while it is read is a reported problem, not a SIGBUS).
pub struct Recording {
    path: PathBuf,
}

impl Recording {
    /// Checks that the file opens and is an MCAP file.
    pub fn open(path: &Path) -> Result<Self, ReplayError> {
        File::open(path).map_err(|source| ReplayError::Open {
            path: path.to_path_buf(),
            source,
        })?;
        Self::reader(path)?;
        Ok(Self {
            path: path.to_path_buf(),
        })
    }

    fn reader(path: &Path) -> Result<LogReader<'static>, ReplayError> {
        LogReader::open(path).map_err(|source| ReplayError::NotMcap {
            path: path.to_path_buf(),
            source,
        })
    }

    /// Log time of the first and last message, ns, from the file's summary (a file without
    /// a summary, e.g. one cut short by a crash, has none).
    pub fn time_range_ns(&self) -> Option<(u64, u64)> {
        Self::reader(&self.path).ok()?.time_range_ns()
    }

    /// Starts iterating.
    pub fn replay(&self, topics: Option<&[String]>) -> Result<Replay<'static>, ReplayError> {
        let reader = Self::reader(&self.path)?;
        Ok(Replay {
            reader,
            topics: topics.map(<[String]>::to_vec),
            stats: ReplayStats::default(),
        })
    }
}

/// One message ready to send.
#[derive(Debug, Clone)]
pub struct Outgoing {
    /// Topic = dora output id.
    pub topic: String,
    /// Payload.
    pub array: ArrayRef,
    /// Metadata as recorded.
    pub meta: Meta,
    /// Recorded receive time, ns.
    pub log_time: u64,
}

/// Counters of a replay.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReplayStats {
    /// Messages yielded per topic.
    pub sent: BTreeMap<String, u64>,
    /// Messages of other encodings (Foxglove views) or filtered topics, skipped.
    pub skipped: u64,
    /// Damage found.
    pub problems: Vec<Problem>,
}

/// What the replay yields next.
#[derive(Debug, Clone)]
pub enum ReplayItem {
    /// Send this.
    Message(Outgoing),
    /// Report this; replay goes on.
    Problem(Problem),
}

/// Iterator over the messages of a recording.
pub struct Replay<'a> {
    reader: LogReader<'a>,
    topics: Option<Vec<String>>,
    stats: ReplayStats,
}

impl Replay<'_> {
    /// Counters so far.
    pub fn stats(&self) -> &ReplayStats {
        &self.stats
    }
}

impl Iterator for Replay<'_> {
    type Item = ReplayItem;

    fn next(&mut self) -> Option<ReplayItem> {
        loop {
            match self.reader.next()? {
                ReadItem::Problem(p) => {
                    self.stats.problems.push(p.clone());
                    return Some(ReplayItem::Problem(p));
                }
                ReadItem::Message(m) => {
                    let wanted = self
                        .topics
                        .as_ref()
                        .is_none_or(|t| t.iter().any(|t| *t == m.channel.topic));
                    if m.channel.message_encoding != codec::MESSAGE_ENCODING || !wanted {
                        self.stats.skipped += 1;
                        continue;
                    }
                    match codec::decode(&m.channel.topic, &m.data) {
                        Ok((array, meta)) => {
                            *self.stats.sent.entry(m.channel.topic.clone()).or_default() += 1;
                            return Some(ReplayItem::Message(Outgoing {
                                topic: m.channel.topic.clone(),
                                array,
                                meta,
                                log_time: m.log_time,
                            }));
                        }
                        Err(e) => {
                            let p = Problem {
                                offset: m.offset,
                                what: format!(
                                    "message {} of `{}`: {e}",
                                    m.sequence, m.channel.topic
                                ),
                            };
                            self.stats.problems.push(p.clone());
                            return Some(ReplayItem::Problem(p));
                        }
                    }
                }
            }
        }
    }
}

/// Spaces messages by their recorded log times.
#[derive(Debug, Clone)]
pub struct Pacer {
    speed: f64,
    origin: Option<(u64, i64)>,
}

impl Pacer {
    /// `speed` 1 = as recorded, 0 = no pacing.
    pub fn new(speed: f64) -> Self {
        Self {
            speed,
            origin: None,
        }
    }

    /// When to send a message logged at `log_time_ns`, nanoseconds of the graph's clock (the
    /// first message: `now_ns`; unpaced: `now_ns`).
    pub fn due_ns(&mut self, log_time_ns: u64, now_ns: i64) -> i64 {
        if self.speed <= 0.0 {
            return now_ns;
        }
        let (t0, start) = *self.origin.get_or_insert((log_time_ns, now_ns));
        start + (log_time_ns.saturating_sub(t0) as f64 / self.speed).round() as i64
    }
}

mod node;
pub use node::ReplayNode;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pacer_follows_recorded_gaps_scaled_by_speed() {
        let t = 7_000;
        let mut p = Pacer::new(2.0);
        assert_eq!(p.due_ns(1_000_000_000, t), t);
        assert_eq!(p.due_ns(1_500_000_000, t + 10), t + 250_000_000);
        assert_eq!(p.due_ns(2_000_000_000, t + 1_000_000_000), t + 500_000_000);
        let mut fast = Pacer::new(0.0);
        assert_eq!(fast.due_ns(5, t), t);
        assert_eq!(fast.due_ns(5_000_000_000, t + 3), t + 3);
    }

    #[test]
    fn a_missing_file_is_named_with_the_variable() {
        let err = Recording::open(Path::new("/nonexistent/x.mcap"))
            .err()
            .unwrap();
        assert!(
            err.to_string()
                .contains("FF_REPLAY_PATH=/nonexistent/x.mcap"),
            "{err}"
        );
    }

    #[test]
    fn negative_speed_is_refused() {
        let cfg = Config::parse_from(["ff-replay", "--path", "x", "--speed=-1"]);
        assert!(cfg.validate().is_err());
    }
}
