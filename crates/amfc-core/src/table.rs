//! Tables of a value over time ([`TimeTable`]): a command r(t), a load coefficient C(t) or an
//! external force F_ext(t) given as points, inline in a scenario or in a CSV file
//! ([`TimeTable::from_csv`]), and [`LaneTables`], one table per SIMD lane.
//!
//! ```text
//! t_0 <= t_1 <= ... <= t_(n-1)      n >= 2, every t_i and x_i finite
//! x(t) = x_0                                  t < t_0       (held)
//!      = x_i + (x_(i+1) - x_i) (t - t_i) / (t_(i+1) - t_i)   t_i <= t < t_(i+1)
//!      = x_(n-1)                              t >= t_(n-1)  (held)
//! ```
//! A repeated time t_i = t_(i+1) is a jump: the later value x_(i+1) holds from that instant on
//! (docs/model.md §1). A table that is constant over a segment gives that constant exactly (no
//! rounding), so a table equal to a step gives the step's run bit for bit.

use std::sync::Arc;

use amfc_control::Real64;

use crate::echo::{clip, quoted};
use crate::error::{Error, Num, Result};

/// The most points one table may hold (a 10 MiB CSV holds fewer).
pub const MAX_TABLE_POINTS: usize = 10_000_000;

/// A validated table of (t (s), value) points: times non-decreasing, at least two points, every
/// number finite. Cheap to clone (the points are shared).
#[derive(Debug, Clone, PartialEq)]
pub struct TimeTable {
    times_s: Arc<[f64]>,
    values: Arc<[f64]>,
}

/// Where a table's numbers come from, for messages: the keys of an inline table, or the file
/// and the column names of a CSV.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TableKeys<'a> {
    /// The key of the times (`reference.times_s`) or, for a CSV, its header's first column
    /// (`t_s`).
    pub times: &'a str,
    /// The key of the values (`reference.values_m_per_s`), or the CSV's second column
    /// (`r_m_per_s`).
    pub values: &'a str,
}

impl TimeTable {
    /// The table of `times_s` and `values`, validated; errors name the keys of `keys` with the
    /// index, the bound and the value (`reference.times_s[3] must be >= ...`).
    pub fn new(times_s: Vec<f64>, values: Vec<f64>, keys: TableKeys<'_>) -> Result<Self> {
        if times_s.len() != values.len() {
            return Err(Error::Inconsistent {
                field: keys.values.into(),
                message: format!(
                    "has {} values but {} has {}; a table needs one value per time",
                    values.len(),
                    keys.times,
                    times_s.len()
                ),
            });
        }
        check_len(times_s.len(), keys.times)?;
        for (i, &t) in times_s.iter().enumerate() {
            if !t.is_finite() {
                return Err(Error::out_of_range(
                    format!("{}[{i}]", keys.times),
                    "finite",
                    t,
                ));
            }
            if i > 0 && t < times_s[i - 1] {
                return Err(Error::out_of_range(
                    format!("{}[{i}]", keys.times),
                    format!(
                        ">= {}[{}] = {} (times must not decrease; a repeated time is a jump)",
                        keys.times,
                        i - 1,
                        Num(times_s[i - 1])
                    ),
                    t,
                ));
            }
        }
        if let Some(i) = values.iter().position(|x| !x.is_finite()) {
            return Err(Error::out_of_range(
                format!("{}[{i}]", keys.values),
                "finite",
                values[i],
            ));
        }
        Ok(TimeTable {
            times_s: times_s.into(),
            values: values.into(),
        })
    }

