//! Reference problems with analytic solutions, shared by tests and benches.

/// `dx/dt = -a (x - u(t))` with a forcing `u(t) = sin(w t)`: a first-order lag (p = [a, w, x0]).
#[derive(Debug, Clone, Copy)]
pub struct FirstOrderLag {
    /// Rate a (1/s).
    pub a: f64,
    /// Forcing frequency w (rad/s).
    pub w: f64,
    /// Initial state x(0).
    pub x0: f64,
}

impl FirstOrderLag {
    /// Right-hand side at (t, x).
    pub fn rhs(&self, t: f64, x: f64) -> f64 {
        -self.a * (x - (self.w * t).sin())
    }
}

/// The lag a = 3, w = 5, x0 = 1, and its exact solution x(t).
pub fn first_order_lag() -> (FirstOrderLag, impl Fn(f64) -> f64) {
    let p = FirstOrderLag {
        a: 3.0,
        w: 5.0,
        x0: 1.0,
    };
    let exact = move |t: f64| {
        // Particular solution a (a sin wt - w cos wt)/(a^2 + w^2) plus the homogeneous part.
        let d = p.a * p.a + p.w * p.w;
        let particular = |t: f64| p.a * (p.a * (p.w * t).sin() - p.w * (p.w * t).cos()) / d;
        particular(t) + (p.x0 - particular(0.0)) * (-p.a * t).exp()
    };
    (p, exact)
}

/// `x'' + 2 z w x' + w^2 x = 0`: an underdamped mass-spring-damper (p = [w, z, x0, v0]).
#[derive(Debug, Clone, Copy)]
pub struct MassSpringDamper {
    /// Natural frequency w (rad/s).
    pub w: f64,
    /// Damping ratio z (< 1).
    pub z: f64,
    /// Initial position.
    pub x0: f64,
    /// Initial velocity.
    pub v0: f64,
}

impl MassSpringDamper {
    /// Right-hand side of the state [x, x'].
    pub fn rhs(&self, s: &nalgebra::Vector2<f64>) -> nalgebra::Vector2<f64> {
        nalgebra::Vector2::new(s[1], -self.w * self.w * s[0] - 2.0 * self.z * self.w * s[1])
    }
}

/// w = 8, z = 0.1, x0 = 1, v0 = 0, and its exact (x(t), x'(t)).
pub fn mass_spring_damper() -> (MassSpringDamper, impl Fn(f64) -> (f64, f64)) {
    let p = MassSpringDamper {
        w: 8.0,
        z: 0.1,
        x0: 1.0,
        v0: 0.0,
    };
    let exact = move |t: f64| {
        let sigma = p.z * p.w;
        let wd = p.w * (1.0 - p.z * p.z).sqrt();
        let c1 = p.x0;
        let c2 = (p.v0 + sigma * p.x0) / wd;
        let e = (-sigma * t).exp();
        let (s, c) = (wd * t).sin_cos();
        let x = e * (c1 * c + c2 * s);
        let v = e * (-sigma * (c1 * c + c2 * s) + wd * (-c1 * s + c2 * c));
        (x, v)
    };
    (p, exact)
}

/// The paper's Fig. 4(a) scenario with `overrides` (`key=value`) applied: the usual starting
/// point of a test. Panics on a bad override (a test's own mistake).
pub fn fig4a(overrides: &[&str]) -> crate::scenario::Scenario {
    let o: Vec<crate::scenario::Override> = overrides
        .iter()
        .map(|s| crate::scenario::Override::parse(s).unwrap())
        .collect();
    crate::scenario::Scenario::parse(crate::scenario::PAPER_SCENARIOS[0].1, "fig4a", &o).unwrap()
}

/// Every scenario file in the repository's `scenarios/` (not its sweep files, nor the table
/// files of `scenarios/profiles/`), parsed with its tables beside it: (path, text, scenario).
/// Panics if one does not parse: every bundled scenario must.
pub fn bundled_scenarios() -> Vec<(std::path::PathBuf, String, crate::scenario::Scenario)> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "toml") {
            continue; // scenarios/profiles: table files
        }
        let text = std::fs::read_to_string(&path).unwrap();
        if text.contains("base =") {
            continue; // a sweep file
        }
        let s = crate::scenario::Scenario::parse_in(&text, "s", &[], path.parent())
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        out.push((path, text, s));
    }
    out
}
