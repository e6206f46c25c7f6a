//! The real loop of docs/model.md §11 (`[valve]`, `[sensor]`) on the paper's scenarios:
//!
//! - every new key at its default is the paper's loop, bit for bit;
//! - a second-order valve converges to the ideal valve as w_v grows (dt shrunk with it), the
//!   error falling as 1 / w_v (order 1);
//! - a first-order valve follows its closed-form step response;
//! - the delay shifts v_meas (and the acceleration) by exactly D controller periods;
//! - quantisation puts v_meas on the grid; the noise has its mean and standard deviation;
//! - a loop that diverges ends with the run's error, never a panic.

use amfc_core::observe::{MemoryRecorder, Sample};
use amfc_core::scenario::{ControllerKind, Override, Scenario};
use amfc_core::Error;

use crate::paper::load_text;

fn scenario(name: &str, overrides: &[&str]) -> Scenario {
    let o: Vec<Override> = overrides
        .iter()
        .map(|s| Override::parse(s).unwrap())
        .collect();
    Scenario::parse(&load_text(name), name, &o).unwrap()
}

fn record(s: &Scenario, kind: ControllerKind) -> Vec<Sample> {
    let mut rec = MemoryRecorder::new();
    s.simulate(kind, &mut rec).unwrap();
    rec.samples
}

fn bits(samples: &[Sample]) -> Vec<[u64; 12]> {
    samples
        .iter()
        .map(|s| s.all_values().map(f64::to_bits))
        .collect()
}

#[test]
fn every_new_key_at_its_default_is_the_papers_loop_bit_for_bit() {
    let defaults = [
        "valve.model=\"ideal\"",
        "sensor.delay_s=0.0",
        "sensor.velocity_noise_std_m_per_s=0.0",
        "sensor.seed=12345",
        "sensor.velocity_resolution_m_per_s=0.0",
        "sensor.acceleration=\"plant\"",
    ];
    for name in ["fig4a", "fig4b", "fig5", "my_servo"] {
        let paper = scenario(name, &[]);
        let explicit = scenario(name, &defaults);
        assert!(explicit.is_ideal_loop());
        // The TOML (which the MCAP's metadata holds) is unchanged: an ideal loop writes no table.
        assert_eq!(explicit.to_toml(), paper.to_toml(), "{name}");
        assert!(!paper.to_toml().contains("[valve]"));
        for &kind in paper.controllers() {
            let a = record(&paper, kind);
            let b = record(&explicit, kind);
            assert_eq!(bits(&a), bits(&b), "{name} {kind}");
            // In the ideal loop the sensor columns are v, a and i themselves.
            for s in &a {
                assert_eq!(s.v_meas_m_per_s.to_bits(), s.v_m_per_s.to_bits());
                assert_eq!(s.a_meas_m_per_s2.to_bits(), s.a_m_per_s2.to_bits());
                if kind != ControllerKind::Model {
                    assert_eq!(s.i_spool_ma.to_bits(), s.i_ma.to_bits());
                }
            }
        }
    }
}

/// The largest |v - v_ideal| / r over the run of `kind` at fig4a with a second-order valve of
/// `w_v` (z_v = 0.7) and `substeps` RK4 steps per 50 us controller period, against the same
/// sampled loop with the ideal valve at the same step.
fn valve_gap(kind: ControllerKind, w_v: f64, substeps: u32) -> f64 {
    let dt = format!("simulation.dt_s={}", 5e-5 / f64::from(substeps));
    let grid = [dt.as_str(), "simulation.controller_period_s=5e-5"];
    let ideal = scenario("fig4a", &grid);
    let mut controller = ideal.controller(kind).unwrap().unwrap();
    let mut rec = MemoryRecorder::new();
    ideal.simulate_with(&mut controller, &mut rec).unwrap();
    let w = format!("valve.natural_frequency_rad_per_s={w_v}");
    let valved = scenario(
        "fig4a",
        &[
            grid[0],
            grid[1],
            "valve.model=\"second_order\"",
            &w,
            "valve.damping_ratio=0.7",
        ],
    );
    let real = record(&valved, kind);
    assert_eq!(real.len(), rec.samples.len());
    real.iter()
        .zip(&rec.samples)
        .map(|(a, b)| (a.v_m_per_s - b.v_m_per_s).abs() / 0.015)
        .fold(0.0, f64::max)
}

