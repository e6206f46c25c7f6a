//! [`NelderMead`]: the downhill simplex with SciPy's coefficients, for a cross-check.

use super::{
    check_max_evaluations, check_start, check_steps, check_tolerance, Budget, CostFunction,
    Minimum, StopReason,
};
use crate::error::{Error, Result};

/// The Nelder-Mead downhill simplex (Nelder & Mead 1965), with its settings.
///
/// The start simplex is x0 and x0 + s_k u_k for each coordinate axis u_k and initial step s_k.
/// Each iteration orders the vertices by cost and replaces the worst one by reflecting it
/// through the centroid of the others (coefficient `reflection` = 1), expanding the reflection
/// (`expansion` = 2), or contracting outside or inside (`contraction` = 0.5); when none of these
/// helps, the simplex shrinks towards the best vertex (`shrink` = 0.5). The steps are SciPy's
/// (`adaptive=False`).
///
/// It stops when both the spread of the costs, `max |f_i - f_best|`, is at most `f_tolerance`
/// and the simplex size, `max |x_ik - x_best,k|` over vertices and coordinates, is at most
/// `x_tolerance` (SciPy's `fatol` and `xatol`), or after `max_evaluations` costs.
///
/// ```
/// # use amfc_core::optimize::NelderMead;
/// # fn main() -> amfc_core::Result<()> {
/// let quadratic = |x: &[f64]| (x[0] - 2.0).powi(2) + 10.0 * (x[1] + 1.0).powi(2);
/// let min = NelderMead::new(vec![0.5, 0.5])?.minimize(quadratic, &[0.0, 0.0])?;
/// assert!((min.x[0] - 2.0).abs() < 1e-5 && (min.x[1] + 1.0).abs() < 1e-5);
/// # Ok(())
/// # }
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct NelderMead {
    initial_steps: Vec<f64>,
    reflection: f64,
    expansion: f64,
    contraction: f64,
    shrink: f64,
    f_tolerance: f64,
    x_tolerance: f64,
    max_evaluations: usize,
}

impl NelderMead {
    /// A simplex search over `initial_steps.len()` dimensions, the start simplex spanned by
    /// these steps (each finite and != 0), with coefficients (1, 2, 0.5, 0.5), f and x
    /// tolerances 1e-12 and 1e-8, and at most 1500 evaluations.
    pub fn new(initial_steps: Vec<f64>) -> Result<Self> {
        check_steps("nelder_mead", &initial_steps)?;
        Ok(NelderMead {
            initial_steps,
            reflection: 1.0,
            expansion: 2.0,
            contraction: 0.5,
            shrink: 0.5,
            f_tolerance: 1e-12,
            x_tolerance: 1e-8,
            max_evaluations: 1500,
        })
    }

    /// SciPy's defaults for a start `x0` (`scipy.optimize.minimize(method="Nelder-Mead")`,
    /// `adaptive=False`): the start simplex moves each coordinate by 5 % of its value
    /// (0.00025 where it is 0), `xatol = fatol = 1e-4`, and at most 200 evaluations per
    /// dimension (SciPy also stops after 200 n iterations, which never comes first).
    ///
    /// ```
    /// # use amfc_core::optimize::NelderMead;
    /// # fn main() -> amfc_core::Result<()> {
    /// let nm = NelderMead::scipy(&[3.0, 4.0, 0.0])?;
    /// assert_eq!(nm.initial_steps().len(), 3);
    /// assert!((nm.initial_steps()[0] - 0.15).abs() < 1e-15);
    /// assert!((nm.initial_steps()[2] - 0.00025).abs() < 1e-15);
    /// assert_eq!(nm.max_evaluations(), 600);
    /// # Ok(())
    /// # }
    /// ```
    pub fn scipy(x0: &[f64]) -> Result<Self> {
        let steps = x0
            .iter()
            .map(|&x| if x.abs() > 0.0 { 0.05 * x } else { 0.00025 })
            .collect();
        let n = x0.len();
        Self::new(steps)?
            .with_x_tolerance(1e-4)?
            .with_f_tolerance(1e-4)?
            .with_max_evaluations(200 * n)
    }

    /// The reflection coefficient: finite and > 0 (default 1).
    pub fn with_reflection(mut self, reflection: f64) -> Result<Self> {
        if !(reflection.is_finite() && reflection > 0.0) {
            return Err(Error::out_of_range(
                "nelder_mead.reflection",
                "finite and > 0",
                reflection,
            ));
        }
        if self.expansion <= reflection {
            return Err(Error::out_of_range(
                "nelder_mead.reflection",
                format!("< nelder_mead.expansion = {}", self.expansion),
                reflection,
            ));
        }
        self.reflection = reflection;
        Ok(self)
    }

