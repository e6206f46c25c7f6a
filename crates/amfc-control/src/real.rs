//! The numbers the laws are written over: [`Real`], a small float trait whose branches are
//! selects, and its first implementation, `f64`.
//!
//! Every law, the reference model and the plant's right-hand side are written once over `T:
//! Real`. A SIMD lane type (L runs side by side) implements the same trait, so the lanes run the
//! same operations in the same order as one `f64` run and give bitwise the same numbers per lane:
//! no fused multiply-add, no reassociation, and every branch (sign, dead zone, clamp, saturation)
//! a [`Real::select`] of values computed the same way.
//!
//! Functions without a bitwise-equal SIMD form (`powf`, `sin`) are evaluated per lane with the
//! scalar call ([`Real::map`]).

use core::fmt::Debug;
use core::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

/// The result of a comparison of two [`Real`]s: one truth value per lane.
pub trait Mask: Copy + BitAnd<Output = Self> + BitOr<Output = Self> + Not<Output = Self> {
    /// True when the comparison holds in at least one lane.
    fn any(self) -> bool;
    /// True when the comparison holds in every lane.
    fn all(self) -> bool;
}

impl Mask for bool {
    #[inline(always)]
    fn any(self) -> bool {
        self
    }
    #[inline(always)]
    fn all(self) -> bool {
        self
    }
}

/// A float, or a bundle of floats advanced together (SIMD lanes), with the operations the laws
/// and the plant need. Arithmetic is IEEE 754 double precision in every lane.
pub trait Real:
    Copy
    + Debug
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// A comparison's result.
    type Mask: Mask;

    /// How many runs one value holds (1 for `f64`).
    const LANES: usize;

    /// `x` in every lane.
    fn splat(x: f64) -> Self;

    /// Lane `i`'s value (`i < LANES`).
    fn lane(self, i: usize) -> f64;

    /// The value whose lane `i` is `f(i)`.
    fn from_fn(f: impl Fn(usize) -> f64) -> Self;

    /// `f` applied to each lane with the scalar call (for `powf`, `sin`, a table lookup).
    fn map(self, f: impl Fn(f64) -> f64) -> Self;

    /// `f` applied to each pair of lanes with the scalar call.
    fn zip_map(self, other: Self, f: impl Fn(f64, f64) -> f64) -> Self;

    /// `self > other`, per lane.
    fn gt(self, other: Self) -> Self::Mask;
    /// `self >= other`, per lane.
    fn ge(self, other: Self) -> Self::Mask;
    /// `self < other`, per lane.
    fn lt(self, other: Self) -> Self::Mask;
    /// `self <= other`, per lane.
    fn le(self, other: Self) -> Self::Mask;
    /// `self == other`, per lane (IEEE: NaN is never equal).
    fn eq(self, other: Self) -> Self::Mask;
    /// Finite (neither NaN nor infinite), per lane.
    fn is_finite(self) -> Self::Mask;
    /// Infinite, per lane.
    fn is_infinite(self) -> Self::Mask;

    /// Per lane: `if_true` where `mask` holds, `if_false` elsewhere.
    fn select(mask: Self::Mask, if_true: Self, if_false: Self) -> Self;

    /// Per lane, `if_true()` where `mask` holds and `if_false()` elsewhere; a branch for `f64`,
    /// so only the side taken is computed. Lanes compute a side only when some lane takes it.
    #[inline(always)]
    fn choose(
        mask: Self::Mask,
        if_true: impl FnOnce() -> Self,
        if_false: impl FnOnce() -> Self,
    ) -> Self {
        if mask.all() {
            if_true()
        } else if !mask.any() {
            if_false()
        } else {
            Self::select(mask, if_true(), if_false())
        }
    }

    /// Square root (IEEE, correctly rounded).
    fn sqrt(self) -> Self;
    /// |x|.
    fn abs(self) -> Self;
    /// The larger of the two (the other one when one is NaN).
    fn max(self, other: Self) -> Self;
    /// The smaller of the two (the other one when one is NaN).
    fn min(self, other: Self) -> Self;

    /// `x^n`, per lane with the scalar `powf`.
    #[inline(always)]
    fn powf(self, n: Self) -> Self {
        self.zip_map(n, powf)
    }

    /// `sin(x)`, per lane with the scalar `sin`.
    #[inline(always)]
    fn sin(self) -> Self {
        self.map(sin)
    }

    /// `sgn(x)`: 1 for x > 0, -1 for x < 0, 0 for 0 (and for NaN), unlike `f64::signum`, which
    /// gives 1 at +0.
    #[inline(always)]
    fn sign(self) -> Self {
        let zero = Self::splat(0.0);
        Self::select(
            self.gt(zero),
            Self::splat(1.0),
            Self::select(self.lt(zero), Self::splat(-1.0), zero),
        )
    }

    /// `x` limited to `[lo, hi]` (`lo <= hi`); NaN stays NaN.
    #[inline(always)]
    fn clamp(self, lo: Self, hi: Self) -> Self {
        Self::select(self.lt(lo), lo, Self::select(self.gt(hi), hi, self))
    }

    /// `sgn(x) sqrt(|x|)`: the orifice law's root, which reverses the flow with the pressure drop.
    #[inline(always)]
    fn signed_sqrt(self) -> Self {
        let zero = Self::splat(0.0);
        Self::choose(self.ge(zero), || self.sqrt(), || -(-self).sqrt())
    }
}

