//! Polynomials and rational functions of s, for the loop check (docs/model.md §14): [`Poly`]
//! (real coefficients in ascending powers, products, sums, evaluation at a complex s),
//! [`Rational`] (a ratio of two), [`pade_delay`] (the Pade approximant of a delay) and
//! [`Poly::roots`] (the eigenvalues of the companion matrix, polished and checked).
//!
//! ```text
//! p(s) = c_0 + c_1 s + ... + c_n s^n
//! e^(-s tau) ~ N(s tau) / N(-s tau),   N(x) = sum_k (2n - k)! n! / ((2n)! k! (n - k)!) (-x)^k
//!   n = 3:  (1 - x/2 + x^2/10 - x^3/120) / (1 + x/2 + x^2/10 + x^3/120)
//! roots:  s = sigma z,  sigma = |c_0 / c_n|^(1/n);  the companion matrix of the monic q(z),
//!         balanced (Parlett-Reinsch, powers of 2), its eigenvalues by nalgebra's real Schur
//!         form, each root polished by Newton's method on p and accepted when
//!         |p(s)| <= 1e-9 sum_i |c_i| |s|^i  (a backward error)
//! ```

use nalgebra::{Complex, DMatrix};

type C64 = Complex<f64>;

/// A polynomial with real coefficients, `c[0] + c[1] s + ... + c[n] s^n` (ascending powers).
/// Trailing zero coefficients are dropped, so the last one is the leading coefficient (the zero
/// polynomial keeps one 0).
#[derive(Debug, Clone, PartialEq)]
pub struct Poly(Vec<f64>);

/// The largest backward error |p(s)| / sum_i |c_i| |s|^i a root may keep.
const ROOT_BACKWARD_ERROR: f64 = 1e-9;

impl Poly {
    /// The polynomial with these coefficients, ascending (`[c0, c1, c2]` is c0 + c1 s + c2 s^2).
    pub fn new(mut coefficients: Vec<f64>) -> Self {
        while coefficients.len() > 1 && coefficients.last() == Some(&0.0) {
            coefficients.pop();
        }
        if coefficients.is_empty() {
            coefficients.push(0.0);
        }
        Poly(coefficients)
    }

    /// The constant polynomial `c`.
    pub fn constant(c: f64) -> Self {
        Poly::new(vec![c])
    }

    /// The coefficients, ascending.
    pub fn coefficients(&self) -> &[f64] {
        &self.0
    }

    /// The degree (0 for a constant, the zero polynomial included).
    pub fn degree(&self) -> usize {
        self.0.len() - 1
    }

    /// p(s), by Horner's rule.
    pub fn eval(&self, s: C64) -> C64 {
        self.0
            .iter()
            .rev()
            .fold(C64::from(0.0), |acc, &c| acc * s + c)
    }

    /// The product p q.
    pub fn mul(&self, other: &Poly) -> Poly {
        let mut c = vec![0.0; self.0.len() + other.0.len() - 1];
        for (i, a) in self.0.iter().enumerate() {
            for (j, b) in other.0.iter().enumerate() {
                c[i + j] += a * b;
            }
        }
        Poly::new(c)
    }

    /// The sum p + q.
    pub fn add(&self, other: &Poly) -> Poly {
        let n = self.0.len().max(other.0.len());
        let at = |p: &Poly, i: usize| p.0.get(i).copied().unwrap_or(0.0);
        Poly::new((0..n).map(|i| at(self, i) + at(other, i)).collect())
    }

    /// The derivative dp/ds.
    pub fn derivative(&self) -> Poly {
        Poly::new(
            self.0
                .iter()
                .enumerate()
                .skip(1)
                .map(|(i, c)| i as f64 * c)
                .collect(),
        )
    }