    /// The table of a CSV text: a header line `<times>,<values>` (the column names of `keys`,
    /// e.g. `t_s,r_m_per_s`), then one `t,x` line per point; blank lines are skipped, spaces
    /// around a field and a final `\r` are ignored. `file` names the file in errors, which give
    /// its line and column: `profile.csv, line 4, column 2 (r_m_per_s): "abc" is not a number`.
    pub fn from_csv(text: &str, file: &str, keys: TableKeys<'_>) -> Result<Self> {
        let header = [keys.times, keys.values];
        let expected = header.join(",");
        let fail = |message: String| Error::parse(format!("{file}, {message}"));
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        // A binary file (or /proc/self/environ, NUL-separated) is said to be one, and none of it
        // is repeated: a message never pours out a file given by mistake.
        if let Some(at) = text.find(|c: char| c.is_control() && !matches!(c, '\t' | '\r' | '\n')) {
            let line = text[..at].matches('\n').count() + 1;
            let byte = text[at..].chars().next().map_or(0, u32::from);
            return Err(Error::parse(format!(
                "{file}: not a text file: line {line} holds the control character U+{byte:04X}; a table file is text, the header {expected} then one row per point"
            )));
        }
        let mut lines = text
            .split('\n')
            .enumerate()
            .map(|(i, l)| (i + 1, l.strip_suffix('\r').unwrap_or(l)))
            .filter(|(_, l)| !l.trim().is_empty());
        let Some((header_line, first)) = lines.next() else {
            return Err(Error::parse(format!(
                "{file}: the file is empty; it needs the header {expected} and at least two rows"
            )));
        };
        let names: Vec<&str> = first.split(',').map(str::trim).collect();
        for (c, name) in names.iter().enumerate() {
            if c >= header.len() {
                return Err(fail(format!(
                    "line {header_line}, column {}: an extra column {}; the header must be {expected}",
                    c + 1,
                    quoted(name)
                )));
            }
            if *name != header[c] {
                return Err(fail(format!(
                    "line {header_line}, column {}: the header's column {} must be {} (got {}); the header must be {expected}",
                    c + 1,
                    c + 1,
                    header[c],
                    quoted(name)
                )));
            }
        }
        if names.len() < header.len() {
            return Err(fail(format!(
                "line {header_line}, column {}: the column {} is missing; the header must be {expected}",
                names.len() + 1,
                header[names.len()]
            )));
        }
        let mut times = Vec::new();
        let mut values = Vec::new();
        let mut previous: Option<(usize, f64)> = None;
        for (line, text) in lines {
            if times.len() >= MAX_TABLE_POINTS {
                return Err(fail(format!(
                    "line {line}: more than {MAX_TABLE_POINTS} rows"
                )));
            }
            let fields: Vec<&str> = text.split(',').collect();
            if fields.len() > header.len() {
                return Err(fail(format!(
                    "line {line}, column {}: an extra column; each row has the {} columns {expected}",
                    header.len() + 1,
                    header.len()
                )));
            }
            if fields.len() < header.len() {
                return Err(fail(format!(
                    "line {line}, column {} ({}): missing; each row has the {} columns {expected}",
                    fields.len() + 1,
                    header[fields.len()],
                    header.len()
                )));
            }
            let mut row = [0.0; 2];
            for (c, field) in fields.iter().enumerate() {
                let field = field.trim();
                let at = format!("line {line}, column {} ({})", c + 1, header[c]);
                let x: f64 = field
                    .parse()
                    .map_err(|_| fail(format!("{at}: {} is not a number", quoted(field))))?;
                if x.is_infinite() && field.bytes().any(|b| b.is_ascii_digit()) {
                    // A number written out that f64 cannot hold, said as TOML's are.
                    let side = if x < 0.0 {
                        "most negative finite number (-1.8e308)"
                    } else {
                        "largest finite number (1.8e308)"
                    };
                    return Err(fail(format!("{at}: {} is beyond the {side}", clip(field))));
                }
                if !x.is_finite() {
                    return Err(fail(format!("{at} must be finite (got {})", Num(x))));
                }
                row[c] = x;
            }
            if let Some((prev_line, prev_t)) = previous {
                if row[0] < prev_t {
                    return Err(fail(format!(
                        "line {line}, column 1 ({}) must be >= {}, the time on line {prev_line} (times must not decrease; a repeated time is a jump) (got {})",
                        header[0],
                        Num(prev_t),
                        Num(row[0])
                    )));
                }
            }
            previous = Some((line, row[0]));
            times.push(row[0]);
            values.push(row[1]);
        }
        if times.len() < 2 {
            return Err(Error::parse(format!(
                "{file}: a table needs at least two rows after the header {expected} (got {})",
                times.len()
            )));
        }
        Ok(TimeTable {
            times_s: times.into(),
            values: values.into(),
        })
    }

