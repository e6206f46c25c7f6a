//! The one snapshot style of the CLI tests: insta (with insta-cmd's layout: exit code, stdout,
//! stderr), with filters for what changes from run to run: temporary paths are `[TMP]`, the
//! package version is `[VERSION]`. [`snapshot`] takes a command's output as it is;
//! [`snapshot_cut`] also cuts full-precision numbers to a few significant digits, so that a
//! harmless change in the last bits of a result (a reordered sum, another platform's libm) does
//! not break a snapshot (the numbers themselves are checked elsewhere, bit for bit).

use std::process::Command;

use crate::run_cmd;

/// insta's settings for every CLI snapshot.
pub fn settings() -> insta::Settings {
    let mut s = insta::Settings::clone_current();
    s.set_omit_expression(true);
    // tempfile's directories: /tmp/.tmpAbC123 (and the like elsewhere).
    s.add_filter(
        r"(?:/private)?/(?:tmp|var/folders/[^/]+/[^/]+/T)/\.tmp[A-Za-z0-9]+",
        "[TMP]",
    );
    s.add_filter(&regex_escape(env!("CARGO_PKG_VERSION")), "[VERSION]");
    s
}

fn regex_escape(s: &str) -> String {
    s.chars()
        .flat_map(|c| {
            if c.is_ascii_alphanumeric() {
                vec![c]
            } else {
                vec!['\\', c]
            }
        })
        .collect()
}

/// Snapshots a command's (`&mut Command`) exit code, stdout and stderr. A macro, so that the
/// snapshot is named after the calling test's module (`cli__snapshots__help.snap`).
macro_rules! snapshot {
    ($name:expr, $cmd:expr $(,)?) => {{
        $crate::snap::settings().bind(|| insta_cmd::assert_cmd_snapshot!($name, $cmd))
    }};
}
pub(crate) use snapshot;

/// Snapshots a command's exit code, stdout and stderr with every decimal number cut to `digits`
/// significant digits ([`cut_digits`]) and, for JSON percentages below 1e-4, hidden
/// ([`hide_tiny_percentages`]); named like [`snapshot!`].
macro_rules! snapshot_cut {
    ($name:expr, $cmd:expr, $digits:expr $(,)?) => {{
        let (text, description) = $crate::snap::cut_output($cmd, $digits);
        let mut settings = $crate::snap::settings();
        settings.set_description(description);
        settings.bind(|| insta::assert_snapshot!($name, text))
    }};
}
pub(crate) use snapshot_cut;

/// The output of `cmd` in insta-cmd's layout and its command line, numbers cut to `digits`.
pub fn cut_output(cmd: &mut Command, digits: usize) -> (String, String) {
    let line: Vec<String> = std::iter::once("amfc".to_string())
        .chain(cmd.get_args().map(|a| a.to_string_lossy().into_owned()))
        .collect();
    let out = run_cmd(cmd);
    let clean = |s: &str| cut_digits(&hide_tiny_percentages(s), digits);
    let text = format!(
        "success: {}\nexit_code: {}\n----- stdout -----\n{}\n----- stderr -----\n{}",
        out.code == 0,
        out.code,
        clean(&out.stdout),
        clean(&out.stderr)
    );
    (text, clean(&line.join(" ")))
}

/// Writes a JSON percentage below 1e-4 % as `"[< 1e-4]"`: those are zero up to rounding (the
/// model's steady-state error, the ripple of a settled run), and their digits are noise.
fn hide_tiny_percentages(s: &str) -> String {
    s.lines()
        .map(|line| {
            let Some((key, value)) = line.split_once("_pct\": ") else {
                return line.to_string();
            };
            let number = value.trim_end_matches(',');
            match number.parse::<f64>() {
                Ok(x) if x.abs() < 1e-4 && x != 0.0 => {
                    format!("{key}_pct\": \"[< 1e-4]\"{}", &value[number.len()..])
                }
                _ => line.to_string(),
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
        + if s.ends_with('\n') { "\n" } else { "" }
}

/// Keeps at most `n` significant digits of each decimal number with a fraction (digits are cut,
/// not rounded); integers, exponents and digits inside words (`fig4a`) are left alone.
pub fn cut_digits(s: &str, n: usize) -> String {
    let c: Vec<char> = s.chars().collect();
    let mut out = String::with_capacity(s.len());
    let mut i = 0;
    while i < c.len() {
        let starts_number =
            c[i].is_ascii_digit() && (i == 0 || !(c[i - 1].is_alphanumeric() || c[i - 1] == '_'));
        if !starts_number {
            out.push(c[i]);
            i += 1;
            continue;
        }
        let start = i;
        while i < c.len() && (c[i].is_ascii_digit() || c[i] == '.') {
            i += 1;
        }
        let mantissa: String = c[start..i].iter().collect();
        if !mantissa.contains('.') {
            out.push_str(&mantissa);
            continue;
        }
        // The integer part is kept whole (it is the magnitude); the fraction is cut.
        let (int, frac) = mantissa.split_once('.').unwrap_or((&mantissa, ""));
        out.push_str(int);
        let mut significant = int.trim_start_matches('0').len();
        let mut kept = String::new();
        for ch in frac.chars() {
            if significant > 0 || ch != '0' {
                significant += 1;
            }
            if significant > n {
                break;
            }
            kept.push(ch);
        }
        if !kept.is_empty() {
            out.push('.');
            out.push_str(&kept);
        }
    }
    out
}

#[test]
fn cutting_digits_keeps_n_significant_ones() {
    assert_eq!(
        cut_digits("\"v\": 0.014564872744123456,", 9),
        "\"v\": 0.0145648727,"
    );
    assert_eq!(cut_digits("1.4570575434850217e-6", 9), "1.45705754e-6");
    assert_eq!(cut_digits("13.200000000000001", 4), "13.20");
    assert_eq!(cut_digits("-3.1919027606204984e-9", 4), "-3.191e-9");
    assert_eq!(cut_digits("fig4a 4001 5e-5", 4), "fig4a 4001 5e-5");
    assert_eq!(cut_digits("G = 10110989.3170 >= 2", 4), "G = 10110989 >= 2");
    assert_eq!(cut_digits("0.0 and 1.5", 4), "0.0 and 1.5");
}