#[test]
fn a_fast_second_order_valve_converges_to_the_ideal_one_at_order_one() {
    // w_v doubles and dt halves with it (w_v dt = 0.2): the valve's lag, 2 z_v / w_v, halves,
    // and so does the trajectory's distance from the ideal valve's (measured: 1.2e-3, 6.0e-4,
    // 3.1e-4, 1.6e-4 of r). Below about 5000 rad/s the valve also reshapes the AMFC's fast
    // loop on the acceleration (docs/model.md §4.2), and the gap falls faster than 1 / w_v.
    let mut gaps = Vec::new();
    for (w_v, substeps) in [(8e3, 2), (16e3, 4), (32e3, 8), (64e3, 16)] {
        gaps.push((w_v, valve_gap(ControllerKind::Amfc, w_v, substeps)));
    }
    for pair in gaps.windows(2) {
        let ((w0, e0), (w1, e1)) = (pair[0], pair[1]);
        let order = (e0 / e1).log2() / (w1 / w0).log2();
        assert!(
            (0.8..1.25).contains(&order),
            "w_v {w0} -> {w1}: gap {e0:e} -> {e1:e}, order {order}; all {gaps:?}"
        );
    }
    assert!(gaps[3].1 < 3e-4, "{gaps:?}");
}

#[test]
fn a_first_order_valve_follows_its_closed_form_step_response() {
    // A constant 5 mA from rest: i_s(t) = 5 (1 - exp(-t / tau_v)), RK4's error ~ 1e-8 mA.
    let tau = 2e-3;
    let s = scenario(
        "fig4a",
        &[
            "controllers=[\"open_loop\"]",
            "open_loop.current_ma=5.0",
            "valve.model=\"first_order\"",
            &format!("valve.time_constant_s={tau}"),
        ],
    );
    let samples = record(&s, ControllerKind::OpenLoop);
    let mut worst: f64 = 0.0;
    for x in &samples {
        let exact = 5.0 * (1.0 - (-x.t_s / tau).exp());
        worst = worst.max((x.i_spool_ma - exact).abs());
        assert_eq!(x.i_ma, 5.0);
    }
    assert!(worst < 2e-8, "{worst:e} mA");
    // The piston lags the ideal valve's: the flow follows i_s, not u.
    let ideal = record(
        &scenario(
            "fig4a",
            &["controllers=[\"open_loop\"]", "open_loop.current_ma=5.0"],
        ),
        ControllerKind::OpenLoop,
    );
    assert!(samples[40].v_m_per_s < ideal[40].v_m_per_s);
}

#[test]
fn the_delay_shifts_what_the_controller_reads_by_exactly_d_periods() {
    // One RK4 step per period, D = 3; and two steps per period, D = 2 (4 steps).
    for (extra, d_steps, substeps) in [
        (&["sensor.delay_s=1.5e-4"][..], 3usize, 1usize),
        (
            &["simulation.controller_period_s=1e-4", "sensor.delay_s=2e-4"][..],
            4,
            2,
        ),
    ] {
        let s = scenario("fig4a", extra);
        assert_eq!(s.sensor().delay_periods * substeps, d_steps);
        for kind in [ControllerKind::Amfc, ControllerKind::Pid] {
            let x = record(&s, kind);
            for k in 0..x.len() {
                // What the controller read at its last instant j <= k: the truth of j - D.
                let j = k - k % substeps;
                let (v, a) = if j < d_steps {
                    (0.0, 0.0)
                } else {
                    (x[j - d_steps].v_m_per_s, x[j - d_steps].a_m_per_s2)
                };
                assert_eq!(x[k].v_meas_m_per_s.to_bits(), v.to_bits(), "{kind} k {k}");
                assert_eq!(x[k].a_meas_m_per_s2.to_bits(), a.to_bits(), "{kind} k {k}");
            }
            // The controller's own states are not delayed: the model is the ideal loop's.
            let ideal = record(&scenario("fig4a", extra.split_last().unwrap().1), kind);
            for (a, b) in x.iter().zip(&ideal) {
                assert_eq!(a.v_model_m_per_s.to_bits(), b.v_model_m_per_s.to_bits());
            }
        }
    }
}

#[test]
fn quantisation_puts_the_measured_velocity_on_its_grid() {
    let res = 1e-5;
    let s = scenario(
        "fig4a",
        &[
            "sensor.velocity_resolution_m_per_s=1e-5",
            "sensor.velocity_noise_std_m_per_s=3e-6",
            "sensor.seed=3",
        ],
    );
    let x = record(&s, ControllerKind::Amfc);
    let mut levels = std::collections::BTreeSet::new();
    for s in &x {
        let n = (s.v_meas_m_per_s / res).round();
        assert_eq!(s.v_meas_m_per_s.to_bits(), (res * n).to_bits(), "{}", s.t_s);
        assert!((s.v_meas_m_per_s / res - n).abs() < 1e-6);
        levels.insert(n as i64);
    }
    // The steady velocity is 0.01456 m/s: levels around 1456 are all visited.
    assert!(levels.contains(&1456) && levels.len() > 100, "{levels:?}");
}

