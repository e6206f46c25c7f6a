//! Dotted-path overrides of scenario keys ([`Override`], `plant.mass_kg=60`), applied to the TOML
//! table before validation so they are type-checked and validated like the file; TOML parsing
//! with the line and column of a syntax error; and [`describe_error`], the one way an error is
//! shown to a user (the CLI and Python both print it).

use super::Value;
use crate::error::{Error, Result};

/// A dotted-path override of one scenario key.
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    /// Dotted key, as in the file (`plant.mass_kg`).
    pub path: String,
    /// The new value.
    pub value: Value,
}

impl Override {
    /// Parses `key.path=value`. The value is read as a TOML value (`60`, `1e-3`, `inf`, `true`,
    /// `"held"`, `["model", "pid"]`); anything that is not one is taken as a string, so the
    /// scenario's own type check reports it.
    pub fn parse(assignment: &str) -> Result<Self> {
        let (path, raw) = assignment.split_once('=').ok_or_else(|| {
            Error::parse(format!("override {assignment:?} must be key.path=value"))
        })?;
        let path = path.trim();
        if path.is_empty() || path.split('.').any(|p| p.trim().is_empty()) {
            return Err(Error::parse(format!(
                "override {assignment:?}: the key must be a dotted path like plant.mass_kg"
            )));
        }
        let raw = raw.trim();
        let value = format!("v = {raw}")
            .parse::<toml::Table>()
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| Value::String(raw.to_string()));
        Ok(Override {
            path: path.to_string(),
            value,
        })
    }
}

/// Parses TOML text into a table; a syntax error gives its 1-based line and column.
pub(super) fn parse_table(text: &str) -> Result<toml::Table> {
    text.parse::<toml::Table>().map_err(|e| {
        let (line, column) = match e.span() {
            Some(span) => {
                let (l, c) = line_column(text, span.start);
                (Some(l), Some(c))
            }
            None => (None, None),
        };
        Error::Parse {
            line,
            column,
            message: e.message().trim().to_string(),
        }
    })
}

/// 1-based line and column (in characters) of byte `offset` in `text`.
pub(crate) fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, before[line_start..].chars().count() + 1)
}

pub(super) fn apply_override(table: &mut toml::Table, o: &Override) -> Result<()> {
    let parts: Vec<&str> = o.path.split('.').map(str::trim).collect();
    let (last, parents) = parts
        .split_last()
        .expect("Override::parse guarantees a non-empty path");
    let mut current = table;
    for (i, part) in parents.iter().enumerate() {
        let entry = current
            .entry(part.to_string())
            .or_insert_with(|| Value::Table(toml::Table::new()));
        current = match entry {
            Value::Table(t) => t,
            _ => {
                return Err(Error::parse(format!(
                    "override {}: {} is a value, not a table",
                    o.path,
                    parts[..=i].join(".")
                )))
            }
        };
    }
    current.insert(last.to_string(), o.value.clone());
    Ok(())
}

/// Formats an error for a user, naming the file: `path:line:column: message` for a syntax error,
/// `path: message` otherwise. The CLI and Python both print this.
pub fn describe_error(origin: &str, err: &Error) -> String {
    match err {
        Error::Parse {
            line: Some(l),
            column: Some(c),
            message,
        } => format!("{origin}:{l}:{c}: {message}"),
        other => format!("{origin}: {other}"),
    }
}