    /// x(t): linear between points, held before the first and after the last, the later value
    /// at a repeated time.
    #[inline]
    pub fn at(&self, t_s: f64) -> f64 {
        let times = &self.times_s;
        let values = &self.values;
        // The number of points at or before t: the segment [i - 1, i] holds t.
        let i = times.partition_point(|&x| x <= t_s);
        if i == 0 {
            return values[0];
        }
        if i >= times.len() {
            return values[values.len() - 1];
        }
        let (t0, t1) = (times[i - 1], times[i]);
        let (x0, x1) = (values[i - 1], values[i]);
        // t0 <= t < t1, so t1 > t0: the division is by a positive span. A span beyond f64's
        // range (times of opposite sign near its limits) overflows; halved, both differences
        // stay finite (each half is at most f64::MAX / 2), and halving is exact for them.
        let span = t1 - t0;
        let f = if span.is_finite() {
            (t_s - t0) / span
        } else {
            (0.5 * t_s - 0.5 * t0) / (0.5 * t1 - 0.5 * t0)
        }
        .clamp(0.0, 1.0);
        let dx = x1 - x0;
        if dx.is_finite() {
            // A constant segment gives x0 exactly (dx = 0), so a table equal to a step is it.
            x0 + dx * f
        } else {
            // Values of opposite sign near f64's limits: their difference overflows.
            x0 * (1.0 - f) + x1 * f
        }
    }

    /// The times (s).
    pub fn times_s(&self) -> &[f64] {
        &self.times_s
    }

    /// The values.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// The last value: what the table holds from its last time on.
    pub fn last_value(&self) -> f64 {
        self.values[self.values.len() - 1]
    }

    /// The largest |value|.
    pub fn max_abs_value(&self) -> f64 {
        self.values.iter().fold(0.0, |m, x| m.max(x.abs()))
    }
}

fn check_len(n: usize, key: &str) -> Result<()> {
    if n < 2 {
        return Err(Error::Inconsistent {
            field: key.into(),
            message: format!("a table needs at least two points (got {n})"),
        });
    }
    if n > MAX_TABLE_POINTS {
        return Err(Error::Inconsistent {
            field: key.into(),
            message: format!("a table holds at most {MAX_TABLE_POINTS} points (got {n})"),
        });
    }
    Ok(())
}

/// One table per lane of a [`Real`](amfc_control::Real) lane type (one for `f64`); a lane without a table takes
/// another value ([`LaneTables::value_or`]). Cheap to clone.
#[derive(Debug, Clone, PartialEq)]
pub struct LaneTables {
    tables: Arc<[Option<TimeTable>]>,
    /// Every entry has a table: decided once, not per lookup.
    every_lane: bool,
}

impl LaneTables {
    /// `table` in every lane.
    pub fn uniform(table: TimeTable) -> Self {
        LaneTables::per_lane(vec![Some(table)])
    }

    /// Lane `i` reads `tables[i]` (None: the lane's other value); at least one entry.
    pub fn per_lane(tables: Vec<Option<TimeTable>>) -> Self {
        let tables = if tables.is_empty() {
            vec![None]
        } else {
            tables
        };
        LaneTables {
            every_lane: tables.iter().all(Option::is_some),
            tables: tables.into(),
        }
    }

    /// Lane `i`'s table (the uniform table in every lane).
    pub fn lane(&self, i: usize) -> Option<&TimeTable> {
        let tables = &self.tables;
        tables.get(i.min(tables.len() - 1)).and_then(Option::as_ref)
    }

    /// True when every lane has a table ([`LaneTables::value_or`] never takes its other value).
    pub fn every_lane(&self) -> bool {
        self.every_lane
    }

    /// Per lane, the table's value at `t_s`, or `otherwise`'s lane where the lane has no table
    /// (each lane a scalar lookup, as [`Real::map`](amfc_control::Real::map) does for `sin`).
    #[inline(always)]
    pub fn value_or<T: Real64>(&self, t_s: f64, otherwise: impl FnOnce() -> T) -> T {
        if let [only] = &*self.tables {
            return match only {
                Some(t) => T::splat(t.at(t_s)),
                None => otherwise(),
            };
        }
        if self.every_lane {
            T::from_fn(
                #[inline(always)]
                |i| self.lane(i).map_or(0.0, |t| t.at(t_s)),
            )
        } else {
            let other = otherwise();
            T::from_fn(
                #[inline(always)]
                |i| match self.lane(i) {
                    Some(t) => t.at(t_s),
                    None => other.lane(i),
                },
            )
        }
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact results (held values, jumps) are compared exactly
mod tests {
    use super::*;

    const KEYS: TableKeys<'static> = TableKeys {
        times: "reference.times_s",
        values: "reference.values_m_per_s",
    };
    const CSV: TableKeys<'static> = TableKeys {
        times: "t_s",
        values: "r_m_per_s",
    };

    fn table(t: &[f64], x: &[f64]) -> Result<TimeTable> {
        TimeTable::new(t.to_vec(), x.to_vec(), KEYS)
    }