#[test]
fn the_noise_has_its_mean_and_standard_deviation_in_the_loop() {
    let std = 2e-5;
    let s = scenario(
        "fig4a",
        &["sensor.velocity_noise_std_m_per_s=2e-5", "sensor.seed=99"],
    );
    for kind in [ControllerKind::Amfc, ControllerKind::Pid] {
        let x = record(&s, kind);
        let n: Vec<f64> = x.iter().map(|s| s.v_meas_m_per_s - s.v_m_per_s).collect();
        let len = n.len() as f64;
        let mean = n.iter().sum::<f64>() / len;
        let var = n.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (len - 1.0);
        // 5 standard errors: the mean's std / sqrt(N); the variance's std^2 sqrt(2 / (N - 1)).
        assert!(mean.abs() < 5.0 * std / len.sqrt(), "{kind}: mean {mean:e}");
        assert!(
            (var - std * std).abs() < 5.0 * std * std * (2.0 / (len - 1.0)).sqrt(),
            "{kind}: std {:e}",
            var.sqrt()
        );
        // Another seed, another run; the same seed, the same run.
        let again = record(&s, kind);
        assert_eq!(bits(&x), bits(&again));
        let other = record(
            &s.with_overrides(&[Override::parse("sensor.seed=100").unwrap()])
                .unwrap(),
            kind,
        );
        assert_ne!(bits(&x), bits(&other));
    }
}

#[test]
fn the_differentiated_acceleration_is_the_filter_of_the_measured_velocity() {
    let (t, tau) = (5e-5, 5e-4);
    let s = scenario(
        "fig4a",
        &[
            "sensor.acceleration=\"differentiate\"",
            "sensor.differentiator_time_constant_s=5e-4",
            "sensor.delay_s=5e-5",
            "sensor.velocity_noise_std_m_per_s=1e-5",
        ],
    );
    let x = record(&s, ControllerKind::Amfc);
    let mut a: f64 = 0.0;
    for k in 0..x.len() {
        if k > 0 {
            let dv = x[k].v_meas_m_per_s - x[k - 1].v_meas_m_per_s;
            a += t / (tau + t) * (dv / t - a);
        }
        assert_eq!(x[k].a_meas_m_per_s2.to_bits(), a.to_bits(), "k {k}");
    }
}

#[test]
fn the_real_scenario_runs_and_writes_the_spool() {
    let s = scenario("fig4a_real", &[]);
    assert!(!s.is_ideal_loop());
    let again = Scenario::parse(&s.to_toml(), "x", &[]).unwrap();
    assert_eq!(again.to_toml(), s.to_toml());
    assert_eq!(again.valve(), s.valve());
    assert_eq!(again.sensor(), s.sensor());
    for kind in [ControllerKind::Amfc, ControllerKind::Pid] {
        let x = record(&s, kind);
        let last = x.last().unwrap();
        assert!(last.v_m_per_s.is_finite());
        // The spool lags the command; driven by |u| <= 15 mA it stays within 15 mA times the
        // L1 norm of its impulse response (about 1.1 at z_v = 0.7).
        assert!(x.iter().any(|s| (s.i_spool_ma - s.i_ma).abs() > 1e-3));
        assert!(x.iter().all(|s| s.i_spool_ma.abs() <= 15.0 * 1.2));
    }
}

#[test]
fn a_diverging_real_loop_is_an_error_with_the_time() {
    // The stiff servo of sim.rs's runaway test at a coarse step, behind a first-order valve and
    // noisy sensors: the run ends with its error, not a panic.
    let s = scenario(
        "fig4a",
        &[
            "plant.total_volume_m3=1e-8",
            "simulation.dt_s=1e-3",
            "valve.model=\"first_order\"",
            "valve.time_constant_s=1e-3",
            "sensor.velocity_noise_std_m_per_s=1e-5",
        ],
    );
    for kind in [ControllerKind::Amfc, ControllerKind::Pid] {
        let err = s
            .simulate(kind, &mut MemoryRecorder::new())
            .expect_err("diverges");
        assert!(
            matches!(err, Error::Diverged { .. } | Error::NonFinite { .. }),
            "{err}"
        );
        assert!(err.to_string().contains("t = "), "{err}");
        assert!(!err.is_input_error());
    }
}
