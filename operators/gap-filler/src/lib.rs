//! # gap-filler: offline gap filling of keypoint streams
//!
//! Buffers every `keypoints_2d` message, one stream per (camera, point set), and when the inputs
//! end runs [`feelforce_hands::fill_gaps`] on each stream (sliding-window outlier test, then
//! linear interpolation, filled points flagged `interpolated`) and returns all messages in stamp
//! order. For preprocessing file-sourced dataflows (a live dataflow never ends its inputs).
#![warn(missing_docs)]

use std::collections::BTreeMap;

use clap::Parser;
use feelforce_hands::gapfill::GapReport;
use feelforce_hands::{GapFill, HandsError};
use feelforce_node::{Ctx, Flow, Message, Node, NodeDef, Port, PortKind};
use feelforce_schemas::ArrowMessage;
use feelforce_schemas::Keypoints2d;

/// Configuration (env `FF_GAPFILL_*`); defaults are the authors'.
#[derive(Debug, Clone, Parser)]
#[command(name = "ff-gap-filler")]
pub struct Config {
    /// Samples in the sliding window of the outlier test.
    #[arg(long, env = "FF_GAPFILL_WINDOW", default_value_t = 10)]
    pub window: usize,
    /// Residual z-score above which a detection is an outlier.
    #[arg(long, env = "FF_GAPFILL_Z", default_value_t = 1.0)]
    pub z_max: f64,
    /// Residuals below this are never outliers (pixels).
    #[arg(long, env = "FF_GAPFILL_MIN_RESIDUAL_PX", default_value_t = 3.0)]
    pub min_residual_px: f64,
    /// Leave gaps longer than this many frames unfilled (unset: fill all).
    #[arg(long, env = "FF_GAPFILL_MAX_GAP_FRAMES")]
    pub max_gap_frames: Option<usize>,
    /// Most messages buffered before the node refuses more (memory guard).
    #[arg(long, env = "FF_GAPFILL_MAX_MESSAGES", default_value_t = 1_000_000)]
    pub max_messages: usize,
}

impl Config {
    /// Checks every value before any data arrives: an error names the variable, the value
    /// given and the allowed range.
    pub fn validate(&self) -> Result<(), HandsError> {
        use feelforce_node::check;
        check::int_in_range("FF_GAPFILL_WINDOW", self.window, 3, 10_000)
            .and(check::above("FF_GAPFILL_Z", self.z_max, 0.0))
            .and(check::at_least(
                "FF_GAPFILL_MIN_RESIDUAL_PX",
                self.min_residual_px,
                0.0,
            ))
            .and(check::int_in_range(
                "FF_GAPFILL_MAX_MESSAGES",
                self.max_messages,
                1,
                100_000_000,
            ))
            .map_err(HandsError::Config)?;
        // the library's own check too (a window it cannot use)
        feelforce_hands::fill_gaps(&mut [], &self.gap_fill())?;
        Ok(())
    }

    /// The library's parameters.
    pub fn gap_fill(&self) -> GapFill {
        GapFill {
            window: self.window,
            z_max: self.z_max,
            min_residual_px: self.min_residual_px,
            max_gap_frames: self.max_gap_frames,
        }
    }
}

/// A stream: (camera, point set).
pub type StreamKey = (String, String);

/// The filled messages in stamp order and a report per stream.
pub type Filled = (Vec<Keypoints2d>, Vec<(StreamKey, GapReport)>);

/// The buffered streams.
#[derive(Debug, Default)]
pub struct GapFiller {
    streams: BTreeMap<StreamKey, Vec<Keypoints2d>>,
    count: usize,
}

impl GapFiller {
    /// Buffers one message; `Err` once `max` messages are held.
    pub fn push(&mut self, k: Keypoints2d, max: usize) -> Result<(), String> {
        if self.count >= max {
            return Err(format!(
                "more than {max} keypoint messages buffered: gap filling is for finite recordings (raise FF_GAPFILL_MAX_MESSAGES)"
            ));
        }
        self.count += 1;
        self.streams
            .entry((k.header.frame_id.clone(), k.point_set.clone()))
            .or_default()
            .push(k);
        Ok(())
    }

    /// Fills every stream; returns all messages in stamp order (ties: camera order) and a report
    /// per stream.
    pub fn finish(self, cfg: &GapFill) -> Result<Filled, HandsError> {
        let mut out = Vec::with_capacity(self.count);
        let mut reports = Vec::new();
        for (key, mut frames) in self.streams {
            frames.sort_by_key(|k| k.header.stamp_ns);
            let r = feelforce_hands::fill_gaps(&mut frames, cfg)?;
            reports.push((key, r));
            out.extend(frames);
        }
        out.sort_by(|a, b| {
            (a.header.stamp_ns, &a.header.frame_id).cmp(&(b.header.stamp_ns, &b.header.frame_id))
        });
        Ok((out, reports))
    }
}

/// The gap filler as a node: every input (any id) buffered; everything sent, filled, at the end.
pub struct GapFillerNode {
    cfg: Config,
    filler: Option<GapFiller>,
}

