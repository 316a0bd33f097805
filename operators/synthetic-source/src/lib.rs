//! # synthetic-source: a numbered stream at a fixed rate
//!
//! Emits synthetic camera frames ([`Kind::Image`], bgr8) or force samples ([`Kind::Force`]) on
//! output `out`, each with `seq` and `stamp_ns`, at `hz` (0 = as fast as dora takes them) for
//! `count` messages (0 = until stopped). Consumers use `seq` to prove nothing was lost.
#![warn(missing_docs)]

use clap::{Parser, ValueEnum};
use feelforce_node::{Ctx, Flow, Message, Next, Node, NodeDef, NodeError, Port};
use feelforce_schemas::{ArrowMessage, ForceSample, ForceUnit, Header, Image, ImageEncoding};

/// What to emit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Kind {
    /// Camera frames.
    Image,
    /// Scalar force samples.
    Force,
}

/// Configuration (env `FF_SYNTH_*`).
#[derive(Debug, Clone, Parser)]
#[command(name = "ff-synthetic-source")]
pub struct Config {
    /// Stream kind.
    #[arg(long, env = "FF_SYNTH_KIND", value_enum, default_value_t = Kind::Image)]
    pub kind: Kind,
    /// Rate in Hz; 0 = unpaced.
    #[arg(long, env = "FF_SYNTH_HZ", default_value_t = 30.0)]
    pub hz: f64,
    /// Messages to send; 0 = until stopped.
    #[arg(long, env = "FF_SYNTH_COUNT", default_value_t = 0)]
    pub count: u64,
    /// Image width.
    #[arg(long, env = "FF_SYNTH_WIDTH", default_value_t = 640)]
    pub width: u32,
    /// Image height.
    #[arg(long, env = "FF_SYNTH_HEIGHT", default_value_t = 480)]
    pub height: u32,
    /// Frame id of the messages.
    #[arg(long, env = "FF_SYNTH_FRAME_ID", default_value = "camera_1")]
    pub frame_id: String,
}

impl Config {
    /// Checks every value before a frame is made: an error names the variable, the value
    /// given and the allowed range (a frame under 8 bytes, which carry the seq, panicked; a
    /// rate of 1e-300 overflowed the stamps).
    pub fn validate(&self) -> Result<(), NodeError> {
        use feelforce_node::check;
        check::zero_or_in_range("FF_SYNTH_HZ", self.hz, 0.001, 1.0e6)
            .and(check::int_in_range("FF_SYNTH_WIDTH", self.width, 2, 8192))
            .and(check::int_in_range("FF_SYNTH_HEIGHT", self.height, 2, 8192))
            .and(check::non_empty("FF_SYNTH_FRAME_ID", &self.frame_id))
            .map_err(|e| NodeError::config(SyntheticSource::NAME, e))
    }
}

/// Builds the messages and their schedule.
pub struct Source {
    cfg: Config,
    frames: Vec<Vec<u8>>,
    start_ns: Option<i64>,
    next: u64,
}

impl Source {
    /// Prepares a few frames up front so emitting costs no rendering.
    pub fn new(cfg: Config) -> Result<Self, NodeError> {
        cfg.validate()?;
        let frames = match cfg.kind {
            Kind::Image => (0..4)
                .map(|i| feelforce_synth::camera_frame(0, i * 8, cfg.width, cfg.height))
                .collect(),
            Kind::Force => Vec::new(),
        };
        Ok(Self {
            cfg,
            frames,
            start_ns: None,
            next: 0,
        })
    }

    /// True when `count` messages were produced.
    pub fn done(&self) -> bool {
        self.cfg.count > 0 && self.next >= self.cfg.count
    }

    /// When the next message is due, nanoseconds of the graph's clock (the first at `now_ns`;
    /// unpaced: now).
    pub fn due_ns(&mut self, now_ns: i64) -> i64 {
        if self.cfg.hz <= 0.0 {
            return now_ns;
        }
        let start = *self.start_ns.get_or_insert(now_ns);
        start + (self.next as f64 / self.cfg.hz * 1e9).round() as i64
    }