    /// The n roots of a polynomial of degree n (module documentation): exact zeros for the
    /// vanishing lowest coefficients, the others from the eigenvalues of the scaled, balanced
    /// companion matrix, each polished by Newton's method and checked against its backward
    /// error. `None` when a coefficient is not finite, the polynomial is zero, the Schur form
    /// does not converge or a root fails the check.
    pub fn roots(&self) -> Option<Vec<C64>> {
        let c = &self.0;
        if c.iter().any(|x| !x.is_finite()) || (c.len() == 1 && c[0] == 0.0) {
            return None;
        }
        let zeros = c.iter().take_while(|&&x| x == 0.0).count();
        let rest = &c[zeros..];
        let n = rest.len() - 1;
        let mut roots = vec![C64::from(0.0); zeros];
        if n == 0 {
            return Some(roots);
        }
        let lead = rest[n];
        let sigma = (rest[0] / lead).abs().powf(1.0 / n as f64);
        if !(sigma.is_finite() && sigma > 0.0) {
            return None;
        }
        // q(z) = p(sigma z) / (c_n sigma^n), monic; its companion matrix has q's coefficients,
        // negated, in the first row and ones below the diagonal.
        let mut m = DMatrix::<f64>::zeros(n, n);
        for j in 0..n {
            m[(0, j)] = -(rest[n - 1 - j] / lead) * sigma.powi(-((j + 1) as i32));
        }
        for i in 1..n {
            m[(i, i - 1)] = 1.0;
        }
        balance(&mut m);
        let schur = nalgebra::linalg::Schur::try_new(m, f64::EPSILON, 1000 * n)?;
        let p = Poly(rest.to_vec());
        let dp = p.derivative();
        for z in schur.complex_eigenvalues().iter() {
            let root = polish(&p, &dp, *z * sigma);
            if !(root.re.is_finite() && root.im.is_finite())
                || backward_error(&p, root) > ROOT_BACKWARD_ERROR
            {
                return None;
            }
            roots.push(root);
        }
        Some(roots)
    }
}

/// |p(s)| / sum_i |c_i| |s|^i: how far the coefficients must move for s to be a root (relative).
fn backward_error(p: &Poly, s: C64) -> f64 {
    let scale =
        p.0.iter()
            .rev()
            .fold(0.0, |acc, c| acc * s.norm() + c.abs());
    if scale == 0.0 {
        return 0.0;
    }
    p.eval(s).norm() / scale
}

/// A few steps of Newton's method from `s`, each kept only while it lowers |p|.
fn polish(p: &Poly, dp: &Poly, mut s: C64) -> C64 {
    let mut r = p.eval(s).norm();
    for _ in 0..8 {
        let d = dp.eval(s);
        if d.norm() == 0.0 || r == 0.0 {
            break;
        }
        let next = s - p.eval(s) / d;
        let r_next = p.eval(next).norm();
        if !(r_next < r) {
            break;
        }
        s = next;
        r = r_next;
    }
    s
}

/// Balances `m` in place by a diagonal similarity of powers of 2 (Parlett and Reinsch, as
/// LAPACK's gebal): each row and column pair gets comparable norms, which keeps the eigenvalues
/// of a companion matrix accurate.
fn balance(m: &mut DMatrix<f64>) {
    let n = m.nrows();
    const RADIX: f64 = 2.0;
    for _ in 0..100 {
        let mut done = true;
        for i in 0..n {
            let (mut c, mut r) = (0.0f64, 0.0f64);
            for j in (0..n).filter(|&j| j != i) {
                c += m[(j, i)].abs();
                r += m[(i, j)].abs();
            }
            if c == 0.0 || r == 0.0 {
                continue;
            }
            let s = c + r;
            let mut f = 1.0;
            let mut g = r / RADIX;
            while c < g {
                f *= RADIX;
                c *= RADIX * RADIX;
            }
            g = r * RADIX;
            while c > g {
                f /= RADIX;
                c /= RADIX * RADIX;
            }
            if (c + r) / f < 0.95 * s {
                done = false;
                for j in 0..n {
                    m[(i, j)] /= f;
                    m[(j, i)] *= f;
                }
            }
        }
        if done {
            break;
        }
    }
}

/// A rational function `num(s) / den(s)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Rational {
    /// The numerator.
    pub num: Poly,
    /// The denominator.
    pub den: Poly,
}

impl Rational {
    /// `num / den`.
    pub fn new(num: Poly, den: Poly) -> Self {
        Rational { num, den }
    }