impl Node for GapFillerNode {
    fn on_input(
        &mut self,
        _ctx: &mut Ctx,
        input: &str,
        msg: &Message,
    ) -> feelforce_node::Result<Flow> {
        let k: Keypoints2d = msg.decode(input)?;
        let max = self.cfg.max_messages;
        self.filler
            .as_mut()
            .ok_or_else(|| feelforce_node::NodeError::fatal("already finished"))?
            .push(k, max)
            .map_err(feelforce_node::NodeError::Fatal)?;
        Ok(Flow::Continue)
    }

    fn finish(&mut self, ctx: &mut Ctx) -> feelforce_node::Result<()> {
        let Some(filler) = self.filler.take() else {
            return Ok(());
        };
        let (out, reports) = filler
            .finish(&self.cfg.gap_fill())
            .map_err(feelforce_node::NodeError::fatal)?;
        for ((camera, set), r) in &reports {
            tracing::info!(%camera, point_set = %set, outliers = r.outliers, filled = r.filled, missing = r.missing, "gap filling");
        }
        for k in &out {
            ctx.send("keypoints", k)?;
        }
        tracing::info!(messages = out.len(), "gap-filler done");
        Ok(())
    }
}

impl NodeDef for GapFillerNode {
    type Config = Config;
    const NAME: &'static str = "ff-gap-filler";
    const ABOUT: &'static str = "offline: keypoint streams (any input ids) -> the same streams with outliers dropped and gaps interpolated, sent when the inputs end";

    fn inputs() -> Vec<Port> {
        Vec::new()
    }
    fn any_inputs() -> Option<PortKind> {
        Some(PortKind::Message(Keypoints2d::KIND))
    }
    fn outputs() -> Vec<Port> {
        vec![Port::of::<Keypoints2d>(
            "keypoints",
            "every message, filled, in stamp order",
        )]
    }
    fn build(cfg: Config) -> feelforce_node::Result<Self> {
        cfg.validate()
            .map_err(|e| feelforce_node::NodeError::config(Self::NAME, e))?;
        Ok(GapFillerNode {
            cfg,
            filler: Some(GapFiller::default()),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use feelforce_schemas::{Header, Keypoint2d};

    fn msg(cam: &str, i: i64, p: Option<f64>) -> Keypoints2d {
        Keypoints2d {
            header: Header::new(i * 33_000_000, cam),
            point_set: "ftf9".into(),
            width: 640,
            height: 480,
            points: vec![Keypoint2d {
                u_px: p.unwrap_or(f64::NAN),
                v_px: p.unwrap_or(f64::NAN),
                confidence: if p.is_some() { 0.9 } else { 0.0 },
                visible: p.is_some(),
                interpolated: false,
            }],
        }
    }

    #[test]
    fn streams_are_filled_separately_and_merged_by_stamp() {
        let mut g = GapFiller::default();
        // camera_2 arrives first and out of order; camera_1 has a gap
        for i in [2, 0, 1] {
            g.push(msg("camera_2", i, Some(50.0)), 100).unwrap();
        }
        for (i, p) in [(0, Some(10.0)), (1, None), (2, Some(30.0))] {
            g.push(msg("camera_1", i, p), 100).unwrap();
        }
        let (out, reports) = g.finish(&GapFill::default()).unwrap();
        assert_eq!(out.len(), 6);
        assert!(
            out.windows(2)
                .all(|w| w[0].header.stamp_ns <= w[1].header.stamp_ns)
        );
        let filled = out
            .iter()
            .find(|k| k.header.frame_id == "camera_1" && k.header.stamp_ns == 33_000_000)
            .unwrap();
        assert!(filled.points[0].interpolated && (filled.points[0].u_px - 20.0).abs() < 1e-9);
        assert_eq!(reports.len(), 2);
        assert_eq!(reports[0].1.filled, 1);
    }

    #[test]
    fn the_buffer_is_bounded() {
        let mut g = GapFiller::default();
        g.push(msg("c", 0, Some(1.0)), 1).unwrap();
        assert!(
            g.push(msg("c", 1, Some(1.0)), 1)
                .unwrap_err()
                .contains("FF_GAPFILL_MAX_MESSAGES")
        );
    }

    /// [`Config::validate`] refuses every value out of range, naming its variable.
    #[test]
    fn every_setting_out_of_range_is_an_error_naming_its_variable() {
        for (flag, value, var) in [
            ("--window", "2", "FF_GAPFILL_WINDOW"),
            ("--z-max", "nan", "FF_GAPFILL_Z"),
            ("--z-max", "0", "FF_GAPFILL_Z"),
            ("--min-residual-px=-1", "", "FF_GAPFILL_MIN_RESIDUAL_PX"),
            ("--max-messages", "0", "FF_GAPFILL_MAX_MESSAGES"),
        ] {
            let arg = if value.is_empty() {
                flag.to_owned()
            } else {
                format!("{flag}={value}")
            };
            let c = Config::parse_from(["x", &arg]);
            let e = c.validate().unwrap_err().to_string();
            assert!(e.starts_with(var), "{arg}: {e}");
            assert!(GapFillerNode::build(c).is_err());
        }
        assert!(Config::parse_from(["x"]).validate().is_ok());
    }
}
