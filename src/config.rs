//! Loading the rig configuration ([`RigParams`] and the `[rig]` table): the bundled default
//! (`config/rig.toml`), an optional file that replaces it, `--set key=value` overrides, and a
//! Table 4 case applied on top.
//!
//! Every failure names what is wrong: the file and line for syntax, the dotted key for unknown
//! keys, bad override values and out-of-range values.

use std::path::Path;

use serde::Deserialize;

use crate::model::params::RangeError;
use crate::rig_params::RigParams;

/// The default rig, compiled in so the binary runs without any file.
pub const DEFAULT_CONFIG_TOML: &str = include_str!("../config/rig.toml");

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read config file {path}")]
    Read { path: String, source: std::io::Error },
    #[error("config {origin}: {message}")]
    Invalid { origin: String, message: String },
    #[error("--set {assignment}: expected key=value")]
    BadAssignment { assignment: String },
    #[error("--set {key}: unknown config key (no `{missing}` in `{parent}`)")]
    UnknownKey { key: String, missing: String, parent: String },
    #[error("--set {key}={value}: {reason}")]
    BadValue { key: String, value: String, reason: String },
    #[error(transparent)]
    Range(#[from] RangeError),
    #[error("config {origin}: {source}")]
    Rig { origin: String, source: crate::rig::RigConfigError },
    #[error("unknown case `{name}`; known cases: {known}")]
    UnknownCase { name: String, known: String },
}

/// Parses TOML text into a validated rig; `origin` names the source in error messages. The
/// `[rig]` table (the virtual rig's actuators, sensors and loop) is left for [`load_rig`].
pub fn parse(text: &str, origin: &str, overrides: &[String]) -> Result<RigParams, ConfigError> {
    parse_with_rig(text, origin, overrides).map(|(p, _)| p)
}

fn parse_with_rig(
    text: &str,
    origin: &str,
    overrides: &[String],
) -> Result<(RigParams, Option<toml::Value>), ConfigError> {
    let mut table: toml::Table = text.parse().map_err(|e: toml::de::Error| ConfigError::Invalid {
        origin: origin.into(),
        message: e.to_string(),
    })?;
    for a in overrides {
        apply_override(&mut table, a)?;
    }
    let rig = table.remove("rig");
    let params = RigParams::deserialize(toml::Value::Table(table))
        .map_err(|e| ConfigError::Invalid { origin: origin.into(), message: e.to_string() })?;
    params.validate()?;
    Ok((params, rig))
}

/// Loads the physics and the virtual rig's `[rig]` table from `path` (or the bundled default).
pub fn load_rig(
    path: Option<&Path>,
    overrides: &[String],
) -> Result<(RigParams, crate::rig::RigConfig), ConfigError> {
    let (text, origin) = match path {
        Some(p) => (
            std::fs::read_to_string(p)
                .map_err(|source| ConfigError::Read { path: p.display().to_string(), source })?,
            p.display().to_string(),
        ),
        None => (DEFAULT_CONFIG_TOML.to_string(), "bundled config/rig.toml".to_string()),
    };
    parse_rig(&text, &origin, overrides)
}

/// The physics and the `[rig]` table from a config text (a file's, or the one a rig's
/// `describe` carries), `origin` naming it in errors.
pub fn parse_rig(
    text: &str,
    origin: &str,
    overrides: &[String],
) -> Result<(RigParams, crate::rig::RigConfig), ConfigError> {
    let origin = origin.to_string();
    let (params, rig) = parse_with_rig(text, &origin, overrides)?;
    let rig = rig.ok_or_else(|| ConfigError::Invalid {
        origin: origin.clone(),
        message: "missing table `rig`".into(),
    })?;
    let cfg = crate::rig::RigConfig::deserialize(rig)
        .map_err(|e| ConfigError::Invalid { origin: format!("{origin} [rig]"), message: e.to_string() })?;
    cfg.validate().map_err(|source| ConfigError::Rig { origin, source })?;
    Ok((params, cfg))
}

/// Loads `path` (or the bundled default) and applies the overrides.
pub fn load(path: Option<&Path>, overrides: &[String]) -> Result<RigParams, ConfigError> {
    match path {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .map_err(|source| ConfigError::Read { path: p.display().to_string(), source })?;
            parse(&text, &p.display().to_string(), overrides)
        }
        None => parse(DEFAULT_CONFIG_TOML, "bundled config/rig.toml", overrides),
    }
}

/// The rig with Table 4 case `name` applied, then `overrides` again: a `--set` always wins over
/// the case (`--case I-3 --set contact.mu_dynamic=0.25` runs I-3 with μd = 0.25).
pub fn with_case(params: &RigParams, name: &str, overrides: &[String]) -> Result<RigParams, ConfigError> {
    let case = params.cases.get(name).ok_or_else(|| ConfigError::UnknownCase {
        name: name.into(),
        known: params.cases.keys().cloned().collect::<Vec<_>>().join(", "),
    })?;
    let mut p = params.clone();
    p.apply_case(case);
    if !overrides.is_empty() {
        let origin = format!("case {name}");
        let mut table = toml::Table::try_from(&p)
            .map_err(|e| ConfigError::Invalid { origin: origin.clone(), message: e.to_string() })?;
        // `rig.…` keys belong to the virtual rig's table, not to the drop physics.
        for a in overrides.iter().filter(|a| !a.trim_start().starts_with("rig.")) {
            apply_override(&mut table, a)?;
        }
        p = RigParams::deserialize(toml::Value::Table(table))
            .map_err(|e| ConfigError::Invalid { origin, message: e.to_string() })?;
    }
    p.validate()?;
    Ok(p)
}

/// Applies `a.b.c=value` to the table; the key must already exist, and the value keeps its type
/// (an integer is accepted where a float stands).
fn apply_override(table: &mut toml::Table, assignment: &str) -> Result<(), ConfigError> {
    let (key, raw) = assignment
        .split_once('=')
        .ok_or_else(|| ConfigError::BadAssignment { assignment: assignment.into() })?;
    let key = key.trim();
    let raw = raw.trim();
    let parts: Vec<&str> = key.split('.').collect();
    let mut cur = table;
    let mut parent = String::from("<root>");
    for (i, part) in parts.iter().enumerate() {
        let last = i + 1 == parts.len();
        let entry = cur.get_mut(*part).ok_or_else(|| ConfigError::UnknownKey {
            key: key.into(),
            missing: (*part).into(),
            parent: parent.clone(),
        })?;
        if last {
            let parsed: toml::Value = format!("v = {raw}")
                .parse::<toml::Table>()
                .ok()
                .and_then(|mut t| t.remove("v"))
                .unwrap_or_else(|| toml::Value::String(raw.into()));
            let new = match (&*entry, parsed) {
                (toml::Value::Float(_), toml::Value::Integer(n)) => toml::Value::Float(n as f64),
                (old, new) if std::mem::discriminant(old) == std::mem::discriminant(&new) => new,
                (old, new) => {
                    return Err(ConfigError::BadValue {
                        key: key.into(),
                        value: raw.into(),
                        reason: format!("expected a {}, got a {}", old.type_str(), new.type_str()),
                    })
                }
            };
            *entry = new;
            return Ok(());
        }
        parent = parts[..=i].join(".");
        cur = entry.as_table_mut().ok_or_else(|| ConfigError::BadValue {
            key: key.into(),
            value: raw.into(),
            reason: format!("`{parent}` is a value, not a table"),
        })?;
    }
    Err(ConfigError::BadAssignment { assignment: assignment.into() })
}