impl Real for f64 {
    type Mask = bool;
    const LANES: usize = 1;

    #[inline(always)]
    fn splat(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn lane(self, _i: usize) -> f64 {
        self
    }
    #[inline(always)]
    fn from_fn(f: impl Fn(usize) -> f64) -> Self {
        f(0)
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        f(self)
    }
    #[inline(always)]
    fn zip_map(self, other: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        f(self, other)
    }
    #[inline(always)]
    fn gt(self, other: Self) -> bool {
        self > other
    }
    #[inline(always)]
    fn ge(self, other: Self) -> bool {
        self >= other
    }
    #[inline(always)]
    fn lt(self, other: Self) -> bool {
        self < other
    }
    #[inline(always)]
    fn le(self, other: Self) -> bool {
        self <= other
    }
    #[inline(always)]
    #[allow(clippy::float_cmp)] // the IEEE comparison is the point
    fn eq(self, other: Self) -> bool {
        self == other
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
    #[inline(always)]
    fn is_infinite(self) -> bool {
        f64::is_infinite(self)
    }
    #[inline(always)]
    fn select(mask: bool, if_true: Self, if_false: Self) -> Self {
        if mask {
            if_true
        } else {
            if_false
        }
    }
    #[inline(always)]
    fn choose(mask: bool, if_true: impl FnOnce() -> Self, if_false: impl FnOnce() -> Self) -> Self {
        if mask {
            if_true()
        } else {
            if_false()
        }
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        f64::max(self, other)
    }
    #[inline(always)]
    fn min(self, other: Self) -> Self {
        f64::min(self, other)
    }
    #[inline(always)]
    fn powf(self, n: Self) -> Self {
        powf(self, n)
    }
    #[inline(always)]
    fn sin(self) -> Self {
        sin(self)
    }
    #[inline(always)]
    fn sign(self) -> Self {
        if self > 0.0 {
            1.0
        } else if self < 0.0 {
            -1.0
        } else {
            0.0
        }
    }
    #[inline(always)]
    fn clamp(self, lo: Self, hi: Self) -> Self {
        if self < lo {
            lo
        } else if self > hi {
            hi
        } else {
            self
        }
    }
}

/// Square root: the standard library's with `std`, libm's (also correctly rounded) without.
#[inline(always)]
pub fn sqrt(x: f64) -> f64 {
    #[cfg(feature = "std")]
    {
        std::primitive::f64::sqrt(x)
    }
    #[cfg(not(feature = "std"))]
    {
        libm::sqrt(x)
    }
}

/// `x^n`: the standard library's with `std`, libm's without (the two may differ in the last bit).
#[inline(always)]
pub fn powf(x: f64, n: f64) -> f64 {
    #[cfg(feature = "std")]
    {
        std::primitive::f64::powf(x, n)
    }
    #[cfg(not(feature = "std"))]
    {
        libm::pow(x, n)
    }
}

/// `sin(x)`: the standard library's with `std`, libm's without (the two may differ in the last bit).
#[inline(always)]
pub fn sin(x: f64) -> f64 {
    #[cfg(feature = "std")]
    {
        std::primitive::f64::sin(x)
    }
    #[cfg(not(feature = "std"))]
    {
        libm::sin(x)
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact results are the point
mod tests {
    use super::*;

    #[test]
    fn sign_is_zero_at_zero_and_nan() {
        assert_eq!(Real::sign(2.5), 1.0);
        assert_eq!(Real::sign(-1e-300), -1.0);
        assert_eq!(Real::sign(0.0), 0.0);
        assert_eq!(Real::sign(-0.0), 0.0);
        assert_eq!(Real::sign(f64::NAN), 0.0);
    }

    #[test]
    fn clamp_and_signed_sqrt() {
        assert_eq!(Real::clamp(20.0, -15.0, 15.0), 15.0);
        assert_eq!(Real::clamp(-20.0, -15.0, 15.0), -15.0);
        assert_eq!(Real::clamp(3.0, -15.0, 15.0), 3.0);
        assert!(Real::clamp(f64::NAN, -1.0, 1.0).is_nan());
        assert_eq!(Real::signed_sqrt(4.0), 2.0);
        assert_eq!(Real::signed_sqrt(-9.0), -3.0);
    }

    // The provided (select-based) methods a SIMD type inherits are checked against f64's
    // branches bit for bit, on edge values in every lane, in `lanes::tests`
    // (`the_provided_defaults_agree_with_f64_bit_for_bit_on_edge_values`).
}
