//! `docs/scenario.md` lists every scenario key: the keys are taken from the core itself (the
//! "expected one of ..." of an unknown key in each table), so a new key without a line in the
//! reference page fails here.

use amfc_core::scenario::{Override, Scenario};

use crate::repo;

/// The keys serde accepts in `table` ("" for the top level), from its unknown-field message.
fn keys_of(table: &str) -> Vec<String> {
    let text = std::fs::read_to_string(repo().join("scenarios/fig4a.toml")).unwrap();
    let path = if table.is_empty() {
        "zzz_unknown=1".to_string()
    } else {
        format!("{table}.zzz_unknown=1")
    };
    let err = Scenario::parse(&text, "fig4a", &[Override::parse(&path).unwrap()])
        .unwrap_err()
        .to_string();
    let list = err
        .split_once("expected ")
        .map(|(_, rest)| rest)
        .unwrap_or_else(|| panic!("{err}"));
    list.split('`')
        .skip(1)
        .step_by(2)
        .map(String::from)
        .collect()
}

/// The part of the page from `## heading` to the next `## `.
fn section<'a>(page: &'a str, heading: &str) -> &'a str {
    let start = page
        .find(&format!("\n## {heading}\n"))
        .unwrap_or_else(|| panic!("docs/scenario.md has a section {heading:?}"));
    let rest = &page[start + 1..];
    let end = rest[3..].find("\n## ").map_or(rest.len(), |i| i + 3);
    &rest[..end]
}

#[test]
fn the_scenario_reference_lists_every_key() {
    let page = std::fs::read_to_string(repo().join("docs/scenario.md")).unwrap();
    let tables = [
        "plant",
        "load",
        "reference",
        "model",
        "amfc",
        "pid",
        "open_loop",
        "simulation",
        "valve",
        "sensor",
        "observer",
    ];
    let top = keys_of("");
    let mut missing = Vec::new();
    for key in &top {
        if tables.contains(&key.as_str()) {
            continue;
        }
        if !section(&page, "Top level").contains(&format!("| `{key}` |")) {
            missing.push(key.clone());
        }
    }
    for table in tables {
        assert!(top.iter().any(|k| k == table), "{table} is a table");
        let body = section(&page, &format!("`[{table}]`"));
        for key in keys_of(table) {
            if !body.contains(&format!("| `{key}` |")) {
                missing.push(format!("{table}.{key}"));
            }
        }
    }
    // Tables inside tables.
    for table in ["load.external_force"] {
        let body = section(&page, &format!("`[{table}]`"));
        for key in keys_of(table) {
            if !body.contains(&format!("| `{key}` |")) {
                missing.push(format!("{table}.{key}"));
            }
        }
    }
    assert!(
        missing.is_empty(),
        "keys missing from docs/scenario.md: {missing:?}"
    );
}