    /// The expansion coefficient: finite, > 1 and > the reflection coefficient (default 2).
    pub fn with_expansion(mut self, expansion: f64) -> Result<Self> {
        if !(expansion.is_finite() && expansion > 1.0) {
            return Err(Error::out_of_range(
                "nelder_mead.expansion",
                "finite and > 1",
                expansion,
            ));
        }
        if expansion <= self.reflection {
            return Err(Error::out_of_range(
                "nelder_mead.expansion",
                format!("> nelder_mead.reflection = {}", self.reflection),
                expansion,
            ));
        }
        self.expansion = expansion;
        Ok(self)
    }

    /// The contraction coefficient: in (0, 1) (default 0.5).
    pub fn with_contraction(mut self, contraction: f64) -> Result<Self> {
        if !(contraction > 0.0 && contraction < 1.0) {
            return Err(Error::out_of_range(
                "nelder_mead.contraction",
                "in (0, 1)",
                contraction,
            ));
        }
        self.contraction = contraction;
        Ok(self)
    }

    /// The shrink coefficient: in (0, 1) (default 0.5).
    pub fn with_shrink(mut self, shrink: f64) -> Result<Self> {
        if !(shrink > 0.0 && shrink < 1.0) {
            return Err(Error::out_of_range(
                "nelder_mead.shrink",
                "in (0, 1)",
                shrink,
            ));
        }
        self.shrink = shrink;
        Ok(self)
    }

    /// Largest spread of the costs over the simplex at convergence: finite and >= 0 (default
    /// 1e-12; it is absolute, so scale it to the cost).
    pub fn with_f_tolerance(mut self, tolerance: f64) -> Result<Self> {
        self.f_tolerance = check_tolerance("nelder_mead.f_tolerance", tolerance, true)?;
        Ok(self)
    }

    /// Largest distance of a vertex from the best one, per coordinate, at convergence: finite
    /// and >= 0 (default 1e-8).
    pub fn with_x_tolerance(mut self, tolerance: f64) -> Result<Self> {
        self.x_tolerance = check_tolerance("nelder_mead.x_tolerance", tolerance, true)?;
        Ok(self)
    }

    /// The most cost evaluations: >= 1 (default 1500).
    pub fn with_max_evaluations(mut self, max_evaluations: usize) -> Result<Self> {
        self.max_evaluations =
            check_max_evaluations("nelder_mead.max_evaluations", max_evaluations)?;
        Ok(self)
    }

    /// The steps that span the start simplex.
    pub fn initial_steps(&self) -> &[f64] {
        &self.initial_steps
    }

    /// The number of dimensions searched.
    pub fn dimension(&self) -> usize {
        self.initial_steps.len()
    }

    /// The cost-spread tolerance.
    pub fn f_tolerance(&self) -> f64 {
        self.f_tolerance
    }

    /// The simplex-size tolerance.
    pub fn x_tolerance(&self) -> f64 {
        self.x_tolerance
    }

    /// The evaluation budget.
    pub fn max_evaluations(&self) -> usize {
        self.max_evaluations
    }

