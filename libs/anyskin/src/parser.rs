//! The AnySkin wire formats and a resynchronising, plausibility-checking frame parser.
//!
//! **Binary burst stream** (the default): one frame = `magnetometers` x (t, x, y, z)
//! little-endian `f32` (16 bytes per magnetometer) followed by `\r\n`, 82 bytes for five
//! magnetometers. There is no start byte and no checksum, and float bytes may themselves contain
//! `\r\n`, so the parser never splits on the terminator: a frame is accepted where the terminator
//! sits exactly `16 * magnetometers` bytes after the frame start *and* the values are plausible
//! (finite, temperature inside the configured range, field magnitudes below a bound). When the
//! expected terminator is not where it should be (a short or long frame, garbage, a port opened
//! mid-frame), the parser searches byte by byte for the next offset that satisfies both rules,
//! counts the discarded bytes and one resync, and continues from there.
//!
//! **ASCII variant**: one line of whitespace/tab-separated decimal numbers ending in `\r\n`
//! (a bare `\n` is accepted too), the same 4 values per magnetometer in the same order.
//! A line with the wrong count, a non-number or a value that fails the plausibility rules is
//! rejected and counted; a line longer than [`MAX_ASCII_LINE`] bytes is discarded.

use feelforce_schemas::Magnetometer;

use crate::{AnySkinError, Result};

/// Bytes per magnetometer in the binary format: (t, x, y, z) as `f32`.
pub const BYTES_PER_MAGNETOMETER: usize = 16;
/// The frame terminator.
pub const TERMINATOR: [u8; 2] = *b"\r\n";
/// Longest ASCII line kept; longer ones are discarded as garbage.
pub const MAX_ASCII_LINE: usize = 4096;
/// Largest magnetometer count accepted in a configuration.
pub const MAX_MAGNETOMETERS: usize = 64;

/// Which encoding the board sends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WireFormat {
    /// Binary burst frames (`f32` LE + CRLF).
    #[default]
    Binary,
    /// Tab-separated decimal text lines.
    Ascii,
}

impl std::str::FromStr for WireFormat {
    type Err = AnySkinError;
    fn from_str(s: &str) -> Result<Self> {
        match s.to_ascii_lowercase().as_str() {
            "binary" | "burst" => Ok(Self::Binary),
            "ascii" | "text" => Ok(Self::Ascii),
            other => Err(AnySkinError::Config {
                name: "format",
                why: format!("unknown wire format `{other}` (expected binary or ascii)"),
            }),
        }
    }
}

/// What a plausible frame looks like.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plausibility {
    /// Lowest accepted chip temperature, degrees Celsius.
    pub temperature_min_c: f32,
    /// Highest accepted chip temperature, degrees Celsius.
    pub temperature_max_c: f32,
    /// Largest accepted absolute value of bx, by, bz (raw units).
    pub max_abs_field: f32,
}

impl Default for Plausibility {
    /// 0-85 degC (boards on a hand or a fingertip read ~15-60), |B| <= 1e5 raw units (the
    /// MLX90393 reports at most a few times 1e4).
    fn default() -> Self {
        Self {
            temperature_min_c: 0.0,
            temperature_max_c: 85.0,
            max_abs_field: 1.0e5,
        }
    }
}

/// Parser settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParserConfig {
    /// Wire format.
    pub format: WireFormat,
    /// Magnetometers per frame (5 on the AnySkin boards).
    pub magnetometers: usize,
    /// Plausibility rules.
    pub plausibility: Plausibility,
}

impl Default for ParserConfig {
    fn default() -> Self {
        Self {
            format: WireFormat::Binary,
            magnetometers: 5,
            plausibility: Plausibility::default(),
        }
    }
}

/// Why a frame was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejection {
    /// A value is NaN or infinite.
    NonFinite,
    /// A temperature is outside the plausible range.
    Temperature,
    /// A field component exceeds the plausible magnitude.
    Field,
    /// An ASCII line with the wrong number of values or a non-number.
    Malformed,
}

/// Counters of what the parser saw. All counters only grow.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ParserStats {
    /// Frames accepted.
    pub frames: u64,
    /// Frames rejected for non-finite values.
    pub rejected_non_finite: u64,
    /// Frames rejected for an implausible temperature.
    pub rejected_temperature: u64,
    /// Frames rejected for an implausible field magnitude.
    pub rejected_field: u64,
    /// ASCII lines rejected as malformed.
    pub rejected_malformed: u64,
    /// Times the binary stream lost frame alignment and had to search for it.
    pub resyncs: u64,
    /// Bytes thrown away while searching for alignment (or in over-long ASCII lines).
    pub bytes_discarded: u64,
}

