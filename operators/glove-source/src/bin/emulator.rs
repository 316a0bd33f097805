//! `ff-anyskin-emulator`: an AnySkin board in software. Publishes a pseudo-terminal at
//! `--link` and streams frames into it once a reader opens it, with optional faults. Runs
//! standalone or as a dora node (it then has no inputs or outputs).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use feelforce_anyskin::emulator::{Script, run};
use feelforce_anyskin::parser::WireFormat;

/// Emulator settings (env `FF_EMULATOR_*`).
#[derive(Debug, Parser)]
#[command(name = "ff-anyskin-emulator")]
struct Args {
    /// Symlink to publish the pty slave under (give this path to glove-source).
    #[arg(long, env = "FF_EMULATOR_LINK")]
    link: PathBuf,
    /// Frames to send (0: until the reader closes the port).
    #[arg(long, env = "FF_EMULATOR_FRAMES", default_value_t = 1000)]
    frames: u64,
    /// Frame rate, Hz (0 = as fast as read).
    #[arg(long, env = "FF_EMULATOR_HZ", default_value_t = 200.0)]
    hz: f64,
    /// binary or ascii.
    #[arg(long, env = "FF_EMULATOR_FORMAT", default_value = "binary")]
    format: WireFormat,
    /// Magnetometers per frame.
    #[arg(long, env = "FF_EMULATOR_MAGNETOMETERS", default_value_t = 5)]
    magnetometers: usize,
    /// Faults, e.g. `garbage@10,truncated@20,crlf@25,nan@30,hot@40,disconnect@50:200`.
    #[arg(long, env = "FF_EMULATOR_FAULTS", default_value = "")]
    faults: String,
    /// Seconds to wait for a reader.
    #[arg(long, env = "FF_EMULATOR_READER_TIMEOUT_S", default_value_t = 30.0)]
    reader_timeout_s: f64,
}

fn main() -> ExitCode {
    feelforce_dora::node_main("ff-anyskin-emulator", || -> anyhow::Result<()> {
        let a = Args::parse();
        let faults = feelforce_glove_source::parse_faults(&a.faults).map_err(anyhow::Error::msg)?;
        // Under dora, register with the daemon so the dataflow starts; nothing is exchanged.
        let _node = if std::env::var_os("DORA_NODE_CONFIG").is_some() {
            Some(feelforce_dora::dora_node_api::DoraNode::init_from_env()?)
        } else {
            None
        };
        let script = Script {
            frames: a.frames,
            hz: a.hz,
            format: a.format,
            magnetometers: a.magnetometers,
            faults,
            reader_timeout: Duration::from_secs_f64(a.reader_timeout_s.max(0.0)),
        };
        tracing::info!(link = %a.link.display(), frames = a.frames, hz = a.hz, "emulating an AnySkin board");
        let report = run(&script, &a.link)?;
        tracing::info!(
            written = report.frames_written,
            replugs = report.replugs,
            "emulator done"
        );
        Ok(())
    })
}
