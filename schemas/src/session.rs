//! A collection session's control of the recorder, and the recorder's account of an episode.
//!
//! [`EpisodeControl`] (ff-session -> ff-recorder) payload: struct, one row: `command` (Utf8:
//! `start`, `stop`, `mark`, `discard`, `end`), `episode` (UInt32), `path` (Utf8, the episode's
//! file; `start` only, else empty), `task` (Utf8), `mark` (Utf8, the operator's mark for
//! `mark`, e.g. `failed`; else empty). The header's `stamp_ns` is the boundary on the graph's
//! clock: an episode holds the messages *captured* (their `stamp_ns`) from its `start` up to
//! its `stop`, whatever order they arrive in. Key `from_start` (bool, `start` only): the episode
//! begins with the streams (a session without a countdown). Keys `episode.<name>` (strings,
//! `start` only): written into the episode file's MCAP metadata record `feelforce.episode`.
//!
//! [`EpisodeReport`] (ff-recorder -> ff-session) payload: struct, one row per recorded input:
//! `input` (Utf8), `received`, `missing` (gaps in the sender's `seq`), `dropped` (by dora's
//! queues) (UInt32). Keys: `episode` (int), `path` (str), `status` (str: `recorded` once
//! every input has passed the stop, `kept` when the file is closed, `discarded`),
//! `start_ns`, `end_ns` (int, the boundaries; `start_ns` is the first message's stamp for an
//! episode `from_start`).

use std::collections::BTreeMap;

use arrow::array::{Array, ArrayRef};
use arrow::datatypes::{DataType, Fields};

use crate::columns::{Columns, build_struct, field, u32_col, utf8_col};
use crate::meta::{MetaReader, MetaValue, header_meta};
use crate::{ArrowMessage, Header, Meta, Result, SchemaError};

/// What the session tells the recorder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EpisodeCommand {
    /// Open the episode's file; messages captured from the stamp on go into it.
    Start,
    /// Messages captured from the stamp on are not part of the episode; the file stays open
    /// for marks until the next `start` or `end`.
    Stop,
    /// Add the operator's mark (`failed`) to the episode (the current one, or the last one
    /// while its file is still open).
    Mark,
    /// Delete the episode's file (re-record).
    Discard,
    /// The session is over: close the open file; the recorder ends.
    End,
}

impl EpisodeCommand {
    /// The wire string.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Start => "start",
            Self::Stop => "stop",
            Self::Mark => "mark",
            Self::Discard => "discard",
            Self::End => "end",
        }
    }

    /// Parses the wire string.
    pub fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "start" => Self::Start,
            "stop" => Self::Stop,
            "mark" => Self::Mark,
            "discard" => Self::Discard,
            "end" => Self::End,
            _ => return None,
        })
    }
}

/// One command of a collection session to the recorder.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeControl {
    /// The boundary's instant (`stamp_ns`) and the session (`frame_id`).
    pub header: Header,
    /// What to do.
    pub command: EpisodeCommand,
    /// The episode's index in the session folder.
    pub episode: u32,
    /// The episode's file (`start`).
    pub path: String,
    /// The task.
    pub task: String,
    /// The mark (`mark`).
    pub mark: String,
    /// The episode begins with the streams (`start` of a session without a countdown).
    pub from_start: bool,
    /// Written into the file's `feelforce.episode` metadata (`start`).
    pub metadata: BTreeMap<String, String>,
}

impl EpisodeControl {
    /// A command without path, mark or metadata.
    pub fn new(header: Header, command: EpisodeCommand, episode: u32, task: &str) -> Self {
        EpisodeControl {
            header,
            command,
            episode,
            path: String::new(),
            task: task.to_owned(),
            mark: String::new(),
            from_start: false,
            metadata: BTreeMap::new(),
        }
    }
}

const META_PREFIX: &str = "episode.";

