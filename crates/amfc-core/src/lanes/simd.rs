//! The lane types of x86-64, whose every operation is an explicit vector instruction:
//! [`Sse2x4`] (4 runs in two SSE2 registers, the baseline) and [`Avx2x8`] (8 runs in two AVX
//! registers, for CPUs with AVX2). Both are [`Pair`]s of a [`Register`] ([`Xmm`], [`Ymm`]):
//! the [`Real`] implementation is written once, over the register's operations.
//!
//! Each lane gives bitwise what one `f64` gives (amfc-control's `testing::agrees_with_f64` checks
//! every method on edge values in every lane):
//! - `+ - * /` and `sqrt` are the IEEE packed instructions (`addpd`, ..., `sqrtpd`), rounded as
//!   the scalar ones; nothing is fused (no FMA) or reordered;
//! - comparisons are the ordered predicates (false where a NaN is involved, as Rust's `<`);
//! - `abs` and `neg` clear and flip the sign bit, as `f64::abs` and `-x` do;
//! - `min`/`max` are x86's `minpd`/`maxpd` corrected for a NaN first operand, the sequence
//!   LLVM emits for `f64::min`/`max`: the other operand where one is NaN, and the first
//!   operand where the two compare equal (`max(-0, +0)` is -0);
//! - `select` is a bitwise blend (a NaN's payload and a zero's sign kept);
//! - `powf`, `sin` and the other per-lane calls ([`Real::map`]) are the scalar call per lane.
//!
//! The tokens. Every intrinsic is called through a `pulp` token, which proves the CPU has the
//! instructions. SSE2's ([`Sse2`]) is part of x86-64: `Sse2::try_new()` is a compile-time
//! check, free and safe. AVX's is not: [`Avx2x8`]'s operations take their [`Avx`] token from
//! [`avx`], the one `unsafe` of the crate, which makes it without checking the CPU again (a
//! check per operation would cost more than the operation). That is sound because an
//! [`Avx2x8`] is only ever made in a batch of `dispatch::Avx2`, a value made only by
//! `Avx2::try_new` after `pulp` has checked that the CPU has AVX2 (and with it AVX): this
//! module and the lane engine are private to amfc-core, and no other code names the type.
//! Debug builds check the CPU again where values are made ([`Real::splat`],
//! [`Real::from_fn`]).

use core::arch::x86_64::{
    __m128d, __m256d, _CMP_EQ_OQ, _CMP_GE_OQ, _CMP_GT_OQ, _CMP_LE_OQ, _CMP_LT_OQ, _CMP_UNORD_Q,
};
use core::fmt::Debug;
use core::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

use amfc_control::{Mask, Real};
use pulp::bytemuck::cast;
use pulp::core_arch::x86::{Avx, Sse2};

/// Four runs in two SSE2 registers: the x86-64 baseline's lane type.
pub(super) type Sse2x4 = Pair<Xmm>;

/// Eight runs in two AVX registers: the lane type of CPUs with AVX2 (only made in a batch that
/// checked the CPU; see the module's documentation).
pub(super) type Avx2x8 = Pair<Ymm>;

