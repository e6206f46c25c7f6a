//! Classical fourth-order Runge-Kutta: [`rk4_step`], generic over the state size and knowing
//! nothing about hydraulics.
//!
//! ```text
//! k1 = f(t, x), k2 = f(t + h/2, x + h k1/2), k3 = f(t + h/2, x + h k2/2), k4 = f(t + h, x + h k3)
//! x(t + h) = x + h (k1 + 2 k2 + 2 k3 + k4) / 6
//! ```

use nalgebra::SVector;

/// A right-hand side `f(t, x)` of `dx/dt = f(t, x)`. Closures implement it; the simulation
/// implements it on small structs whose `eval` is `#[inline(always)]`, so the four stages of a
/// step inline into one block (a closure's body is left to the optimiser's judgement).
pub trait Rhs<const N: usize> {
    /// dx/dt at (t, x).
    fn eval(&mut self, t_s: f64, x: &SVector<f64, N>) -> SVector<f64, N>;
}

impl<const N: usize, F> Rhs<N> for F
where
    F: FnMut(f64, &SVector<f64, N>) -> SVector<f64, N>,
{
    #[inline(always)]
    fn eval(&mut self, t_s: f64, x: &SVector<f64, N>) -> SVector<f64, N> {
        self(t_s, x)
    }
}

/// One RK4 step of `dx/dt = f(t, x)` from `(t_s, x)` over `h_s` seconds.
#[inline(always)]
pub fn rk4_step<const N: usize, F: Rhs<N>>(
    f: &mut F,
    t_s: f64,
    x: &SVector<f64, N>,
    h_s: f64,
) -> SVector<f64, N> {
    let half = 0.5 * h_s;
    let k1 = f.eval(t_s, x);
    let k2 = f.eval(t_s + half, &(x + k1 * half));
    let k3 = f.eval(t_s + half, &(x + k2 * half));
    let k4 = f.eval(t_s + h_s, &(x + k3 * h_s));
    x + (k1 + (k2 + k3) * 2.0 + k4) * (h_s / 6.0)
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact results (0, limits, copies) are compared exactly
mod tests {
    use super::*;
    use crate::testing::{first_order_lag, mass_spring_damper};
    use nalgebra::{Vector1, Vector2};

    fn global_error_lag(h: f64) -> f64 {
        let (problem, exact) = first_order_lag();
        let steps = (1.0 / h).round() as usize;
        let mut x = Vector1::new(problem.x0);
        let mut f = |t: f64, x: &Vector1<f64>| Vector1::new(problem.rhs(t, x[0]));
        for k in 0..steps {
            x = rk4_step(&mut f, k as f64 * h, &x, h);
        }
        (x[0] - exact(1.0)).abs()
    }

    fn global_error_msd(h: f64) -> f64 {
        let (problem, exact) = mass_spring_damper();
        let steps = (1.0 / h).round() as usize;
        let mut x = Vector2::new(problem.x0, problem.v0);
        let mut f = |_t: f64, x: &Vector2<f64>| problem.rhs(x);
        for k in 0..steps {
            x = rk4_step(&mut f, k as f64 * h, &x, h);
        }
        let (xe, ve) = exact(1.0);
        ((x[0] - xe).powi(2) + (x[1] - ve).powi(2)).sqrt()
    }

    #[test]
    fn global_error_falls_sixteen_fold_when_the_step_halves() {
        for err in [global_error_lag as fn(f64) -> f64, global_error_msd] {
            let coarse = err(0.02);
            let fine = err(0.01);
            let ratio = coarse / fine;
            assert!(
                (13.0..19.0).contains(&ratio),
                "error ratio {ratio} (coarse {coarse:e}, fine {fine:e}) is not about 16"
            );
            let order = ratio.log2();
            assert!((order - 4.0).abs() < 0.25, "observed order {order}");
        }
    }
}
