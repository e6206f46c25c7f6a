//! Discrete algebraic Riccati equation in python-control's and SciPy's convention: [`dare`]
//! solves `Aᵀ X A - X - Aᵀ X B (R + Bᵀ X B)⁻¹ Bᵀ X A + Q = 0` for its stabilizing X, as
//! `scipy.linalg.solve_discrete_are(A, B, Q, R)` and `control.dare(A, B, Q, R)` do.
//!
//! The steady-state Kalman filter of x_(k+1) = F x_k + w_k, y_k = H x_k + v_k (cov w = W,
//! cov v = R) has the a-priori covariance `dare(Fᵀ, Hᵀ, W, R)`.
//!
//! The method is the structure-preserving doubling algorithm (Chu, Fan and Lin, 2005): with
//! G = B R⁻¹ Bᵀ,
//!
//! ```text
//! A_0 = A,  G_0 = G,  H_0 = Q
//! W_k = I + G_k H_k
//! A_(k+1) = A_k W_k⁻¹ A_k,   G_(k+1) = G_k + A_k W_k⁻¹ G_k A_kᵀ,   H_(k+1) = H_k + A_kᵀ H_k W_k⁻¹ A_k
//! ```
//!
//! H_k converges quadratically to X (each step doubles the horizon of the Riccati recursion).
//! The answer is then checked, like [`crate::lyap`]'s: its residual relative to ‖X‖ + ‖Q‖, and
//! the spectral radius of the closed loop A - B K, K = (R + Bᵀ X B)⁻¹ Bᵀ X A, which must be
//! below 1; a solution that fails either is [`Error::Riccati`], never a NaN.

use nalgebra::DMatrix;

use crate::error::{Error, Result};

/// Largest supported order.
pub const MAX_ORDER: usize = 16;

/// Doubling steps before giving up (each doubles the horizon: 2^100 steps of the recursion).
const MAX_DOUBLINGS: usize = 100;

/// The largest relative residual ‖res‖ / (‖X‖ + ‖Q‖) (Frobenius norms) accepted.
pub const RESIDUAL_TOLERANCE: f64 = 1e-9;