/// One vector register of f64 lanes, and the instructions on it (each one instruction, or
/// the fixed sequence its documentation gives).
pub(super) trait Register: Copy + Debug {
    /// f64 lanes per register.
    const LANES: usize;
    /// `x` in every lane.
    fn splat(x: f64) -> Self;
    /// Lane `i` is `f(i)`.
    fn from_fn(f: impl Fn(usize) -> f64) -> Self;
    /// Lane `i`.
    fn lane(self, i: usize) -> f64;
    /// IEEE `+`, per lane.
    fn add(self, o: Self) -> Self;
    /// IEEE `-`, per lane.
    fn sub(self, o: Self) -> Self;
    /// IEEE `*`, per lane.
    fn mul(self, o: Self) -> Self;
    /// IEEE `/`, per lane.
    fn div(self, o: Self) -> Self;
    /// IEEE square root, per lane.
    fn sqrt(self) -> Self;
    /// x86's `maxpd`: `self > o ? self : o` (so `o` where either is NaN, or both are zeros).
    fn max_x86(self, o: Self) -> Self;
    /// x86's `minpd`: `self < o ? self : o`.
    fn min_x86(self, o: Self) -> Self;
    /// Bitwise and.
    fn and(self, o: Self) -> Self;
    /// Bitwise or.
    fn or(self, o: Self) -> Self;
    /// Bitwise exclusive or.
    fn xor(self, o: Self) -> Self;
    /// All ones where `self > o` (ordered), zeros elsewhere.
    fn gt(self, o: Self) -> Self;
    /// All ones where `self >= o` (ordered).
    fn ge(self, o: Self) -> Self;
    /// All ones where `self < o` (ordered).
    fn lt(self, o: Self) -> Self;
    /// All ones where `self <= o` (ordered).
    fn le(self, o: Self) -> Self;
    /// All ones where `self == o` (ordered: never for NaN).
    fn eq(self, o: Self) -> Self;
    /// All ones where `self` or `o` is NaN.
    fn unordered(self, o: Self) -> Self;
    /// Per lane, `t` where the lane of `mask` (all ones or all zeros) is set, `f` elsewhere,
    /// bit for bit.
    fn blend(mask: Self, t: Self, f: Self) -> Self;
    /// Bit `i` set where lane `i`'s sign bit is.
    fn sign_bits(self) -> u32;
}

/// The SSE2 token: part of x86-64, so the check is `cfg!(target_feature = "sse2")`, true at
/// compile time, and the `None` arm is never compiled in.
#[inline(always)]
fn sse2() -> Sse2 {
    match Sse2::try_new() {
        Some(token) => token,
        None => unreachable!("x86-64 has SSE2"),
    }
}

/// The AVX token, not checked again: only [`Avx2x8`]'s operations call it, and an [`Avx2x8`]
/// exists only in a batch that `dispatch::Avx2::try_new` let run (see the module's
/// documentation).
#[inline(always)]
#[allow(unsafe_code)]
fn avx() -> Avx {
    // SAFETY: `Avx::new_unchecked` requires the CPU to have AVX. This function is private to
    // this module and called only by `Ymm`'s operations, and a `Ymm` is only made inside an
    // `Avx2x8`, which only the lane engine's batches of `dispatch::Avx2` make; an `Avx2` is
    // made only by `Avx2::try_new`, which returns one only after `pulp::x86::V3::try_new` has
    // detected AVX2 (which implies AVX) on this CPU. Debug builds re-check where values are
    // made (`Ymm::splat`, `Ymm::from_fn`).
    unsafe { Avx::new_unchecked() }
}

/// One SSE2 register: two f64 lanes.
#[derive(Debug, Clone, Copy)]
#[repr(transparent)]
pub(super) struct Xmm(__m128d);

impl Register for Xmm {
    const LANES: usize = 2;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        Xmm(sse2()._mm_set1_pd(x))
    }
    #[inline(always)]
    fn from_fn(f: impl Fn(usize) -> f64) -> Self {
        Xmm(cast([f(0), f(1)]))
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f64 {
        cast::<__m128d, [f64; 2]>(self.0)[i]
    }
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Xmm(sse2()._mm_add_pd(self.0, o.0))
    }
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Xmm(sse2()._mm_sub_pd(self.0, o.0))
    }
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        Xmm(sse2()._mm_mul_pd(self.0, o.0))
    }
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        Xmm(sse2()._mm_div_pd(self.0, o.0))
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Xmm(sse2()._mm_sqrt_pd(self.0))
    }
    #[inline(always)]
    fn max_x86(self, o: Self) -> Self {
        Xmm(sse2()._mm_max_pd(self.0, o.0))
    }
    #[inline(always)]
    fn min_x86(self, o: Self) -> Self {
        Xmm(sse2()._mm_min_pd(self.0, o.0))
    }
    #[inline(always)]
    fn and(self, o: Self) -> Self {
        Xmm(sse2()._mm_and_pd(self.0, o.0))
    }
    #[inline(always)]
    fn or(self, o: Self) -> Self {
        Xmm(sse2()._mm_or_pd(self.0, o.0))
    }
    #[inline(always)]
    fn xor(self, o: Self) -> Self {
        Xmm(sse2()._mm_xor_pd(self.0, o.0))
    }
    #[inline(always)]
    fn gt(self, o: Self) -> Self {
        Xmm(sse2()._mm_cmpgt_pd(self.0, o.0))
    }
    #[inline(always)]
    fn ge(self, o: Self) -> Self {
        Xmm(sse2()._mm_cmpge_pd(self.0, o.0))
    }
    #[inline(always)]
    fn lt(self, o: Self) -> Self {
        Xmm(sse2()._mm_cmplt_pd(self.0, o.0))
    }
    #[inline(always)]
    fn le(self, o: Self) -> Self {
        Xmm(sse2()._mm_cmple_pd(self.0, o.0))
    }
    #[inline(always)]
    fn eq(self, o: Self) -> Self {
        Xmm(sse2()._mm_cmpeq_pd(self.0, o.0))
    }
    #[inline(always)]
    fn unordered(self, o: Self) -> Self {
        Xmm(sse2()._mm_cmpunord_pd(self.0, o.0))
    }
    /// `(mask & t) | (!mask & f)`: SSE2 has no blend instruction.
    #[inline(always)]
    fn blend(mask: Self, t: Self, f: Self) -> Self {
        let s = sse2();
        Xmm(s._mm_or_pd(s._mm_and_pd(mask.0, t.0), s._mm_andnot_pd(mask.0, f.0)))
    }
    #[inline(always)]
    fn sign_bits(self) -> u32 {
        sse2()._mm_movemask_pd(self.0) as u32
    }
}

