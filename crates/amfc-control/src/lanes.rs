//! SIMD lanes: [`F64Lanes`], N runs' `f64`s side by side, a [`Real`] whose every operation is the
//! `f64` one applied lane by lane, and [`LaneMask`], its comparisons' results.
//!
//! The arithmetic is written once, as plain loops over `[f64; N]` that the compiler may turn
//! into vector instructions (`addpd`, `sqrtpd`, `cmppd`, bitwise blends) for the target it
//! compiles for: the portable lane type, any N, no unsafe code. On x86-64 amfc-core's lane
//! engine runs explicit vector types instead (its `lanes::simd`: two SSE2 or AVX registers,
//! every operation one instruction, which its SLP-vectorised form did not reach), through the
//! same [`Real`] trait and the same laws; this type is its form on other architectures.
//!
//! Each lane gives bitwise what one `f64` run gives:
//! - `+ - * /`, `sqrt`, `abs`, the comparisons, `min` and `max` are IEEE 754 operations, rounded
//!   the same way in a vector register as in a scalar one, and no operation is fused (no FMA)
//!   or reordered (Rust never contracts or reassociates floating point);
//! - a branch of the `f64` form (sign, dead zone, clamp, saturation) is a [`Real::select`] here,
//!   a bitwise blend of two values computed exactly as the branch computes them;
//! - functions without a bitwise-equal vector form (`powf`, `sin`) are the scalar call per lane
//!   ([`Real::map`]).
//!
//! The tests run every method against `f64` over edge values (±0, NaN, ±inf, subnormals) in
//! every lane position ([`crate::testing::agrees_with_f64`]).

use core::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

use crate::real::{sqrt, Mask, Real};

/// N `f64`s advanced together, one run per lane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct F64Lanes<const N: usize>(pub [f64; N]);

/// Two lanes: one SSE2 register.
pub type F64x2 = F64Lanes<2>;
/// Four lanes: one AVX2 register, or two SSE2 ones.
pub type F64x4 = F64Lanes<4>;
/// Eight lanes: two AVX2 registers, or four SSE2 ones.
pub type F64x8 = F64Lanes<8>;

/// The result of a comparison of [`F64Lanes`]: per lane, all ones (true) or all zeros (false), the
/// form vector compares give and bitwise blends take.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LaneMask<const N: usize>(pub [u64; N]);

impl<const N: usize> LaneMask<N> {
    /// The mask whose lane `i` is `f(i)`.
    #[inline(always)]
    pub fn from_fn(f: impl Fn(usize) -> bool) -> Self {
        LaneMask(core::array::from_fn(|i| if f(i) { u64::MAX } else { 0 }))
    }
}

#[inline(always)]
fn lanewise<const N: usize, A: Copy, B: Copy, R: Copy + Default>(
    a: [A; N],
    b: [B; N],
    f: impl Fn(A, B) -> R,
) -> [R; N] {
    let mut out = [R::default(); N];
    for (i, o) in out.iter_mut().enumerate() {
        *o = f(a[i], b[i]);
    }
    out
}

#[inline(always)]
fn bits(mask: bool) -> u64 {
    if mask {
        u64::MAX
    } else {
        0
    }
}

impl<const N: usize> BitAnd for LaneMask<N> {
    type Output = Self;
    #[inline(always)]
    fn bitand(self, o: Self) -> Self {
        LaneMask(lanewise(self.0, o.0, |a, b| a & b))
    }
}

impl<const N: usize> BitOr for LaneMask<N> {
    type Output = Self;
    #[inline(always)]
    fn bitor(self, o: Self) -> Self {
        LaneMask(lanewise(self.0, o.0, |a, b| a | b))
    }
}

impl<const N: usize> Not for LaneMask<N> {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        LaneMask(lanewise(self.0, self.0, |a, _| !a))
    }
}

