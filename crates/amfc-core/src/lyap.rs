//! Continuous Lyapunov equation in python-control's convention: [`lyap`] solves `A X + X Aᵀ + Q = 0`.
//!
//! The AMFC's `A_mᵀ P + P A_m = -Q` (eqn 18) is therefore `lyap(A_mᵀ, Q)`.
//! The solver forms the Kronecker system `(I ⊗ A + A ⊗ I) vec X = -vec Q` and solves it by LU with
//! partial pivoting and one step of iterative refinement: exact for the small n (<= 8) of this
//! field, and simple enough to trust. A is required to be Hurwitz, which makes the system
//! nonsingular and X positive definite for a positive definite Q.

use nalgebra::{DMatrix, DVector};

use crate::error::{Error, Result};

/// Largest supported order (the Kronecker system has n^2 unknowns).
pub const MAX_ORDER: usize = 16;

/// Largest real part of the eigenvalues of the square matrix `a` (1/s for a system matrix).
pub fn max_real_eigenvalue(a: &DMatrix<f64>) -> f64 {
    let eig = a.clone().complex_eigenvalues();
    eig.iter().map(|c| c.re).fold(f64::NEG_INFINITY, f64::max)
}

/// Solves `A X + X Aᵀ + Q = 0` for X (continuous Lyapunov equation, python-control's `lyap(A, Q)`).
///
/// Errors: [`Error::Shape`] when A is not square or Q does not match it, [`Error::OutOfRange`] for a
/// non-finite entry, [`Error::NotHurwitz`] when A has an eigenvalue with real part >= 0, and
/// [`Error::SingularLyapunov`] when the elimination breaks down anyway.
///
/// ```
/// # use amfc_core::lyap::lyap;
/// # use nalgebra::DMatrix;
/// # fn main() -> Result<(), amfc_core::Error> {
/// let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -2.0, -3.0]);
/// let q = DMatrix::identity(2, 2);
/// let x = lyap(&a, &q)?;
/// let residual = &a * &x + &x * a.transpose() + &q;
/// assert!(residual.norm() < 1e-12);
/// # Ok(())
/// # }
/// ```
pub fn lyap(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let n = a.nrows();
    if n == 0 || a.ncols() != n || n > MAX_ORDER {
        return Err(Error::Shape {
            what: "A".into(),
            expected: format!("square, n x n with 1 <= n <= {MAX_ORDER}"),
            found: format!("{} x {}", a.nrows(), a.ncols()),
        });
    }
    if q.nrows() != n || q.ncols() != n {
        return Err(Error::Shape {
            what: "Q".into(),
            expected: format!("{n} x {n}"),
            found: format!("{} x {}", q.nrows(), q.ncols()),
        });
    }
    for (name, m) in [("A", a), ("Q", q)] {
        if let Some(bad) = m.iter().find(|x| !x.is_finite()) {
            return Err(Error::out_of_range(name, "finite in every entry", *bad));
        }
    }
    let max_re = max_real_eigenvalue(a);
    if !(max_re < 0.0) {
        return Err(Error::NotHurwitz {
            what: "A".into(),
            max_re,
        });
    }
    let nn = n * n;
    // Column-major vec: vec(A X) = (I ⊗ A) vec X, vec(X Aᵀ) = (A ⊗ I) vec X.
    let mut k = DMatrix::<f64>::zeros(nn, nn);
    for j in 0..n {
        for i in 0..n {
            let row = j * n + i;
            for m in 0..n {
                k[(row, j * n + m)] += a[(i, m)];
                k[(row, m * n + i)] += a[(j, m)];
            }
        }
    }
    let rhs = DVector::from_iterator(nn, q.iter().map(|x| -x));
    let lu = k.clone().lu();
    let u = lu.u();
    let diag = u.diagonal();
    let largest = diag.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let smallest = diag.iter().fold(f64::INFINITY, |m, x| m.min(x.abs()));
    let pivot = smallest / largest;
    if !(pivot > 1e-14) {
        return Err(Error::SingularLyapunov { pivot });
    }
    let mut x = lu.solve(&rhs).ok_or(Error::SingularLyapunov { pivot })?;
    // One step of iterative refinement.
    let r = &rhs - &k * &x;
    if let Some(dx) = lu.solve(&r) {
        x += dx;
    }
    // A badly scaled A (e.g. subnormal entries) can still overflow in the elimination.
    if !x.iter().all(|v| v.is_finite()) {
        return Err(Error::SingularLyapunov { pivot });
    }
    let x = DMatrix::from_column_slice(n, n, x.as_slice());
    Ok(x)
}