/// One AVX register: four f64 lanes.
#[derive(Debug, Clone, Copy)]
#[repr(transparent)]
pub(super) struct Ymm(__m256d);

impl Register for Ymm {
    const LANES: usize = 4;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        debug_assert!(
            pulp::x86::V3::is_available(),
            "AVX2 lanes on a CPU without AVX2"
        );
        Ymm(avx()._mm256_set1_pd(x))
    }
    #[inline(always)]
    fn from_fn(f: impl Fn(usize) -> f64) -> Self {
        debug_assert!(
            pulp::x86::V3::is_available(),
            "AVX2 lanes on a CPU without AVX2"
        );
        Ymm(cast([f(0), f(1), f(2), f(3)]))
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f64 {
        cast::<__m256d, [f64; 4]>(self.0)[i]
    }
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Ymm(avx()._mm256_add_pd(self.0, o.0))
    }
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Ymm(avx()._mm256_sub_pd(self.0, o.0))
    }
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        Ymm(avx()._mm256_mul_pd(self.0, o.0))
    }
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        Ymm(avx()._mm256_div_pd(self.0, o.0))
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Ymm(avx()._mm256_sqrt_pd(self.0))
    }
    #[inline(always)]
    fn max_x86(self, o: Self) -> Self {
        Ymm(avx()._mm256_max_pd(self.0, o.0))
    }
    #[inline(always)]
    fn min_x86(self, o: Self) -> Self {
        Ymm(avx()._mm256_min_pd(self.0, o.0))
    }
    #[inline(always)]
    fn and(self, o: Self) -> Self {
        Ymm(avx()._mm256_and_pd(self.0, o.0))
    }
    #[inline(always)]
    fn or(self, o: Self) -> Self {
        Ymm(avx()._mm256_or_pd(self.0, o.0))
    }
    #[inline(always)]
    fn xor(self, o: Self) -> Self {
        Ymm(avx()._mm256_xor_pd(self.0, o.0))
    }
    #[inline(always)]
    fn gt(self, o: Self) -> Self {
        Ymm(avx()._mm256_cmp_pd::<_CMP_GT_OQ>(self.0, o.0))
    }
    #[inline(always)]
    fn ge(self, o: Self) -> Self {
        Ymm(avx()._mm256_cmp_pd::<_CMP_GE_OQ>(self.0, o.0))
    }
    #[inline(always)]
    fn lt(self, o: Self) -> Self {
        Ymm(avx()._mm256_cmp_pd::<_CMP_LT_OQ>(self.0, o.0))
    }
    #[inline(always)]
    fn le(self, o: Self) -> Self {
        Ymm(avx()._mm256_cmp_pd::<_CMP_LE_OQ>(self.0, o.0))
    }
    #[inline(always)]
    fn eq(self, o: Self) -> Self {
        Ymm(avx()._mm256_cmp_pd::<_CMP_EQ_OQ>(self.0, o.0))
    }
    #[inline(always)]
    fn unordered(self, o: Self) -> Self {
        Ymm(avx()._mm256_cmp_pd::<_CMP_UNORD_Q>(self.0, o.0))
    }
    /// `vblendvpd`, which picks by each lane's sign bit: the same as a bitwise blend for a
    /// mask whose lanes are all ones or all zeros (what the comparisons give).
    #[inline(always)]
    fn blend(mask: Self, t: Self, f: Self) -> Self {
        Ymm(avx()._mm256_blendv_pd(f.0, t.0, mask.0))
    }
    #[inline(always)]
    fn sign_bits(self) -> u32 {
        avx()._mm256_movemask_pd(self.0) as u32
    }
}

