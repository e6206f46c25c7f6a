//! The numbers the laws are written over: [`Real`], a small float trait whose branches are
//! selects; [`Float`], one float (`f64`, or `f32` for a single-precision FPU); [`Real64`], what
//! has f64 lanes (the simulator's numbers).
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
    /// True when it holds in lane `i` (`i` below the number of lanes).
    fn lane(self, i: usize) -> bool;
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
    #[inline(always)]
    fn lane(self, _i: usize) -> bool {
        self
    }
}

/// A float, or a bundle of floats advanced together (SIMD lanes), with the operations the laws
/// and the plant need. Arithmetic is IEEE 754 in every lane, in the precision of
/// [`Real::Scalar`] (f64, or f32 for a controller on a single-precision FPU): nothing is computed
/// in another type along the way.
pub trait Real:
    Copy
    + Debug
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// The float of one lane: `f64` or `f32` (for the floats themselves, `Self`). Times and
    /// steps, which every lane shares, are of this type.
    type Scalar: Float;

    /// A comparison's result.
    type Mask: Mask;

    /// How many runs one value holds (1 for a float).
    const LANES: usize;

    /// `x` in every lane.
    fn splat(x: Self::Scalar) -> Self;

    /// Lane `i`'s value (`i < LANES`).
    fn lane(self, i: usize) -> Self::Scalar;

    /// The value whose lane `i` is `f(i)`.
    fn from_fn(f: impl Fn(usize) -> Self::Scalar) -> Self;

    /// `f` applied to each lane with the scalar call (for `powf`, `sin`, a table lookup).
    fn map(self, f: impl Fn(Self::Scalar) -> Self::Scalar) -> Self;

    /// `f` applied to each pair of lanes with the scalar call.
    fn zip_map(self, other: Self, f: impl Fn(Self::Scalar, Self::Scalar) -> Self::Scalar) -> Self;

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

    /// Per lane, `if_true()` where `mask` holds and `if_false()` elsewhere; a branch for a
    /// float, so only the side taken is computed. Lanes compute a side only when some lane
    /// takes it.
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

    /// A constant: `x` in every lane, in this type's precision. For the small literals the laws
    /// need (0, ±1, 2, 0.5, 6): each is exact in f32, so it is the same number in every type.
    /// A constant that f32 cannot hold exactly (0.1, a physical value) is not one of these: it is
    /// a parameter, given in the law's own type.
    #[inline(always)]
    fn lit(x: f32) -> Self {
        Self::splat(<Self::Scalar as Float>::from_f32(x))
    }

    /// `x^n`, per lane with the scalar type's `powf`.
    #[inline(always)]
    fn powf(self, n: Self) -> Self {
        self.zip_map(n, Float::scalar_powf)
    }

    /// `sin(x)`, per lane with the scalar type's `sin`.
    #[inline(always)]
    fn sin(self) -> Self {
        self.map(Float::scalar_sin)
    }

    /// `sgn(x)`: 1 for x > 0, -1 for x < 0, 0 for 0 (and for NaN), unlike `f64::signum`, which
    /// gives 1 at +0.
    #[inline(always)]
    fn sign(self) -> Self {
        let zero = Self::lit(0.0);
        Self::select(
            self.gt(zero),
            Self::lit(1.0),
            Self::select(self.lt(zero), Self::lit(-1.0), zero),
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
        let zero = Self::lit(0.0);
        Self::choose(
            self.ge(zero),
            #[inline(always)]
            || self.sqrt(),
            #[inline(always)]
            || -(-self).sqrt(),
        )
    }
}

/// A [`Real`] whose lanes are f64: what the plant, the simulation and the metrics compute in
/// (f64 itself, or f64 lanes).
pub trait Real64: Real<Scalar = f64> {}

impl<T: Real<Scalar = f64>> Real64 for T {}

/// One float, `f64` or `f32`: a [`Real`] of one lane whose comparisons are `bool`s, so laws
/// that keep state across samples (the discrete controllers) can branch on them.
pub trait Float: Real<Scalar = Self, Mask = bool> + PartialOrd {
    /// The smallest positive normal number.
    const MIN_POSITIVE: Self;
    /// The range of a number whose square is a finite normal number, as a message says it.
    const NORMAL_SQUARES: &'static str;
    /// The float nearest `x` (exact: every f32 is an f64).
    fn from_f32(x: f32) -> Self;
    /// The float nearest `x` (f64: `x` itself; f32: rounded to nearest).
    fn from_f64(x: f64) -> Self;
    /// The value as an f64 (exact).
    fn to_f64(self) -> f64;
    /// `x^n` in this precision (libm's `pow` or `powf`, the standard library's with `std`).
    fn scalar_powf(x: Self, n: Self) -> Self;
    /// `sin(x)` in this precision.
    fn scalar_sin(x: Self) -> Self;
}