/// Solves `Aᵀ X A - X - Aᵀ X B (R + Bᵀ X B)⁻¹ Bᵀ X A + Q = 0` for the stabilizing X
/// (SciPy's `solve_discrete_are(A, B, Q, R)`).
///
/// Errors: [`Error::Shape`] for mismatched shapes, [`Error::OutOfRange`] for a non-finite
/// entry, and [`Error::Riccati`] when the doubling does not converge, its X fails the residual
/// check, or the closed loop it gives is not stable (no stabilizing solution to working
/// precision).
///
/// ```
/// # use amfc_core::dare::{dare, dare_residual};
/// # use nalgebra::DMatrix;
/// # fn main() -> Result<(), amfc_core::Error> {
/// // A scalar: a^2 x - x - a^2 x^2 b^2 / (r + b^2 x) + q = 0.
/// let (a, b, q, r) = (DMatrix::from_element(1, 1, 1.0), DMatrix::from_element(1, 1, 1.0),
///                     DMatrix::from_element(1, 1, 1.0), DMatrix::from_element(1, 1, 1.0));
/// let x = dare(&a, &b, &q, &r)?;
/// // x^2 - x - 1 = 0: the golden ratio.
/// assert!((x[(0, 0)] - (1.0 + 5f64.sqrt()) / 2.0).abs() < 1e-12);
/// assert!(dare_residual(&a, &b, &q, &r, &x) < 1e-12);
/// # Ok(())
/// # }
/// ```
pub fn dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<DMatrix<f64>> {
    let n = a.nrows();
    let m = b.ncols();
    let shape = |what: &str, expected: String, found: &DMatrix<f64>| Error::Shape {
        what: what.into(),
        expected,
        found: format!("{} x {}", found.nrows(), found.ncols()),
    };
    if n == 0 || a.ncols() != n || n > MAX_ORDER {
        return Err(shape(
            "A",
            format!("square, n x n with 1 <= n <= {MAX_ORDER}"),
            a,
        ));
    }
    if b.nrows() != n || m == 0 {
        return Err(shape("B", format!("{n} x m with m >= 1"), b));
    }
    if q.nrows() != n || q.ncols() != n {
        return Err(shape("Q", format!("{n} x {n}"), q));
    }
    if r.nrows() != m || r.ncols() != m {
        return Err(shape("R", format!("{m} x {m}"), r));
    }
    for (name, x) in [("A", a), ("B", b), ("Q", q), ("R", r)] {
        if let Some(bad) = x.iter().find(|v| !v.is_finite()) {
            return Err(Error::out_of_range(name, "finite in every entry", *bad));
        }
    }
    let not_solved = |residual: f64, spectral_radius: f64| Error::Riccati {
        residual,
        spectral_radius,
    };
    let r_inv_bt = r
        .clone()
        .lu()
        .solve(&b.transpose())
        .ok_or_else(|| not_solved(f64::INFINITY, f64::NAN))?;
    let identity = DMatrix::<f64>::identity(n, n);
    let mut ak = a.clone();
    let mut gk = b * r_inv_bt;
    let mut hk = q.clone();
    let mut converged = false;
    for _ in 0..MAX_DOUBLINGS {
        let w = &identity + &gk * &hk;
        let lu = w.lu();
        let (Some(w_inv_a), Some(w_inv_g)) = (lu.solve(&ak), lu.solve(&gk)) else {
            return Err(not_solved(f64::INFINITY, f64::NAN));
        };
        let h_next = &hk + ak.transpose() * &hk * &w_inv_a;
        let g_next = &gk + &ak * w_inv_g * ak.transpose();
        let a_next = &ak * w_inv_a;
        let change = (&h_next - &hk).norm();
        let size = h_next.norm();
        hk = h_next;
        gk = g_next;
        ak = a_next;
        if !hk.iter().all(|v| v.is_finite()) {
            return Err(not_solved(f64::INFINITY, f64::NAN));
        }
        if change <= 1e-15 * size {
            converged = true;
            break;
        }
    }
    // Symmetrise away rounding.
    let x = (&hk + hk.transpose()) * 0.5;
    let residual = dare_residual(a, b, q, r, &x) / (x.norm() + q.norm()).max(f64::MIN_POSITIVE);
    let radius = closed_loop_spectral_radius(a, b, r, &x);
    if !(converged && residual <= RESIDUAL_TOLERANCE && radius < 1.0) {
        return Err(not_solved(residual, radius));
    }
    Ok(x)
}

/// Frobenius norm of `Aᵀ X A - X - Aᵀ X B (R + Bᵀ X B)⁻¹ Bᵀ X A + Q` (infinite where R + Bᵀ X B
/// is singular).
pub fn dare_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    x: &DMatrix<f64>,
) -> f64 {
    let s = r + b.transpose() * x * b;
    let Some(k) = s.lu().solve(&(b.transpose() * x * a)) else {
        return f64::INFINITY;
    };
    (a.transpose() * x * a - x - a.transpose() * x * b * k + q).norm()
}

