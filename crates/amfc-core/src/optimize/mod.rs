//! Derivative-free minimisers, generic over a cost `f: R^n -> R` ([`CostFunction`], implemented
//! for every `FnMut(&[f64]) -> f64`):
//!
//! - [`Rosenbrock`]: Rosenbrock's rotating-coordinates direct search (Rosenbrock 1960, "An
//!   automatic method for finding the greatest or least value of a function", Comput. J. 3(3)),
//!   the method the paper tunes its PID with (docs/model.md §5);
//! - [`NelderMead`]: the downhill simplex with the standard coefficients (1, 2, 0.5, 0.5), as in
//!   SciPy's `minimize(method="Nelder-Mead")`, for a cross-check.
//!
//! Both return a [`Minimum`]: the best point, its cost, the evaluations and stages used, and
//! why the search stopped ([`StopReason`]). A cost that is NaN or infinite is taken as +inf: a
//! trial there is a failure, never a panic. Neither method evaluates the cost more often than
//! its `max_evaluations`.
//!
//! ```
//! # use amfc_core::optimize::{Rosenbrock, StopReason};
//! # fn main() -> amfc_core::Result<()> {
//! // The banana function f(x, y) = 100 (y - x^2)^2 + (1 - x)^2, minimum 0 at (1, 1).
//! let banana = |x: &[f64]| 100.0 * (x[1] - x[0] * x[0]).powi(2) + (1.0 - x[0]).powi(2);
//! let min = Rosenbrock::new(vec![0.1, 0.1])?.minimize(banana, &[-1.2, 1.0])?;
//! assert!((min.x[0] - 1.0).abs() < 1e-3 && (min.x[1] - 1.0).abs() < 1e-3);
//! assert!(min.evaluations <= 1500);
//! # Ok(())
//! # }
//! ```

mod nelder_mead;
mod rosenbrock;

pub use nelder_mead::NelderMead;
pub use rosenbrock::Rosenbrock;

use crate::error::{Error, Result};

/// A cost to minimise: `f(x)` for a point `x` of the search space.
///
/// Implemented for every closure `FnMut(&[f64]) -> f64`. A NaN or infinite return value is
/// taken as +inf (a failed trial).
pub trait CostFunction {
    /// The cost at `x`.
    fn cost(&mut self, x: &[f64]) -> f64;
}

impl<F: FnMut(&[f64]) -> f64> CostFunction for F {
    #[inline]
    fn cost(&mut self, x: &[f64]) -> f64 {
        self(x)
    }
}

/// Why a search stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum StopReason {
    /// Rosenbrock: every step size |e_i| fell below the step tolerance.
    StepsBelowTolerance,
    /// Rosenbrock: a whole stage moved the point less than the stage tolerance (norm of lambda).
    StageBelowTolerance,
    /// Nelder-Mead: the spread of f over the simplex and its size are both within tolerance.
    SimplexConverged,
    /// The evaluation budget was used up before any other criterion was met.
    MaxEvaluations,
}

impl StopReason {
    /// A short snake_case name, as in JSON output.
    pub fn name(&self) -> &'static str {
        match self {
            StopReason::StepsBelowTolerance => "steps_below_tolerance",
            StopReason::StageBelowTolerance => "stage_below_tolerance",
            StopReason::SimplexConverged => "simplex_converged",
            StopReason::MaxEvaluations => "max_evaluations",
        }
    }

    /// True unless the search ran out of evaluations.
    pub fn converged(&self) -> bool {
        !matches!(self, StopReason::MaxEvaluations)
    }
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The outcome of a search.
#[derive(Debug, Clone, PartialEq)]
pub struct Minimum {
    /// The best point found.
    pub x: Vec<f64>,
    /// Its cost (+inf when no finite cost was ever seen).
    pub f: f64,
    /// Cost evaluations used, the one at the start point included.
    pub evaluations: usize,
    /// Outer iterations: completed stages (one rotation of the directions each) for
    /// [`Rosenbrock`], simplex iterations for [`NelderMead`].
    pub stages: usize,
    /// Why the search stopped.
    pub stop: StopReason,
}

/// Counts evaluations, enforces the budget and maps non-finite costs to +inf.
struct Budget<'c, C: ?Sized> {
    cost: &'c mut C,
    used: usize,
    max: usize,
}

impl<C: CostFunction + ?Sized> Budget<'_, C> {
    /// f(x), or None when the budget is used up.
    #[inline]
    fn eval(&mut self, x: &[f64]) -> Option<f64> {
        if self.used >= self.max {
            return None;
        }
        self.used += 1;
        let f = self.cost.cost(x);
        Some(if f.is_finite() { f } else { f64::INFINITY })
    }
}