fn control_fields() -> Fields {
    Fields::from(vec![
        field("command", DataType::Utf8),
        field("episode", DataType::UInt32),
        field("path", DataType::Utf8),
        field("task", DataType::Utf8),
        field("mark", DataType::Utf8),
    ])
}

impl ArrowMessage for EpisodeControl {
    const KIND: &'static str = "episode_control";

    fn data_type() -> DataType {
        DataType::Struct(control_fields())
    }

    fn to_arrow(&self) -> Result<(ArrayRef, Meta)> {
        let arr = build_struct(
            Self::KIND,
            control_fields(),
            vec![
                utf8_col([self.command.as_str()]),
                u32_col([self.episode]),
                utf8_col([self.path.as_str()]),
                utf8_col([self.task.as_str()]),
                utf8_col([self.mark.as_str()]),
            ],
        )?;
        let mut meta = header_meta(Self::KIND, &self.header);
        meta.insert("from_start".into(), MetaValue::Bool(self.from_start));
        for (k, v) in &self.metadata {
            meta.insert(format!("{META_PREFIX}{k}"), MetaValue::Str(v.clone()));
        }
        Ok((arr, meta))
    }

    fn from_arrow(array: &dyn Array, meta: &Meta) -> Result<Self> {
        let r = MetaReader::new(Self::KIND, meta)?;
        let c = Columns::new(Self::KIND, array, &control_fields())?;
        c.expect_rows(1)?;
        let command = c.utf8("command")?.remove(0);
        let command = EpisodeCommand::parse(&command).ok_or_else(|| SchemaError::BadValue {
            kind: Self::KIND,
            field: "command",
            row: 0,
            reason: format!(
                "unknown command `{command}` (expected start, stop, mark, discard or end)"
            ),
        })?;
        let from_start = match meta.get("from_start") {
            None => false,
            Some(MetaValue::Bool(b)) => *b,
            Some(other) => {
                return Err(r.bad("from_start", format!("expected a bool, got {other:?}")));
            }
        };
        let mut metadata = BTreeMap::new();
        for (k, v) in meta {
            if let Some(name) = k.strip_prefix(META_PREFIX) {
                match v {
                    MetaValue::Str(s) => {
                        metadata.insert(name.to_owned(), s.clone());
                    }
                    other => {
                        return Err(SchemaError::BadValue {
                            kind: Self::KIND,
                            field: "metadata",
                            row: 0,
                            reason: format!("key {k}: expected a string, got {other:?}"),
                        });
                    }
                }
            }
        }
        Ok(EpisodeControl {
            header: r.header()?,
            command,
            episode: c.u32("episode")?[0],
            path: c.utf8("path")?.remove(0),
            task: c.utf8("task")?.remove(0),
            mark: c.utf8("mark")?.remove(0),
            from_start,
            metadata,
        })
    }
}

/// What the recorder got on one input during an episode.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct InputTally {
    /// Messages written into the episode's file.
    pub received: u32,
    /// Messages missing by the sender's `seq` numbers, within the episode.
    pub missing: u32,
    /// Messages dora's queues dropped during the episode.
    pub dropped: u32,
}

/// The recorder's account of one episode.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeReport {
    /// When it was made and by whom (the recorder's node id).
    pub header: Header,
    /// The episode's index.
    pub episode: u32,
    /// Its file.
    pub path: String,
    /// `recorded` (every input passed the stop), `kept` (the file is closed) or `discarded`.
    pub status: String,
    /// The start boundary (or the first message's stamp), ns.
    pub start_ns: i64,
    /// The stop boundary, ns (the last message's stamp when the session ended first).
    pub end_ns: i64,
    /// Per recorded input.
    pub inputs: BTreeMap<String, InputTally>,
}

fn report_fields() -> Fields {
    Fields::from(vec![
        field("input", DataType::Utf8),
        field("received", DataType::UInt32),
        field("missing", DataType::UInt32),
        field("dropped", DataType::UInt32),
    ])
}

