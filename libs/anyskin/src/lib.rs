//! # feelforce-anyskin: the AnySkin magnetometer skin, without the hardware
//!
//! - [`parser`]: the binary burst and ASCII wire formats, a resynchronising parser that checks
//!   every frame's plausibility and counts what it rejects.
//! - [`force`]: baseline subtraction and the force norm; resampling to a target rate (average,
//!   as the paper, or nearest sample, as the authors' code).
//! - [`calibration`]: sensor norm -> newtons, fitted from (norm, scale reading) pairs, as YAML.
//! - [`emulator`]: a board in software writing real frames into a pseudo-terminal, with faults.
//!
//! ```
//! use feelforce_anyskin::parser::{FrameParser, ParserConfig, encode_binary};
//! use feelforce_anyskin::emulator::emulated_frame;
//!
//! let mut parser = FrameParser::new(ParserConfig::default())?;
//! let mut bytes = b"\x01\x02garbage".to_vec();
//! bytes.extend(encode_binary(&emulated_frame(0, 5)));
//! let mut frames = Vec::new();
//! parser.push(&bytes, &mut frames);
//! assert_eq!(frames, vec![emulated_frame(0, 5)]);
//! assert_eq!(parser.stats().bytes_discarded, 9);
//! # Ok::<(), feelforce_anyskin::AnySkinError>(())
//! ```
#![warn(missing_docs)]

pub mod calibration;
pub mod emulator;
mod error;
pub mod force;
pub mod parser;

pub use error::{AnySkinError, Result};
