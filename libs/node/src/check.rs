//! # Range checks of configuration values
//!
//! A node validates its whole configuration once, before it opens a device, a file or a model
//! (its `Config::validate`, called first thing in [`crate::NodeDef::build`]). These checks give
//! the message: the variable, the value given and what is allowed
//! (`FF_GLOVE_MAX_BACKOFF_S=NaN: must be a number from 0 to 1000000`); the node wraps it in its
//! crate's error.
//!
//! Why every number is checked: clap parses `nan`, `inf` and `-0.5` as an `f64`, and a NaN
//! fails every comparison, so an unchecked value panics later (`clamp` with min > max,
//! `Duration::from_secs_f64`, stamp arithmetic that overflows) or silently does nothing (a
//! threshold that is never crossed). NaN fails every check here. The checks of numbers take an
//! `f64` or an `f32` (the message shows the value as given).
//!
//! ```
//! use feelforce_node::check;
//! assert!(check::above("FF_X_HZ", 30.0, 0.0).is_ok());
//! let e = check::in_range("FF_X_TIMEOUT_S", f64::NAN, 0.0, 60.0).unwrap_err();
//! assert_eq!(e, "FF_X_TIMEOUT_S=NaN: must be a number from 0 to 60");
//! ```

use std::fmt::Display;

/// The longest time a setting may give, seconds (about 11.6 days): longer is a typo, and
/// stamps (i64 nanoseconds, about 292 years) keep a wide margin for sums with it.
pub const MAX_SECONDS: f64 = 1.0e6;

/// `v` is a finite number `> min`.
pub fn above<V: Into<f64> + Copy + Display>(var: &str, v: V, min: f64) -> Result<(), String> {
    let x = v.into();
    if x.is_finite() && x > min {
        Ok(())
    } else {
        Err(format!("{var}={v}: must be a finite number > {min}"))
    }
}

/// `v` is a finite number `>= min`.
pub fn at_least<V: Into<f64> + Copy + Display>(var: &str, v: V, min: f64) -> Result<(), String> {
    let x = v.into();
    if x.is_finite() && x >= min {
        Ok(())
    } else {
        Err(format!("{var}={v}: must be a finite number >= {min}"))
    }
}

/// `lo <= v <= hi`.
pub fn in_range<V: Into<f64> + Copy + Display>(
    var: &str,
    v: V,
    lo: f64,
    hi: f64,
) -> Result<(), String> {
    if (lo..=hi).contains(&v.into()) {
        Ok(())
    } else {
        Err(format!("{var}={v}: must be a number from {lo} to {hi}"))
    }
}

/// `lo < v <= hi` (a rate, a period, a size that must not be 0).
pub fn above_up_to<V: Into<f64> + Copy + Display>(
    var: &str,
    v: V,
    lo: f64,
    hi: f64,
) -> Result<(), String> {
    let x = v.into();
    if x > lo && x <= hi {
        Ok(())
    } else {
        Err(format!("{var}={v}: must be a number > {lo} and <= {hi}"))
    }
}

/// `v` is 0 (off, unpaced, the source's own rate) or `lo <= v <= hi` (a rate whose
/// period `1 / v` must stay a sane time).
pub fn zero_or_in_range<V: Into<f64> + Copy + Display>(
    var: &str,
    v: V,
    lo: f64,
    hi: f64,
) -> Result<(), String> {
    let x = v.into();
    if x == 0.0 || (lo..=hi).contains(&x) {
        Ok(())
    } else {
        Err(format!(
            "{var}={v}: must be 0 or a number from {lo} to {hi}"
        ))
    }
}

/// A time in seconds `> 0` and at most [`MAX_SECONDS`].
pub fn seconds(var: &str, v: f64) -> Result<(), String> {
    above_up_to(var, v, 0.0, MAX_SECONDS)
        .map_err(|_| format!("{var}={v}: must be a number of seconds > 0 and <= {MAX_SECONDS}"))
}

/// A time in seconds from 0 to [`MAX_SECONDS`] (0: none, off).
pub fn seconds_or_zero(var: &str, v: f64) -> Result<(), String> {
    in_range(var, v, 0.0, MAX_SECONDS)
        .map_err(|_| format!("{var}={v}: must be a number of seconds from 0 to {MAX_SECONDS}"))
}