impl ArrowMessage for EpisodeReport {
    const KIND: &'static str = "episode_report";

    fn data_type() -> DataType {
        DataType::Struct(report_fields())
    }

    fn to_arrow(&self) -> Result<(ArrayRef, Meta)> {
        let arr = build_struct(
            Self::KIND,
            report_fields(),
            vec![
                utf8_col(self.inputs.keys()),
                u32_col(self.inputs.values().map(|t| t.received)),
                u32_col(self.inputs.values().map(|t| t.missing)),
                u32_col(self.inputs.values().map(|t| t.dropped)),
            ],
        )?;
        let mut meta = header_meta(Self::KIND, &self.header);
        meta.insert("episode".into(), MetaValue::Int(self.episode.into()));
        meta.insert("path".into(), MetaValue::Str(self.path.clone()));
        meta.insert("status".into(), MetaValue::Str(self.status.clone()));
        meta.insert("start_ns".into(), MetaValue::Int(self.start_ns));
        meta.insert("end_ns".into(), MetaValue::Int(self.end_ns));
        Ok((arr, meta))
    }

    fn from_arrow(array: &dyn Array, meta: &Meta) -> Result<Self> {
        let r = MetaReader::new(Self::KIND, meta)?;
        let c = Columns::new(Self::KIND, array, &report_fields())?;
        let names = c.utf8("input")?;
        let (rec, mis, drop) = (c.u32("received")?, c.u32("missing")?, c.u32("dropped")?);
        let inputs = names
            .into_iter()
            .enumerate()
            .map(|(i, n)| {
                (
                    n,
                    InputTally {
                        received: rec[i],
                        missing: mis[i],
                        dropped: drop[i],
                    },
                )
            })
            .collect();
        Ok(EpisodeReport {
            header: r.header()?,
            episode: r.u32("episode")?,
            path: r.str("path")?.to_owned(),
            status: r.str("status")?.to_owned(),
            start_ns: r.i64("start_ns")?,
            end_ns: r.i64("end_ns")?,
            inputs,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_and_report_round_trip() {
        let mut c = EpisodeControl::new(
            Header::new(42, "session"),
            EpisodeCommand::Start,
            3,
            "pick the bread",
        );
        c.path = "/tmp/x/pick_0003.mcap".into();
        c.from_start = true;
        c.metadata.insert("calibration_sha256".into(), "ab".into());
        let (a, m) = c.to_arrow().unwrap();
        assert_eq!(EpisodeControl::from_arrow(a.as_ref(), &m).unwrap(), c);

        let mut r = EpisodeReport {
            header: Header::new(43, "recorder"),
            episode: 3,
            path: c.path.clone(),
            status: "recorded".into(),
            start_ns: 42,
            end_ns: 99,
            inputs: BTreeMap::new(),
        };
        r.inputs.insert(
            "camera_1".into(),
            InputTally {
                received: 30,
                missing: 1,
                dropped: 0,
            },
        );
        let (a, m) = r.to_arrow().unwrap();
        assert_eq!(EpisodeReport::from_arrow(a.as_ref(), &m).unwrap(), r);
    }

    #[test]
    fn an_unknown_command_is_an_error_naming_it() {
        let c = EpisodeControl::new(Header::new(1, "s"), EpisodeCommand::Stop, 0, "t");
        let (_, m) = c.to_arrow().unwrap();
        let arr = build_struct(
            EpisodeControl::KIND,
            control_fields(),
            vec![
                utf8_col(["explode"]),
                u32_col([0]),
                utf8_col([""]),
                utf8_col([""]),
                utf8_col([""]),
            ],
        )
        .unwrap();
        let e = EpisodeControl::from_arrow(arr.as_ref(), &m)
            .unwrap_err()
            .to_string();
        assert!(e.contains("explode"), "{e}");
    }
}