/// Two registers of lanes, the low one holding lanes `0..R::LANES`: two registers in flight
/// hide the square root's latency (docs/performance.md, "Lanes").
#[derive(Debug, Clone, Copy)]
pub(super) struct Pair<R> {
    lo: R,
    hi: R,
}

impl<R: Register> Pair<R> {
    #[inline(always)]
    fn each(self, f: impl Fn(R) -> R) -> Self {
        Pair {
            lo: f(self.lo),
            hi: f(self.hi),
        }
    }

    #[inline(always)]
    fn each2(self, o: Self, f: impl Fn(R, R) -> R) -> Self {
        Pair {
            lo: f(self.lo, o.lo),
            hi: f(self.hi, o.hi),
        }
    }

    /// The sign bit (bit 63) in every lane.
    #[inline(always)]
    fn sign_bit() -> R {
        R::splat(-0.0)
    }
}

/// The result of a comparison of [`Pair`]s: per lane all ones (true) or all zeros (false).
#[derive(Debug, Clone, Copy)]
pub(super) struct PairMask<R>(Pair<R>);

impl<R: Register> BitAnd for PairMask<R> {
    type Output = Self;
    #[inline(always)]
    fn bitand(self, o: Self) -> Self {
        PairMask(self.0.each2(o.0, R::and))
    }
}

impl<R: Register> BitOr for PairMask<R> {
    type Output = Self;
    #[inline(always)]
    fn bitor(self, o: Self) -> Self {
        PairMask(self.0.each2(o.0, R::or))
    }
}

impl<R: Register> Not for PairMask<R> {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        let ones = R::splat(f64::from_bits(u64::MAX));
        PairMask(self.0.each(
            #[inline(always)]
            |m| m.xor(ones),
        ))
    }
}

impl<R: Register> Mask for PairMask<R> {
    #[inline(always)]
    fn any(self) -> bool {
        (self.0.lo.sign_bits() | self.0.hi.sign_bits()) != 0
    }
    #[inline(always)]
    fn all(self) -> bool {
        (self.0.lo.sign_bits() & self.0.hi.sign_bits()) == (1 << R::LANES) - 1
    }
    #[inline(always)]
    fn lane(self, i: usize) -> bool {
        self.0.lane(i).to_bits() != 0
    }
}

macro_rules! binary {
    ($trait:ident, $method:ident) => {
        impl<R: Register> $trait for Pair<R> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, o: Self) -> Self {
                self.each2(o, R::$method)
            }
        }
    };
}

binary!(Add, add);
binary!(Sub, sub);
binary!(Mul, mul);
binary!(Div, div);

impl<R: Register> Neg for Pair<R> {
    type Output = Self;
    /// The sign bit flipped, as `-x` on an f64 (NaN too).
    #[inline(always)]
    fn neg(self) -> Self {
        let sign = Self::sign_bit();
        self.each(
            #[inline(always)]
            |x| x.xor(sign),
        )
    }
}

impl<R: Register> Real for Pair<R> {
    type Scalar = f64;
    type Mask = PairMask<R>;
    const LANES: usize = 2 * R::LANES;

