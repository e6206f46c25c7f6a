//! The output-size bound (`--max-output-bytes`): an upper estimate of a CSV's size from its row
//! and column counts ([`csv_estimate_bytes`]), checked before anything runs ([`check`]), so a
//! command that would fill the disk is refused as bad input instead of failing midway.
//!
//! The estimate is conservative: every number is counted at [`NUMBER_WIDTH_BYTES`], the widest
//! text the csv crate (ryu's shortest round-trip form) writes for an f64, plus its separator.
//! Used by `amfc realtime`; `amfc run` and `amfc sweep` are to take the same flag.

use anyhow::anyhow;

/// The default bound of `--max-output-bytes`: 2 GiB.
pub const DEFAULT_MAX_OUTPUT_BYTES: u64 = 2 << 30;

/// The widest number the CSV writer emits (bytes): an f64 in shortest round-trip form, such as
/// `-2.2250738585072014e-308`, is at most 24 characters.
pub const NUMBER_WIDTH_BYTES: u64 = 24;

/// How many rows a run of `n_steps` RK4 steps records (samples k = 0..=n_steps) when every
/// `every`-th sample and the last one are kept ([`amfc_core::observe::Every`]).
pub fn decimated_rows(n_steps: u64, every: u64) -> u64 {
    let every = every.max(1);
    let kept = n_steps / every + 1;
    if n_steps.is_multiple_of(every) {
        kept
    } else {
        kept + 1
    }
}

/// An upper bound on the size (bytes) of a CSV file with the header `columns` and `rows` rows
/// of numbers: the header line plus, per row, each column at [`NUMBER_WIDTH_BYTES`] and its
/// separator (a comma, or the newline after the last one). Saturates rather than overflows.
pub fn csv_estimate_bytes(rows: u64, columns: &[&str]) -> u64 {
    let header: u64 = columns.iter().map(|c| c.len() as u64 + 1).sum();
    let per_row = (NUMBER_WIDTH_BYTES + 1).saturating_mul(columns.len() as u64);
    header.saturating_add(rows.saturating_mul(per_row))
}

/// Refuses an output whose estimated size `estimate_bytes` is past `max_bytes`, naming what
/// would be written (`what`), the estimate, the bound and the flag that moves it.
pub fn check(what: &str, estimate_bytes: u64, max_bytes: u64) -> anyhow::Result<()> {
    if estimate_bytes <= max_bytes {
        return Ok(());
    }
    Err(anyhow!(
        "{what} would take up to {estimate_bytes} bytes ({}), past the bound of {max_bytes} bytes \
({}); shorten the run, record fewer rows (simulation.record_every) or raise --max-output-bytes",
        human(estimate_bytes),
        human(max_bytes)
    ))
}

/// `2.0 GiB`, `9.4 MiB`, `512 B`.
fn human(bytes: u64) -> String {
    const UNITS: [&str; 5] = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut value = bytes as f64;
    let mut unit = 0;
    while value >= 1024.0 && unit + 1 < UNITS.len() {
        value /= 1024.0;
        unit += 1;
    }
    if unit == 0 {
        format!("{bytes} B")
    } else {
        format!("{value:.1} {}", UNITS[unit])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_follow_the_decimation_and_keep_the_last_sample() {
        assert_eq!(decimated_rows(4000, 1), 4001);
        assert_eq!(decimated_rows(4000, 10), 401);
        // k = 0, 3, 6, 9 and the last, 10.
        assert_eq!(decimated_rows(10, 3), 5);
        assert_eq!(decimated_rows(0, 5), 1);
        assert_eq!(decimated_rows(7, 0), 8);
    }

    #[test]
    fn the_estimate_bounds_a_real_row() {
        let columns = ["t_s", "v_m_per_s"];
        // "t_s,v_m_per_s\n" is 14 bytes; each row at most 2 x 25.
        assert_eq!(csv_estimate_bytes(0, &columns), 14);
        assert_eq!(csv_estimate_bytes(10, &columns), 14 + 10 * 50);
        // The widest values, as the CSV writer prints them.
        let mut w = csv::Writer::from_writer(Vec::new());
        w.serialize([-f64::MIN_POSITIVE, -f64::MAX]).unwrap();
        w.serialize([-1.2345678901234567e-300, -5e-324]).unwrap();
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        for line in text.lines() {
            // The line and its newline.
            assert!(line.len() < 50, "{line}");
        }
        assert_eq!(csv_estimate_bytes(u64::MAX, &columns), u64::MAX);
    }

    #[test]
    fn past_the_bound_is_refused_with_both_numbers_and_the_flag() {
        assert!(check("the CSV", 100, 100).is_ok());
        let msg = check("the CSV x.csv", 3 << 30, DEFAULT_MAX_OUTPUT_BYTES)
            .unwrap_err()
            .to_string();
        assert_eq!(
            msg,
            "the CSV x.csv would take up to 3221225472 bytes (3.0 GiB), past the bound of \
2147483648 bytes (2.0 GiB); shorten the run, record fewer rows (simulation.record_every) or \
raise --max-output-bytes"
        );
        assert_eq!(human(512), "512 B");
        assert_eq!(human(9 << 20), "9.0 MiB");
    }
}
