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
            Error::parse(format!(
                "override {} must be key.path=value",
                crate::echo::quoted(assignment)
            ))
        })?;
        let path = path.trim();
        if path.is_empty() || path.split('.').any(|p| p.trim().is_empty()) {
            return Err(Error::parse(format!(
                "override {}: the key must be a dotted path like plant.mass_kg",
                crate::echo::quoted(assignment)
            )));
        }
        let raw = raw.trim();
        let value = match format!("v = {raw}").parse::<toml::Table>() {
            Ok(mut t) => t.remove("v"),
            // A number too large for an f64 is said so, as in a file (not "invalid type: string").
            Err(e) if is_float_overflow(&e) || is_integer_overflow(&e) => {
                let at = e.span().map_or(0, |s| s.start.saturating_sub(4));
                let literal = number_at(raw, at);
                return Err(Error::parse(overflow_message(
                    path,
                    &literal,
                    literal == raw,
                )));
            }
            Err(_) => None,
        }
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
                "unset {}: the key must be a dotted path like reference.start_s",
                crate::echo::quoted(path)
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
            "unset {}: the scenario does not set this key (a key that is not set takes its default)",
            crate::echo::clip(path)
        ))
    };
    let mut current = table;
    for (i, part) in parents.iter().enumerate() {
        current = match current.get_mut(*part) {
            Some(Value::Table(t)) => t,
            Some(_) => {
                return Err(Error::parse(format!(
                    "unset {}: {} is a value, not a table",
                    crate::echo::clip(path),
                    crate::echo::clip(&parts[..=i].join("."))
                )))
            }
            None => return Err(not_set()),
        };
    }
    current.remove(*last).map(|_| ()).ok_or_else(not_set)
}

/// Parses TOML text into a table (a scenario or a sweep file); a syntax error gives its 1-based
/// line and column. A duplicate key is named with its dotted path and the line that set it
/// first, and a number too large for an f64 with its key (toml says only "duplicate key" and
/// "floating-point number overflowed").
pub(crate) fn parse_table(text: &str) -> Result<toml::Table> {
    text.parse::<toml::Table>().map_err(|e| {
        let (line, column) = match e.span() {
            Some(span) => {
                let (l, c) = line_column(text, span.start);
                (Some(l), Some(c))
            }
            None => (None, None),
        };
        let mut message = e.message().trim().to_string();
        if let Some(span) = e.span() {
            if message == "duplicate key" {
                message = duplicate_key_message(text, span.start);
            } else if is_float_overflow(&e) || is_integer_overflow(&e) {
                let literal = number_at(text, span.start);
                let whole = value_at(text, span.start).is_some_and(|v| v == literal);
                message = match dotted_key_at(text, span.start) {
                    Some(key) => overflow_message(&key, &literal, whole),
                    None => format!("{} {}", crate::echo::clip(&literal), beyond(&literal)),
                };
            }
        }
        Error::Parse {
            line,
            column,
            message,
        }
    })
}

fn is_float_overflow(e: &toml::de::Error) -> bool {
    e.message().contains("floating-point number overflowed")
}

/// An integer literal beyond TOML's 64-bit signed integers (toml says "u64 value was too
/// large", or "invalid type: integer ... as i128").
fn is_integer_overflow(e: &toml::de::Error) -> bool {
    let m = e.message();
    m.contains("u64 value was too large")
        || (m.contains("invalid type: integer") && m.contains("as i128"))
}

/// `is beyond the largest finite number (1.8e308)`, or the most negative for a negative literal;
/// for an integer literal, the 64-bit bounds of TOML integers.
fn beyond(literal: &str) -> &'static str {
    let integer = literal
        .trim_start_matches(['-', '+'])
        .chars()
        .all(|c| c.is_ascii_digit() || c == '_');
    match (integer, literal.starts_with('-')) {
        (true, true) => {
            "is beyond the most negative TOML integer (-9223372036854775808: TOML integers are 64-bit signed)"
        }
        (true, false) => {
            "is beyond the largest TOML integer (9223372036854775807: TOML integers are 64-bit signed)"
        }
        (false, true) => "is beyond the most negative finite number (-1.8e308)",
        (false, false) => "is beyond the largest finite number (1.8e308)",
    }
}

/// A serde message about an unsigned integer key (`invalid value: integer `-1`, expected u64`,
/// `invalid type: floating point `1.5`, expected u64`) said with the range TOML can give it,
/// and a value where a table belongs (`expected struct PlantFile`) as `expected a table`: not
/// Rust's type names. Other messages as they are.
pub(crate) fn range_message(message: &str) -> String {
    let bounds = [
        (
            "u64",
            "9223372036854775807 (TOML integers are 64-bit signed)",
        ),
        (
            "usize",
            "9223372036854775807 (TOML integers are 64-bit signed)",
        ),
        ("u32", "4294967295"),
        ("u16", "65535"),
        ("u8", "255"),
    ];
    let Some((what, ty)) = message.rsplit_once(", expected ") else {
        return message.to_string();
    };
    // A key that holds a table (`[plant]`) given a value: say so, not the Rust type's name.
    if ty.starts_with("struct ") {
        return format!("{what}, expected a table");
    }
    let Some((_, max)) = bounds.iter().find(|(t, _)| *t == ty) else {
        return message.to_string();
    };
    let got = match what.strip_prefix("invalid value: integer `") {
        Some(value) => value.trim_end_matches('`').to_string(),
        None => what
            .strip_prefix("invalid type: ")
            .unwrap_or(what)
            .to_string(),
    };
    format!("must be an integer in 0 ..= {max} (got {got})")
}

