//! The studies on the paper's scenarios.
#![allow(clippy::float_cmp)] // identical runs give identical numbers

use super::*;
use crate::tests::paper;
use crate::ReproduceSettings;
use approx::assert_relative_eq;

#[test]
fn the_figures_match_reconstruction_section_6() {
    let f = figures(&paper()).unwrap();
    assert_relative_eq!(
        f[0].amfc.metrics.final_velocity_m_per_s,
        0.0145649,
        epsilon = 1e-7
    );
    assert_relative_eq!(
        f[0].amfc.metrics.ss_error_pct.unwrap(),
        2.9008,
        epsilon = 0.01
    );
    // §4.1's fixed point predicts the steady-state error.
    for r in &f {
        let measured = r.amfc.metrics.ss_error_pct.unwrap();
        assert!(
            (r.predicted_ss_error_pct - measured).abs() < 0.75,
            "{}: {} vs {measured}",
            r.fig,
            r.predicted_ss_error_pct
        );
    }
    // Fig. 4(d): the AMFC saturates early in the transient at C = 9.8e6.
    let c = &f[2].amfc.extras;
    assert!(c.saturation_first_ms.unwrap() < 10.0);
    assert!(c.saturation_last_ms.unwrap() > 20.0 && c.saturation_last_ms.unwrap() < 40.0);
    // Fig. 5: the AMFC's ripple is at the disturbance's 20 Hz.
    assert_relative_eq!(
        f[3].amfc.extras.oscillation_hz.unwrap(),
        20.0,
        epsilon = 1.0
    );
    // z_p grows with C.
    assert!(f[1].z_p < f[0].z_p && f[0].z_p < f[2].z_p);
}

#[test]
fn the_printed_p_chatters_and_the_used_p_does_not() {
    let p = printed_p_study(&paper(), &ReproduceSettings::paper()).unwrap();
    let a = &p.rows[0];
    assert!(
        a.printed
            .extras
            .current_sign_change_fraction_last_50ms
            .unwrap()
            > 0.5
    );
    assert!(a.printed.extras.chatter_period_samples.is_some());
    assert_eq!(
        a.used.extras.current_sign_change_fraction_last_50ms,
        Some(0.0)
    );
    assert_eq!(a.used.extras.chatter_period_samples, None);
    assert!(a.printed.metrics.ss_error_pct.unwrap() > 10.0);
    assert!(a.printed.metrics.saturated_fraction.unwrap() > 0.9);
    assert_relative_eq!(p.smooth_loop_error_needed_pct, 40.0, epsilon = 1.0);
}

#[test]
fn the_design_study_reports_the_section_3_numbers() {
    let d = design_study(&paper(), &ReproduceSettings::paper()).unwrap();
    assert_relative_eq!(d.paper.design.xi_b_eqn26, 27317.0, epsilon = 1.0);
    assert_relative_eq!(d.paper.xi_b_floor, 10456.0, epsilon = 3.0);
    assert_relative_eq!(d.paper.fast_loop_gain().unwrap(), 0.282, epsilon = 1e-3);
    assert_relative_eq!(d.eqn41.design.p[(0, 0)], 76.38, epsilon = 0.01);
    assert_relative_eq!(
        d.eqn41.design.qtilde[0].eigenvalues[0],
        -0.64,
        epsilon = 0.01
    );
    assert_relative_eq!(d.printed_p.p11_for_q12_zero, 66.9, epsilon = 0.05);
    assert!(!d.printed_p.design.qtilde_positive_definite());
    assert_eq!(d.q22_scan.positive_definite_count, 0);
    assert!(d.q22_scan.best_min_eigenvalue < 0.0);
}

#[test]
fn theta_variants_and_the_relay() {
    let s = paper();
    let mut settings = ReproduceSettings::paper();
    settings.thetas = vec![300.0, f64::INFINITY];
    let rows = theta_study(&s, &settings).unwrap();
    assert_eq!(rows.len(), 4);
    assert_eq!(rows[0].theta_label, "300");
    assert_eq!(rows[1].theta_label, "inf");
    assert_eq!(rows[1].fast_loop_gain, None);
    let g100 = s.get(Fig::Fig4a).design().unwrap().fast_loop_gain;
    assert_relative_eq!(
        rows[0].fast_loop_gain.unwrap(),
        3.0 * g100,
        max_relative = 1e-12
    );
    // A higher gain lowers the error.
    let e300 = rows[0].amfc.metrics.ss_error_pct.unwrap();
    assert!(e300 < 2.9, "{e300}");
}