    /// The constant `k` (k / 1).
    pub fn constant(k: f64) -> Self {
        Rational::new(Poly::constant(k), Poly::constant(1.0))
    }

    /// The value at s.
    pub fn eval(&self, s: C64) -> C64 {
        self.num.eval(s) / self.den.eval(s)
    }

    /// The product (numerators and denominators multiplied, nothing cancelled).
    pub fn mul(&self, other: &Rational) -> Rational {
        Rational::new(self.num.mul(&other.num), self.den.mul(&other.den))
    }

    /// The characteristic polynomial of the unity negative feedback around this loop,
    /// den + num: its roots are the closed loop's poles.
    pub fn closed_loop_characteristic(&self) -> Poly {
        self.den.add(&self.num)
    }
}

/// The Pade approximant of order (`order`, `order`) of e^(-s tau) (module documentation),
/// with `tau_s` >= 0 the delay (s); 1 for a zero delay. Its poles are in the left half plane
/// and its magnitude on the imaginary axis is 1.
pub fn pade_delay(tau_s: f64, order: usize) -> Rational {
    if tau_s == 0.0 || order == 0 {
        return Rational::constant(1.0);
    }
    let n = order;
    // c_k = (2n - k)! n! / ((2n)! k! (n - k)!), built up from c_0 = 1.
    let mut c = vec![1.0f64; n + 1];
    for k in 1..=n {
        c[k] = c[k - 1] * (n - k + 1) as f64 / ((2 * n - k + 1) as f64 * k as f64);
    }
    let num = (0..=n).map(|k| c[k] * (-tau_s).powi(k as i32)).collect();
    let den = (0..=n).map(|k| c[k] * tau_s.powi(k as i32)).collect();
    Rational::new(Poly::new(num), Poly::new(den))
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// The monic polynomial with these roots (conjugates given explicitly).
    fn from_roots(roots: &[C64]) -> Poly {
        let mut c = vec![C64::from(1.0)];
        for r in roots {
            let mut next = vec![C64::from(0.0); c.len() + 1];
            for (i, a) in c.iter().enumerate() {
                next[i + 1] += a;
                next[i] -= a * r;
            }
            c = next;
        }
        assert!(c.iter().all(|x| x.im.abs() <= 1e-9 * x.norm().max(1.0)));
        Poly::new(c.iter().map(|x| x.re).collect())
    }

    /// Every expected root matched by a distinct found one within `rel` of its modulus.
    fn assert_same_roots(found: &[C64], expected: &[C64], rel: f64) {
        assert_eq!(found.len(), expected.len(), "{found:?}");
        let mut left: Vec<C64> = found.to_vec();
        for e in expected {
            let (i, d) = left
                .iter()
                .enumerate()
                .map(|(i, f)| (i, (f - e).norm()))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap();
            assert!(
                d <= rel * e.norm().max(1e-300),
                "root {e} found as {} ({found:?})",
                left[i]
            );
            left.remove(i);
        }
    }

    #[test]
    fn roots_of_polynomials_with_known_roots() {
        let c = |re: f64, im: f64| C64::new(re, im);
        // Real roots, well separated.
        let r = [c(-1.0, 0.0), c(-2.0, 0.0), c(-3.0, 0.0)];
        assert_same_roots(&from_roots(&r).roots().unwrap(), &r, 1e-12);
        // A lightly damped pair and a fast real pole, as a servo loop has (5 decades apart).
        let r = [
            c(-1.55, 182.0),
            c(-1.55, -182.0),
            c(-1.5e5, 0.0),
            c(-0.1, 0.0),
            c(414.6, 1139.1),
            c(414.6, -1139.1),
        ];
        assert_same_roots(&from_roots(&r).roots().unwrap(), &r, 1e-9);
        // Zero roots are exact, whatever the rest.
        let p = Poly::new(vec![0.0, 0.0, 6.0, -5.0, 1.0]); // s^2 (s - 2)(s - 3)
        let found = p.roots().unwrap();
        assert_eq!(found.iter().filter(|z| z.norm() == 0.0).count(), 2);
        assert_same_roots(&found[2..], &[c(2.0, 0.0), c(3.0, 0.0)], 1e-12);
        // A constant has none; the zero polynomial and a non-finite coefficient have no answer.
        assert_eq!(Poly::constant(3.0).roots().unwrap(), vec![]);
        assert!(Poly::new(vec![0.0]).roots().is_none());
        assert!(Poly::new(vec![1.0, f64::NAN, 1.0]).roots().is_none());
        // The Wilkinson-like spread 1, 10, ..., 1e6: every root to 1e-9 of itself.
        let r: Vec<C64> = (0..7).map(|k| c(-(10f64.powi(k)), 0.0)).collect();
        assert_same_roots(&from_roots(&r).roots().unwrap(), &r, 1e-9);
    }

    #[test]
    fn polynomial_arithmetic() {
        let p = Poly::new(vec![1.0, 2.0]); // 1 + 2 s
        let q = Poly::new(vec![-1.0, 0.0, 3.0]); // -1 + 3 s^2
        assert_eq!(p.mul(&q).coefficients(), &[-1.0, -2.0, 3.0, 6.0]);
        assert_eq!(p.add(&q).coefficients(), &[0.0, 2.0, 3.0]);
        assert_eq!(q.derivative().coefficients(), &[0.0, 6.0]);
        assert_eq!(Poly::new(vec![1.0, 0.0, 0.0]).degree(), 0);
        let s = C64::new(0.5, -2.0);
        assert_relative_eq!(q.eval(s).re, (s * s * 3.0 - 1.0).re, epsilon = 1e-15);
        assert_relative_eq!(q.eval(s).im, (s * s * 3.0 - 1.0).im, epsilon = 1e-15);
        let loop_ = Rational::new(p.clone(), q.clone());
        assert_eq!(
            loop_.closed_loop_characteristic().coefficients(),
            &[0.0, 2.0, 3.0]
        );
    }

    #[test]
    fn pade_coefficients_are_the_classical_ones() {
        let tau = 2.5e-5;
        let r = pade_delay(tau, 3);
        let num = r.num.coefficients();
        let den = r.den.coefficients();
        let expected = [1.0, 0.5, 0.1, 1.0 / 120.0];
        for k in 0..4 {
            assert_relative_eq!(
                den[k],
                expected[k] * tau.powi(k as i32),
                max_relative = 1e-15
            );
            assert_relative_eq!(
                num[k],
                expected[k] * (-tau).powi(k as i32),
                max_relative = 1e-15
            );
        }
        // Order 1 is (1 - x/2) / (1 + x/2); a zero delay is 1.
        let r1 = pade_delay(1.0, 1);
        assert_eq!(r1.num.coefficients(), &[1.0, -0.5]);
        assert_eq!(r1.den.coefficients(), &[1.0, 0.5]);
        assert_eq!(pade_delay(0.0, 3), Rational::constant(1.0));
    }

    #[test]
    fn pade_matches_the_delay_at_low_frequency() {
        // e^(-x) - R_3(x) ~ (3!)^2 / (6! 7!) x^7 = x^7 / 100800 on the imaginary axis.
        let tau = 1e-3;
        let r = pade_delay(tau, 3);
        for x in [0.05f64, 0.1, 0.2, 0.4] {
            let s = C64::new(0.0, x / tau);
            let exact = (-s * tau).exp();
            let err = (r.eval(s) - exact).norm();
            let predicted = x.powi(7) / 100_800.0;
            assert!(
                err < 1.05 * predicted && err > 0.95 * predicted,
                "x = {x}: error {err}, predicted {predicted}"
            );
            // All-pass: magnitude 1.
            assert_relative_eq!(r.eval(s).norm(), 1.0, epsilon = 1e-14);
        }
        // Its poles are in the left half plane: the three roots of 120 + 60 x + 12 x^2 + x^3.
        let poles = r.den.roots().unwrap();
        assert_eq!(poles.len(), 3);
        assert!(poles.iter().all(|p| p.re < 0.0), "{poles:?}");
    }
}
