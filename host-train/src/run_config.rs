//! The VO configuration and decision policy that a run's options name:
//! `--policy` (a built-in policy or an agent blob path), `--init`, `--set
//! NAME=VALUE` and `--config FILE` overrides (as `rlvo grid-search` writes
//! them). Shared by `rlvo run`, `demo` and `grid-search`.

use std::path::Path;

use vo_core::{Config, InitMode, KeyframeHeuristic};

use crate::agent_policy::{from_policy_arg, PolicyChoice};
use crate::error::{Error, Result};
use crate::runner::BuiltinPolicy;

/// `name=value` overrides from a TOML file: numbers at the top level or in
/// a `[config]` table (other tables and non-numbers are errors).
pub fn read_overrides(path: &Path) -> Result<Vec<String>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let doc: toml::Table = text.parse().map_err(|e: toml::de::Error| {
        Error::InvalidArgument(format!("{}: {}", path.display(), e.message()))
    })?;
    let table = match doc.get("config") {
        Some(toml::Value::Table(t)) => t.clone(),
        Some(_) => {
            return Err(Error::InvalidArgument(format!(
                "{}: `config` must be a table",
                path.display()
            )))
        }
        None => doc,
    };
    table
        .iter()
        .map(|(k, v)| match v {
            toml::Value::Float(x) => Ok(format!("{k}={x}")),
            toml::Value::Integer(x) => Ok(format!("{k}={x}")),
            toml::Value::Boolean(b) => Ok(format!("{k}={}", *b as u8)),
            _ => Err(Error::InvalidArgument(format!(
                "{}: `{k}` must be a number",
                path.display()
            ))),
        })
        .collect()
}

/// `--config FILE` overrides followed by the `--set` ones.
pub fn overrides(config: Option<&Path>, set: &[String]) -> Result<Vec<String>> {
    let mut all = match config {
        Some(p) => read_overrides(p)?,
        None => Vec::new(),
    };
    all.extend_from_slice(set);
    Ok(all)
}

/// The configuration and policy a `--policy` / `--init` / `--set` choice means.
pub fn config_and_policy(
    policy: &str,
    init: &str,
    set: &[String],
) -> Result<(Config, BuiltinPolicy)> {
    let mut cfg = Config::default();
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
    for kv in set {
        let (k, v) = kv.split_once('=').ok_or_else(|| {
            Error::InvalidArgument(format!("--set expects NAME=VALUE, got `{kv}`"))
        })?;
        let x: f64 = v
            .parse()
            .map_err(|_| Error::InvalidArgument(format!("--set {k}: `{v}` is not a number")))?;
        cfg.set(k, x).map_err(|_| {
            Error::InvalidArgument(format!("--set {k}={v}: unknown name or bad value"))
        })?;
    }
    Ok((cfg, p))
}

/// The configuration and policy of a `--policy` that may also be an agent
/// blob path (the agent decides agent steps; the SVO heuristic the others).
pub fn config_and_choice(
    policy: &str,
    init: &str,
    set: &[String],
) -> Result<(Config, PolicyChoice)> {
    match from_policy_arg(policy)? {
        Some(agent) => {
            let (cfg, _) = config_and_policy("heuristic-svo", init, set)?;
            Ok((cfg, PolicyChoice::Agent(agent)))
        }
        None => {
            let (cfg, p) = config_and_policy(policy, init, set)?;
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