    /// The next message, stamped `stamp_ns`.
    pub fn next_message(
        &mut self,
        stamp_ns: i64,
    ) -> feelforce_schemas::Result<(arrow::array::ArrayRef, feelforce_schemas::Meta)> {
        let seq = self.next as i64;
        self.next += 1;
        let header = Header::new(stamp_ns, self.cfg.frame_id.clone()).with_seq(seq);
        match self.cfg.kind {
            Kind::Image => {
                let mut data = self.frames[(seq as usize) % self.frames.len()].clone();
                data[..8].copy_from_slice(&seq.to_le_bytes());
                Image {
                    header,
                    encoding: ImageEncoding::Bgr8,
                    width: self.cfg.width,
                    height: self.cfg.height,
                    data: data.into(),
                }
                .to_arrow()
            }
            Kind::Force => ForceSample {
                header,
                force: (seq as f64 * 0.01).sin() * 50.0 + 60.0,
                unit: ForceUnit::RawNorm,
            }
            .to_arrow(),
        }
    }
}

/// The source as a node: output `out`, one message when due.
pub struct SyntheticSource(Source);

impl Node for SyntheticSource {
    fn on_input(&mut self, _: &mut Ctx, _: &str, _: &Message) -> feelforce_node::Result<Flow> {
        Ok(Flow::Continue)
    }

    fn produce(&mut self, ctx: &mut Ctx) -> feelforce_node::Result<Next> {
        if self.0.done() {
            return Ok(Next::Done);
        }
        let now = ctx.now_ns();
        let due = self.0.due_ns(now);
        if due > now {
            return Ok(Next::At(due));
        }
        let (array, meta) = self
            .0
            .next_message(now)
            .map_err(|source| NodeError::Encode {
                output: "out".into(),
                source,
            })?;
        ctx.send_raw("out", array, meta);
        Ok(if self.0.done() {
            Next::Done
        } else {
            Next::At(self.0.due_ns(now))
        })
    }
}

impl NodeDef for SyntheticSource {
    type Config = Config;
    const NAME: &'static str = "ff-synthetic-source";
    const ABOUT: &'static str =
        "a numbered synthetic image or force stream at a fixed rate (tests, benchmarks)";
    const SOURCE: bool = true;

    fn inputs() -> Vec<Port> {
        Vec::new()
    }
    fn outputs() -> Vec<Port> {
        vec![Port::any(
            "out",
            "image (bgr8) or force (raw_norm), by FF_SYNTH_KIND",
        )]
    }
    fn build(cfg: Config) -> feelforce_node::Result<Self> {
        Source::new(cfg).map(SyntheticSource)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_are_numbered_and_paced() {
        let cfg = Config::parse_from([
            "x", "--kind", "image", "--hz", "10", "--count", "3", "--width", "8", "--height", "4",
        ]);
        let mut s = Source::new(cfg).unwrap();
        let t = 1_000;
        assert_eq!(s.due_ns(t), t);
        let (a, meta) = s.next_message(5).unwrap();
        assert_eq!(a.len(), 8 * 4 * 3);
        assert_eq!(meta["seq"], feelforce_schemas::MetaValue::Int(0));
        assert_eq!(s.due_ns(t + 5), t + 100_000_000);
        s.next_message(6).unwrap();
        s.next_message(7).unwrap();
        assert!(s.done());
    }

    /// [`Config::validate`] refuses every value out of range, naming its variable.
    #[test]
    fn every_setting_out_of_range_is_an_error_naming_its_variable() {
        for (args, var) in [
            (&["--hz", "nan"][..], "FF_SYNTH_HZ=NaN"),
            (&["--hz=-1"][..], "FF_SYNTH_HZ=-1"),
            (&["--hz", "1e-300"][..], "FF_SYNTH_HZ"),
            (&["--width", "0"][..], "FF_SYNTH_WIDTH=0"),
            (&["--height", "100000"][..], "FF_SYNTH_HEIGHT=100000"),
            (&["--frame-id", ""][..], "FF_SYNTH_FRAME_ID"),
        ] {
            let c = Config::parse_from(std::iter::once("x").chain(args.iter().copied()));
            let e = c.validate().unwrap_err().to_string();
            assert!(e.contains(var), "{args:?}: {e}");
            assert!(Source::new(c).is_err());
        }
    }
}