    #[test]
    fn interpolates_holds_and_jumps() {
        let t = table(&[0.0, 0.1, 0.1, 0.3], &[0.0, 1.0, 3.0, 5.0]).unwrap();
        assert_eq!(t.at(-1.0), 0.0);
        assert_eq!(t.at(0.0), 0.0);
        assert!((t.at(0.05) - 0.5).abs() < 1e-15);
        // Just before the jump, the first segment; at it, the later value.
        assert!((t.at(0.1 - 1e-12) - 1.0).abs() < 1e-9);
        assert_eq!(t.at(0.1), 3.0);
        assert!((t.at(0.2) - 4.0).abs() < 1e-12);
        assert_eq!(t.at(0.3), 5.0);
        assert_eq!(t.at(7.0), 5.0);
        assert_eq!(t.last_value(), 5.0);
        assert_eq!(t.max_abs_value(), 5.0);
        // Values near f64's limits interpolate without overflowing.
        let big = table(&[0.0, 1.0], &[-1e308, 1e308]).unwrap();
        assert_eq!(big.at(0.5), 0.0);
        let wide = table(&[-1e308, 1e308], &[0.0, 1.0]).unwrap();
        assert!(wide.at(0.0).is_finite());
        // Times and values both near the limits: the line through the points, r(0) = 0 (the
        // span's difference overflowed and gave f = 0, r(0) = -1e308), r(t) = t on it.
        let both = table(&[-1e308, 1e308], &[-1e308, 1e308]).unwrap();
        assert_eq!(both.at(0.0), 0.0);
        assert!((both.at(5e307) / 5e307 - 1.0).abs() < 1e-15);
        assert_eq!(both.at(-1e308), -1e308);
        assert_eq!(both.at(f64::MAX), 1e308);
        let lopsided = table(&[-f64::MAX, f64::MAX], &[0.0, 2.0]).unwrap();
        assert_eq!(lopsided.at(0.0), 1.0);
        // A constant segment gives the constant exactly.
        let c = table(&[0.0, 0.2], &[0.015, 0.015]).unwrap();
        for k in 0..=4000 {
            assert_eq!(c.at(k as f64 * 5e-5 + 2.5e-5), 0.015);
        }
    }

    #[test]
    fn bad_tables_name_the_key_the_index_the_bound_and_the_value() {
        let msg = |t: &[f64], x: &[f64]| table(t, x).unwrap_err().to_string();
        assert_eq!(
            msg(&[0.0, 1.0, 2.0], &[1.0, 2.0]),
            "reference.values_m_per_s: has 2 values but reference.times_s has 3; a table needs one value per time"
        );
        assert_eq!(
            msg(&[0.0], &[1.0]),
            "reference.times_s: a table needs at least two points (got 1)"
        );
        assert_eq!(
            msg(&[0.0, 0.2, 0.1], &[1.0, 2.0, 3.0]),
            "reference.times_s[2] must be >= reference.times_s[1] = 0.2 (times must not decrease; a repeated time is a jump) (got 0.1)"
        );
        assert_eq!(
            msg(&[0.0, f64::INFINITY], &[1.0, 2.0]),
            "reference.times_s[1] must be finite (got inf)"
        );
        assert_eq!(
            msg(&[0.0, 1.0], &[1.0, f64::NAN]),
            "reference.values_m_per_s[1] must be finite (got NaN)"
        );
    }

