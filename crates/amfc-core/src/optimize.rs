//! Derivative-free minimisers, generic over a cost `f: R^n -> R` ([`CostFunction`], implemented
//! for every `FnMut(&[f64]) -> f64`):
//!
//! - [`Rosenbrock`]: Rosenbrock's rotating-coordinates direct search (Rosenbrock 1960, "An
//!   automatic method for finding the greatest or least value of a function", Comput. J. 3(3)),
//!   the method the paper tunes its PID with (RECONSTRUCTION §5);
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
/// These details (tests after whole sweeps, either order, `<=`) are those of RECONSTRUCTION §5:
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
fn rotate(directions: &[Vec<f64>], lambda: &[f64]) -> Vec<Vec<f64>> {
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

#[cfg(test)]
mod tests {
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