impl ParserStats {
    /// All rejected frames together.
    pub fn rejected(&self) -> u64 {
        self.rejected_non_finite
            + self.rejected_temperature
            + self.rejected_field
            + self.rejected_malformed
    }

    fn count(&mut self, why: Rejection) {
        match why {
            Rejection::NonFinite => self.rejected_non_finite += 1,
            Rejection::Temperature => self.rejected_temperature += 1,
            Rejection::Field => self.rejected_field += 1,
            Rejection::Malformed => self.rejected_malformed += 1,
        }
    }
}

/// One parsed frame, magnetometers in the board's order.
pub type ParsedFrame = Vec<Magnetometer>;

/// Incremental parser: feed it whatever the port returned, collect whole frames.
#[derive(Debug, Clone)]
pub struct FrameParser {
    cfg: ParserConfig,
    buf: Vec<u8>,
    synced: bool,
    /// ASCII: the rest of an over-long line is being thrown away.
    skipping_line: bool,
    stats: ParserStats,
}

impl FrameParser {
    /// A parser for `cfg`; errors when the magnetometer count or the plausibility range is
    /// unusable.
    pub fn new(cfg: ParserConfig) -> Result<Self> {
        if cfg.magnetometers == 0 || cfg.magnetometers > MAX_MAGNETOMETERS {
            return Err(AnySkinError::Config {
                name: "magnetometers",
                why: format!(
                    "{} (expected 1..={MAX_MAGNETOMETERS}; AnySkin boards have 5)",
                    cfg.magnetometers
                ),
            });
        }
        let p = cfg.plausibility;
        let ok = p.temperature_min_c.is_finite()
            && p.temperature_max_c.is_finite()
            && p.temperature_min_c < p.temperature_max_c
            && p.max_abs_field.is_finite()
            && p.max_abs_field > 0.0;
        if !ok {
            return Err(AnySkinError::Config {
                name: "plausibility",
                why: format!(
                    "temperature range {}..{} degC and field bound {} must be finite, ordered and positive",
                    p.temperature_min_c, p.temperature_max_c, p.max_abs_field
                ),
            });
        }
        Ok(Self {
            cfg,
            buf: Vec::with_capacity(4096),
            synced: false,
            skipping_line: false,
            stats: ParserStats::default(),
        })
    }

    /// The settings.
    pub fn config(&self) -> &ParserConfig {
        &self.cfg
    }

    /// Binary frame length including the terminator.
    pub fn frame_len(&self) -> usize {
        self.cfg.magnetometers * BYTES_PER_MAGNETOMETER + TERMINATOR.len()
    }

    /// Counters so far.
    pub fn stats(&self) -> ParserStats {
        self.stats
    }

    /// Bytes held waiting for the rest of a frame.
    pub fn pending(&self) -> usize {
        self.buf.len()
    }

    /// Forget a partial frame (after the port was reopened); its bytes count as discarded.
    pub fn reset(&mut self) {
        self.stats.bytes_discarded += self.buf.len() as u64;
        self.buf.clear();
        self.synced = false;
        self.skipping_line = false;
    }

    /// Feed bytes; complete, plausible frames are appended to `out`.
    pub fn push(&mut self, bytes: &[u8], out: &mut Vec<ParsedFrame>) {
        self.buf.extend_from_slice(bytes);
        let consumed = match self.cfg.format {
            WireFormat::Binary => self.parse_binary(out),
            WireFormat::Ascii => self.parse_ascii(out),
        };
        self.buf.drain(..consumed);
    }

    fn parse_binary(&mut self, out: &mut Vec<ParsedFrame>) -> usize {
        let body = self.cfg.magnetometers * BYTES_PER_MAGNETOMETER;
        let total = body + TERMINATOR.len();
        let buf = &self.buf;
        let mut pos = 0;
        while buf.len() - pos >= total {
            let here = &buf[pos..pos + total];
            if here[body..] == TERMINATOR {
                match decode_binary(&here[..body], &self.cfg.plausibility) {
                    Ok(frame) => {
                        out.push(frame);
                        self.stats.frames += 1;
                        self.synced = true;
                        pos += total;
                        continue;
                    }
                    Err(why) if self.synced => {
                        // Aligned (the previous frame ended right here) but implausible.
                        self.stats.count(why);
                        pos += total;
                        continue;
                    }
                    Err(_) => {}
                }
            }
            if self.synced {
                self.stats.resyncs += 1;
                self.synced = false;
            }
            // Search the next offset with a terminator in place and plausible values.
            let mut skip = 1;
            let mut found = false;
            while pos + skip + total <= buf.len() {
                let start = pos + skip;
                if buf[start + body..start + total] == TERMINATOR
                    && decode_binary(&buf[start..start + body], &self.cfg.plausibility).is_ok()
                {
                    found = true;
                    break;
                }
                skip += 1;
            }
            // Every offset below `pos + skip` has been ruled out as a frame start.
            self.stats.bytes_discarded += skip as u64;
            pos += skip;
            if !found {
                break;
            }
        }
        pos
    }