impl<const N: usize> LaneMask<N> {
    /// Bit `i` set where lane `i` is true (N <= 64): each lane's sign bit, gathered, which the
    /// compiler makes one `movmskpd` per register.
    #[inline(always)]
    fn sign_bits(self) -> u64 {
        let mut out = 0u64;
        for (i, &m) in self.0.iter().enumerate() {
            out |= u64::from((m as i64) < 0) << i;
        }
        out
    }
}

impl<const N: usize> Mask for LaneMask<N> {
    #[inline(always)]
    fn lane(self, i: usize) -> bool {
        self.0[i] != 0
    }
    #[inline(always)]
    fn any(self) -> bool {
        if N <= 64 {
            self.sign_bits() != 0
        } else {
            self.0.iter().any(|&m| m != 0)
        }
    }
    #[inline(always)]
    fn all(self) -> bool {
        if N <= 64 {
            self.sign_bits() == u64::MAX >> (64 - N)
        } else {
            self.0.iter().all(|&m| m != 0)
        }
    }
}

macro_rules! binary {
    ($trait:ident, $method:ident, $op:tt) => {
        impl<const N: usize> $trait for F64Lanes<N> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, o: Self) -> Self {
                F64Lanes(lanewise(self.0, o.0, |a, b| a $op b))
            }
        }
    };
}

binary!(Add, add, +);
binary!(Sub, sub, -);
binary!(Mul, mul, *);
binary!(Div, div, /);

impl<const N: usize> Neg for F64Lanes<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        F64Lanes(lanewise(self.0, self.0, |a, _| -a))
    }
}

impl<const N: usize> Real for F64Lanes<N> {
    type Scalar = f64;
    type Mask = LaneMask<N>;
    const LANES: usize = N;

