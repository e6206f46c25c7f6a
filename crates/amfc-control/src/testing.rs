//! The check every f64 [`Real`] implementation ([`Real64`]) passes: each method against
//! `f64`'s, bit for bit, over edge values (±0, NaN of both signs, ±inf, subnormals) placed in
//! every lane position ([`agrees_with_f64`]). This crate's [`crate::F64Lanes`] and amfc-core's
//! explicit SIMD lane types run it in their tests; a new lane type should too.

use crate::real::{Mask, Real, Real64};

/// ±0, ±1, NaN (both signs), ±inf, the smallest and largest subnormals and normals, and a
/// few ordinary values, including ones whose square root and reciprocal round.
pub const EDGES: [f64; 20] = [
    0.0,
    -0.0,
    1.0,
    -1.0,
    f64::NAN,
    -f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    5e-324,
    -5e-324,
    2.225073858507201e-308,
    -2.225073858507201e-308,
    f64::MIN_POSITIVE,
    f64::MAX,
    f64::MIN,
    2.0,
    3.0,
    -0.1,
    6.86e6,
    1e-300,
];

/// Equal bit patterns; two NaNs count as equal (IEEE leaves a NaN's payload to the
/// hardware and to which operand came first, which the optimiser may swap in `a + b`).
pub fn same(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

/// Every unary method of [`Real`], by name, in f64 form and in T's.
#[allow(clippy::type_complexity)]
fn unary<T: Real64>() -> [(&'static str, fn(f64) -> f64, fn(T) -> T); 9] {
    [
        ("neg", |x| -x, |x| -x),
        ("sqrt", Real::sqrt, Real::sqrt),
        ("abs", Real::abs, Real::abs),
        ("sign", Real::sign, Real::sign),
        ("signed_sqrt", Real::signed_sqrt, Real::signed_sqrt),
        ("sin", Real::sin, Real::sin),
        ("map", |x| x * 3.0, |x| x.map(|a| a * 3.0)),
        (
            "clamp",
            |x| Real::clamp(x, -15.0, 15.0),
            |x| x.clamp(T::splat(-15.0), T::splat(15.0)),
        ),
        ("choose", |x| x.choose_demo(), |x| x.choose_demo()),
    ]
}

/// Every binary method, likewise.
#[allow(clippy::type_complexity)]
fn binary<T: Real64>() -> [(&'static str, fn(f64, f64) -> f64, fn(T, T) -> T); 8] {
    [
        ("add", |a, b| a + b, |a, b| a + b),
        ("sub", |a, b| a - b, |a, b| a - b),
        ("mul", |a, b| a * b, |a, b| a * b),
        ("div", |a, b| a / b, |a, b| a / b),
        ("max", Real::max, Real::max),
        ("min", Real::min, Real::min),
        ("powf", Real::powf, Real::powf),
        (
            "zip_map",
            |a, b| a - 2.0 * b,
            |a, b| a.zip_map(b, |x, y| x - 2.0 * y),
        ),
    ]
}

/// Every comparison, as 0/1.
#[allow(clippy::type_complexity)]
fn comparisons<T: Real64>() -> [(&'static str, fn(f64, f64) -> bool, fn(T, T) -> T::Mask); 7] {
    [
        ("gt", Real::gt, Real::gt),
        ("ge", Real::ge, Real::ge),
        ("lt", Real::lt, Real::lt),
        ("le", Real::le, Real::le),
        ("eq", Real::eq, Real::eq),
        ("is_finite", |a, _| Real::is_finite(a), |a, _| a.is_finite()),
        (
            "is_infinite",
            |a, _| Real::is_infinite(a),
            |a, _| a.is_infinite(),
        ),
    ]
}

trait ChooseDemo: Real64 {
    /// A `choose` whose two sides differ: sqrt where x >= 0, x * 2 - 1 elsewhere.
    fn choose_demo(self) -> Self {
        Self::choose(
            self.ge(Self::splat(0.0)),
            || self.sqrt(),
            || self * Self::splat(2.0) - Self::splat(1.0),
        )
    }
}
impl<T: Real64> ChooseDemo for T {}

/// Checks `T` against `f64` for every method of [`Real`], panicking with the method, the
/// operands and the lane at the first difference: the [`EDGES`] placed in every lane position
/// (the other lanes hold the values shifted by one, so a mixed mask is exercised), against
/// a second operand shifted by 0, 1, 7 and -1; every comparison's mask (read through
/// [`Mask::lane`]), its `any`/`all`, `&`, `|` and `!`, and `select` on it.
pub fn agrees_with_f64<T: Real64>() {
    let n = EDGES.len();
    let at = |i: usize, shift: usize| EDGES[(i + shift) % n];
    for shift in 0..n {
        let a = T::from_fn(|l| at(l, shift));
        // 1 and n - 1 pair each value with its neighbours in both orders (max(-0, +0) and
        // max(+0, -0), a NaN first and second).
        for s2 in [0, 1, 7, n - 1] {
            let b = T::from_fn(|l| at(l + s2, shift));
            for (name, f, g) in unary::<T>() {
                let y = g(a);
                for l in 0..T::LANES {
                    let x = at(l, shift);
                    assert!(same(y.lane(l), f(x)), "{name}({x:e}) lane {l}");
                }
            }
            for (name, f, g) in binary::<T>() {
                let y = g(a, b);
                for l in 0..T::LANES {
                    let (x, z) = (at(l, shift), at(l + s2, shift));
                    assert!(same(y.lane(l), f(x, z)), "{name}({x:e}, {z:e}) lane {l}");
                }
            }
            for (name, f, g) in comparisons::<T>() {
                let m = g(a, b);
                let sel = T::select(m, a, b);
                for l in 0..T::LANES {
                    let (x, z) = (at(l, shift), at(l + s2, shift));
                    assert_eq!(m.lane(l), f(x, z), "{name}({x:e}, {z:e}) lane {l}");
                    let expect = if f(x, z) { x } else { z };
                    assert_eq!(sel.lane(l).to_bits(), expect.to_bits(), "select {name}");
                }
                let any = (0..T::LANES).any(|l| m.lane(l));
                let all = (0..T::LANES).all(|l| m.lane(l));
                assert_eq!((m.any(), m.all()), (any, all), "{name} any/all");
                let (and, or, not) = (m & (!m), m | (!m), !m);
                for l in 0..T::LANES {
                    assert!(!and.lane(l) && or.lane(l));
                    assert_eq!(not.lane(l), !m.lane(l));
                }
            }
        }
    }
    assert_eq!(T::splat(-0.0).lane(0).to_bits(), (-0.0f64).to_bits());
}
