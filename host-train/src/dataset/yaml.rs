//! A small, forgiving reader for the flat YAML of EuRoC `sensor.yaml` files.
//!
//! Only what those files use: top-level `key: value` pairs whose value may
//! continue on indented lines (`T_BS:` with `cols`, `rows`, `data: [...]`
//! over several lines), flow lists `[a, b, c]`, `#` comments and the OpenCV
//! `%YAML:1.0` header. A full YAML parser would be a dependency for four keys.

use std::path::Path;

use crate::error::{Error, Result};
use crate::textfile::parse_f64;

/// One top-level entry: key, value text (continuation lines joined), line.
struct Entry {
    key: String,
    value: String,
    line: usize,
}

/// The top-level entries of a YAML file.
pub(crate) struct FlatYaml {
    entries: Vec<Entry>,
}

impl FlatYaml {
    /// Split `text` into top-level entries.
    pub(crate) fn parse(text: &str) -> Self {
        let mut entries: Vec<Entry> = Vec::new();
        for (i, raw) in text.lines().enumerate() {
            let line = match raw.find('#') {
                Some(p) => &raw[..p],
                None => raw,
            };
            if line.trim().is_empty() || line.starts_with('%') || line.starts_with("---") {
                continue;
            }
            let indented = line.starts_with(' ') || line.starts_with('\t');
            match (indented, line.find(':'), entries.last_mut()) {
                (true, _, Some(last)) => {
                    last.value.push(' ');
                    last.value.push_str(line.trim());
                }
                (false, Some(p), _) => entries.push(Entry {
                    key: line[..p].trim().to_string(),
                    value: line[p + 1..].trim().to_string(),
                    line: i + 1,
                }),
                // a stray line without a key: ignored, as YAML readers do for
                // the parts of these files we do not use
                _ => {}
            }
        }
        Self { entries }
    }

    fn entry(&self, path: &Path, key: &str) -> Result<&Entry> {
        self.entries
            .iter()
            .find(|e| e.key == key)
            .ok_or_else(|| Error::malformed(path, 0, format!("missing key `{key}`")))
    }

    /// The scalar text of `key` (quotes removed).
    pub(crate) fn string(&self, path: &Path, key: &str) -> Result<String> {
        let e = self.entry(path, key)?;
        Ok(e.value.trim_matches(|c| c == '"' || c == '\'').to_string())
    }

    /// The 1-based line of `key` (0 when absent).
    pub(crate) fn line_of(&self, key: &str) -> usize {
        self.entries
            .iter()
            .find(|e| e.key == key)
            .map_or(0, |e| e.line)
    }

    /// True when `key` is present.
    pub(crate) fn has(&self, key: &str) -> bool {
        self.entries.iter().any(|e| e.key == key)
    }

    /// The numbers of the flow list of `key`; with `sub`, the list after
    /// `sub:` inside the value (e.g. `T_BS` -> `data`).
    pub(crate) fn numbers(&self, path: &Path, key: &str, sub: Option<&str>) -> Result<Vec<f64>> {
        let e = self.entry(path, key)?;
        let mut v = e.value.as_str();
        if let Some(sub) = sub {
            let pat = format!("{sub}:");
            let p = v
                .find(&pat)
                .ok_or_else(|| Error::malformed(path, e.line, format!("`{key}` has no `{sub}`")))?;
            v = &v[p + pat.len()..];
        }
        let (open, close) = match (v.find('['), v.find(']')) {
            (Some(o), Some(c)) if o < c => (o, c),
            _ => {
                return Err(Error::malformed(
                    path,
                    e.line,
                    format!("`{key}` is not a list `[...]`"),
                ))
            }
        };
        v[open + 1..close]
            .split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(|s| parse_f64(path, e.line, s))
            .collect()
    }

    /// Like [`FlatYaml::numbers`] but requiring exactly `n` values.
    pub(crate) fn numbers_n(
        &self,
        path: &Path,
        key: &str,
        sub: Option<&str>,
        n: usize,
    ) -> Result<Vec<f64>> {
        self.numbers_of_len(path, key, sub, &[n])
    }

    /// [`FlatYaml::numbers`] with one of the lengths `ns` (the error names
    /// the first).
    pub(crate) fn numbers_of_len(
        &self,
        path: &Path,
        key: &str,
        sub: Option<&str>,
        ns: &[usize],
    ) -> Result<Vec<f64>> {
        let v = self.numbers(path, key, sub)?;
        if !ns.contains(&v.len()) {
            return Err(Error::ColumnCount {
                path: path.to_path_buf(),
                line: self.entry(path, key)?.line,
                expected: ns.first().copied().unwrap_or(0),
                found: v.len(),
            });
        }
        Ok(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SENSOR: &str = "%YAML:1.0\n# c\nsensor_type: camera\nT_BS:\n  cols: 4\n  rows: 4\n  data: [1.0, 0.0, 0.0, 0.5,\n    0.0, 1.0, 0.0, 0.0,\n     0.0, 0.0, 1.0, 0.0,\n 0.0, 0.0, 0.0, 1.0]\nresolution: [752, 480]\nintrinsics: [458.6, 457.2, 367.2, 248.3] #fu, fv, cu, cv\ncamera_model: \"pinhole\"\n";

    #[test]
    fn reads_multiline_lists_and_scalars() {
        let p = Path::new("s.yaml");
        let y = FlatYaml::parse(SENSOR);
        let t = y.numbers_n(p, "T_BS", Some("data"), 16).unwrap();
        assert_eq!(t[3], 0.5);
        assert_eq!(t[15], 1.0);
        assert_eq!(
            y.numbers(p, "resolution", None).unwrap(),
            vec![752.0, 480.0]
        );
        assert_eq!(y.numbers(p, "intrinsics", None).unwrap()[3], 248.3);
        assert_eq!(y.string(p, "camera_model").unwrap(), "pinhole");
        assert!(y.has("sensor_type") && !y.has("rate_hz"));
    }

    #[test]
    fn bad_yaml_gives_typed_errors() {
        let p = Path::new("s.yaml");
        let y = FlatYaml::parse("intrinsics: [1, 2, x, 4]\nresolution: 752 480\n");
        assert!(matches!(
            y.numbers(p, "intrinsics", None),
            Err(Error::Malformed { line: 1, .. })
        ));
        assert!(matches!(
            y.numbers(p, "resolution", None),
            Err(Error::Malformed { line: 2, .. })
        ));
        assert!(matches!(
            y.numbers_n(p, "intrinsics", None, 3),
            Err(Error::Malformed { .. })
        ));
        assert!(y.string(p, "T_BS").is_err());
        let y = FlatYaml::parse("intrinsics: [1, 2, 3]\n");
        assert!(matches!(
            y.numbers_n(p, "intrinsics", None, 4),
            Err(Error::ColumnCount { found: 3, .. })
        ));
    }
}