fn check_steps(method: &str, steps: &[f64]) -> Result<()> {
    if steps.is_empty() {
        return Err(Error::Shape {
            what: format!("{method}.initial_steps"),
            expected: "at least 1 entry".into(),
            found: "0 entries".into(),
        });
    }
    for (i, &s) in steps.iter().enumerate() {
        if !s.is_finite() || s.abs() <= 0.0 {
            return Err(Error::out_of_range(
                format!("{method}.initial_steps[{i}]"),
                "finite and != 0",
                s,
            ));
        }
    }
    Ok(())
}

fn check_start(method: &str, x0: &[f64], n: usize) -> Result<()> {
    if x0.len() != n {
        return Err(Error::Shape {
            what: "x0".into(),
            expected: format!("{n} entries (as {method}.initial_steps)"),
            found: format!("{} entries", x0.len()),
        });
    }
    for (i, &v) in x0.iter().enumerate() {
        if !v.is_finite() {
            return Err(Error::out_of_range(format!("x0[{i}]"), "finite", v));
        }
    }
    Ok(())
}

fn check_tolerance(field: &str, value: f64, allow_zero: bool) -> Result<f64> {
    let ok = value.is_finite() && (value > 0.0 || (allow_zero && value >= 0.0));
    if ok {
        Ok(value)
    } else {
        let bound = if allow_zero {
            "finite and >= 0"
        } else {
            "finite and > 0"
        };
        Err(Error::out_of_range(field, bound, value))
    }
}

