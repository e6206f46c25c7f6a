//! A sweep's result table, the one schema every face derives from: the columns
//! (`case,controller,<swept keys>,<metrics>,error`, [`Sweep::columns`]), what each column holds
//! ([`ColumnKind`]), and each row's cells ([`Sweep::cells`]). The command line writes them as
//! CSV; Python makes them numpy arrays and a DataFrame.

use super::{Case, Row, Sweep};
use crate::metrics::Metrics;
use crate::scenario::Value;

/// What a column holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColumnKind {
    /// Integers: the case numbers, and swept keys whose values are all integers.
    Int,
    /// Floats: the metrics (empty where one does not exist, is not finite, or the case
    /// failed), and numeric swept keys.
    Float,
    /// Text: the controller, and the error (empty for a case that ran).
    Text,
    /// Any scenario value: swept keys with strings, booleans or arrays.
    Value,
}

/// One cell of a row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Cell<'a> {
    /// An integer.
    Int(i64),
    /// A float.
    Float(f64),
    /// Text.
    Text(&'a str),
    /// A swept key's value.
    Value(&'a Value),
    /// Nothing: a metric that does not exist, or the error of a case that ran.
    Empty,
}

impl Sweep {
    /// The table's column names, in order.
    pub fn columns(&self) -> Vec<&str> {
        let mut out = vec!["case", "controller"];
        out.extend(self.swept_keys());
        out.extend(self.metrics.iter().copied());
        out.push("error");
        out
    }

    /// What each of [`Sweep::columns`] holds.
    pub fn column_kinds(&self) -> Vec<ColumnKind> {
        let mut out = vec![ColumnKind::Int, ColumnKind::Text];
        for axis in &self.axes {
            out.push(
                if axis.values.iter().all(|v| matches!(v, Value::Integer(_))) {
                    ColumnKind::Int
                } else if axis
                    .values
                    .iter()
                    .all(|v| matches!(v, Value::Integer(_) | Value::Float(_)))
                {
                    ColumnKind::Float
                } else {
                    ColumnKind::Value
                },
            );
        }
        out.extend(self.vary.iter().map(|_| ColumnKind::Float));
        out.extend(self.draw_seed.iter().map(|_| ColumnKind::Int));
        out.extend(self.metrics.iter().map(|_| ColumnKind::Float));
        out.push(ColumnKind::Text);
        out
    }

    /// The cells of `row` (of `case`, the case it names), one per column of [`Sweep::columns`].
    pub fn cells<'a>(&'a self, case: &'a Case, row: &'a Row) -> Vec<Cell<'a>> {
        let mut out = Vec::with_capacity(3 + case.overrides.len() + self.metrics.len());
        out.push(Cell::Int(i64::try_from(row.case).unwrap_or(i64::MAX)));
        out.push(Cell::Text(row.controller.name()));
        out.extend(self.case_values(case).into_iter().map(|v| match v {
            Value::Float(x) => Cell::Float(*x),
            Value::Integer(i) => Cell::Int(*i),
            Value::String(s) => Cell::Text(s),
            other => Cell::Value(other),
        }));
        match &row.outcome {
            Ok(m) => {
                let values = m.values();
                out.extend(self.metrics.iter().map(|name| {
                    Metrics::NAMES
                        .iter()
                        .position(|n| n == name)
                        .and_then(|i| values[i])
                        .filter(|v| v.is_finite())
                        .map_or(Cell::Empty, Cell::Float)
                }));
                out.push(Cell::Empty);
            }
            Err(e) => {
                out.extend(self.metrics.iter().map(|_| Cell::Empty));
                out.push(Cell::Text(e));
            }
        }
        out
    }
}
