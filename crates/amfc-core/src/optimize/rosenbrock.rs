//! [`Rosenbrock`]: Rosenbrock's rotating-coordinates direct search, the paper's tuning method
//! (docs/model.md §5).

use super::{
    check_max_evaluations, check_start, check_steps, check_tolerance, dot, norm, Budget,
    CostFunction, Minimum, StopReason,
};
use crate::error::{Error, Result};

/// Rosenbrock's rotating-coordinates direct search (Rosenbrock 1960), with its settings.
///
/// The search keeps an orthonormal set of directions d_1..d_n (at first the coordinate axes)
/// and a step e_i along each. It sweeps through them, i = 1..n, trying x + e_i d_i:
/// - a **success** when f does not increase (`f(x + e_i d_i) <= f(x)`, and finite): x moves
///   there, lambda_i += e_i and e_i *= `expansion` (2);
/// - else a **failure**: e_i *= `contraction` (-0.5), reversing and shortening the step.
///
/// A **stage** ends after the first whole sweep by which every direction has had at least one
/// success and one failure (in either order). lambda_i is then the stage's progress along d_i
/// (the sum of its successful steps), and the directions rotate: with
/// A_i = sum over j >= i of lambda_j d_j, Gram-Schmidt gives the new d_1 along A_1 (the stage's
/// whole move), d_2 along the part of A_2 orthogonal to d_1, and so on. A degenerate A_i (one
/// that lies in the span of the new d_1..d_{i-1}, as when lambda_{i-1} = 0) keeps its old
/// direction d_i, orthogonalised the same way (or, should that be degenerate too, the first
/// old direction that is not). The steps restart at `initial_steps` each stage.
///
/// It stops when, after a sweep that does not end the stage, every |e_i| is below
/// `step_tolerance` (1e-6); when a stage moves less than `stage_tolerance` (1e-6, the norm of
/// lambda); or after `max_evaluations` (1500) costs, possibly in the middle of a sweep.
/// [`Minimum::stages`] counts the completed stages.
///
/// These details (tests after whole sweeps, either order, `<=`) are those of docs/model.md §5:
/// with them the PID tuning of the paper's Fig. 4(a) reproduces its 259 evaluations and 7
/// stages exactly; testing after every trial instead ends on a different, equally flat, optimum
/// of the ISE.
///
/// ```
/// # use amfc_core::optimize::Rosenbrock;
/// # fn main() -> amfc_core::Result<()> {
/// let search = Rosenbrock::new(vec![0.1; 3])?
///     .with_expansion(3.0)?
///     .with_max_evaluations(500)?;
/// assert_eq!(search.max_evaluations(), 500);
/// assert!(Rosenbrock::new(vec![0.1]).unwrap().with_contraction(0.5).is_err());
/// # Ok(())
/// # }
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Rosenbrock {
    initial_steps: Vec<f64>,
    expansion: f64,
    contraction: f64,
    step_tolerance: f64,
    stage_tolerance: f64,
    max_evaluations: usize,
}

impl Rosenbrock {
    /// A search over `initial_steps.len()` dimensions with these first steps e_i (each finite
    /// and != 0; a negative step tries the negative direction first), expansion 2,
    /// contraction -0.5, both tolerances 1e-6 and at most 1500 evaluations.
    pub fn new(initial_steps: Vec<f64>) -> Result<Self> {
        check_steps("rosenbrock", &initial_steps)?;
        Ok(Rosenbrock {
            initial_steps,
            expansion: 2.0,
            contraction: -0.5,
            step_tolerance: 1e-6,
            stage_tolerance: 1e-6,
            max_evaluations: 1500,
        })
    }

    /// The factor a step grows by after a success: finite and > 1 (default 2).
    pub fn with_expansion(mut self, expansion: f64) -> Result<Self> {
        if !(expansion.is_finite() && expansion > 1.0) {
            return Err(Error::out_of_range(
                "rosenbrock.expansion",
                "finite and > 1",
                expansion,
            ));
        }
        self.expansion = expansion;
        Ok(self)
    }

    /// The factor a step is multiplied by after a failure: in (-1, 0), so that it reverses
    /// and shortens (default -0.5).
    pub fn with_contraction(mut self, contraction: f64) -> Result<Self> {
        if !(contraction > -1.0 && contraction < 0.0) {
            return Err(Error::out_of_range(
                "rosenbrock.contraction",
                "in (-1, 0)",
                contraction,
            ));
        }
        self.contraction = contraction;
        Ok(self)
    }

    /// Stop when every step size |e_i| is below this: finite and > 0 (default 1e-6).
    pub fn with_step_tolerance(mut self, tolerance: f64) -> Result<Self> {
        self.step_tolerance = check_tolerance("rosenbrock.step_tolerance", tolerance, false)?;
        Ok(self)
    }

    /// Stop when a stage moves the point less than this (Euclidean norm of lambda): finite and
    /// >= 0; 0 turns the criterion off (default 1e-6).
    pub fn with_stage_tolerance(mut self, tolerance: f64) -> Result<Self> {
        self.stage_tolerance = check_tolerance("rosenbrock.stage_tolerance", tolerance, true)?;
        Ok(self)
    }

