//! Scenario text: a TOML table written as `toml::to_string` lays it out (top-level keys, then
//! each table under its `[header]`, keys in their order), but with every float in
//! [`toml_float`]'s form, so that 2.24e-13 reads `2.24e-13` and not `0.000000000000224`.

use std::fmt::Write;

use toml::{Table, Value};

use crate::format::toml_float;

/// `table` as TOML text.
pub fn to_toml_text(table: &Table) -> String {
    let mut out = String::new();
    write_table(&mut out, &[], table);
    out
}

fn write_table(out: &mut String, path: &[&str], table: &Table) {
    let (tables, keys): (Vec<_>, Vec<_>) = table
        .iter()
        .partition(|(_, v)| matches!(v, Value::Table(_)));
    if !path.is_empty() && (!keys.is_empty() || tables.is_empty()) {
        if !out.is_empty() {
            out.push('\n');
        }
        let header: Vec<String> = path.iter().map(|k| key(k)).collect();
        let _ = writeln!(out, "[{}]", header.join("."));
    }
    for (k, v) in keys {
        let _ = writeln!(out, "{} = {}", key(k), value(v));
    }
    for (k, v) in tables {
        if let Value::Table(t) = v {
            let mut sub = path.to_vec();
            sub.push(k);
            write_table(out, &sub, t);
        }
    }
}

/// A bare key where TOML allows one (`A-Za-z0-9_-`), else a quoted one.
fn key(k: &str) -> String {
    let bare = !k.is_empty()
        && k.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if bare {
        k.to_string()
    } else {
        Value::String(k.to_string()).to_string()
    }
}

fn value(v: &Value) -> String {
    match v {
        Value::Float(x) => toml_float(*x),
        Value::Array(items) => {
            let items: Vec<String> = items.iter().map(value).collect();
            format!("[{}]", items.join(", "))
        }
        Value::Table(t) => {
            let entries: Vec<String> = t
                .iter()
                .map(|(k, v)| format!("{} = {}", key(k), value(v)))
                .collect();
            if entries.is_empty() {
                "{}".into()
            } else {
                format!("{{ {} }}", entries.join(", "))
            }
        }
        other => other.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each bundled scenario's normalised file, as toml::to_string writes it.
    fn bundled() -> Vec<(String, Table)> {
        let out: Vec<(String, Table)> = crate::testing::bundled_scenarios()
            .into_iter()
            .map(|(path, _, s)| {
                let table = Table::try_from(s.to_file()).unwrap();
                (path.display().to_string(), table)
            })
            .collect();
        assert!(out.len() >= 5, "{out:?}");
        out
    }

    #[test]
    fn the_layout_is_tomls_own_and_only_long_floats_change() {
        for (path, table) in bundled() {
            let ours = to_toml_text(&table);
            let theirs = toml::to_string(&table).unwrap();
            let back: Table = toml::from_str(&ours).unwrap();
            assert_eq!(back, table, "{path}");
            let (a, b): (Vec<_>, Vec<_>) = (ours.lines().collect(), theirs.lines().collect());
            assert_eq!(a.len(), b.len(), "{path}:\n{ours}\n{theirs}");
            for (x, y) in a.iter().zip(&b) {
                if x != y {
                    // Only a float may be written differently, and then only one out of range.
                    let (kx, vx) = x.split_once(" = ").unwrap();
                    let (ky, vy) = y.split_once(" = ").unwrap();
                    let (fx, fy): (f64, f64) = (vx.parse().unwrap(), vy.parse().unwrap());
                    assert!(
                        kx == ky
                            && fx.to_bits() == fy.to_bits()
                            && !(1e-5..1e16).contains(&fx.abs()),
                        "{path}: {x} vs {y}"
                    );
                }
            }
        }
    }

    #[test]
    fn tables_arrays_and_keys_that_need_quotes() {
        let table: Table = toml::from_str(
            r#"
            name = "a \"b\""
            m = [[1.0, 2.24e-13], [0.5, 1e300]]
            [t]
            "odd key" = 1
            flag = true
            [t.sub]
            x = -0.0
            [only.nested]
            y = 2.0
            "#,
        )
        .unwrap();
        let text = to_toml_text(&table);
        assert_eq!(
            text,
            "name = 'a \"b\"'\nm = [[1.0, 2.24e-13], [0.5, 1e300]]\n\n[t]\n\"odd key\" = 1\nflag = true\n\n[t.sub]\nx = -0.0\n\n[only.nested]\ny = 2.0\n"
        );
        assert_eq!(toml::from_str::<Table>(&text).unwrap(), table);
    }
}
