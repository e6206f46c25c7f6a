//! Numbers as text, one formatter for every face (messages, reports, tables, figure labels):
//! [`Num`] (the shortest digits that round-trip, for messages and files), [`significant`] (a
//! number of significant digits, for reports and labels), [`fixed`] (a number of decimals,
//! for metric tables) and [`toml_float`] (a TOML float, for scenario text).

/// Displays an f64 the way a scenario file would write it: plain for 1e-4 <= |x| < 1e15, with an
/// exponent otherwise (`2.24e-13`, not `0.000000000000224`), and the shortest digits that round-trip.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Num(pub f64);

impl std::fmt::Display for Num {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let x = self.0;
        if x.is_nan() {
            write!(f, "NaN")
        } else if x.is_infinite() {
            write!(f, "{}", if x > 0.0 { "inf" } else { "-inf" })
        } else if x == 0.0 || (1e-4..1e15).contains(&x.abs()) {
            write!(f, "{x}")
        } else {
            write!(f, "{x:e}")
        }
    }
}

/// `x` with `digits` significant digits (at least 1), trailing zeros dropped, written plain where
/// its decimal exponent after rounding is in `plain` and with an exponent elsewhere:
/// `significant(2.4e-5, 6, -4..6)` is `2.4e-5`, `significant(182.11066, 6, -4..6)` is `182.111`,
/// `significant(2542430.0, 6, -4..6)` is `2.54243e6`. Zero is `0`; NaN and infinities as [`Num`].
///
/// ```
/// use amfc_core::format::significant;
/// assert_eq!(significant(0.005005, 4, -3..4), "0.005005");
/// assert_eq!(significant(27316.9, 4, -3..4), "2.732e4");
/// assert_eq!(significant(99999.7, 4, -3..5), "1e5"); // rounded first, then placed
/// ```
pub fn significant(x: f64, digits: usize, plain: std::ops::Range<i32>) -> String {
    if x == 0.0 {
        return "0".into();
    }
    if !x.is_finite() {
        return Num(x).to_string();
    }
    let digits = digits.max(1);
    let trim = |s: &str| {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s.to_string()
        }
    };
    // Round first, so that 99999.7 at 4 digits is 1e5 and is placed as such.
    let rounded: f64 = format!("{x:.prec$e}", prec = digits - 1)
        .parse()
        .unwrap_or(x);
    let exp = rounded.abs().log10().floor() as i32;
    if plain.contains(&exp) {
        let decimals = (digits as i32 - 1 - exp).max(0) as usize;
        trim(&format!("{rounded:.decimals$}"))
    } else {
        let s = format!("{rounded:.prec$e}", prec = digits - 1);
        match s.split_once('e') {
            Some((mantissa, e)) => format!("{}e{e}", trim(mantissa)),
            None => s,
        }
    }
}

/// Where [`fixed`] switches to an exponent.
pub const FIXED_LIMIT: f64 = 1e9;

/// `x` with `decimals` decimals, a negative zero written without its sign (`0.0000`, not
/// `-0.0000`); from [`FIXED_LIMIT`] on, where a fixed form would outgrow a table's column (1e300
/// has 301 digits), with 6 significant digits and an exponent (`1.23457e12`, `1e300`).
/// Infinities and NaN as [`Num`].
pub fn fixed(x: f64, decimals: usize) -> String {
    if !(x.abs() < FIXED_LIMIT) {
        return significant(x, 6, 0..0);
    }
    let s = format!("{x:.decimals$}");
    match s.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| matches!(c, '0' | '.')) => rest.to_string(),
        _ => s,
    }
}

/// A TOML float, shortest digits that round-trip: plain for 1e-5 <= |x| < 1e16, always with a
/// decimal point there (`0.00005`, `6860000.0`), and with an exponent beyond (`2.24e-13`,
/// `1e300`), where a plain form would be long (`0.000000000000224`, 301 digits). Infinities and
/// NaN as TOML writes them (`inf`, `-inf`, `nan`).
pub fn toml_float(x: f64) -> String {
    if x.is_nan() {
        "nan".into()
    } else if x.is_infinite() {
        if x > 0.0 { "inf" } else { "-inf" }.into()
    } else if x == 0.0 {
        if x.is_sign_negative() { "-0.0" } else { "0.0" }.into()
    } else if (1e-5..1e16).contains(&x.abs()) {
        if x.fract() == 0.0 {
            format!("{x}.0")
        } else {
            format!("{x}")
        }
    } else {
        format!("{x:e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn significant_digits_and_placement() {
        let g = |x: f64| significant(x, 6, -4..6);
        assert_eq!(g(182.110_66), "182.111");
        assert_eq!(g(1.1), "1.1");
        assert_eq!(g(2.4e-5), "2.4e-5");
        assert_eq!(g(0.005_005), "0.005005");
        assert_eq!(g(2_542_430.0), "2.54243e6");
        assert_eq!(g(-0.013_2), "-0.0132");
        assert_eq!(g(0.0), "0");
        assert_eq!(g(100.0), "100");
        assert_eq!(significant(f64::INFINITY, 3, -3..4), "inf");
        assert_eq!(significant(1946.1, 4, -3..4), "1946");
        assert_eq!(significant(12345.0, 3, -3..4), "1.23e4");
    }

    #[test]
    fn fixed_drops_the_sign_of_zero() {
        assert_eq!(fixed(-0.000_01, 4), "0.0000");
        assert_eq!(fixed(-0.1, 2), "-0.10");
        assert_eq!(fixed(2.900_848, 4), "2.9008");
    }

    #[test]
    fn toml_floats_round_trip_with_exponents_where_plain_would_be_long() {
        for (x, text) in [
            (2.24e-13, "2.24e-13"),
            (1.62e-9, "1.62e-9"),
            (5e-5, "0.00005"),
            (1e-5, "0.00001"),
            (9.9e-6, "9.9e-6"),
            (6.86e6, "6860000.0"),
            (1e300, "1e300"),
            (-1.5e16, "-1.5e16"),
            (0.00142439585654, "0.00142439585654"),
            (0.0, "0.0"),
            (f64::NEG_INFINITY, "-inf"),
        ] {
            assert_eq!(toml_float(x), text);
            let parsed: toml::Table = toml::from_str(&format!("x = {}", toml_float(x))).unwrap();
            assert_eq!(
                parsed["x"].as_float().map(f64::to_bits),
                Some(x.to_bits()),
                "{x}"
            );
        }
    }

    #[test]
    fn fixed_takes_an_exponent_where_it_would_be_wide() {
        assert_eq!(fixed(123_456_789.123, 2), "123456789.12");
        assert_eq!(fixed(1e300, 4), "1e300");
        assert_eq!(fixed(-1.234_567_89e12, 7), "-1.23457e12");
        assert_eq!(fixed(f64::INFINITY, 2), "inf");
        assert_eq!(fixed(f64::NAN, 2), "NaN");
        assert!(fixed(f64::MAX, 7).len() <= 12);
    }

    #[test]
    fn num_round_trips_with_exponents_where_plain_would_be_long() {
        assert_eq!(Num(2.24e-13).to_string(), "2.24e-13");
        assert_eq!(Num(0.015).to_string(), "0.015");
        assert_eq!(Num(f64::NEG_INFINITY).to_string(), "-inf");
    }
}
