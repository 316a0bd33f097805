//! # console: bytes from an operator's terminal, button or pedal
//!
//! [`Device::open`] opens a terminal (non-canonical, no echo: each key press arrives at once)
//! or a serial device (raw, at a baud rate); [`Device::read_into`] starts a thread that sends
//! what it reads, and says when the device ends or fails (an e-stop button that is unplugged
//! must be noticed). The terminal's settings are restored when the device is dropped.
#![warn(missing_docs)]

use std::io::Read;
use std::os::fd::AsRawFd;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};
use std::sync::mpsc;

/// Errors of the devices.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConsoleError {
    /// The device cannot be opened or read.
    #[error("{what} {path}: {source}")]
    Io {
        /// What was being done (names the setting).
        what: String,
        /// The device.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A baud rate the serial table does not have.
    #[error("baud rate {0}: use one of 1200, 2400, 4800, 9600, 19200, 38400, 57600, 115200")]
    Baud(u32),
}

/// What a device's reader thread sends.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Input {
    /// Bytes, as read.
    Bytes(Vec<u8>),
    /// The device ended (end of file: a closed terminal, an unplugged adapter) or failed.
    Gone(String),
}

/// A terminal or serial device, set to deliver each byte at once.
pub struct Device {
    file: std::fs::File,
    path: PathBuf,
    saved: Option<libc::termios>,
}

/// The termios constant of a baud rate.
pub fn baud_constant(baud: u32) -> Result<libc::speed_t, ConsoleError> {
    Ok(match baud {
        1200 => libc::B1200,
        2400 => libc::B2400,
        4800 => libc::B4800,
        9600 => libc::B9600,
        19200 => libc::B19200,
        38400 => libc::B38400,
        57600 => libc::B57600,
        115200 => libc::B115200,
        _ => return Err(ConsoleError::Baud(baud)),
    })
}

impl Device {
    /// Opens `path` (`what`: the setting it came from, for errors); a terminal is put in
    /// non-canonical mode without echo; `raw`: a serial port, raw at this baud rate.
    pub fn open(path: &Path, what: &str, raw: Option<u32>) -> Result<Self, ConsoleError> {
        let speed = raw.map(baud_constant).transpose()?;
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .custom_flags(libc::O_NOCTTY)
            .open(path)
            .map_err(|source| ConsoleError::Io {
                what: what.to_owned(),
                path: path.to_owned(),
                source,
            })?;
        let fd = file.as_raw_fd();
        let mut saved = None;
        // SAFETY: `fd` is an open descriptor; termios is plain data filled by tcgetattr.
        unsafe {
            let mut t: libc::termios = std::mem::zeroed();
            if libc::isatty(fd) == 1 && libc::tcgetattr(fd, &mut t) == 0 {
                saved = Some(t);
                match speed {
                    Some(s) => {
                        libc::cfmakeraw(&mut t);
                        libc::cfsetspeed(&mut t, s);
                    }
                    None => t.c_lflag &= !(libc::ICANON | libc::ECHO),
                }
                t.c_cc[libc::VMIN] = 1;
                t.c_cc[libc::VTIME] = 0;
                libc::tcsetattr(fd, libc::TCSANOW, &t);
            }
        }
        Ok(Device {
            file,
            path: path.to_owned(),
            saved,
        })
    }

    /// The device's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes to the device (a terminal's cues), ignoring a device that went away.
    pub fn write_all(&self, bytes: &[u8]) {
        use std::io::Write;
        let _ = (&self.file).write_all(bytes);
    }

    /// A thread that sends the device's bytes as they come, then [`Input::Gone`] once.
    pub fn read_into(&self, tx: mpsc::Sender<Input>) -> Result<(), ConsoleError> {
        let mut reader = self.file.try_clone().map_err(|source| ConsoleError::Io {
            what: "cloning".into(),
            path: self.path.clone(),
            source,
        })?;
        let path = self.path.clone();
        std::thread::spawn(move || {
            let mut buf = [0u8; 64];
            let why = loop {
                match reader.read(&mut buf) {
                    Ok(0) => {
                        break format!("{}: end of input (closed or unplugged)", path.display());
                    }
                    Ok(n) => {
                        if tx.send(Input::Bytes(buf[..n].to_vec())).is_err() {
                            return;
                        }
                    }
                    Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                    // a pty whose other side closed reads EIO
                    Err(e) => break format!("{}: {e}", path.display()),
                };
            };
            let _ = tx.send(Input::Gone(why));
        });
        Ok(())
    }

    /// Puts the terminal's settings back (also done on drop).
    pub fn restore(&mut self) {
        if let Some(t) = self.saved.take() {
            // SAFETY: the descriptor is open; `t` came from tcgetattr on it.
            unsafe { libc::tcsetattr(self.file.as_raw_fd(), libc::TCSANOW, &t) };
        }
    }
}

impl Drop for Device {
    fn drop(&mut self) {
        self.restore();
    }
}
