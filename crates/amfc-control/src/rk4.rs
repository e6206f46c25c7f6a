//! Classical fourth-order Runge-Kutta over any state made of [`Real`] numbers: [`rk4_step`].
//!
//! ```text
//! k1 = f(t, x), k2 = f(t + h/2, x + h k1/2), k3 = f(t + h/2, x + h k2/2), k4 = f(t + h, x + h k3)
//! x(t + h) = x + h (k1 + 2 k2 + 2 k3 + k4) / 6
//! ```
//! Each entry is computed by the same operations in the same order, `x + k h/2` for a stage and
//! `x + ((k1 + (k2 + k3) 2) + k4) (h/6)` for the step, so a state split into parts (the plant,
//! a controller, a monitor) integrates to bitwise the same numbers as the parts joined.

use crate::real::{Float, Real};

/// The time (and step) type of a state `S`: its lanes' float (every lane shares the time grid).
pub type Time<S> = <<S as OdeState>::Scalar as Real>::Scalar;

/// A state RK4 can integrate: a fixed set of numbers of type [`OdeState::Scalar`].
pub trait OdeState: Copy + core::fmt::Debug {
    /// The numbers it is made of.
    type Scalar: Real;

    /// `self + k h`, entry by entry.
    fn add_scaled(&self, k: &Self, h: Self::Scalar) -> Self;

    /// `self + ((k1 + (k2 + k3) 2) + k4) h6`, entry by entry (RK4's combination, `h6 = h / 6`).
    fn rk4_combine(&self, k1: &Self, k2: &Self, k3: &Self, k4: &Self, h6: Self::Scalar) -> Self;

    /// True (per lane) where every entry is finite.
    fn is_finite(&self) -> <Self::Scalar as Real>::Mask;
}

impl<T: Real, const N: usize> OdeState for [T; N] {
    type Scalar = T;

    #[inline(always)]
    fn add_scaled(&self, k: &Self, h: T) -> Self {
        let mut out = *self;
        for i in 0..N {
            out[i] = self[i] + k[i] * h;
        }
        out
    }

    #[inline(always)]
    fn rk4_combine(&self, k1: &Self, k2: &Self, k3: &Self, k4: &Self, h6: T) -> Self {
        let two = T::lit(2.0);
        let mut out = *self;
        for i in 0..N {
            out[i] = self[i] + ((k1[i] + (k2[i] + k3[i]) * two) + k4[i]) * h6;
        }
        out
    }

    #[inline(always)]
    fn is_finite(&self) -> T::Mask {
        let zero = T::lit(0.0);
        self.iter()
            .fold(zero.eq(zero), |all, x| all & x.is_finite())
    }
}

impl<A: OdeState, B: OdeState<Scalar = A::Scalar>> OdeState for (A, B) {
    type Scalar = A::Scalar;

    #[inline(always)]
    fn add_scaled(&self, k: &Self, h: Self::Scalar) -> Self {
        (self.0.add_scaled(&k.0, h), self.1.add_scaled(&k.1, h))
    }

    #[inline(always)]
    fn rk4_combine(&self, k1: &Self, k2: &Self, k3: &Self, k4: &Self, h6: Self::Scalar) -> Self {
        (
            self.0.rk4_combine(&k1.0, &k2.0, &k3.0, &k4.0, h6),
            self.1.rk4_combine(&k1.1, &k2.1, &k3.1, &k4.1, h6),
        )
    }

    #[inline(always)]
    fn is_finite(&self) -> <Self::Scalar as Real>::Mask {
        self.0.is_finite() & self.1.is_finite()
    }
}

/// A right-hand side `f(t, x)` of `dx/dt = f(t, x)`; closures implement it. Stage times are one
/// float for every lane (lanes share the time grid): [`Time`].
pub trait Rhs<S: OdeState> {
    /// dx/dt at (t, x).
    fn eval(&mut self, t_s: Time<S>, x: &S) -> S;
}

impl<S: OdeState, F: FnMut(Time<S>, &S) -> S> Rhs<S> for F {
    #[inline(always)]
    fn eval(&mut self, t_s: Time<S>, x: &S) -> S {
        self(t_s, x)
    }
}

/// One RK4 step of `dx/dt = f(t, x)` from `(t_s, x)` over `h_s` seconds, in the state's own
/// precision.
#[inline(always)]
pub fn rk4_step<S: OdeState, F: Rhs<S>>(f: &mut F, t_s: Time<S>, x: &S, h_s: Time<S>) -> S {
    let half = <Time<S> as Float>::from_f32(0.5) * h_s;
    let half_t = S::Scalar::splat(half);
    let k1 = f.eval(t_s, x);
    let k2 = f.eval(t_s + half, &x.add_scaled(&k1, half_t));
    let k3 = f.eval(t_s + half, &x.add_scaled(&k2, half_t));
    let k4 = f.eval(t_s + h_s, &x.add_scaled(&k3, S::Scalar::splat(h_s)));
    x.rk4_combine(
        &k1,
        &k2,
        &k3,
        &k4,
        S::Scalar::splat(h_s / <Time<S> as Float>::from_f32(6.0)),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// dx/dt = -x: the error after one unit of time falls about 16-fold when the step halves.
    fn error(h: f64) -> f64 {
        let steps = (1.0 / h) as usize;
        let mut x = [1.0f64];
        for k in 0..steps {
            x = rk4_step(&mut |_t: f64, x: &[f64; 1]| [-x[0]], k as f64 * h, &x, h);
        }
        (x[0] - libm::exp(-1.0)).abs()
    }

    #[test]
    fn fourth_order() {
        let ratio = error(0.1) / error(0.05);
        assert!((14.0..18.0).contains(&ratio), "ratio {ratio}");
    }

    #[test]
    fn a_split_state_integrates_like_the_joined_one() {
        // dx/dt = [x1, -4 x0 - 0.3 x1 + cos-like forcing]: the same system as one array of 3 and
        // as ([2], [1]).
        let f3 = |t: f64, x: &[f64; 3]| [x[1], -4.0 * x[0] - 0.3 * x[1] + x[2] * t, -x[2]];
        let f21 = |t: f64, x: &([f64; 2], [f64; 1])| {
            let (a, b) = x;
            ([a[1], -4.0 * a[0] - 0.3 * a[1] + b[0] * t], [-b[0]])
        };
        let (mut joined, mut split) = ([0.1, 0.0, 1.0], ([0.1, 0.0], [1.0]));
        for k in 0..100 {
            let t = k as f64 * 0.01;
            joined = rk4_step(&mut { f3 }, t, &joined, 0.01);
            split = rk4_step(&mut { f21 }, t, &split, 0.01);
        }
        assert_eq!(joined[0].to_bits(), split.0[0].to_bits());
        assert_eq!(joined[1].to_bits(), split.0[1].to_bits());
        assert_eq!(joined[2].to_bits(), split.1[0].to_bits());
    }
}
