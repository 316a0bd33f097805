//! Reading files that may be hostile (configs, annotations, model cards): a size cap checked
//! before the bytes are read, and a nesting check for YAML text.
//!
//! serde_yaml stops at 128 levels and after replaying aliases 100 times per event (a "billion
//! laughs" is an error), but the libyaml scanner under it spends time quadratic in the depth of
//! flow collections (`{a: {a: ...`: 20 000 levels take 1.6 s, a 1 MiB file minutes) before
//! serde_yaml's limit is reached. [`check_yaml_nesting`] refuses such text first, in one pass.
//!
//! ```
//! use feelforce_schemas::untrusted::check_yaml_nesting;
//!
//! assert!(check_yaml_nesting("a: {b: [1, 2]}", 64).is_ok());
//! let deep = "{a: ".repeat(1000);
//! assert!(check_yaml_nesting(&deep, 64).unwrap_err().contains("line 1"));
//! ```

use std::io::Read;
use std::path::Path;

/// Deepest YAML nesting the readers of feelforce files accept (serde_yaml's own limit is 128).
pub const MAX_YAML_DEPTH: usize = 128;

/// The bytes of `path`, at most `max` of them: a larger file is an error (saying how large it
/// may be) before anything is read into memory, so a sparse or endless file costs nothing.
pub fn read_capped(path: &Path, max: u64) -> std::result::Result<Vec<u8>, String> {
    let f = std::fs::File::open(path).map_err(|e| e.to_string())?;
    let mut bytes = Vec::new();
    f.take(max.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|e| e.to_string())?;
    if bytes.len() as u64 > max {
        return Err(format!("the file is over {max} bytes (the most read)"));
    }
    Ok(bytes)
}

/// [`read_capped`] of a UTF-8 text file.
pub fn read_text_capped(path: &Path, max: u64) -> std::result::Result<String, String> {
    String::from_utf8(read_capped(path, max)?)
        .map_err(|e| format!("not UTF-8 text (at byte {})", e.utf8_error().valid_up_to()))
}

/// Errs when YAML `text` nests deeper than `max`: flow brackets (`[`, `{`) outside quotes and
/// comments, plus block indentation (one level per indent step is at most one per column, so
/// the column of a line's first character bounds it). The error names the line.
pub fn check_yaml_nesting(text: &str, max: usize) -> std::result::Result<(), String> {
    let mut depth = 0usize;
    for (n, line) in text.lines().enumerate() {
        let indent = line.len() - line.trim_start_matches([' ', '-', '?', ':']).len();
        let mut quote = None;
        let mut prev = ' ';
        let mut chars = line.chars().peekable();
        while let Some(c) = chars.next() {
            match (quote, c) {
                (Some('"'), '\\') => {
                    chars.next();
                }
                (Some(q), c) if c == q => {
                    if q == '\'' && chars.peek() == Some(&'\'') {
                        chars.next();
                    } else {
                        quote = None;
                    }
                }
                (Some(_), _) => {}
                (None, '"' | '\'') if depth > 0 || matches!(prev, ' ' | ':' | '-' | ',') => {
                    quote = Some(c)
                }
                (None, '#') if prev.is_whitespace() => break,
                (None, '[' | '{') => {
                    depth += 1;
                    if depth > max {
                        break;
                    }
                }
                (None, ']' | '}') => depth = depth.saturating_sub(1),
                _ => {}
            }
            prev = c;
        }
        if depth > max || indent > 2 * max {
            return Err(format!(
                "nested deeper than {max} levels at line {} (not a file feelforce wrote)",
                n + 1
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ordinary_yaml_passes_and_deep_yaml_names_its_line() {
        let ok = "a: {b: [1, 2, {c: '[[[['}]}  # [[[[[\nd: \"{{{\\\"{{\"\ne: 'it''s [['\n";
        assert!(check_yaml_nesting(ok, 3).is_ok());
        assert!(check_yaml_nesting(ok, 2).is_err());
        let deep = format!("a: 1\nb: {}{}", "[".repeat(200), "]".repeat(200));
        assert!(
            check_yaml_nesting(&deep, 128)
                .unwrap_err()
                .contains("line 2")
        );
        let block: String = (0..300).map(|i| format!("{}a:\n", " ".repeat(i))).collect();
        assert!(
            check_yaml_nesting(&block, 128)
                .unwrap_err()
                .contains("line 258")
        );
        let dashes = format!("{}1\n", "- ".repeat(300));
        assert!(check_yaml_nesting(&dashes, 128).is_err());
    }

    #[test]
    fn a_file_over_the_cap_is_refused_before_it_is_read() {
        let dir = std::env::temp_dir().join(format!("ff-untrusted-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("big.yml");
        std::fs::File::create(&file)
            .unwrap()
            .set_len(1 << 40)
            .unwrap();
        assert!(
            read_capped(&file, 1 << 20)
                .unwrap_err()
                .contains("over 1048576")
        );
        std::fs::write(&file, b"ok").unwrap();
        assert_eq!(read_text_capped(&file, 2).unwrap(), "ok");
        std::fs::write(&file, b"\xff").unwrap();
        assert!(read_text_capped(&file, 2).unwrap_err().contains("UTF-8"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