/// Frobenius norm of the residual `A X + X Aᵀ + Q`.
pub fn lyap_residual(a: &DMatrix<f64>, x: &DMatrix<f64>, q: &DMatrix<f64>) -> f64 {
    (a * x + x * a.transpose() + q).norm()
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact results (0, limits, copies) are compared exactly
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    /// docs/model.md §1 closed form of `A_mᵀ P + P A_m = -Q`, A_m = [[0,1],[-K_a,-K_b]], Q = diag(q11, q22).
    fn closed_form(k_a: f64, k_b: f64, q11: f64, q22: f64) -> [f64; 3] {
        let p12 = q11 / (2.0 * k_a);
        let p22 = (q11 / k_a + q22) / (2.0 * k_b);
        let p11 = k_b * p12 + k_a * p22;
        [p11, p12, p22]
    }

    #[test]
    fn two_by_two_matches_the_closed_form_of_the_paper() {
        let (w_m, z_m) = (165.44, 0.72);
        let (k_a, k_b) = (w_m * w_m, 2.0 * z_m * w_m);
        let a_m = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -k_a, -k_b]);
        for &(q11, q22) in &[(274.0, 0.001_424_395_856_54), (274.0, 1.2988), (1.0, 1.0)] {
            let q = DMatrix::from_row_slice(2, 2, &[q11, 0.0, 0.0, q22]);
            let p = lyap(&a_m.transpose(), &q).unwrap();
            let [p11, p12, p22] = closed_form(k_a, k_b, q11, q22);
            assert_relative_eq!(p[(0, 0)], p11, max_relative = 1e-12);
            assert_relative_eq!(p[(0, 1)], p12, max_relative = 1e-12);
            assert_relative_eq!(p[(1, 0)], p12, max_relative = 1e-12);
            assert_relative_eq!(p[(1, 1)], p22, max_relative = 1e-12);
        }
        // The paper scenarios' q22 gives p22 = 2.4e-5 to 12 digits (docs/model.md §8).
        let q = DMatrix::from_row_slice(2, 2, &[274.0, 0.0, 0.0, 0.001_424_395_856_54]);
        let p = lyap(&a_m.transpose(), &q).unwrap();
        assert_relative_eq!(p[(1, 1)], 2.4e-5, max_relative = 1e-11);
        assert_relative_eq!(p[(0, 1)], 0.005005, max_relative = 1e-3);
    }

    #[test]
    fn scalar_case_is_minus_q_over_two_a() {
        let x = lyap(
            &DMatrix::from_element(1, 1, -4.0),
            &DMatrix::from_element(1, 1, 2.0),
        )
        .unwrap();
        assert_relative_eq!(x[(0, 0)], 0.25, max_relative = 1e-15);
    }

    #[test]
    fn non_hurwitz_singular_and_misshapen_inputs_are_errors() {
        let q = DMatrix::identity(2, 2);
        let unstable = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 2.0, -1.0]);
        assert!(matches!(lyap(&unstable, &q), Err(Error::NotHurwitz { .. })));
        // Eigenvalues +-i: lambda_i + lambda_j = 0.
        let marginal = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -1.0, 0.0]);
        let err = lyap(&marginal, &q).unwrap_err();
        assert!(matches!(err, Error::NotHurwitz { .. }), "{err}");
        let err = lyap(&DMatrix::zeros(2, 3), &q).unwrap_err();
        assert_eq!(
            err.to_string(),
            "A must be square, n x n with 1 <= n <= 16 (got 2 x 3)"
        );
        let err = lyap(&DMatrix::identity(3, 3).scale(-1.0), &q).unwrap_err();
        assert_eq!(err.to_string(), "Q must be 3 x 3 (got 2 x 2)");
        // Subnormal A: the elimination overflows; an error, not NaN.
        let tiny = lyap(
            &DMatrix::from_element(1, 1, -1e-320),
            &DMatrix::from_element(1, 1, 1.0),
        );
        assert!(
            matches!(tiny, Err(Error::SingularLyapunov { .. })),
            "{tiny:?}"
        );
        let mut nan = DMatrix::identity(2, 2).scale(-1.0);
        nan[(0, 1)] = f64::NAN;
        assert!(matches!(lyap(&nan, &q), Err(Error::OutOfRange { .. })));
    }

    /// Random A with eigenvalues in [-10, -0.1]: S diag(lambda) S^-1 with a well-conditioned S,
    /// plus a rotation block so complex pairs occur too.
    fn hurwitz_and_spd() -> impl Strategy<Value = (DMatrix<f64>, DMatrix<f64>)> {
        (1usize..=8).prop_flat_map(|n| {
            (
                prop::collection::vec(0.1f64..10.0, n),
                prop::collection::vec(-0.3f64..0.3, n * n),
                prop::collection::vec(-1.0f64..1.0, n * n),
                0.0f64..3.0,
            )
                .prop_map(move |(rates, perturb, g, spin)| {
                    let mut d = DMatrix::from_diagonal(&DVector::from_iterator(
                        n,
                        rates.iter().map(|r| -r),
                    ));
                    if n >= 2 {
                        d[(0, 1)] = spin;
                        d[(1, 0)] = -spin;
                        d[(1, 1)] = d[(0, 0)];
                    }
                    let s = DMatrix::identity(n, n) + DMatrix::from_vec(n, n, perturb);
                    let s_inv = s
                        .clone()
                        .try_inverse()
                        .expect("near-identity S is invertible");
                    let a = &s * d * s_inv;
                    let g = DMatrix::from_vec(n, n, g);
                    let q = &g * g.transpose() + DMatrix::identity(n, n).scale(0.1);
                    (a, q)
                })
        })
    }

    proptest! {
        #[test]
        fn residual_is_tiny_and_x_is_symmetric_positive_definite((a, q) in hurwitz_and_spd()) {
            let x = lyap(&a, &q).unwrap();
            let residual = lyap_residual(&a, &x, &q);
            prop_assert!(residual <= 1e-10 * q.norm(), "residual {residual} vs |Q| {}", q.norm());
            let asym = (&x - x.transpose()).norm();
            prop_assert!(asym <= 1e-10 * x.norm(), "asymmetry {asym}");
            let sym = (&x + x.transpose()).scale(0.5);
            let min_eig = sym.symmetric_eigenvalues().min();
            prop_assert!(min_eig > 0.0, "X not positive definite: min eigenvalue {min_eig}");
        }
    }
}
