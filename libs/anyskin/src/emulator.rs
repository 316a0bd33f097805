//! An AnySkin board in software: real byte frames written into a pseudo-terminal.
//!
//! [`Pty`] opens a pty pair (`posix_openpt`), sets it raw, and publishes the slave device under a
//! stable symlink (what udev gives a real board, e.g. `/dev/serial/by-id/...`). [`run`] streams a
//! [`Script`]: frames of [`emulated_frame`] at a rate, with [`Fault`]s injected before chosen
//! frames, and unplug/replug (close the pty, remove the link, publish a new pty at the same link).
//! Streaming starts only once a reader has opened the slave (the master stops reporting hang-up),
//! and the emulator lets the reader drain before it closes a pty, so tests can assert exact
//! counts.

use std::ffi::CStr;
use std::fs::File;
use std::io::Write;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use feelforce_schemas::Magnetometer;

use crate::parser::{BYTES_PER_MAGNETOMETER, TERMINATOR, WireFormat, encode};
use crate::{AnySkinError, Result};

fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> AnySkinError {
    let what = what.into();
    move |source| AnySkinError::Io { what, source }
}

fn last_os(what: &str) -> AnySkinError {
    AnySkinError::Io {
        what: what.into(),
        source: std::io::Error::last_os_error(),
    }
}

/// The master side of a pty whose slave is published under a symlink.
#[derive(Debug)]
pub struct Pty {
    master: File,
    slave: PathBuf,
    link: PathBuf,
}

impl Pty {
    /// Open a raw pty pair and point `link` at its slave (replacing an old link).
    pub fn open(link: &Path) -> Result<Self> {
        // SAFETY: plain libc calls on a descriptor this function owns; every return is checked.
        unsafe {
            let fd = libc::posix_openpt(libc::O_RDWR | libc::O_NOCTTY | libc::O_CLOEXEC);
            if fd < 0 {
                return Err(last_os("posix_openpt"));
            }
            let master = File::from(OwnedFd::from_raw_fd(fd));
            let flags = libc::fcntl(fd, libc::F_GETFL);
            if flags < 0 || libc::fcntl(fd, libc::F_SETFL, flags | libc::O_NONBLOCK) != 0 {
                return Err(last_os("making the pty master non-blocking"));
            }
            if libc::grantpt(fd) != 0 || libc::unlockpt(fd) != 0 {
                return Err(last_os("grantpt/unlockpt"));
            }
            let mut name = [0 as libc::c_char; 128];
            if libc::ptsname_r(fd, name.as_mut_ptr(), name.len()) != 0 {
                return Err(last_os("ptsname_r"));
            }
            let slave = PathBuf::from(CStr::from_ptr(name.as_ptr()).to_string_lossy().into_owned());
            // Raw mode on the pair, so CR/LF bytes pass untouched before the reader sets it too.
            let sfd = libc::open(
                name.as_ptr(),
                libc::O_RDWR | libc::O_NOCTTY | libc::O_CLOEXEC,
            );
            if sfd < 0 {
                return Err(last_os("opening the pty slave"));
            }
            let slave_fd = OwnedFd::from_raw_fd(sfd);
            let mut t: libc::termios = std::mem::zeroed();
            if libc::tcgetattr(sfd, &mut t) != 0 {
                return Err(last_os("tcgetattr"));
            }
            libc::cfmakeraw(&mut t);
            if libc::tcsetattr(sfd, libc::TCSANOW, &t) != 0 {
                return Err(last_os("tcsetattr"));
            }
            drop(slave_fd);
            let tmp = link.with_extension("ff-link-tmp");
            let _ = std::fs::remove_file(&tmp);
            std::os::unix::fs::symlink(&slave, &tmp)
                .map_err(io(format!("linking {}", tmp.display())))?;
            std::fs::rename(&tmp, link).map_err(io(format!("publishing {}", link.display())))?;
            Ok(Self {
                master,
                slave,
                link: link.to_owned(),
            })
        }
    }

    /// The slave device (`/dev/pts/N`).
    pub fn slave(&self) -> &Path {
        &self.slave
    }

    /// Another handle on the master (non-blocking), to read what the slave's side writes.
    pub fn try_clone_master(&self) -> Result<File> {
        self.master
            .try_clone()
            .map_err(io("cloning the pty master"))
    }

    /// Whether some process holds the slave open.
    pub fn reader_attached(&self) -> bool {
        let mut p = libc::pollfd {
            fd: self.master.as_raw_fd(),
            events: libc::POLLOUT,
            revents: 0,
        };
        // SAFETY: one valid pollfd, zero timeout.
        let n = unsafe { libc::poll(&mut p, 1, 0) };
        n >= 0 && (p.revents & libc::POLLHUP) == 0
    }

