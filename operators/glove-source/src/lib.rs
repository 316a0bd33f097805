//! # glove-source: an AnySkin board over USB serial -> raw frames and a force stream
//!
//! [`GloveProcessor`] is the pure half: bytes in (stamped on arrival with the host monotonic
//! clock), `anyskin_frame` and `force` messages out. [`PortReader`] is the device half: it opens
//! the port (exclusive, raw, DTR asserted: the board only streams with DTR up), reads on a thread,
//! and on unplug reopens the same path with exponential backoff. The node's `main.rs` joins them
//! to dora.
//!
//! Force: L2 norm of the chosen magnetometer's (x, y, z) minus a baseline (mean of the first
//! `baseline_frames` frames; the `rezero` input re-takes it), optionally mapped to newtons by a
//! calibration file, optionally resampled to `rate_hz` by averaging (the paper) or by taking the
//! nearest sample (the authors' code).
#![warn(missing_docs)]

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::Sender;
use std::time::{Duration, Instant};

use clap::Parser;
use feelforce_anyskin::calibration::ForceCalibration;
use feelforce_anyskin::force::{Aggregation, ForceEstimator, RateAggregator};
use feelforce_anyskin::parser::{FrameParser, ParserConfig, ParserStats, Plausibility, WireFormat};
use feelforce_anyskin::{AnySkinError, emulator};
use feelforce_schemas::{AnySkinFrame, ForceSample, ForceUnit, Header};

/// Configuration (env `FF_GLOVE_*`).
#[derive(Debug, Clone, Parser)]
#[command(name = "ff-glove-source")]
pub struct Config {
    /// Serial device of the board (`/dev/ttyACM0`, `/dev/serial/by-id/...`).
    #[arg(long, env = "FF_GLOVE_PORT")]
    pub port: PathBuf,
    /// Baud rate (USB CDC ignores it; kept for UART bridges).
    #[arg(long, env = "FF_GLOVE_BAUD", default_value_t = 115_200)]
    pub baud: u32,
    /// Wire format: binary (burst frames) or ascii.
    #[arg(long, env = "FF_GLOVE_FORMAT", default_value = "binary")]
    pub format: WireFormat,
    /// Magnetometers per frame.
    #[arg(long, env = "FF_GLOVE_MAGNETOMETERS", default_value_t = 5)]
    pub magnetometers: usize,
    /// Sensor name: the messages' `frame_id` (`glove`, `robot_finger`).
    #[arg(long, env = "FF_GLOVE_SENSOR", default_value = "glove")]
    pub sensor: String,
    /// Magnetometer whose norm is the force (0 = centre, the authors' ordering).
    #[arg(long, env = "FF_GLOVE_FORCE_MAGNETOMETER", default_value_t = 0)]
    pub force_magnetometer: usize,
    /// Frames averaged into the baseline.
    #[arg(long, env = "FF_GLOVE_BASELINE_FRAMES", default_value_t = 5)]
    pub baseline_frames: usize,
    /// Force output rate in Hz; 0 = one force sample per sensor frame.
    #[arg(long, env = "FF_GLOVE_RATE_HZ", default_value_t = 0.0)]
    pub rate_hz: f64,
    /// How sensor frames become one force sample at `rate_hz`: average or nearest.
    #[arg(long, env = "FF_GLOVE_AGGREGATE", default_value = "average")]
    pub aggregate: Aggregation,
    /// Sensor norm -> newton calibration YAML; without it the force is in raw norm units.
    #[arg(long, env = "FF_GLOVE_CALIBRATION")]
    pub calibration: Option<PathBuf>,
    /// Lowest plausible chip temperature, degC.
    #[arg(long, env = "FF_GLOVE_TEMPERATURE_MIN_C", default_value_t = 0.0)]
    pub temperature_min_c: f32,
    /// Highest plausible chip temperature, degC.
    #[arg(long, env = "FF_GLOVE_TEMPERATURE_MAX_C", default_value_t = 85.0)]
    pub temperature_max_c: f32,
    /// How long to wait for the port to appear at start, seconds.
    #[arg(long, env = "FF_GLOVE_OPEN_TIMEOUT_S", default_value_t = 10.0)]
    pub open_timeout_s: f64,
    /// Longest wait between reopen attempts after an unplug, seconds.
    #[arg(long, env = "FF_GLOVE_MAX_BACKOFF_S", default_value_t = 2.0)]
    pub max_backoff_s: f64,
    /// After the port goes away, keep trying to reopen it for this many seconds, then end the
    /// node cleanly (for emulated and file-sourced runs). Unset: wait for a replug forever.
    #[arg(long, env = "FF_GLOVE_END_AFTER_DISCONNECT_S")]
    pub end_after_disconnect_s: Option<f64>,
}