    #[inline(always)]
    fn splat(x: f64) -> Self {
        F64Lanes([x; N])
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f64 {
        self.0[i]
    }
    #[inline(always)]
    fn from_fn(f: impl Fn(usize) -> f64) -> Self {
        F64Lanes(core::array::from_fn(f))
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        F64Lanes(lanewise(self.0, self.0, |a, _| f(a)))
    }
    #[inline(always)]
    fn zip_map(self, other: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        F64Lanes(lanewise(self.0, other.0, f))
    }
    #[inline(always)]
    fn gt(self, o: Self) -> LaneMask<N> {
        LaneMask(lanewise(self.0, o.0, |a, b| bits(a > b)))
    }
    #[inline(always)]
    fn ge(self, o: Self) -> LaneMask<N> {
        LaneMask(lanewise(self.0, o.0, |a, b| bits(a >= b)))
    }
    #[inline(always)]
    fn lt(self, o: Self) -> LaneMask<N> {
        LaneMask(lanewise(self.0, o.0, |a, b| bits(a < b)))
    }
    #[inline(always)]
    fn le(self, o: Self) -> LaneMask<N> {
        LaneMask(lanewise(self.0, o.0, |a, b| bits(a <= b)))
    }
    #[inline(always)]
    #[allow(clippy::float_cmp)] // the IEEE comparison is the point
    fn eq(self, o: Self) -> LaneMask<N> {
        LaneMask(lanewise(self.0, o.0, |a, b| bits(a == b)))
    }
    #[inline(always)]
    fn is_finite(self) -> LaneMask<N> {
        LaneMask(lanewise(self.0, self.0, |a, _| bits(a.is_finite())))
    }
    #[inline(always)]
    fn is_infinite(self) -> LaneMask<N> {
        LaneMask(lanewise(self.0, self.0, |a, _| bits(a.is_infinite())))
    }
    /// A bitwise blend: `(mask & t) | (!mask & f)` on the bit patterns, so the value chosen is
    /// the one given, bit for bit (a NaN's payload, a zero's sign).
    #[inline(always)]
    fn select(mask: LaneMask<N>, if_true: Self, if_false: Self) -> Self {
        let mut out = [0.0; N];
        for (i, o) in out.iter_mut().enumerate() {
            let m = mask.0[i];
            *o = f64::from_bits((m & if_true.0[i].to_bits()) | (!m & if_false.0[i].to_bits()));
        }
        F64Lanes(out)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        F64Lanes(lanewise(self.0, self.0, |a, _| sqrt(a)))
    }
    #[inline(always)]
    fn abs(self) -> Self {
        F64Lanes(lanewise(self.0, self.0, |a, _| f64::abs(a)))
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        F64Lanes(lanewise(self.0, o.0, f64::max))
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        F64Lanes(lanewise(self.0, o.0, f64::min))
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact results are the point
mod tests {
    use super::*;
    use crate::testing::agrees_with_f64;

    /// A one-lane type that keeps every provided method of [`Real`] (select-based `sign`,
    /// `clamp`, `signed_sqrt`, `choose`, `powf`, `sin`), as a SIMD type without overrides would.
    #[derive(Debug, Clone, Copy)]
    struct One(f64);
    macro_rules! one_op {
        ($trait:ident, $method:ident, $op:tt) => {
            impl $trait for One {
                type Output = One;
                fn $method(self, o: One) -> One {
                    One(self.0 $op o.0)
                }
            }
        };
    }
    one_op!(Add, add, +);
    one_op!(Sub, sub, -);
    one_op!(Mul, mul, *);
    one_op!(Div, div, /);
    impl Neg for One {
        type Output = One;
        fn neg(self) -> One {
            One(-self.0)
        }
    }
    impl Real for One {
        type Scalar = f64;
        type Mask = bool;
        const LANES: usize = 1;
        fn splat(x: f64) -> Self {
            One(x)
        }
        fn lane(self, _i: usize) -> f64 {
            self.0
        }
        fn from_fn(f: impl Fn(usize) -> f64) -> Self {
            One(f(0))
        }
        fn map(self, f: impl Fn(f64) -> f64) -> Self {
            One(f(self.0))
        }
        fn zip_map(self, o: Self, f: impl Fn(f64, f64) -> f64) -> Self {
            One(f(self.0, o.0))
        }
        fn gt(self, o: Self) -> bool {
            self.0 > o.0
        }
        fn ge(self, o: Self) -> bool {
            self.0 >= o.0
        }
        fn lt(self, o: Self) -> bool {
            self.0 < o.0
        }
        fn le(self, o: Self) -> bool {
            self.0 <= o.0
        }
        fn eq(self, o: Self) -> bool {
            self.0 == o.0
        }
        fn is_finite(self) -> bool {
            self.0.is_finite()
        }
        fn is_infinite(self) -> bool {
            self.0.is_infinite()
        }
        fn select(m: bool, t: Self, f: Self) -> Self {
            if m {
                t
            } else {
                f
            }
        }
        fn sqrt(self) -> Self {
            One(sqrt(self.0))
        }
        fn abs(self) -> Self {
            One(self.0.abs())
        }
        fn max(self, o: Self) -> Self {
            One(self.0.max(o.0))
        }
        fn min(self, o: Self) -> Self {
            One(self.0.min(o.0))
        }
    }

    #[test]
    fn lanes_agree_with_f64_bit_for_bit_on_edge_values() {
        agrees_with_f64::<F64x2>();
        agrees_with_f64::<F64x4>();
        agrees_with_f64::<F64x8>();
        agrees_with_f64::<F64Lanes<3>>();
    }

    #[test]
    fn the_provided_defaults_agree_with_f64_bit_for_bit_on_edge_values() {
        agrees_with_f64::<One>();
    }

    #[test]
    fn masks_from_lanes_and_back() {
        let m = LaneMask::<4>::from_fn(|i| i % 2 == 1);
        assert_eq!(m.0, [0, u64::MAX, 0, u64::MAX]);
        assert!(m.any() && !m.all() && m.lane(3) && !m.lane(0));
        assert!(LaneMask::<4>::from_fn(|_| true).all());
        assert!(!LaneMask::<4>::from_fn(|_| false).any());
    }
}