    /// Wait until a reader opens the slave.
    pub fn wait_for_reader(&self, timeout: Duration) -> Result<()> {
        let end = Instant::now() + timeout;
        while !self.reader_attached() {
            if Instant::now() > end {
                return Err(AnySkinError::Io {
                    what: format!("waiting for a reader on {}", self.link.display()),
                    source: std::io::Error::new(
                        std::io::ErrorKind::TimedOut,
                        "nobody opened the port",
                    ),
                });
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        Ok(())
    }

    /// Write bytes to the reader; an error when the reader stops taking them for
    /// [`STALL`] (a full pty buffer would otherwise block the emulator forever).
    pub fn write_all(&mut self, mut bytes: &[u8]) -> Result<()> {
        while !bytes.is_empty() {
            let mut p = libc::pollfd {
                fd: self.master.as_raw_fd(),
                events: libc::POLLOUT,
                revents: 0,
            };
            // SAFETY: one valid pollfd.
            let n = unsafe { libc::poll(&mut p, 1, STALL.as_millis() as libc::c_int) };
            if n > 0 && (p.revents & (libc::POLLHUP | libc::POLLERR)) != 0 {
                return Err(AnySkinError::Io {
                    what: format!("writing to {}", self.link.display()),
                    source: std::io::Error::new(
                        std::io::ErrorKind::BrokenPipe,
                        "the reader closed the port",
                    ),
                });
            }
            if n == 0 {
                return Err(AnySkinError::Io {
                    what: format!("writing to {}", self.link.display()),
                    source: std::io::Error::new(
                        std::io::ErrorKind::TimedOut,
                        "the reader stopped reading",
                    ),
                });
            }
            match self.master.write(bytes) {
                Ok(k) => bytes = &bytes[k..],
                Err(e)
                    if e.kind() == std::io::ErrorKind::WouldBlock
                        || e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(io("writing to the pty")(e)),
            }
        }
        Ok(())
    }

    /// Unplug: close the master (the reader sees a hang-up) and remove the link.
    pub fn unplug(self) {
        drop(self);
    }

    /// Unplug once the reader has had [`DRAIN`] to take what was written (a hang-up drops
    /// the reader's unread input).
    pub fn close(self) {
        std::thread::sleep(DRAIN);
        self.unplug();
    }
}

impl Drop for Pty {
    /// The link goes with the pty (only if it still names this pty's slave: a newer pty may
    /// have been published under the same name).
    fn drop(&mut self) {
        if std::fs::read_link(&self.link).is_ok_and(|t| t == self.slave) {
            let _ = std::fs::remove_file(&self.link);
        }
    }
}

/// A value whose little-endian bytes are `\r\n ...`: a frame holding it has a terminator inside
/// its float bytes.
pub fn crlf_float() -> f32 {
    f32::from_le_bytes([b'\r', b'\n', 0x20, 0x44])
}

/// The press the emulated finger applies to magnetometer 0 at frame `i`: 0 before frame 20,
/// then a half-sine of 150 units over 100 frames, repeating every 160 frames.
pub fn press_depth(i: u64) -> f32 {
    if i < 20 {
        return 0.0;
    }
    let k = (i - 20) % 160;
    if k >= 100 {
        return 0.0;
    }
    150.0 * (std::f32::consts::PI * k as f32 / 100.0).sin()
}

/// The frame the emulator sends as number `i`: temperature 30 degC plus a slow wobble, a fixed
/// field per magnetometer, and [`press_depth`] added to magnetometer 0's z. With the default
/// 5-frame baseline the force of frame `i` is exactly `press_depth(i)` (up to f32 rounding).
pub fn emulated_frame(i: u64, magnetometers: usize) -> Vec<Magnetometer> {
    (0..magnetometers)
        .map(|k| {
            let k = k as f32;
            Magnetometer {
                temperature_c: 30.0 + 0.25 * ((i % 8) as f32),
                bx: 100.0 + 10.0 * k,
                by: -50.0 + 5.0 * k,
                bz: 200.0 - 20.0 * k + if k == 0.0 { press_depth(i) } else { 0.0 },
            }
        })
        .collect()
}

/// A fault injected before a frame.
#[derive(Debug, Clone, PartialEq)]
pub enum Fault {
    /// These bytes go out before the frame (the frame itself still arrives).
    Garbage(Vec<u8>),
    /// The frame is cut to half its body and terminated: it is lost.
    Truncated,
    /// The frame carries [`crlf_float`] in magnetometer 1's `bx` (binary only); it arrives.
    CrlfInFloats,
    /// The frame carries a NaN: it is rejected.
    NonFinite,
    /// The frame reports 200 degC: it is rejected.
    Overheated,
    /// Unplug before the frame, wait, replug at the same link; the frame arrives afterwards.
    Disconnect(Duration),
}

impl Fault {
    /// Whether the frame the fault precedes is lost (never yields a parsed frame). In the
    /// ASCII variant, garbage that does not end in a newline spoils the line it runs into.
    pub fn loses_frame(&self, format: WireFormat) -> bool {
        match self {
            Self::Truncated | Self::NonFinite | Self::Overheated => true,
            Self::Garbage(g) => format == WireFormat::Ascii && g.last() != Some(&b'\n'),
            Self::CrlfInFloats | Self::Disconnect(_) => false,
        }
    }
}

/// What to stream.
#[derive(Debug, Clone)]
pub struct Script {
    /// Frames to send (numbered 0..frames); 0: until the reader closes the port.
    pub frames: u64,
    /// Frame rate, Hz; 0 = as fast as the reader takes them.
    pub hz: f64,
    /// Wire format.
    pub format: WireFormat,
    /// Magnetometers per frame.
    pub magnetometers: usize,
    /// Faults, each before the frame of the given number.
    pub faults: Vec<(u64, Fault)>,
    /// How long to wait for a reader to open the port.
    pub reader_timeout: Duration,
}

impl Script {
    /// Frame numbers that the reader will get, in order.
    pub fn expected_frames(&self) -> Vec<u64> {
        (0..self.frames)
            .filter(|i| {
                !self
                    .faults
                    .iter()
                    .any(|(at, f)| at == i && f.loses_frame(self.format))
            })
            .collect()
    }
}

/// What [`run`] did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Report {
    /// Frames written (including broken ones).
    pub frames_written: u64,
    /// Times the port was unplugged and replugged.
    pub replugs: u64,
}

/// How long a write may wait for the reader before the emulator gives up.
pub const STALL: Duration = Duration::from_secs(3);

/// Time the reader gets to drain the pty before it is closed.
pub const DRAIN: Duration = Duration::from_millis(250);

/// Stream `script` through a pty published at `link`; returns after the last frame, with the
/// pty closed and the link removed.
pub fn run(script: &Script, link: &Path) -> Result<Report> {
    if script.magnetometers < 2 {
        return Err(AnySkinError::Config {
            name: "magnetometers",
            why: "the emulator needs at least 2".into(),
        });
    }
    let mut pty = Pty::open(link)?;
    pty.wait_for_reader(script.reader_timeout)?;
    let mut report = Report::default();
    let period = (script.hz > 0.0).then(|| Duration::from_secs_f64(1.0 / script.hz));
    let mut next = Instant::now();
    // frames = 0: until the reader closes the port (a session's stop)
    let endless = script.frames == 0;
    for i in 0..if endless { u64::MAX } else { script.frames } {
        if endless && !pty.reader_attached() {
            pty.unplug();
            return Ok(report);
        }
        let mut frame = emulated_frame(i, script.magnetometers);
        let mut truncate = false;
        for (_, fault) in script.faults.iter().filter(|(at, _)| *at == i) {
            match fault {
                Fault::Garbage(bytes) => pty.write_all(bytes)?,
                Fault::Truncated => truncate = true,
                Fault::CrlfInFloats => frame[1].bx = crlf_float(),
                Fault::NonFinite => frame[1].by = f32::NAN,
                Fault::Overheated => frame[0].temperature_c = 200.0,
                Fault::Disconnect(pause) => {
                    std::thread::sleep(DRAIN);
                    pty.unplug();
                    std::thread::sleep(*pause);
                    pty = Pty::open(link)?;
                    pty.wait_for_reader(script.reader_timeout)?;
                    report.replugs += 1;
                    next = Instant::now();
                }
            }
        }
        let mut bytes = encode(script.format, &frame);
        if truncate {
            let body = script.magnetometers * BYTES_PER_MAGNETOMETER;
            bytes.truncate(body / 2);
            bytes.extend_from_slice(&TERMINATOR);
        }
        if let Some(p) = period {
            let now = Instant::now();
            if next > now {
                std::thread::sleep(next - now);
            }
            next += p;
        }
        match pty.write_all(&bytes) {
            Ok(()) => {}
            // the reader closed the port between the check above and this frame
            Err(AnySkinError::Io { source, .. })
                if endless && source.kind() == std::io::ErrorKind::BrokenPipe =>
            {
                pty.unplug();
                return Ok(report);
            }
            Err(e) => return Err(e),
        }
        report.frames_written += 1;
    }
    pty.close();
    Ok(report)
}
