//! Dotted-path overrides of scenario keys ([`Override`], `plant.mass_kg=60`) and removals
//! ([`Edit::Unset`], `--unset reference.start_s`), applied to the TOML table before validation so
//! they are type-checked and validated like the file; TOML parsing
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

/// A change to a scenario's table: set a key ([`Override`]) or remove one, so that it takes its
/// default or another key can take its place (switching `reference.kind`, or Q for P). Removals
/// apply before every set ([`order_edits`]), so `--unset amfc.q11 --set amfc.p=...` works in
/// either order on the command line.
#[derive(Debug, Clone, PartialEq)]
pub enum Edit {
    /// Set a dotted key to a value.
    Set(Override),
    /// Remove a dotted key (a value or a whole table) from the scenario as written.
    Unset(String),
}

impl From<Override> for Edit {
    fn from(o: Override) -> Self {
        Edit::Set(o)
    }
}

impl Edit {
    /// The dotted key the edit changes.
    pub fn path(&self) -> &str {
        match self {
            Edit::Set(o) => &o.path,
            Edit::Unset(path) => path,
        }
    }

    /// `--unset KEY`: a dotted key to remove.
    pub fn unset(path: &str) -> Result<Self> {
        let path = path.trim();
        if path.is_empty() || path.split('.').any(|p| p.trim().is_empty()) {
            return Err(Error::parse(format!(
                "unset {path:?}: the key must be a dotted path like reference.start_s"
            )));
        }
        Ok(Edit::Unset(path.to_string()))
    }
}

/// `edits` with every removal first, each group in its given order.
pub fn order_edits(edits: &[Edit]) -> Vec<&Edit> {
    let (unsets, sets): (Vec<&Edit>, Vec<&Edit>) =
        edits.iter().partition(|e| matches!(e, Edit::Unset(_)));
    unsets.into_iter().chain(sets).collect()
}

pub(super) fn apply_edit(table: &mut toml::Table, edit: &Edit) -> Result<()> {
    match edit {
        Edit::Set(o) => apply_override(table, o),
        Edit::Unset(path) => remove_key(table, path),
    }
}

fn remove_key(table: &mut toml::Table, path: &str) -> Result<()> {
    let parts: Vec<&str> = path.split('.').map(str::trim).collect();
    let (last, parents) = parts.split_last().expect("Edit::unset checks the path");
    let not_set = || {
        Error::parse(format!(
            "unset {path}: the scenario does not set this key (a key that is not set takes its default)"
        ))
    };
    let mut current = table;
    for (i, part) in parents.iter().enumerate() {
        current = match current.get_mut(*part) {
            Some(Value::Table(t)) => t,
            Some(_) => {
                return Err(Error::parse(format!(
                    "unset {path}: {} is a value, not a table",
                    parts[..=i].join(".")
                )))
            }
            None => return Err(not_set()),
        };
    }
    current.remove(*last).map(|_| ()).ok_or_else(not_set)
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