/// Errors of the glove source.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum GloveError {
    /// A setting or the calibration file is invalid.
    #[error(transparent)]
    AnySkin(#[from] AnySkinError),
    /// The port never opened.
    #[error("{0}")]
    Port(String),
    /// A configuration value is out of range (the message names its variable).
    #[error("{0}")]
    Config(String),
}

impl Config {
    /// Checks every value, before the node opens the port or reads the calibration: an error
    /// names the variable, the value given and the allowed range (a NaN backoff panicked the
    /// port thread: a Duration of NaN).
    pub fn validate(&self) -> Result<(), GloveError> {
        use feelforce_anyskin::parser::MAX_MAGNETOMETERS;
        use feelforce_node::check;
        check::int_in_range("FF_GLOVE_BAUD", self.baud, 1, 4_000_000)
            .and(check::int_in_range(
                "FF_GLOVE_MAGNETOMETERS",
                self.magnetometers,
                1,
                MAX_MAGNETOMETERS,
            ))
            .and(check::non_empty("FF_GLOVE_SENSOR", &self.sensor))
            .and(check::int_in_range(
                "FF_GLOVE_BASELINE_FRAMES",
                self.baseline_frames,
                1,
                100_000,
            ))
            .and(check::zero_or_in_range(
                "FF_GLOVE_RATE_HZ",
                self.rate_hz,
                0.01,
                1.0e6,
            ))
            .and(check::in_range(
                "FF_GLOVE_TEMPERATURE_MIN_C",
                self.temperature_min_c,
                -273.0,
                500.0,
            ))
            .and(check::in_range(
                "FF_GLOVE_TEMPERATURE_MAX_C",
                self.temperature_max_c,
                -273.0,
                500.0,
            ))
            .and(check::seconds_or_zero(
                "FF_GLOVE_OPEN_TIMEOUT_S",
                self.open_timeout_s,
            ))
            .and(check::in_range(
                "FF_GLOVE_MAX_BACKOFF_S",
                self.max_backoff_s,
                0.0,
                60.0,
            ))
            .and(match self.end_after_disconnect_s {
                Some(v) => check::seconds_or_zero("FF_GLOVE_END_AFTER_DISCONNECT_S", v),
                None => Ok(()),
            })
            .map_err(GloveError::Config)?;
        if self.force_magnetometer >= self.magnetometers {
            return Err(GloveError::Config(format!(
                "FF_GLOVE_FORCE_MAGNETOMETER={} but FF_GLOVE_MAGNETOMETERS={}: use 0 to {}",
                self.force_magnetometer,
                self.magnetometers,
                self.magnetometers - 1
            )));
        }
        if self.temperature_min_c >= self.temperature_max_c {
            return Err(GloveError::Config(format!(
                "FF_GLOVE_TEMPERATURE_MIN_C={} is not below FF_GLOVE_TEMPERATURE_MAX_C={}: the plausible range must be ordered",
                self.temperature_min_c, self.temperature_max_c
            )));
        }
        Ok(())
    }
}

/// What one batch of bytes produced.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Output {
    /// Raw frames.
    pub raw: Vec<AnySkinFrame>,
    /// Force samples.
    pub force: Vec<ForceSample>,
}