    #[inline(always)]
    fn splat(x: f64) -> Self {
        let r = R::splat(x);
        Pair { lo: r, hi: r }
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f64 {
        if i < R::LANES {
            self.lo.lane(i)
        } else {
            self.hi.lane(i - R::LANES)
        }
    }
    #[inline(always)]
    fn from_fn(f: impl Fn(usize) -> f64) -> Self {
        Pair {
            lo: R::from_fn(&f),
            hi: R::from_fn(|i| f(i + R::LANES)),
        }
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        self.each(
            #[inline(always)]
            |r| R::from_fn(|i| f(r.lane(i))),
        )
    }
    #[inline(always)]
    fn zip_map(self, other: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        self.each2(
            other,
            #[inline(always)]
            |a, b| R::from_fn(|i| f(a.lane(i), b.lane(i))),
        )
    }
    #[inline(always)]
    fn gt(self, o: Self) -> PairMask<R> {
        PairMask(self.each2(o, R::gt))
    }
    #[inline(always)]
    fn ge(self, o: Self) -> PairMask<R> {
        PairMask(self.each2(o, R::ge))
    }
    #[inline(always)]
    fn lt(self, o: Self) -> PairMask<R> {
        PairMask(self.each2(o, R::lt))
    }
    #[inline(always)]
    fn le(self, o: Self) -> PairMask<R> {
        PairMask(self.each2(o, R::le))
    }
    #[inline(always)]
    fn eq(self, o: Self) -> PairMask<R> {
        PairMask(self.each2(o, R::eq))
    }
    /// `|x| < inf`, as `f64::is_finite`.
    #[inline(always)]
    fn is_finite(self) -> PairMask<R> {
        let inf = R::splat(f64::INFINITY);
        PairMask(self.abs().each(
            #[inline(always)]
            |x| x.lt(inf),
        ))
    }
    /// `|x| == inf`, as `f64::is_infinite`.
    #[inline(always)]
    fn is_infinite(self) -> PairMask<R> {
        let inf = R::splat(f64::INFINITY);
        PairMask(self.abs().each(
            #[inline(always)]
            |x| x.eq(inf),
        ))
    }
    #[inline(always)]
    fn select(mask: PairMask<R>, if_true: Self, if_false: Self) -> Self {
        Pair {
            lo: R::blend(mask.0.lo, if_true.lo, if_false.lo),
            hi: R::blend(mask.0.hi, if_true.hi, if_false.hi),
        }
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        self.each(R::sqrt)
    }
    /// The sign bit cleared, as `f64::abs` (NaN too).
    #[inline(always)]
    fn abs(self) -> Self {
        let magnitude = R::splat(f64::from_bits(!(-0.0f64).to_bits()));
        self.each(
            #[inline(always)]
            |x| x.and(magnitude),
        )
    }
    /// `f64::max` as LLVM compiles it for x86: `b` where `a` is NaN, else `maxpd(b, a)`
    /// (`b > a ? b : a`: `a` where `b` is NaN or the two are equal).
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        self.each2(
            o,
            #[inline(always)]
            |a, b| R::blend(a.unordered(a), b, b.max_x86(a)),
        )
    }
    /// `f64::min` likewise: `b` where `a` is NaN, else `minpd(b, a)`.
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        self.each2(
            o,
            #[inline(always)]
            |a, b| R::blend(a.unordered(a), b, b.min_x86(a)),
        )
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact lane values are the point
mod tests {
    use super::*;
    use amfc_control::testing::agrees_with_f64;

    #[test]
    fn sse2_lanes_agree_with_f64_bit_for_bit_on_edge_values() {
        agrees_with_f64::<Sse2x4>();
    }

    #[test]
    fn avx2_lanes_agree_with_f64_bit_for_bit_on_edge_values() {
        if !pulp::x86::V3::is_available() {
            // Never made on such a CPU (the dispatch runs the baseline): nothing to check.
            return;
        }
        agrees_with_f64::<Avx2x8>();
    }

    #[test]
    fn masks_read_their_lanes_and_the_pair_keeps_lane_order() {
        let x = Sse2x4::from_fn(|i| i as f64);
        let m = x.ge(Sse2x4::splat(2.0));
        assert_eq!([0, 1, 2, 3].map(|i| m.lane(i)), [false, false, true, true]);
        assert!(m.any() && !m.all());
        assert_eq!([0, 1, 2, 3].map(|i| x.lane(i)), [0.0, 1.0, 2.0, 3.0]);
    }
}