    fn parse_ascii(&mut self, out: &mut Vec<ParsedFrame>) -> usize {
        let mut pos = 0;
        loop {
            let rest = &self.buf[pos..];
            let Some(nl) = rest.iter().position(|&b| b == b'\n') else {
                if self.skipping_line || rest.len() > MAX_ASCII_LINE {
                    if !self.skipping_line {
                        self.stats.rejected_malformed += 1;
                    }
                    self.stats.bytes_discarded += rest.len() as u64;
                    self.skipping_line = true;
                    pos = self.buf.len();
                }
                break;
            };
            let line = &rest[..nl];
            let line = line.strip_suffix(b"\r").unwrap_or(line);
            if self.skipping_line {
                self.stats.bytes_discarded += line.len() as u64;
                self.skipping_line = false;
            } else if line.len() > MAX_ASCII_LINE {
                self.stats.bytes_discarded += line.len() as u64;
                self.stats.rejected_malformed += 1;
            } else if !line.iter().all(u8::is_ascii_whitespace) {
                match decode_ascii(line, self.cfg.magnetometers, &self.cfg.plausibility) {
                    Ok(frame) => {
                        out.push(frame);
                        self.stats.frames += 1;
                    }
                    Err(why) => self.stats.count(why),
                }
            }
            pos += nl + 1;
        }
        pos
    }
}

fn check(m: &Magnetometer, p: &Plausibility) -> std::result::Result<(), Rejection> {
    let vals = [m.temperature_c, m.bx, m.by, m.bz];
    if vals.iter().any(|v| !v.is_finite()) {
        return Err(Rejection::NonFinite);
    }
    if !(p.temperature_min_c..=p.temperature_max_c).contains(&m.temperature_c) {
        return Err(Rejection::Temperature);
    }
    if vals[1..].iter().any(|v| v.abs() > p.max_abs_field) {
        return Err(Rejection::Field);
    }
    Ok(())
}

fn decode_binary(body: &[u8], p: &Plausibility) -> std::result::Result<ParsedFrame, Rejection> {
    let f = |b: &[u8]| f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
    body.chunks_exact(BYTES_PER_MAGNETOMETER)
        .map(|c| {
            let m = Magnetometer {
                temperature_c: f(&c[0..4]),
                bx: f(&c[4..8]),
                by: f(&c[8..12]),
                bz: f(&c[12..16]),
            };
            check(&m, p).map(|()| m)
        })
        .collect()
}

fn decode_ascii(
    line: &[u8],
    n: usize,
    p: &Plausibility,
) -> std::result::Result<ParsedFrame, Rejection> {
    let text = std::str::from_utf8(line).map_err(|_| Rejection::Malformed)?;
    let mut vals = Vec::with_capacity(4 * n);
    for tok in text.split_ascii_whitespace() {
        if vals.len() == 4 * n {
            return Err(Rejection::Malformed);
        }
        vals.push(tok.parse::<f32>().map_err(|_| Rejection::Malformed)?);
    }
    if vals.len() != 4 * n {
        return Err(Rejection::Malformed);
    }
    vals.chunks_exact(4)
        .map(|c| {
            let m = Magnetometer {
                temperature_c: c[0],
                bx: c[1],
                by: c[2],
                bz: c[3],
            };
            check(&m, p).map(|()| m)
        })
        .collect()
}

/// Encode one frame in the binary burst format (what the board sends).
pub fn encode_binary(frame: &[Magnetometer]) -> Vec<u8> {
    let mut out = Vec::with_capacity(frame.len() * BYTES_PER_MAGNETOMETER + 2);
    for m in frame {
        for v in [m.temperature_c, m.bx, m.by, m.bz] {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out.extend_from_slice(&TERMINATOR);
    out
}

/// Encode one frame in the ASCII variant (tab-separated, CRLF). `f32`'s `Display` is the
/// shortest text that parses back to the same value, so the round trip is exact.
pub fn encode_ascii(frame: &[Magnetometer]) -> Vec<u8> {
    let vals: Vec<String> = frame
        .iter()
        .flat_map(|m| [m.temperature_c, m.bx, m.by, m.bz])
        .map(|v| v.to_string())
        .collect();
    let mut out = vals.join("\t").into_bytes();
    out.extend_from_slice(&TERMINATOR);
    out
}

/// Encode in `format`.
pub fn encode(format: WireFormat, frame: &[Magnetometer]) -> Vec<u8> {
    match format {
        WireFormat::Binary => encode_binary(frame),
        WireFormat::Ascii => encode_ascii(frame),
    }
}