/// Bytes -> frames -> force; no I/O.
#[derive(Debug)]
pub struct GloveProcessor {
    sensor: String,
    parser: FrameParser,
    estimator: ForceEstimator,
    aggregator: Option<RateAggregator>,
    calibration: Option<ForceCalibration>,
    raw_seq: u64,
    force_seq: u64,
    frames: Vec<Vec<feelforce_schemas::Magnetometer>>,
    aggregated: Vec<feelforce_anyskin::force::Aggregated>,
}

impl GloveProcessor {
    /// Build from the configuration (reads the calibration file if one is named).
    pub fn new(cfg: &Config) -> Result<Self, GloveError> {
        cfg.validate()?;
        let parser = FrameParser::new(ParserConfig {
            format: cfg.format,
            magnetometers: cfg.magnetometers,
            plausibility: Plausibility {
                temperature_min_c: cfg.temperature_min_c,
                temperature_max_c: cfg.temperature_max_c,
                ..Plausibility::default()
            },
        })?;
        let aggregator = (cfg.rate_hz != 0.0)
            .then(|| RateAggregator::new(cfg.rate_hz, cfg.aggregate))
            .transpose()?;
        let calibration = cfg
            .calibration
            .as_deref()
            .map(ForceCalibration::load)
            .transpose()?;
        Ok(Self {
            sensor: cfg.sensor.clone(),
            parser,
            estimator: ForceEstimator::new(cfg.force_magnetometer, cfg.baseline_frames)?,
            aggregator,
            calibration,
            raw_seq: 0,
            force_seq: 0,
            frames: Vec::new(),
            aggregated: Vec::new(),
        })
    }

    /// The force unit of the output.
    pub fn unit(&self) -> ForceUnit {
        if self.calibration.is_some() {
            ForceUnit::Newton
        } else {
            ForceUnit::RawNorm
        }
    }

    /// Parser counters.
    pub fn stats(&self) -> ParserStats {
        self.parser.stats()
    }

    /// Take the baseline again from the next frames.
    pub fn rezero(&mut self) {
        self.estimator.rezero();
    }

    /// The port was reopened: drop any partial frame.
    pub fn reconnected(&mut self) {
        self.parser.reset();
    }

    /// Feed bytes that arrived at `stamp_ns` (host monotonic).
    pub fn push(&mut self, bytes: &[u8], stamp_ns: i64) -> Output {
        let mut out = Output::default();
        self.frames.clear();
        self.parser.push(bytes, &mut self.frames);
        for frame in std::mem::take(&mut self.frames) {
            let header = Header {
                stamp_ns,
                frame_id: self.sensor.clone(),
                seq: Some(self.raw_seq as i64),
            };
            self.raw_seq += 1;
            // The parser only yields frames with the configured count, so the index is valid.
            let norm = self.estimator.push(&frame).ok().flatten();
            out.raw.push(AnySkinFrame {
                header,
                magnetometers: frame,
                unit: "raw".into(),
            });
            let Some(norm) = norm else { continue };
            let value = match &self.calibration {
                Some(c) => match c.apply(norm) {
                    Some(v) => v,
                    None => continue,
                },
                None => norm,
            };
            match &mut self.aggregator {
                None => self.emit(&mut out, stamp_ns, value),
                Some(agg) => {
                    self.aggregated.clear();
                    agg.push(stamp_ns.max(0) as u64, value, &mut self.aggregated);
                    for a in std::mem::take(&mut self.aggregated) {
                        self.emit(&mut out, a.stamp_ns as i64, a.value);
                    }
                }
            }
        }
        out
    }

    fn emit(&mut self, out: &mut Output, stamp_ns: i64, force: f64) {
        let header = Header {
            stamp_ns,
            frame_id: self.sensor.clone(),
            seq: Some(self.force_seq as i64),
        };
        self.force_seq += 1;
        out.force.push(ForceSample {
            header,
            force,
            unit: self.unit(),
        });
    }
}

