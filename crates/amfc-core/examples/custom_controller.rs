//! Your own controller on the paper's plant, next to the built-in AMFC.
//!
//! ```sh
//! cargo run --release -p amfc-core --example custom_controller
//! ```
//!
//! A controller is anything that implements [`Controller`]: `output` (the valve current in mA
//! for a measurement of t, r, v and dv/dt) and `advance` (move your states over one controller
//! period). The simulator samples it once per period (`simulation.controller_period_s`, default
//! `dt_s`), limits its output to the valve's range and holds it. The same object runs in your
//! own loop, on a target board (amfc-control is `no_std`), in an FMU or on a wall clock.
//!
//! Here: a PI on the velocity error with a feed-forward of the steady-state current the
//! command needs (from the plant's linearisation at the command, eqns 5-7), on Fig. 4(a)'s
//! servo and load.
// An example prints its results.
#![allow(clippy::print_stdout)]

use amfc_core::control::{Controller, Measurement};
use amfc_core::metrics::Metrics;
use amfc_core::observe::NoObserver;
use amfc_core::scenario::{ControllerKind, Scenario};

/// u = u_ff r / r0 + Kp e + Ki ∫e dt, e = r - v, limited to +-u_max, with the integrator
/// stopped while the output is saturated in the direction of the error (clamping anti-windup).
struct PiFeedForward {
    /// Feed-forward current per unit command (mA per m/s): i* / v* at the operating point.
    feed_forward_ma_per_m_per_s: f64,
    /// Proportional gain (mA per m/s).
    kp: f64,
    /// Integral gain (mA per m).
    ki: f64,
    /// Current limit (mA).
    u_max_ma: f64,
    /// The controller period (s).
    period_s: f64,
    /// ∫e dt (m), by the forward rectangle rule.
    integral_m: f64,
}

impl PiFeedForward {
    fn unsaturated_ma(&self, m: &Measurement) -> f64 {
        let e = m.r_m_per_s - m.v_m_per_s;
        self.feed_forward_ma_per_m_per_s * m.r_m_per_s + self.kp * e + self.ki * self.integral_m
    }
}

impl Controller for PiFeedForward {
    fn output(&self, m: &Measurement) -> f64 {
        self.unsaturated_ma(m).clamp(-self.u_max_ma, self.u_max_ma)
    }

    fn advance(&mut self, m: &Measurement, u_ma: f64) {
        let e = m.r_m_per_s - m.v_m_per_s;
        let winding_up = u_ma.abs() >= self.u_max_ma && e * u_ma > 0.0;
        if !winding_up {
            self.integral_m += e * self.period_s;
        }
    }

    fn reset(&mut self) {
        self.integral_m = 0.0;
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let text = include_str!("../../../scenarios/fig4a.toml");
    let scenario = Scenario::parse(text, "fig4a", &[])?;
    let r = scenario.reference().nominal_m_per_s();

    // The current that holds v = r against the load, from the linearisation at r.
    let point = scenario.linearize(r)?.point;
    let mut mine = PiFeedForward {
        feed_forward_ma_per_m_per_s: point.current_ma / r,
        kp: 2.0e4,
        ki: 2.0e6,
        u_max_ma: scenario.servo().params.current_limit_ma,
        period_s: scenario.timing().controller_period_s(),
        integral_m: 0.0,
    };

    let builtin = scenario
        .simulate(ControllerKind::Amfc, &mut NoObserver)?
        .metrics;
    let own = scenario.simulate_with(&mut mine, &mut NoObserver)?;

    println!(
        "fig4a (C = {:.3e} N s^2/m^2, r = {r} m/s): the built-in AMFC and a PI with feed-forward",
        scenario.servo().load.coefficient
    );
    println!(
        "(feed-forward {:.4} mA at r, Kp = {:e} mA/(m/s), Ki = {:e} mA/m)",
        point.current_ma, mine.kp, mine.ki
    );
    print_table("amfc (built-in)", &builtin);
    print_table("pi + feed-forward (your own)", &own);
    Ok(())
}

/// The metrics of one run as a table; "-" where a metric does not exist (no rise, never settles).
fn print_table(title: &str, metrics: &Metrics) {
    println!();
    println!("{title}");
    let width = Metrics::NAMES.iter().map(|n| n.len()).max().unwrap_or(0);
    for (name, value) in Metrics::NAMES.iter().zip(metrics.values()) {
        match value {
            Some(x) => println!("  {name:width$}  {x:>14.6e}"),
            None => println!("  {name:width$}  {:>14}", "-"),
        }
    }
}