    #[test]
    fn csv_tables_parse_and_bad_ones_give_the_line_and_the_column() {
        let t = TimeTable::from_csv(
            "\u{feff}t_s,r_m_per_s\r\n0, 0\r\n\n0.1,0.015\r\n",
            "p.csv",
            CSV,
        )
        .unwrap();
        assert_eq!(t.times_s(), &[0.0, 0.1]);
        assert_eq!(t.values(), &[0.0, 0.015]);
        let msg = |text: &str| {
            TimeTable::from_csv(text, "p.csv", CSV)
                .unwrap_err()
                .to_string()
        };
        for (text, expect) in [
            ("", "p.csv: the file is empty; it needs the header t_s,r_m_per_s and at least two rows"),
            ("t_s,v\n0,1\n1,1\n", "p.csv, line 1, column 2: the header's column 2 must be r_m_per_s (got \"v\"); the header must be t_s,r_m_per_s"),
            ("t_s\n0\n1\n", "p.csv, line 1, column 2: the column r_m_per_s is missing; the header must be t_s,r_m_per_s"),
            ("t_s,r_m_per_s,x\n", "p.csv, line 1, column 3: an extra column \"x\"; the header must be t_s,r_m_per_s"),
            ("t_s,r_m_per_s\n0,1\n1\n", "p.csv, line 3, column 2 (r_m_per_s): missing; each row has the 2 columns t_s,r_m_per_s"),
            ("t_s,r_m_per_s\n0,1\n1,2,3\n", "p.csv, line 3, column 3: an extra column; each row has the 2 columns t_s,r_m_per_s"),
            ("t_s,r_m_per_s\n0,1\n\n1,abc\n", "p.csv, line 4, column 2 (r_m_per_s): \"abc\" is not a number"),
            ("t_s,r_m_per_s\n0,1\nnan,2\n", "p.csv, line 3, column 1 (t_s) must be finite (got NaN)"),
            ("t_s,r_m_per_s\n0,1\n1,1e999\n", "p.csv, line 3, column 2 (r_m_per_s): 1e999 is beyond the largest finite number (1.8e308)"),
            ("t_s,r_m_per_s\n0,-2e308\n1,1\n", "p.csv, line 2, column 2 (r_m_per_s): -2e308 is beyond the most negative finite number (-1.8e308)"),
            ("t_s,r_m_per_s\n0,1\n1,-inf\n", "p.csv, line 3, column 2 (r_m_per_s) must be finite (got -inf)"),
            ("t_s,r_m_per_s\n0,1\n1,\u{0}2\n", "p.csv: not a text file: line 3 holds the control character U+0000; a table file is text, the header t_s,r_m_per_s then one row per point"),
            ("t_s,r_m_per_s\n0,1\n1,2\n0.5,2\n", "p.csv, line 4, column 1 (t_s) must be >= 1, the time on line 3 (times must not decrease; a repeated time is a jump) (got 0.5)"),
            ("t_s,r_m_per_s\n0,1\n", "p.csv: a table needs at least two rows after the header t_s,r_m_per_s (got 1)"),
        ] {
            assert_eq!(msg(text), expect, "{text:?}");
        }
        // What a message repeats of the file is cut to 200 characters, with the length said.
        let long = "x".repeat(1000);
        let cut = format!("\"{}\"... (1000 characters)", "x".repeat(200));
        for (text, expect) in [
            (format!("t_s,{long}\n0,1\n1,1\n"), format!("p.csv, line 1, column 2: the header's column 2 must be r_m_per_s (got {cut}); the header must be t_s,r_m_per_s")),
            (format!("t_s,r_m_per_s,{long}\n"), format!("p.csv, line 1, column 3: an extra column {cut}; the header must be t_s,r_m_per_s")),
            (format!("t_s,r_m_per_s\n0,{long}\n1,1\n"), format!("p.csv, line 2, column 2 (r_m_per_s): {cut} is not a number")),
        ] {
            assert_eq!(msg(&text), expect);
        }
        let huge = format!("1{}", "0".repeat(400));
        assert_eq!(
            msg(&format!("t_s,r_m_per_s\n0,1\n1,{huge}\n")),
            format!("p.csv, line 3, column 2 (r_m_per_s): {}... (401 characters) is beyond the largest finite number (1.8e308)", &huge[..200])
        );
    }

    #[test]
    fn lanes_read_their_own_table_or_their_other_value() {
        let a = table(&[0.0, 1.0], &[0.0, 2.0]).unwrap();
        let uniform = LaneTables::uniform(a.clone());
        assert_eq!(uniform.value_or::<f64>(0.5, || 9.0), 1.0);
        let none = LaneTables::per_lane(vec![None]);
        assert_eq!(none.value_or::<f64>(0.5, || 9.0), 9.0);
        assert_eq!(uniform.lane(3), Some(&a));
        assert!(uniform.every_lane() && !none.every_lane());
        let b = table(&[0.0, 1.0], &[0.0, 4.0]).unwrap();
        let two = LaneTables::per_lane(vec![Some(a.clone()), Some(b.clone())]);
        assert!(two.every_lane());
        assert_eq!((two.lane(0), two.lane(1)), (Some(&a), Some(&b)));
        let mixed = LaneTables::per_lane(vec![Some(a.clone()), None]);
        assert!(!mixed.every_lane() && mixed.lane(1).is_none());
        assert!(!LaneTables::per_lane(Vec::new()).every_lane());
    }
}