/// What the port thread reports.
#[derive(Debug)]
pub enum PortEvent {
    /// The port is open (again).
    Opened {
        /// Opens so far, this one included.
        count: u64,
    },
    /// Bytes arrived.
    Bytes {
        /// The bytes.
        data: Vec<u8>,
        /// Host monotonic arrival stamp.
        stamp_ns: i64,
    },
    /// The port went away; the thread is trying to reopen it.
    Lost(String),
    /// The thread ended: the port stayed away longer than `end_after_disconnect_s`, or it was
    /// stopped.
    Ended,
    /// The port could not be opened at start: the reason, for the user.
    Failed(String),
}

/// The port thread: open (with retries), read, reopen on loss.
#[derive(Debug)]
pub struct PortReader {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl PortReader {
    /// Start reading `cfg.port`; events go to `tx`; `clock` stamps arrivals.
    pub fn spawn(cfg: &Config, tx: Sender<PortEvent>, clock: fn() -> i64) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let s = stop.clone();
        let cfg = cfg.clone();
        let thread = std::thread::Builder::new()
            .name("glove-port".into())
            .spawn(move || port_loop(&cfg, &tx, &s, clock))
            .expect("spawning the port thread");
        Self {
            stop,
            thread: Some(thread),
        }
    }

    /// Stop the thread and wait for it.
    pub fn stop(mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn describe_open_error(path: &std::path::Path, e: &serialport::Error) -> String {
    let seen: Vec<String> = serialport::available_ports()
        .map(|v| v.into_iter().map(|p| p.port_name).collect())
        .unwrap_or_default();
    let seen = if seen.is_empty() {
        "none".to_string()
    } else {
        seen.join(", ")
    };
    let hint = match e.kind() {
        serialport::ErrorKind::NoDevice => "is the AnySkin board plugged in?",
        serialport::ErrorKind::Io(std::io::ErrorKind::NotFound) => {
            "is the AnySkin board plugged in?"
        }
        serialport::ErrorKind::Io(std::io::ErrorKind::PermissionDenied) => {
            "add yourself to the `dialout` group (then log in again)"
        }
        _ if e.to_string().to_lowercase().contains("busy") || e.to_string().contains("lock") => {
            "another program holds it (a serial monitor, a second glove-source?)"
        }
        _ => "check FF_GLOVE_PORT",
    };
    format!(
        "cannot open AnySkin port {}: {e}; {hint}. Serial ports seen: {seen}. Set FF_GLOVE_PORT to the board's device.",
        path.display()
    )
}

fn open(cfg: &Config) -> Result<Box<dyn serialport::SerialPort>, serialport::Error> {
    let mut port = serialport::new(cfg.port.to_string_lossy(), cfg.baud)
        .timeout(Duration::from_millis(100))
        .exclusive(true)
        .open()?;
    // The board only streams with DTR asserted. A pty has no modem lines: that error is expected.
    if let Err(e) = port.write_data_terminal_ready(true) {
        tracing::debug!(port = %cfg.port.display(), "DTR not settable ({e}); fine for a pty");
    }
    Ok(port)
}

fn port_loop(cfg: &Config, tx: &Sender<PortEvent>, stop: &AtomicBool, clock: fn() -> i64) {
    let max_backoff = Duration::from_secs_f64(cfg.max_backoff_s.clamp(0.01, 60.0));
    let mut opens = 0u64;
    let mut buf = vec![0u8; 4096];
    'outer: while !stop.load(Ordering::Relaxed) {
        // Open, retrying with backoff.
        let started = Instant::now();
        let mut backoff = Duration::from_millis(20);
        let mut port = loop {
            if stop.load(Ordering::Relaxed) {
                break 'outer;
            }
            match open(cfg) {
                Ok(p) => break p,
                Err(e) => {
                    if opens == 0 && started.elapsed().as_secs_f64() >= cfg.open_timeout_s {
                        let _ = tx.send(PortEvent::Failed(describe_open_error(&cfg.port, &e)));
                        return;
                    }
                    if opens > 0
                        && let Some(grace) = cfg.end_after_disconnect_s
                        && started.elapsed().as_secs_f64() >= grace
                    {
                        break 'outer;
                    }
                    std::thread::sleep(backoff);
                    backoff = (backoff * 2).min(max_backoff);
                }
            }
        };
        opens += 1;
        if tx.send(PortEvent::Opened { count: opens }).is_err() {
            return;
        }
        loop {
            if stop.load(Ordering::Relaxed) {
                break 'outer;
            }
            match port.read(&mut buf) {
                Ok(0) => {}
                Ok(n) => {
                    let ev = PortEvent::Bytes {
                        data: buf[..n].to_vec(),
                        stamp_ns: clock(),
                    };
                    if tx.send(ev).is_err() {
                        return;
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => {
                    let _ = tx.send(PortEvent::Lost(format!("{}: {e}", cfg.port.display())));
                    continue 'outer;
                }
            }
        }
    }
    let _ = tx.send(PortEvent::Ended);
}

/// Parse the emulator's fault list: `garbage@10,truncated@20,crlf@25,nan@30,hot@40,disconnect@50:200`
/// (the disconnect pause in milliseconds).
pub fn parse_faults(text: &str) -> Result<Vec<(u64, emulator::Fault)>, String> {
    use emulator::Fault;
    let mut out = Vec::new();
    for item in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let (name, rest) = item
            .split_once('@')
            .ok_or_else(|| format!("fault `{item}`: expected NAME@FRAME"))?;
        let (at, arg) = match rest.split_once(':') {
            Some((a, b)) => (a, Some(b)),
            None => (rest, None),
        };
        let at: u64 = at
            .parse()
            .map_err(|_| format!("fault `{item}`: `{at}` is not a frame number"))?;
        let fault = match name {
            "garbage" => Fault::Garbage(b"\x00\xff\x13garbage\r\n\x7f".to_vec()),
            "truncated" => Fault::Truncated,
            "crlf" => Fault::CrlfInFloats,
            "nan" => Fault::NonFinite,
            "hot" => Fault::Overheated,
            "disconnect" => {
                let ms: u64 = arg
                    .unwrap_or("200")
                    .parse()
                    .map_err(|_| format!("fault `{item}`: pause in ms"))?;
                Fault::Disconnect(Duration::from_millis(ms))
            }
            other => {
                return Err(format!(
                    "unknown fault `{other}` (expected garbage, truncated, crlf, nan, hot, disconnect)"
                ));
            }
        };
        out.push((at, fault));
    }
    Ok(out)
}

mod node;
pub use node::GloveNode;

#[cfg(test)]
mod tests {
    use super::*;
    use feelforce_anyskin::emulator::{emulated_frame, press_depth};
    use feelforce_anyskin::parser::encode_binary;

    fn cfg() -> Config {
        Config::parse_from(["ff-glove-source", "--port", "/dev/null"])
    }

    #[test]
    fn processor_emits_raw_frames_and_exact_force() {
        let mut p = GloveProcessor::new(&cfg()).unwrap();
        let bytes: Vec<u8> = (0..100)
            .flat_map(|i| encode_binary(&emulated_frame(i, 5)))
            .collect();
        let out = p.push(&bytes, 7);
        assert_eq!(out.raw.len(), 100);
        assert_eq!(out.raw[3].header.seq, Some(3));
        assert_eq!(out.force.len(), 95, "five frames go into the baseline");
        for (k, f) in out.force.iter().enumerate() {
            let i = k as u64 + 5;
            assert!(
                (f.force - f64::from(press_depth(i)).abs()).abs() < 1e-3,
                "frame {i}"
            );
            assert_eq!(f.unit, ForceUnit::RawNorm);
        }
        p.rezero();
        let out = p.push(&encode_binary(&emulated_frame(60, 5)), 8);
        assert!(out.force.is_empty());
    }

    #[test]
    fn bad_settings_are_errors() {
        let mut c = cfg();
        c.force_magnetometer = 5;
        assert!(
            GloveProcessor::new(&c)
                .unwrap_err()
                .to_string()
                .contains("FF_GLOVE_FORCE_MAGNETOMETER")
        );
        let mut c = cfg();
        c.calibration = Some("/nonexistent.yml".into());
        assert!(
            GloveProcessor::new(&c)
                .unwrap_err()
                .to_string()
                .contains("/nonexistent.yml")
        );
        let mut c = cfg();
        c.rate_hz = -3.0;
        assert!(GloveProcessor::new(&c).is_err());
        // a NaN backoff would panic the port thread (a Duration of NaN): an error naming it
        let mut c = cfg();
        c.max_backoff_s = f64::NAN;
        let e = GloveProcessor::new(&c).err().unwrap().to_string();
        assert!(e.contains("FF_GLOVE_MAX_BACKOFF_S"), "{e}");
        let mut c = cfg();
        c.end_after_disconnect_s = Some(-1.0);
        let e = GloveProcessor::new(&c).err().unwrap().to_string();
        assert!(e.contains("FF_GLOVE_END_AFTER_DISCONNECT_S"), "{e}");
    }

    /// [`Config::validate`] refuses every value out of range, naming its variable, before
    /// the port or the calibration is touched.
    #[test]
    fn every_setting_out_of_range_is_an_error_naming_its_variable() {
        for (flag, value, var) in [
            ("--baud", "0", "FF_GLOVE_BAUD"),
            ("--magnetometers", "0", "FF_GLOVE_MAGNETOMETERS"),
            ("--magnetometers", "65", "FF_GLOVE_MAGNETOMETERS"),
            ("--sensor", "", "FF_GLOVE_SENSOR"),
            ("--force-magnetometer", "5", "FF_GLOVE_FORCE_MAGNETOMETER"),
            ("--baseline-frames", "0", "FF_GLOVE_BASELINE_FRAMES"),
            ("--rate-hz", "nan", "FF_GLOVE_RATE_HZ"),
            ("--rate-hz", "-3", "FF_GLOVE_RATE_HZ"),
            ("--rate-hz", "1e-300", "FF_GLOVE_RATE_HZ"),
            ("--temperature-min-c", "nan", "FF_GLOVE_TEMPERATURE_MIN_C"),
            ("--temperature-max-c", "-10", "FF_GLOVE_TEMPERATURE_MIN_C"),
            ("--open-timeout-s", "inf", "FF_GLOVE_OPEN_TIMEOUT_S"),
            ("--max-backoff-s", "nan", "FF_GLOVE_MAX_BACKOFF_S"),
            ("--max-backoff-s", "-1", "FF_GLOVE_MAX_BACKOFF_S"),
            (
                "--end-after-disconnect-s",
                "nan",
                "FF_GLOVE_END_AFTER_DISCONNECT_S",
            ),
        ] {
            let c = Config::parse_from([
                "x",
                "--port",
                "/nonexistent",
                "--calibration",
                "/nonexistent.yml",
                &format!("{flag}={value}"),
            ]);
            let e = c.validate().unwrap_err().to_string();
            assert!(e.starts_with(var), "{flag} {value}: {e}");
            let e = GloveProcessor::new(&c).err().unwrap().to_string();
            assert!(
                e.starts_with(var),
                "checked before the calibration is read: {e}"
            );
        }
    }

    #[test]
    fn faults_parse() {
        let f = parse_faults("garbage@1, truncated@2,crlf@3,nan@4,hot@5,disconnect@6:50").unwrap();
        assert_eq!(f.len(), 6);
        assert_eq!(
            f[5],
            (6, emulator::Fault::Disconnect(Duration::from_millis(50)))
        );
        assert!(parse_faults("boom@3").unwrap_err().contains("boom"));
        assert!(parse_faults("nan").is_err());
    }
}
