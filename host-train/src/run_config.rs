//! The VO configuration and decision policy that a run's options name:
//! `--policy` (a built-in policy or an agent blob path), `--init`, `--set
//! NAME=VALUE` and `--config FILE` overrides (as `rlvo grid-search` writes
//! them). Shared by `rlvo run`, `demo` and `grid-search`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Serialize;
use vo_core::{Config, ConfigError, InitMode, KeyframeHeuristic};

use crate::agent_policy::{from_policy_arg, PolicyChoice};
use crate::error::{Error, Result};
use crate::runner::BuiltinPolicy;

/// Where a configuration override came from, so an error can name it.
#[derive(Clone, Debug, PartialEq)]
pub enum Origin {
    /// A `--set NAME=VALUE` flag.
    Flag,
    /// A `--config` TOML file, at a 1-based line.
    File {
        /// The file.
        path: PathBuf,
        /// 1-based line of the key.
        line: usize,
    },
}

/// One VO configuration override, `name=value`, and where it came from.
/// Serialises (and displays) as `name=value`, as `--set` takes it.
#[derive(Clone, Debug, PartialEq)]
pub struct Override {
    /// The field name (`vo_core::Config::FIELDS`).
    pub name: String,
    /// The value as written.
    pub value: String,
    /// The flag or file line it came from.
    pub origin: Origin,
}

impl Override {
    /// A `--set NAME=VALUE` flag's override.
    pub fn from_flag(kv: &str) -> Result<Self> {
        let (name, value) = kv.split_once('=').ok_or_else(|| Error::Setting {
            at: format!("--set {kv}"),
            msg: "expected NAME=VALUE".into(),
        })?;
        Ok(Override {
            name: name.to_string(),
            value: value.to_string(),
            origin: Origin::Flag,
        })
    }

    /// An [`Error::Setting`] for this override: `--set NAME=VALUE: msg`
    /// or `FILE:LINE: NAME = VALUE: msg`.
    pub fn error(&self, msg: impl std::fmt::Display) -> Error {
        let at = match &self.origin {
            Origin::Flag => format!("--set {}={}", self.name, self.value),
            Origin::File { path, line } => {
                format!("{}:{line}: {} = {}", path.display(), self.name, self.value)
            }
        };
        Error::Setting {
            at,
            msg: msg.to_string(),
        }
    }

    /// Apply it to `cfg`: the error names the flag or file line, the
    /// field, the value and what the field accepts.
    pub fn apply(&self, cfg: &mut Config) -> Result<()> {
        let x: f64 = self.value.parse().map_err(|_| self.error("not a number"))?;
        cfg.set(&self.name, x).map_err(|e| match e {
            ConfigError::UnknownName => self.error(format_args!(
                "unknown VO configuration name (known: {})",
                Config::FIELDS.join(", ")
            )),
            ConfigError::OutOfRange { allowed, .. } => {
                self.error(format_args!("must be {allowed}"))
            }
        })
    }
}

impl std::fmt::Display for Override {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}={}", self.name, self.value)
    }
}