fn check_max_evaluations(field: &str, n: usize) -> Result<usize> {
    if n >= 1 {
        Ok(n)
    } else {
        Err(Error::out_of_range(field, ">= 1", n as f64))
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

#[cfg(test)]
mod tests {
    use super::rosenbrock::rotate;
    use super::*;

    /// f(x, y) = 100 (y - x^2)^2 + (1 - x)^2, minimum 0 at (1, 1).
    fn banana(x: &[f64]) -> f64 {
        100.0 * (x[1] - x[0] * x[0]).powi(2) + (1.0 - x[0]).powi(2)
    }

    /// f(x) = (x - c)ᵀ Rᵀ D R (x - c) + 5 with D = diag(1, 1e2, 1e4) and R a rotation: a 3-D
    /// ill-conditioned (1e4), rotated quadratic, minimum 5 at c = (1, -2, 3).
    fn rotated_quadratic(x: &[f64]) -> f64 {
        let c = [1.0, -2.0, 3.0];
        let d = [1.0, 1e2, 1e4];
        let (a, b) = (0.7_f64, 0.4_f64);
        // R = Rz(a) Rx(b)
        let r = [
            [a.cos(), -a.sin() * b.cos(), a.sin() * b.sin()],
            [a.sin(), a.cos() * b.cos(), -a.cos() * b.sin()],
            [0.0, b.sin(), b.cos()],
        ];
        let e: Vec<f64> = x.iter().zip(&c).map(|(xi, ci)| xi - ci).collect();
        let mut f = 5.0;
        for (row, di) in r.iter().zip(&d) {
            let y = dot(row, &e);
            f += di * y * y;
        }
        f
    }

    #[test]
    fn rosenbrock_solves_the_banana_function() {
        let min = Rosenbrock::new(vec![0.1, 0.1])
            .unwrap()
            .minimize(banana, &[-1.2, 1.0])
            .unwrap();
        assert!(
            (min.x[0] - 1.0).abs() < 1e-3 && (min.x[1] - 1.0).abs() < 1e-3,
            "{min:?}"
        );
        assert!(min.f < 1e-6, "{min:?}");
        assert!(min.stop.converged(), "{min:?}");
        assert!(min.stages > 1);
    }

    #[test]
    fn nelder_mead_solves_the_banana_function() {
        let min = NelderMead::new(vec![0.1, 0.1])
            .unwrap()
            .minimize(banana, &[-1.2, 1.0])
            .unwrap();
        assert!(
            (min.x[0] - 1.0).abs() < 1e-3 && (min.x[1] - 1.0).abs() < 1e-3,
            "{min:?}"
        );
        assert_eq!(min.stop, StopReason::SimplexConverged, "{min:?}");
    }

    #[test]
    fn both_solve_a_rotated_ill_conditioned_quadratic() {
        let x0 = [0.0, 0.0, 0.0];
        let r = Rosenbrock::new(vec![0.5; 3])
            .unwrap()
            .with_max_evaluations(20_000)
            .unwrap()
            .with_step_tolerance(1e-9)
            .unwrap()
            .with_stage_tolerance(1e-9)
            .unwrap()
            .minimize(rotated_quadratic, &x0)
            .unwrap();
        let nm = NelderMead::new(vec![0.5; 3])
            .unwrap()
            .with_max_evaluations(20_000)
            .unwrap()
            .minimize(rotated_quadratic, &x0)
            .unwrap();
        for min in [&r, &nm] {
            assert!(min.stop.converged(), "{min:?}");
            let c = [1.0, -2.0, 3.0];
            for (xi, ci) in min.x.iter().zip(&c) {
                assert!((xi - ci).abs() < 1e-4, "{min:?}");
            }
            assert!((min.f - 5.0).abs() < 1e-8, "{min:?}");
        }
    }

    fn assert_orthonormal(d: &[Vec<f64>]) {
        for (i, di) in d.iter().enumerate() {
            for (j, dj) in d.iter().enumerate() {
                let expect = if i == j { 1.0 } else { 0.0 };
                assert!((dot(di, dj) - expect).abs() < 1e-12, "{d:?}");
            }
        }
    }

    fn assert_close(a: &[Vec<f64>], b: &[[f64; 3]]) {
        for (ai, bi) in a.iter().zip(b) {
            for (x, y) in ai.iter().zip(bi) {
                assert!((x - y).abs() < 1e-12, "{a:?} vs {b:?}");
            }
        }
    }

    #[test]
    fn rotation_keeps_an_orthonormal_basis_and_leads_along_the_move() {
        let eye: Vec<Vec<f64>> = vec![
            vec![1.0, 0.0, 0.0],
            vec![0.0, 1.0, 0.0],
            vec![0.0, 0.0, 1.0],
        ];
        // A rotated start basis, so that the old directions are not the axes.
        let tilted = rotate(&eye, &[0.3, -0.2, 0.1]);
        assert_orthonormal(&tilted);
        let l = norm(&[0.3, -0.2, 0.1]);
        assert_close(&tilted[..1], &[[0.3 / l, -0.2 / l, 0.1 / l]]);
        for lambda in [
            [0.3, -0.2, 0.1],
            [0.0, 0.5, 0.0],
            [0.0; 3],
            [1.0, 0.0, -1e-3],
        ] {
            assert_orthonormal(&rotate(&eye, &lambda));
            assert_orthonormal(&rotate(&tilted, &lambda));
        }
        // No move at all: every A_i is 0 and every old direction is kept.
        assert_close(
            &rotate(&eye, &[0.0; 3]),
            &[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        );
        // Gram-Schmidt proper: A_1 = (1, 1, 1), A_2 = (0, 1, 1), A_3 = (0, 0, 1).
        let s2 = 0.5_f64.sqrt();
        let s3 = (1.0_f64 / 3.0).sqrt();
        let s6 = (1.0_f64 / 6.0).sqrt();
        assert_close(
            &rotate(&eye, &[1.0, 1.0, 1.0]),
            &[[s3, s3, s3], [-2.0 * s6, s6, s6], [0.0, -s2, s2]],
        );
        // lambda_2 = 0 makes A_3 = A_2 degenerate, and its old direction e_3 lies in the span
        // of the new d_1, d_2 too: the old direction that is left, e_2, takes its place.
        let new = rotate(&eye, &[0.3, 0.0, 0.2]);
        assert_orthonormal(&new);
        assert_close(&new[2..], &[[0.0, 1.0, 0.0]]);
        // lambda = (0, 0, 1): A_1 = A_2 = A_3 = e_3, so d_1 = e_3; A_2 is degenerate and keeps
        // its old direction e_2; A_3 and its old e_3 are both taken, so e_1 fills the gap.
        assert_close(
            &rotate(&eye, &[0.0, 0.0, 1.0]),
            &[[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]],
        );
    }

    #[test]
    fn evaluation_budget_is_respected() {
        for max in [1, 2, 3, 7, 50] {
            let mut count = 0;
            let min = Rosenbrock::new(vec![0.1, 0.1])
                .unwrap()
                .with_max_evaluations(max)
                .unwrap()
                .minimize(
                    |x: &[f64]| {
                        count += 1;
                        banana(x)
                    },
                    &[-1.2, 1.0],
                )
                .unwrap();
            assert_eq!(count, max);
            assert_eq!(min.evaluations, max);
            assert_eq!(min.stop, StopReason::MaxEvaluations);
            let mut count = 0;
            let min = NelderMead::new(vec![0.1, 0.1])
                .unwrap()
                .with_max_evaluations(max)
                .unwrap()
                .minimize(
                    |x: &[f64]| {
                        count += 1;
                        banana(x)
                    },
                    &[-1.2, 1.0],
                )
                .unwrap();
            assert_eq!(count, max);
            assert_eq!(min.evaluations, max);
            assert_eq!(min.stop, StopReason::MaxEvaluations);
            assert!(min.f <= banana(&[-1.2, 1.0]));
        }
    }

    #[test]
    fn non_finite_costs_are_failures() {
        // NaN outside the disc |x - (1, 1)| < 2 and on a stripe, -inf on another: never a
        // success, never a panic.
        let cost = |x: &[f64]| {
            let r2 = (x[0] - 1.0).powi(2) + (x[1] - 1.0).powi(2);
            if r2 > 4.0 || (x[0] > 0.3 && x[0] < 0.31) {
                f64::NAN
            } else if x[1] > 2.5 {
                f64::NEG_INFINITY
            } else {
                r2
            }
        };
        let r = Rosenbrock::new(vec![0.4, 0.4])
            .unwrap()
            .minimize(cost, &[0.0, 0.0])
            .unwrap();
        let nm = NelderMead::new(vec![0.4, 0.4])
            .unwrap()
            .minimize(cost, &[0.0, 0.0])
            .unwrap();
        for min in [r, nm] {
            assert!(min.f.is_finite() && min.f < 1e-6, "{min:?}");
        }
        // Everything non-finite: the search ends at the start with f = +inf.
        let r = Rosenbrock::new(vec![0.1])
            .unwrap()
            .minimize(|_: &[f64]| f64::NAN, &[0.0])
            .unwrap();
        assert!(r.f.is_infinite() && r.f > 0.0);
        assert_eq!(r.x, vec![0.0]);
        assert_eq!(r.stop, StopReason::StepsBelowTolerance);
        let nm = NelderMead::new(vec![0.1])
            .unwrap()
            .with_max_evaluations(100)
            .unwrap()
            .minimize(|_: &[f64]| f64::NAN, &[0.0])
            .unwrap();
        assert!(nm.f.is_infinite());
        assert_eq!(nm.stop, StopReason::MaxEvaluations);
    }

    #[test]
    fn a_stage_stops_when_every_step_is_below_tolerance() {
        // At the exact minimum of |x|, every trial fails: e shrinks by 2 per failure until it
        // is below 1e-6 (0.1 / 2^17 < 1e-6 <= 0.1 / 2^16), i.e. 17 failures per direction.
        let min = Rosenbrock::new(vec![0.1, 0.1])
            .unwrap()
            .minimize(|x: &[f64]| x[0].abs() + x[1].abs(), &[0.0, 0.0])
            .unwrap();
        assert_eq!(min.stop, StopReason::StepsBelowTolerance);
        assert_eq!(min.evaluations, 1 + 2 * 17);
        assert_eq!(min.stages, 0);
        assert_eq!(min.x, vec![0.0, 0.0]);
    }

    #[test]
    fn start_point_is_checked() {
        let r = Rosenbrock::new(vec![0.1, 0.1]).unwrap();
        assert_eq!(
            r.minimize(banana, &[1.0]).unwrap_err().to_string(),
            "x0 must be 2 entries (as rosenbrock.initial_steps) (got 1 entries)"
        );
        assert_eq!(
            r.minimize(banana, &[1.0, f64::NAN])
                .unwrap_err()
                .to_string(),
            "x0[1] must be finite (got NaN)"
        );
        let nm = NelderMead::new(vec![0.1, 0.1]).unwrap();
        assert!(nm.minimize(banana, &[1.0, 2.0, 3.0]).is_err());
    }

    #[test]
    #[allow(clippy::float_cmp)] // the getters return exactly what was set
    fn rosenbrock_settings_are_validated() {
        let msg = |r: Result<Rosenbrock>| r.unwrap_err().to_string();
        assert_eq!(
            msg(Rosenbrock::new(vec![])),
            "rosenbrock.initial_steps must be at least 1 entry (got 0 entries)"
        );
        assert_eq!(
            msg(Rosenbrock::new(vec![0.1, 0.0])),
            "rosenbrock.initial_steps[1] must be finite and != 0 (got 0)"
        );
        assert_eq!(
            msg(Rosenbrock::new(vec![f64::INFINITY])),
            "rosenbrock.initial_steps[0] must be finite and != 0 (got inf)"
        );
        let r = Rosenbrock::new(vec![0.1, -0.2]).unwrap();
        assert_eq!(r.initial_steps(), &[0.1, -0.2]);
        assert_eq!(r.expansion(), 2.0);
        assert_eq!(r.contraction(), -0.5);
        assert_eq!(r.step_tolerance(), 1e-6);
        assert_eq!(r.stage_tolerance(), 1e-6);
        assert_eq!(r.max_evaluations(), 1500);

        assert_eq!(r.clone().with_expansion(3.0).unwrap().expansion(), 3.0);
        assert_eq!(
            msg(r.clone().with_expansion(1.0)),
            "rosenbrock.expansion must be finite and > 1 (got 1)"
        );
        assert_eq!(
            msg(r.clone().with_expansion(f64::NAN)),
            "rosenbrock.expansion must be finite and > 1 (got NaN)"
        );
        assert_eq!(
            r.clone().with_contraction(-0.3).unwrap().contraction(),
            -0.3
        );
        assert_eq!(
            msg(r.clone().with_contraction(0.5)),
            "rosenbrock.contraction must be in (-1, 0) (got 0.5)"
        );
        assert_eq!(
            msg(r.clone().with_contraction(-1.0)),
            "rosenbrock.contraction must be in (-1, 0) (got -1)"
        );
        assert_eq!(
            r.clone()
                .with_step_tolerance(1e-9)
                .unwrap()
                .step_tolerance(),
            1e-9
        );
        assert_eq!(
            msg(r.clone().with_step_tolerance(0.0)),
            "rosenbrock.step_tolerance must be finite and > 0 (got 0)"
        );
        assert_eq!(
            r.clone()
                .with_stage_tolerance(0.0)
                .unwrap()
                .stage_tolerance(),
            0.0
        );
        assert_eq!(
            msg(r.clone().with_stage_tolerance(-1e-6)),
            "rosenbrock.stage_tolerance must be finite and >= 0 (got -1e-6)"
        );
        assert_eq!(
            r.clone()
                .with_max_evaluations(10)
                .unwrap()
                .max_evaluations(),
            10
        );
        assert_eq!(
            msg(r.clone().with_max_evaluations(0)),
            "rosenbrock.max_evaluations must be >= 1 (got 0)"
        );
    }

    #[test]
    #[allow(clippy::float_cmp)] // the getters return exactly what was set
    fn nelder_mead_settings_are_validated() {
        let msg = |r: Result<NelderMead>| r.unwrap_err().to_string();
        assert_eq!(
            msg(NelderMead::new(vec![0.0])),
            "nelder_mead.initial_steps[0] must be finite and != 0 (got 0)"
        );
        let nm = NelderMead::new(vec![0.1]).unwrap();
        assert_eq!(nm.f_tolerance(), 1e-12);
        assert_eq!(nm.x_tolerance(), 1e-8);
        assert!(nm.clone().with_reflection(1.5).is_ok());
        assert_eq!(
            msg(nm.clone().with_reflection(0.0)),
            "nelder_mead.reflection must be finite and > 0 (got 0)"
        );
        assert_eq!(
            msg(nm.clone().with_reflection(2.0)),
            "nelder_mead.reflection must be < nelder_mead.expansion = 2 (got 2)"
        );
        assert!(nm.clone().with_expansion(3.0).is_ok());
        assert_eq!(
            msg(nm.clone().with_expansion(0.9)),
            "nelder_mead.expansion must be finite and > 1 (got 0.9)"
        );
        assert_eq!(
            msg(nm.clone().with_reflection(1.5).unwrap().with_expansion(1.2)),
            "nelder_mead.expansion must be > nelder_mead.reflection = 1.5 (got 1.2)"
        );
        assert!(nm.clone().with_contraction(0.25).is_ok());
        assert_eq!(
            msg(nm.clone().with_contraction(1.0)),
            "nelder_mead.contraction must be in (0, 1) (got 1)"
        );
        assert!(nm.clone().with_shrink(0.9).is_ok());
        assert_eq!(
            msg(nm.clone().with_shrink(0.0)),
            "nelder_mead.shrink must be in (0, 1) (got 0)"
        );
        assert_eq!(
            nm.clone().with_f_tolerance(1e-3).unwrap().f_tolerance(),
            1e-3
        );
        assert_eq!(
            msg(nm.clone().with_f_tolerance(f64::NAN)),
            "nelder_mead.f_tolerance must be finite and >= 0 (got NaN)"
        );
        assert_eq!(
            nm.clone().with_x_tolerance(1e-4).unwrap().x_tolerance(),
            1e-4
        );
        assert_eq!(
            msg(nm.clone().with_x_tolerance(-1.0)),
            "nelder_mead.x_tolerance must be finite and >= 0 (got -1)"
        );
        assert_eq!(
            msg(nm.clone().with_max_evaluations(0)),
            "nelder_mead.max_evaluations must be >= 1 (got 0)"
        );
    }
}