    /// Minimises `cost` from `x0` (finite, with one entry per initial step).
    ///
    /// Errors only on a bad `x0`; running out of evaluations is a [`StopReason`], not an error.
    pub fn minimize<C: CostFunction>(&self, mut cost: C, x0: &[f64]) -> Result<Minimum> {
        let n = self.dimension();
        check_start("nelder_mead", x0, n)?;
        let mut budget = Budget {
            cost: &mut cost,
            used: 0,
            max: self.max_evaluations,
        };
        let mut simplex: Vec<Vec<f64>> = Vec::with_capacity(n + 1);
        let mut costs: Vec<f64> = Vec::with_capacity(n + 1);
        let mut stages = 0;
        let best = |simplex: &[Vec<f64>], costs: &[f64], used, stages, stop| {
            // costs are never NaN, so the minimum is well defined.
            let (i, f) = costs
                .iter()
                .enumerate()
                .fold(
                    (0, f64::INFINITY),
                    |acc, (i, &f)| {
                        if f < acc.1 {
                            (i, f)
                        } else {
                            acc
                        }
                    },
                );
            Minimum {
                x: simplex[i].clone(),
                f,
                evaluations: used,
                stages,
                stop,
            }
        };
        for k in 0..=n {
            let mut v = x0.to_vec();
            if k > 0 {
                v[k - 1] += self.initial_steps[k - 1];
            }
            let Some(f) = budget.eval(&v) else {
                return Ok(best(
                    &simplex,
                    &costs,
                    budget.used,
                    stages,
                    StopReason::MaxEvaluations,
                ));
            };
            simplex.push(v);
            costs.push(f);
        }
        macro_rules! eval_or_stop {
            ($x:expr) => {
                match budget.eval(&$x) {
                    Some(f) => f,
                    None => {
                        return Ok(best(
                            &simplex,
                            &costs,
                            budget.used,
                            stages,
                            StopReason::MaxEvaluations,
                        ))
                    }
                }
            };
        }
        let (rho, chi, psi, sigma) = (
            self.reflection,
            self.expansion,
            self.contraction,
            self.shrink,
        );
        loop {
            sort_simplex(&mut simplex, &mut costs);
            // A simplex with a failed (infinite) vertex has not converged.
            let f_spread = if costs.iter().all(|f| f.is_finite()) {
                costs[1..]
                    .iter()
                    .map(|f| (f - costs[0]).abs())
                    .fold(0.0, f64::max)
            } else {
                f64::INFINITY
            };
            let x_spread = simplex[1..]
                .iter()
                .flat_map(|v| v.iter().zip(&simplex[0]).map(|(a, b)| (a - b).abs()))
                .fold(0.0, f64::max);
            if f_spread <= self.f_tolerance && x_spread <= self.x_tolerance {
                return Ok(best(
                    &simplex,
                    &costs,
                    budget.used,
                    stages,
                    StopReason::SimplexConverged,
                ));
            }
            if budget.used >= budget.max {
                return Ok(best(
                    &simplex,
                    &costs,
                    budget.used,
                    stages,
                    StopReason::MaxEvaluations,
                ));
            }
            stages += 1;
            let mut centroid = vec![0.0; n];
            for v in &simplex[..n] {
                for (c, vk) in centroid.iter_mut().zip(v) {
                    *c += vk / n as f64;
                }
            }
            let worst = simplex[n].clone();
            let along = |t: f64| -> Vec<f64> {
                // centroid + t (centroid - worst)
                centroid
                    .iter()
                    .zip(&worst)
                    .map(|(c, w)| c + t * (c - w))
                    .collect()
            };
            let xr = along(rho);
            let fr = eval_or_stop!(xr);
            let mut shrink = false;
            if fr < costs[0] {
                let xe = along(rho * chi);
                let fe = eval_or_stop!(xe);
                if fe < fr {
                    simplex[n] = xe;
                    costs[n] = fe;
                } else {
                    simplex[n] = xr;
                    costs[n] = fr;
                }
            } else if fr < costs[n - 1] {
                simplex[n] = xr;
                costs[n] = fr;
            } else if fr < costs[n] {
                let xc = along(psi * rho);
                let fc = eval_or_stop!(xc);
                if fc <= fr {
                    simplex[n] = xc;
                    costs[n] = fc;
                } else {
                    shrink = true;
                }
            } else {
                let xcc = along(-psi);
                let fcc = eval_or_stop!(xcc);
                if fcc < costs[n] {
                    simplex[n] = xcc;
                    costs[n] = fcc;
                } else {
                    shrink = true;
                }
            }
            if shrink {
                for j in 1..=n {
                    let moved: Vec<f64> = simplex[j]
                        .iter()
                        .zip(&simplex[0])
                        .map(|(v, b)| b + sigma * (v - b))
                        .collect();
                    let f = eval_or_stop!(moved);
                    simplex[j] = moved;
                    costs[j] = f;
                }
            }
        }
    }
}

/// Orders the vertices by cost, best first (stable, so ties keep their order).
fn sort_simplex(simplex: &mut [Vec<f64>], costs: &mut [f64]) {
    let mut order: Vec<usize> = (0..costs.len()).collect();
    order.sort_by(|&a, &b| costs[a].total_cmp(&costs[b]));
    let sorted_x: Vec<Vec<f64>> = order.iter().map(|&i| simplex[i].clone()).collect();
    let sorted_f: Vec<f64> = order.iter().map(|&i| costs[i]).collect();
    simplex.clone_from_slice(&sorted_x);
    costs.copy_from_slice(&sorted_f);
}