impl Serialize for Override {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

/// The overrides as `name=value` words joined by spaces (as `--set` takes
/// them).
pub fn joined(set: &[Override]) -> String {
    set.iter()
        .map(ToString::to_string)
        .collect::<Vec<_>>()
        .join(" ")
}

/// The 1-based line of byte `offset` in `text`.
fn line_of(text: &str, offset: usize) -> usize {
    text.as_bytes()[..offset.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// Overrides from a TOML file: numbers (or booleans, as 0 / 1) at the top
/// level or in a `[config]` table (other tables and non-numbers are errors
/// naming the file and line), in key order.
pub fn read_overrides(path: &Path) -> Result<Vec<Override>> {
    type Spanned = toml::Spanned<toml::Value>;
    #[derive(serde::Deserialize)]
    struct Nested {
        config: BTreeMap<String, Spanned>,
    }
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let syntax = |e: toml::de::Error| {
        let line = e.span().map_or(0, |s| line_of(&text, s.start));
        Error::malformed(path, line, e.message())
    };
    let top: BTreeMap<String, Spanned> = toml::from_str(&text).map_err(syntax)?;
    let table = match top.get("config") {
        Some(v) if v.get_ref().is_table() => {
            toml::from_str::<Nested>(&text).map_err(syntax)?.config
        }
        Some(v) => {
            return Err(Error::malformed(
                path,
                line_of(&text, v.span().start),
                "`config` must be a table",
            ))
        }
        None => top,
    };
    table
        .iter()
        .map(|(k, v)| {
            let line = line_of(&text, v.span().start);
            let value = match v.get_ref() {
                toml::Value::Float(x) => x.to_string(),
                toml::Value::Integer(x) => x.to_string(),
                toml::Value::Boolean(b) => (*b as u8).to_string(),
                _ => {
                    return Err(Error::malformed(
                        path,
                        line,
                        format!("`{k}` must be a number"),
                    ))
                }
            };
            Ok(Override {
                name: k.clone(),
                value,
                origin: Origin::File {
                    path: path.to_path_buf(),
                    line,
                },
            })
        })
        .collect()
}

/// `--config FILE` overrides followed by the `--set` ones, each knowing
/// where it came from.
pub fn overrides(config: Option<&Path>, set: &[String]) -> Result<Vec<Override>> {
    let mut all = match config {
        Some(p) => read_overrides(p)?,
        None => Vec::new(),
    };
    for kv in set {
        all.push(Override::from_flag(kv)?);
    }
    Ok(all)
}

/// The configuration and policy a `--policy` / `--init` / `--set` choice means,
/// on the defaults.
pub fn config_and_policy(
    policy: &str,
    init: &str,
    set: &[Override],
) -> Result<(Config, BuiltinPolicy)> {
    config_and_policy_on(Config::default(), policy, init, set)
}

/// [`config_and_policy`] on `base` (e.g. [`Config::for_image`]) instead of
/// the defaults.
pub fn config_and_policy_on(
    base: Config,
    policy: &str,
    init: &str,
    set: &[Override],
) -> Result<(Config, BuiltinPolicy)> {
    let mut cfg = base;
    let p = match policy {
        "heuristic-svo" => BuiltinPolicy::Heuristic,
        "heuristic-dso" => {
            cfg.heuristic = KeyframeHeuristic::Dso;
            BuiltinPolicy::Heuristic
        }
        "always" => BuiltinPolicy::Always,
        "never" => BuiltinPolicy::Never,
        other => {
            return Err(Error::InvalidArgument(format!(
                "unknown policy `{other}` (heuristic-svo, heuristic-dso, always, never, or an \
                 agent blob path)"
            )))
        }
    };
    cfg.init = match init {
        "gt" => InitMode::GroundTruth,
        "own" => InitMode::TwoView,
        other => {
            return Err(Error::InvalidArgument(format!(
                "unknown init `{other}` (gt, own)"
            )))
        }
    };
    for o in set {
        o.apply(&mut cfg)?;
    }
    Ok((cfg, p))
}

/// The configuration and policy of a `--policy` that may also be an agent
/// blob path (the agent decides agent steps; the SVO heuristic the others).
pub fn config_and_choice(
    policy: &str,
    init: &str,
    set: &[Override],
) -> Result<(Config, PolicyChoice)> {
    config_and_choice_on(Config::default(), policy, init, set)
}

/// [`config_and_choice`] on `base` instead of the defaults.
pub fn config_and_choice_on(
    base: Config,
    policy: &str,
    init: &str,
    set: &[Override],
) -> Result<(Config, PolicyChoice)> {
    match from_policy_arg(policy)? {
        Some(agent) => {
            let (cfg, _) = config_and_policy_on(base, "heuristic-svo", init, set)?;
            Ok((cfg, PolicyChoice::Agent(agent)))
        }
        None => {
            let (cfg, p) = config_and_policy_on(base, policy, init, set)?;
            Ok((cfg, PolicyChoice::Builtin(p)))
        }
    }
}

/// A file-name-safe label of a `--policy` value (a blob's file stem).
pub fn policy_label(policy: &str) -> String {
    let path = Path::new(policy);
    if policy.contains(['/', '\\', '.']) {
        if let Some(stem) = path.file_stem() {
            return stem.to_string_lossy().into_owned();
        }
    }
    policy.to_string()
}
