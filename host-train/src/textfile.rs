//! Line-oriented parsing shared by the trajectory and dataset readers.
//!
//! All readers follow the same rules: `#` starts a comment line, blank lines
//! are skipped, fields are separated by whitespace or commas, and line numbers
//! in errors are 1-based and count every physical line.

use std::path::Path;

use crate::error::{Error, Result};

/// Read a whole text file; a missing file becomes [`Error::Io`] naming it.
pub(crate) fn read_to_string(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| Error::io(path, e))
}

/// The data lines of `text`: `(1-based line number, fields)`, comments and
/// blank lines left out.
pub(crate) fn data_lines(text: &str) -> impl Iterator<Item = (usize, Vec<&str>)> {
    text.lines().enumerate().filter_map(|(i, l)| {
        let l = l.trim();
        if l.is_empty() || l.starts_with('#') || l.starts_with('%') {
            None
        } else {
            let fields: Vec<&str> = l
                .split(|c: char| c.is_whitespace() || c == ',')
                .filter(|f| !f.is_empty())
                .collect();
            Some((i + 1, fields))
        }
    })
}

/// Parse one field as a finite `f64`.
pub(crate) fn parse_f64(path: &Path, line: usize, field: &str) -> Result<f64> {
    let v: f64 = field
        .parse()
        .map_err(|_| Error::malformed(path, line, format!("`{field}` is not a number")))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Error::NonFinite {
            path: path.to_path_buf(),
            line,
        })
    }
}

/// Parse exactly `n` fields as finite numbers ([`Error::ColumnCount`] otherwise).
pub(crate) fn parse_exact(path: &Path, line: usize, fields: &[&str], n: usize) -> Result<Vec<f64>> {
    if fields.len() != n {
        return Err(Error::ColumnCount {
            path: path.to_path_buf(),
            line,
            expected: n,
            found: fields.len(),
        });
    }
    fields.iter().map(|f| parse_f64(path, line, f)).collect()
}

/// Parse an integer nanosecond timestamp into seconds, keeping sub-microsecond
/// precision (splitting seconds and nanoseconds before the conversion).
pub(crate) fn parse_ns(path: &Path, line: usize, field: &str) -> Result<f64> {
    let ns: u64 = field.parse().map_err(|_| {
        Error::malformed(
            path,
            line,
            format!("`{field}` is not an integer nanosecond timestamp"),
        )
    })?;
    Ok((ns / 1_000_000_000) as f64 + (ns % 1_000_000_000) as f64 * 1e-9)
}

/// Tracks that timestamps strictly increase.
pub(crate) struct Monotonic {
    previous: Option<f64>,
}

impl Monotonic {
    /// A fresh checker.
    pub(crate) fn new() -> Self {
        Self { previous: None }
    }

    /// Accept `stamp` if it is greater than the previous one.
    pub(crate) fn check(&mut self, path: &Path, line: usize, stamp: f64) -> Result<()> {
        if let Some(previous) = self.previous {
            if stamp <= previous {
                return Err(Error::NonMonotonicTimestamp {
                    path: path.to_path_buf(),
                    line,
                    previous,
                    stamp,
                });
            }
        }
        self.previous = Some(stamp);
        Ok(())
    }
}