/// The spectral radius of A - B K with K = (R + Bᵀ X B)⁻¹ Bᵀ X A (infinite where R + Bᵀ X B
/// is singular).
pub fn closed_loop_spectral_radius(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    r: &DMatrix<f64>,
    x: &DMatrix<f64>,
) -> f64 {
    let s = r + b.transpose() * x * b;
    let Some(k) = s.lu().solve(&(b.transpose() * x * a)) else {
        return f64::INFINITY;
    };
    let closed = a - b * k;
    if !closed.iter().all(|v| v.is_finite()) {
        return f64::INFINITY;
    }
    closed
        .complex_eigenvalues()
        .iter()
        .map(|c| c.norm())
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn m(rows: usize, cols: usize, v: &[f64]) -> DMatrix<f64> {
        DMatrix::from_row_slice(rows, cols, v)
    }

    /// The Riccati recursion X <- Aᵀ X A - Aᵀ X B (R + Bᵀ X B)⁻¹ Bᵀ X A + Q from X = Q, run to
    /// a fixed point: an independent (slow) solution.
    fn recursion(
        a: &DMatrix<f64>,
        b: &DMatrix<f64>,
        q: &DMatrix<f64>,
        r: &DMatrix<f64>,
    ) -> DMatrix<f64> {
        let mut x = q.clone();
        for _ in 0..200_000 {
            let s = r + b.transpose() * &x * b;
            let k = s.lu().solve(&(b.transpose() * &x * a)).unwrap();
            let next = a.transpose() * &x * a - a.transpose() * &x * b * k + q;
            if (&next - &x).norm() <= 1e-15 * next.norm() {
                return next;
            }
            x = next;
        }
        x
    }

    #[test]
    fn the_doubling_agrees_with_the_recursion_and_leaves_a_small_residual() {
        for (a, b, q, r) in [
            (
                m(2, 2, &[1.1, 0.2, 0.0, 0.9]),
                m(2, 1, &[0.0, 1.0]),
                m(2, 2, &[1.0, 0.0, 0.0, 2.0]),
                m(1, 1, &[0.5]),
            ),
            (
                // A double integrator (eigenvalues on the unit circle), two inputs.
                m(2, 2, &[1.0, 0.1, 0.0, 1.0]),
                m(2, 2, &[0.005, 0.0, 0.1, 1.0]),
                m(2, 2, &[1.0, 0.0, 0.0, 0.0]),
                m(2, 2, &[1.0, 0.1, 0.1, 2.0]),
            ),
            (
                m(3, 3, &[0.5, 1.0, 0.0, 0.0, 1.2, 0.3, 0.1, 0.0, 0.8]),
                m(3, 1, &[1.0, 0.0, 0.5]),
                m(3, 3, &[2.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 3.0]),
                m(1, 1, &[1.0]),
            ),
        ] {
            let x = dare(&a, &b, &q, &r).unwrap();
            let slow = recursion(&a, &b, &q, &r);
            for (got, want) in x.iter().zip(slow.iter()) {
                assert_relative_eq!(*got, *want, max_relative = 1e-9, epsilon = 1e-12);
            }
            assert!(dare_residual(&a, &b, &q, &r, &x) <= 1e-10 * x.norm());
            assert!(closed_loop_spectral_radius(&a, &b, &r, &x) < 1.0);
            assert_relative_eq!(x.clone(), x.transpose(), epsilon = 1e-12 * x.norm());
        }
    }

    #[test]
    fn no_stabilizing_solution_is_an_error_not_a_nan() {
        // An unstable mode that Q does not weigh and B cannot reach: no stabilizing X.
        let a = m(2, 2, &[1.5, 0.0, 0.0, 0.5]);
        let b = m(2, 1, &[0.0, 1.0]);
        let q = m(2, 2, &[0.0, 0.0, 0.0, 1.0]);
        let r = m(1, 1, &[1.0]);
        let e = dare(&a, &b, &q, &r).unwrap_err();
        assert!(matches!(e, Error::Riccati { .. }), "{e}");
        assert!(
            e.to_string().starts_with(
                "the discrete Riccati equation has no stabilizing solution to working precision"
            ),
            "{e}"
        );
        assert!(matches!(
            dare(&a, &b, &q, &m(1, 1, &[f64::NAN])).unwrap_err(),
            Error::OutOfRange { .. }
        ));
        assert!(matches!(
            dare(&a, &m(3, 1, &[0.0; 3]), &q, &r).unwrap_err(),
            Error::Shape { .. }
        ));
    }
}