/// The [`Real`] of one float type: its operations are the type's own, and every branch a branch.
macro_rules! float_real {
    ($t:ty, $sqrt:path, $powf:path, $sin:path) => {
        impl Real for $t {
            type Scalar = $t;
            type Mask = bool;
            const LANES: usize = 1;

            #[inline(always)]
            fn splat(x: $t) -> Self {
                x
            }
            #[inline(always)]
            fn lane(self, _i: usize) -> $t {
                self
            }
            #[inline(always)]
            fn from_fn(f: impl Fn(usize) -> $t) -> Self {
                f(0)
            }
            #[inline(always)]
            fn map(self, f: impl Fn($t) -> $t) -> Self {
                f(self)
            }
            #[inline(always)]
            fn zip_map(self, other: Self, f: impl Fn($t, $t) -> $t) -> Self {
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
                <$t>::is_finite(self)
            }
            #[inline(always)]
            fn is_infinite(self) -> bool {
                <$t>::is_infinite(self)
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
            fn choose(
                mask: bool,
                if_true: impl FnOnce() -> Self,
                if_false: impl FnOnce() -> Self,
            ) -> Self {
                if mask {
                    if_true()
                } else {
                    if_false()
                }
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                $sqrt(self)
            }
            #[inline(always)]
            fn abs(self) -> Self {
                <$t>::abs(self)
            }
            #[inline(always)]
            fn max(self, other: Self) -> Self {
                <$t>::max(self, other)
            }
            #[inline(always)]
            fn min(self, other: Self) -> Self {
                <$t>::min(self, other)
            }
            #[inline(always)]
            fn lit(x: f32) -> Self {
                <$t as Float>::from_f32(x)
            }
            #[inline(always)]
            fn powf(self, n: Self) -> Self {
                $powf(self, n)
            }
            #[inline(always)]
            fn sin(self) -> Self {
                $sin(self)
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
    };
}

float_real!(f64, sqrt, powf, sin);
float_real!(f32, sqrt_f32, powf_f32, sin_f32);

impl Float for f64 {
    const MIN_POSITIVE: Self = f64::MIN_POSITIVE;
    const NORMAL_SQUARES: &'static str =
        "such that w_m^2 and 2 z_m w_m are finite normal numbers (about 1e-150 .. 1e150)";
    #[inline(always)]
    fn from_f32(x: f32) -> Self {
        f64::from(x)
    }
    #[inline(always)]
    fn from_f64(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline(always)]
    fn scalar_powf(x: Self, n: Self) -> Self {
        powf(x, n)
    }
    #[inline(always)]
    fn scalar_sin(x: Self) -> Self {
        sin(x)
    }
}

impl Float for f32 {
    const MIN_POSITIVE: Self = f32::MIN_POSITIVE;
    const NORMAL_SQUARES: &'static str =
        "such that w_m^2 and 2 z_m w_m are finite normal f32 numbers (about 1e-19 .. 1e19)";
    #[inline(always)]
    fn from_f32(x: f32) -> Self {
        x
    }
    #[inline(always)]
    #[allow(clippy::cast_possible_truncation)] // rounding to f32 is the point
    fn from_f64(x: f64) -> Self {
        x as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    #[inline(always)]
    fn scalar_powf(x: Self, n: Self) -> Self {
        powf_f32(x, n)
    }
    #[inline(always)]
    fn scalar_sin(x: Self) -> Self {
        sin_f32(x)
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

/// Square root in single precision: the standard library's with `std`, libm's without (both
/// correctly rounded).
#[inline(always)]
pub fn sqrt_f32(x: f32) -> f32 {
    #[cfg(feature = "std")]
    {
        std::primitive::f32::sqrt(x)
    }
    #[cfg(not(feature = "std"))]
    {
        libm::sqrtf(x)
    }
}

/// `x^n` in single precision: the standard library's with `std`, libm's without.
#[inline(always)]
pub fn powf_f32(x: f32, n: f32) -> f32 {
    #[cfg(feature = "std")]
    {
        std::primitive::f32::powf(x, n)
    }
    #[cfg(not(feature = "std"))]
    {
        libm::powf(x, n)
    }
}

/// `sin(x)` in single precision: the standard library's with `std`, libm's without.
#[inline(always)]
pub fn sin_f32(x: f32) -> f32 {
    #[cfg(feature = "std")]
    {
        std::primitive::f32::sin(x)
    }
    #[cfg(not(feature = "std"))]
    {
        libm::sinf(x)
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
