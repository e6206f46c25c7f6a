//! Classical fourth-order Runge-Kutta, [`rk4_step`], over any state made of numbers and knowing
//! nothing about hydraulics: the implementation lives in [`amfc_control::rk4`] (one copy for the
//! simulator, the controllers' reference model and the SIMD lanes), re-exported here.
//!
//! ```text
//! k1 = f(t, x), k2 = f(t + h/2, x + h k1/2), k3 = f(t + h/2, x + h k2/2), k4 = f(t + h, x + h k3)
//! x(t + h) = x + h (k1 + 2 k2 + 2 k3 + k4) / 6
//! ```

pub use amfc_control::rk4::{rk4_step, OdeState, Rhs};

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact results (0, limits, copies) are compared exactly
mod tests {
    use super::*;
    use crate::testing::{first_order_lag, mass_spring_damper};

    fn global_error_lag(h: f64) -> f64 {
        let (problem, exact) = first_order_lag();
        let steps = (1.0 / h).round() as usize;
        let mut x = [problem.x0];
        let mut f = |t: f64, x: &[f64; 1]| [problem.rhs(t, x[0])];
        for k in 0..steps {
            x = rk4_step(&mut f, k as f64 * h, &x, h);
        }
        (x[0] - exact(1.0)).abs()
    }

    fn global_error_msd(h: f64) -> f64 {
        let (problem, exact) = mass_spring_damper();
        let steps = (1.0 / h).round() as usize;
        let mut x = [problem.x0, problem.v0];
        let mut f = |_t: f64, x: &[f64; 2]| {
            let d = problem.rhs(&nalgebra::Vector2::new(x[0], x[1]));
            [d[0], d[1]]
        };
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