/// `plant.mass_kg = 1e400 is beyond ...` when the literal is the key's whole value,
/// `amfc.p: 1e400 is beyond ...` when it is inside it (an array).
fn overflow_message(key: &str, literal: &str, whole: bool) -> String {
    let why = beyond(literal);
    let (key, literal) = (crate::echo::clip(key), crate::echo::clip(literal));
    if whole {
        format!("{key} = {literal} {why}")
    } else {
        format!("{key}: {literal} {why}")
    }
}

/// The number (or bare key) that starts at byte `offset` of `text`.
fn number_at(text: &str, offset: usize) -> String {
    let rest = text.get(offset..).unwrap_or("");
    rest.chars()
        .take_while(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '+' | '.'))
        .collect()
}

/// The line of `text` around byte `offset`: (its start, its text).
fn line_at(text: &str, offset: usize) -> (usize, &str) {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let start = text[..offset].rfind('\n').map_or(0, |i| i + 1);
    let end = text[offset..].find('\n').map_or(text.len(), |i| offset + i);
    (start, &text[start..end])
}

/// The value of the assignment whose value holds byte `offset`: from the last `=` before it on
/// its line to the next `,`, `}` or comment.
fn value_at(text: &str, offset: usize) -> Option<&str> {
    let (start, line) = line_at(text, offset);
    let eq = text.get(start..offset)?.rfind('=')?;
    let value = &line[eq + 1..];
    let end = value.find([',', '}', '#']).unwrap_or(value.len());
    Some(value[..end].trim())
}

/// A key as written (`"a b"`, ` mass_kg `) without quotes and spaces around its dots.
fn clean_key(key: &str) -> String {
    key.split('.')
        .map(|p| p.trim().trim_matches(['"', '\'']))
        .collect::<Vec<_>>()
        .join(".")
}

/// The table a line-based reading of `before` ends in: its last `[header]` or `[[header]]`.
fn current_table(before: &str) -> String {
    before.lines().rev().find_map(header).unwrap_or_default()
}

/// The dotted name of a `[table]` or `[[array]]` header line.
fn header(line: &str) -> Option<String> {
    let code = line.split('#').next().unwrap_or("").trim();
    let inner = code.strip_prefix('[')?.strip_suffix(']')?;
    let inner = inner
        .strip_prefix('[')
        .and_then(|i| i.strip_suffix(']'))
        .unwrap_or(inner);
    if inner.is_empty() || inner.contains([',', '=', '[', ']']) {
        return None;
    }
    Some(clean_key(inner))
}

fn join(table: &str, key: &str) -> String {
    if table.is_empty() {
        key.to_string()
    } else {
        format!("{table}.{key}")
    }
}

/// The dotted key of the key or value at byte `offset` of `text`, as a line-based reading finds
/// it (`plant.mass_kg` for `mass_kg = 1e400` under `[plant]`); None where that reading fails.
fn dotted_key_at(text: &str, offset: usize) -> Option<String> {
    let (start, _) = line_at(text, offset);
    let head = text.get(start..offset)?;
    let token = number_at(text, offset);
    if head.trim_start().starts_with('[') {
        // A table header: the name up to the token at the offset.
        let upto = format!("{head}{token}");
        let inner = upto.trim_start().trim_start_matches('[');
        return Some(clean_key(inner));
    }
    let table = current_table(&text[..start]);
    let key = match head.split_once('=') {
        // In key position: the dotted prefix on the line and the key at the offset.
        None => format!("{}{token}", head.trim_start()),
        Some((outer, rest)) => match rest.rfind(['{', ',']) {
            // Inside an inline table: its key before the offset.
            Some(i) if rest.contains('{') => {
                let inner = &rest[i + 1..];
                let inner_key = match inner.split_once('=') {
                    Some((k, _)) => k.to_string(),
                    None => format!("{inner}{token}"),
                };
                format!("{}.{}", outer.trim(), inner_key.trim())
            }
            _ => outer.to_string(),
        },
    };
    Some(join(&table, &clean_key(&key)))
}

/// `duplicate key `plant.mass_kg`: it is already set on line 13` for the duplicate at `offset`.
fn duplicate_key_message(text: &str, offset: usize) -> String {
    let Some(key) = dotted_key_at(text, offset) else {
        return "duplicate key".into();
    };
    let (start, _) = line_at(text, offset);
    let this_line = text[..start].matches('\n').count() + 1;
    // The first line that set the same key (a header or a `key = value` line).
    let mut table = String::new();
    let mut first = None;
    for (i, line) in text.lines().enumerate().take(this_line.saturating_sub(1)) {
        if let Some(h) = header(line) {
            if h == key {
                first = Some(i + 1);
                break;
            }
            table = h;
        } else if let Some((k, _)) = line.split('#').next().unwrap_or("").split_once('=') {
            if !k.trim().is_empty() && join(&table, &clean_key(k)) == key {
                first = Some(i + 1);
                break;
            }
        }
    }
    let is_table = line_at(text, offset).1.trim_start().starts_with('[');
    let key = crate::echo::clip(&key);
    let what = if is_table {
        format!("duplicate table [{key}]")
    } else {
        format!("duplicate key `{key}`")
    };
    match first {
        Some(l) if is_table => format!("{what}: it is already defined on line {l}"),
        Some(l) => format!("{what}: it is already set on line {l}"),
        None => format!("{what}: it is already set above"),
    }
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
                    crate::echo::clip(&o.path),
                    crate::echo::clip(&parts[..=i].join("."))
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
    // A path is the user's text too: at most 200 characters of it.
    let origin = crate::echo::clip(origin);
    match err {
        Error::Parse {
            line: Some(l),
            column: Some(c),
            message,
        } => format!("{origin}:{l}:{c}: {message}"),
        other => format!("{origin}: {other}"),
    }
}
