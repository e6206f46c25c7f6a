//! The study on a small grid: its plan, its numbers and its report.
#![allow(clippy::float_cmp)] // the settings' values are compared exactly as written

use super::*;
use crate::tests::paper;

fn small() -> RobustnessSettings {
    RobustnessSettings {
        figures: vec![Fig::Fig4a],
        valve_frequencies_rad_per_s: vec![5000.0, 300.0],
        noise_pct_of_r: vec![0.0, 1.0],
        differentiator_time_constants_ms: vec![0.5],
        delay_periods: vec![0, 2],
        seeds: 2,
        ..RobustnessSettings::paper()
    }
}

#[test]
fn the_paper_settings_span_the_issues_ranges() {
    let s = RobustnessSettings::paper();
    s.validate().unwrap();
    assert_eq!(s.valve_frequencies_rad_per_s[0], 5000.0);
    assert_eq!(*s.valve_frequencies_rad_per_s.last().unwrap(), 100.0);
    assert!(s
        .valve_frequencies_rad_per_s
        .windows(2)
        .all(|w| w[0] > w[1]));
    assert_eq!(*s.noise_pct_of_r.last().unwrap(), 2.0);
    assert_eq!(*s.differentiator_time_constants_ms.last().unwrap(), 2.0);
    assert_eq!(s.delay_periods, [0, 1, 2, 3, 4, 5]);
    let bad = RobustnessSettings {
        seeds: 0,
        ..RobustnessSettings::paper()
    };
    assert!(bad.validate().is_err());
}

#[test]
fn a_small_study_runs_and_its_numbers_are_consistent() {
    let r = robustness(&paper(), &small()).unwrap();
    assert_eq!(r.studies.len(), 4);
    assert_eq!(
        r.amfc_more_tolerant + r.pid_more_tolerant + r.as_tolerant,
        4
    );
    // The noise-free point of (b) and (d) is the ideal loop: its numbers are the paper's.
    for study in [Study::VelocityNoise, Study::Delay] {
        let rec = r.get(study, Fig::Fig4a).unwrap();
        let amfc = rec.curve(ControllerKind::Amfc).unwrap();
        let first = &amfc.points[0];
        assert_eq!(first.runs, 1);
        assert_eq!(first.ss_error_pct.mean, amfc.ideal_ss_error_pct);
        assert!(first.acceptable, "{study:?}");
    }
    // A noisy point has every seed.
    let noisy = &r.get(Study::VelocityNoise, Fig::Fig4a).unwrap().curves[0].points[1];
    assert_eq!(noisy.runs, 2);
    assert!(noisy.ss_error_pct.std.is_some());
    let md = robustness_markdown(&r, 11);
    assert!(md.starts_with("## 11. The real loop"), "{md}");
    assert!(md.contains("### 11.5. Verdict"), "{md}");
    for s in Study::ALL {
        assert!(md.contains(&format!("]({})", s.figure_name())));
    }
    let figures = robustness_figures(&r);
    assert_eq!(figures.len(), 4);
    assert_eq!(figures[0].panels.len(), 4);
    assert_eq!(figures[0].panels[0].series.len(), 2);
    assert_eq!(figures[0].panels[0].series[0].points.len(), 2);
    // The same study again gives the same numbers (parallel, each run on its own).
    assert_eq!(robustness(&paper(), &small()).unwrap(), r);
}