    /// The most cost evaluations, the start point's included: >= 1 (default 1500).
    pub fn with_max_evaluations(mut self, max_evaluations: usize) -> Result<Self> {
        self.max_evaluations =
            check_max_evaluations("rosenbrock.max_evaluations", max_evaluations)?;
        Ok(self)
    }

    /// The first step along each direction, at the start of every stage.
    pub fn initial_steps(&self) -> &[f64] {
        &self.initial_steps
    }

    /// The number of dimensions searched.
    pub fn dimension(&self) -> usize {
        self.initial_steps.len()
    }

    /// The expansion factor.
    pub fn expansion(&self) -> f64 {
        self.expansion
    }

    /// The contraction factor.
    pub fn contraction(&self) -> f64 {
        self.contraction
    }

    /// The step-size tolerance.
    pub fn step_tolerance(&self) -> f64 {
        self.step_tolerance
    }

    /// The stage-progress tolerance.
    pub fn stage_tolerance(&self) -> f64 {
        self.stage_tolerance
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
        check_start("rosenbrock", x0, n)?;
        let mut budget = Budget {
            cost: &mut cost,
            used: 0,
            max: self.max_evaluations,
        };
        let mut x = x0.to_vec();
        // max_evaluations >= 1, so the start point is always evaluated.
        let mut fx = budget.eval(&x).unwrap_or(f64::INFINITY);
        let mut directions: Vec<Vec<f64>> = (0..n)
            .map(|i| (0..n).map(|k| if i == k { 1.0 } else { 0.0 }).collect())
            .collect();
        let mut stages = 0;
        let mut trial = vec![0.0; n];
        let finish = |x: Vec<f64>, f, evaluations, stages, stop| Minimum {
            x,
            f,
            evaluations,
            stages,
            stop,
        };
        loop {
            let mut steps = self.initial_steps.clone();
            let mut lambda = vec![0.0; n];
            let mut succeeded = vec![false; n];
            let mut failed = vec![false; n];
            'stage: loop {
                for i in 0..n {
                    for (t, (xk, dk)) in trial.iter_mut().zip(x.iter().zip(&directions[i])) {
                        *t = xk + steps[i] * dk;
                    }
                    let Some(ft) = budget.eval(&trial) else {
                        return Ok(finish(
                            x,
                            fx,
                            budget.used,
                            stages,
                            StopReason::MaxEvaluations,
                        ));
                    };
                    if ft <= fx && ft.is_finite() {
                        x.copy_from_slice(&trial);
                        fx = ft;
                        lambda[i] += steps[i];
                        steps[i] *= self.expansion;
                        succeeded[i] = true;
                    } else {
                        steps[i] *= self.contraction;
                        failed[i] = true;
                    }
                }
                // Both tests come after a whole sweep through the n directions.
                if succeeded.iter().zip(&failed).all(|(s, f)| *s && *f) {
                    break 'stage;
                }
                if steps.iter().all(|e| e.abs() < self.step_tolerance) {
                    return Ok(finish(
                        x,
                        fx,
                        budget.used,
                        stages,
                        StopReason::StepsBelowTolerance,
                    ));
                }
            }
            stages += 1;
            if norm(&lambda) < self.stage_tolerance {
                return Ok(finish(
                    x,
                    fx,
                    budget.used,
                    stages,
                    StopReason::StageBelowTolerance,
                ));
            }
            directions = rotate(&directions, &lambda);
        }
    }
}

/// Rosenbrock's rotation: A_i = sum_{j>=i} lambda_j d_j, orthonormalised by Gram-Schmidt in
/// order. A degenerate A_i (in the span of the new d_1..d_{i-1}) is replaced by the old d_i,
/// and should that be degenerate too, by the first old direction that is not, so the result is
/// always an orthonormal basis.
pub(super) fn rotate(directions: &[Vec<f64>], lambda: &[f64]) -> Vec<Vec<f64>> {
    let n = directions.len();
    let mut new: Vec<Vec<f64>> = Vec::with_capacity(n);
    for i in 0..n {
        let mut a = vec![0.0; n];
        for (d, l) in directions[i..].iter().zip(&lambda[i..]) {
            for (ak, dk) in a.iter_mut().zip(d) {
                *ak += l * dk;
            }
        }
        let candidates = std::iter::once(a)
            .chain(std::iter::once(directions[i].clone()))
            .chain(directions.iter().cloned());
        let mut chosen = None;
        for candidate in candidates {
            let scale = norm(&candidate);
            let mut b = candidate;
            for d in &new {
                let c = dot(&b, d);
                for (bk, dk) in b.iter_mut().zip(d) {
                    *bk -= c * dk;
                }
            }
            let len = norm(&b);
            if scale > 0.0 && len > 1e-10 * scale {
                b.iter_mut().for_each(|bk| *bk /= len);
                chosen = Some(b);
                break;
            }
        }
        // The old directions span the space, so one of them always survives.
        new.push(chosen.unwrap_or_else(|| directions[i].clone()));
    }
    new
}
