//! The AMFC as firmware: the loop body a single-precision target (a Cortex-M4F, say) runs once
//! per controller period, in f32 throughout, with the design's numbers as constants; and a host
//! `main` that drives it against the paper's servo at Fig. 4(a) to show it works.
//!
//! ```sh
//! cargo run --release -p amfc-control --example firmware
//! ```
//!
//! The constants come from `amfc design scenarios/fig4a.toml --json` (`p`, `xi_b`, `theta`,
//! `w_m_rad_per_s`, `z_m`, `u_max_ma`, `controller_period_s`). On a board, `firmware` is the
//! whole of the controller: copy the module into a `#![no_std]` crate that depends on
//! `amfc-control` with `default-features = false` (no std, no allocation), and call
//! `Firmware::tick` from the timer interrupt with the ADC's velocity and acceleration.
// A host example prints its result.
#![allow(clippy::print_stdout)]

/// The part that goes on the board: no std, no allocation, f32 only.
mod firmware {
    use amfc_control::{Amfc, AmfcController, AmfcGains, AmfcLaw, Controller, Measurement};
    use amfc_control::{Period, ReferenceModel};

    /// p12 and p22 of the Lyapunov matrix P (`amfc design --json`: `p[0][1]`, `p[1][1]`).
    const P12: f32 = 0.005_005_408_5;
    const P22: f32 = 2.4e-5;
    /// w_m = 165.44 rad/s, z_m = 0.72: A_m's second row and B_m's second entry.
    const W_M: f32 = 165.44;
    const Z_M: f32 = 0.72;
    /// The law: the margin w_m^2 - xi_b (xi_b = 1946.1), theta and the current limit (mA).
    const MARGIN: f32 = W_M * W_M - 1946.1;
    const THETA: f32 = 100.0;
    const U_MAX_MA: f32 = 15.0;
    /// The controller period T = 50 us, integrated in one RK4 step.
    const PERIOD: Period<f32> = Period::new_unchecked(5e-5, 1);

    /// The controller's whole state.
    pub struct Firmware {
        amfc: AmfcController<f32>,
    }

    impl Firmware {
        /// At rest, the reference model at rest.
        pub fn new() -> Self {
            let model = ReferenceModel {
                a21: -W_M * W_M,
                a22: -2.0 * Z_M * W_M,
                b2: W_M * W_M,
            };
            let gains = AmfcGains::from_parts(P12, P22, MARGIN, THETA, U_MAX_MA);
            Firmware {
                amfc: AmfcController::new(Amfc::new(gains, AmfcLaw::Linear, model), PERIOD),
            }
        }

        /// One period: the command `r` (m/s) and what the sensors read, the velocity `v` (m/s)
        /// and the acceleration `a` (m/s^2); the valve current to apply until the next (mA).
        pub fn tick(&mut self, r: f32, v: f32, a: f32) -> f32 {
            self.amfc.update(&Measurement::new(0.0, r, v, a))
        }
    }
}

/// The paper's servo (eqns 1-3 and 45 with the constants of Fig. 4(a)), in f64 on the host:
/// d[v, P_l]/dt for the current `i_ma`.
fn servo(x: [f64; 2], i_ma: f64) -> [f64; 2] {
    let (area, b, c_t, k_i, m) = (1.52e-3, 88.2, 2.24e-13, 1.62e-9, 53.4);
    let (p_s, v_t, beta, c) = (6.86e6, 1.79e-3, 3.43e8, 4.9e6);
    let [v, p_l] = x;
    let i = i_ma.clamp(-15.0, 15.0);
    let drop = p_s - i.signum() * p_l;
    let q = k_i * i * drop.abs().sqrt() * drop.signum();
    let f_load = c * v * v.abs();
    [
        (area * p_l - b * v - f_load) / m,
        4.0 * beta / v_t * (q - area * v - c_t * p_l),
    ]
}

fn main() {
    let mut board = firmware::Firmware::new();
    let (r, dt) = (0.015, 5e-5);
    let mut x = [0.0f64; 2];
    for _ in 0..4000 {
        // The sensors: the exact velocity and acceleration, rounded to what the ADC gives.
        let a = servo(x, 0.0)[0];
        #[allow(clippy::cast_possible_truncation)] // the board's f32
        let i = f64::from(board.tick(r as f32, x[0] as f32, a as f32));
        // One RK4 step of the plant with the current held.
        let f = |x: [f64; 2]| servo(x, i);
        let k1 = f(x);
        let k2 = f([x[0] + 0.5 * dt * k1[0], x[1] + 0.5 * dt * k1[1]]);
        let k3 = f([x[0] + 0.5 * dt * k2[0], x[1] + 0.5 * dt * k2[1]]);
        let k4 = f([x[0] + dt * k3[0], x[1] + dt * k3[1]]);
        for j in 0..2 {
            x[j] += dt / 6.0 * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j]);
        }
    }
    // amfc's own run of Fig. 4(a) ends at 0.0145649 m/s (a steady-state error of 2.9 %).
    println!(
        "v(0.2 s) = {:.7} m/s under the f32 firmware (r = {r} m/s)",
        x[0]
    );
    assert!((x[0] - 0.01456).abs() < 2e-5, "{}", x[0]);
}