/// An integer (or any ordered value) with `lo <= v <= hi`.
pub fn int_in_range<T: PartialOrd + Display>(var: &str, v: T, lo: T, hi: T) -> Result<(), String> {
    if lo <= v && v <= hi {
        Ok(())
    } else {
        Err(format!("{var}={v}: must be from {lo} to {hi}"))
    }
}

/// A name that is not empty (a frame id, a camera, a point set).
pub fn non_empty(var: &str, v: &str) -> Result<(), String> {
    if v.trim().is_empty() {
        Err(format!("{var} is empty: give it a name"))
    } else {
        Ok(())
    }
}

/// Three finite comma-separated numbers (`"0,0,-0.127"`): a vector setting, e.g. an offset in
/// metres.
pub fn vec3(var: &str, v: &str) -> Result<[f64; 3], String> {
    let parts: Result<Vec<f64>, _> = v.split(',').map(|x| x.trim().parse::<f64>()).collect();
    match parts.as_deref() {
        Ok(&[x, y, z]) if [x, y, z].iter().all(|c| c.is_finite()) => Ok([x, y, z]),
        _ => Err(format!(
            "{var}={v:?}: must be three finite comma-separated numbers (x,y,z)"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_vector_is_three_finite_numbers() {
        assert_eq!(vec3("FF_X_M", " 0, 0 ,-0.127"), Ok([0.0, 0.0, -0.127]));
        for bad in ["", "0,0", "0,0,0,0", "0,0,x", "0,0,NaN", "0,inf,0", "0;0;0"] {
            let e = vec3("FF_X_M", bad).unwrap_err();
            assert!(e.starts_with("FF_X_M="), "{e}");
        }
    }

    #[test]
    fn nan_and_infinities_fail_every_check() {
        for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert!(above("V", v, 0.0).is_err());
            assert!(at_least("V", v, 0.0).is_err());
            assert!(in_range("V", v, 0.0, 1.0).is_err());
            assert!(above_up_to("V", v, 0.0, 1.0).is_err());
            assert!(seconds("V", v).is_err());
            assert!(seconds_or_zero("V", v).is_err());
            assert!(zero_or_in_range("V", v, 0.01, 1000.0).is_err());
        }
        assert!(zero_or_in_range("V", 1e-300, 0.01, 1000.0).is_err());
        assert!(zero_or_in_range("V", 0.0, 0.01, 1000.0).is_ok());
        assert!(in_range("V", f32::NAN, 0.0, 1.0).is_err());
        assert_eq!(
            in_range("FF_C", 1.1f32, 0.0, 1.0).unwrap_err(),
            "FF_C=1.1: must be a number from 0 to 1"
        );
    }

    #[test]
    fn messages_name_the_variable_the_value_and_the_range() {
        assert_eq!(
            above("FF_A", -1.0, 0.0).unwrap_err(),
            "FF_A=-1: must be a finite number > 0"
        );
        assert_eq!(
            at_least("FF_A", -0.5, 0.0).unwrap_err(),
            "FF_A=-0.5: must be a finite number >= 0"
        );
        assert_eq!(
            int_in_range("FF_N", 0u32, 1, 16).unwrap_err(),
            "FF_N=0: must be from 1 to 16"
        );
        assert_eq!(
            seconds("FF_T", 0.0).unwrap_err(),
            "FF_T=0: must be a number of seconds > 0 and <= 1000000"
        );
        assert_eq!(
            non_empty("FF_ID", " ").unwrap_err(),
            "FF_ID is empty: give it a name"
        );
    }

    #[test]
    fn bounds_are_inclusive_where_they_say_so() {
        assert!(in_range("V", 0.0, 0.0, 1.0).is_ok());
        assert!(in_range("V", 1.0, 0.0, 1.0).is_ok());
        assert!(above_up_to("V", 0.0, 0.0, 1.0).is_err());
        assert!(above_up_to("V", 1.0, 0.0, 1.0).is_ok());
        assert!(seconds_or_zero("V", 0.0).is_ok());
        assert!(seconds("V", 1.0e6).is_ok());
        assert!(seconds("V", 1.0e7).is_err());
        assert!(int_in_range("V", 16usize, 1, 16).is_ok());
    }
}
