//! Where the design's ultimate bound exists (docs/model.md §1, eqn 29), a closed-loop AMFC run
//! ends with V(e) = e^T P e inside the level set the bound gives. On these well-damped variants of
//! the paper's servo the bound exists (Qtilde positive definite over Z2 in [Z2min, 1]) but is loose,
//! and flagged vacuous.

use amfc_core::design::UltimateBound;
use amfc_core::observe::MemoryRecorder;
use amfc_core::scenario::{ControllerKind, Override, Scenario};
use nalgebra::Vector2;

fn scenario(overrides: &[String]) -> Scenario {
    let path =
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/fig4a.toml");
    let text = std::fs::read_to_string(path).unwrap();
    let o: Vec<Override> = overrides
        .iter()
        .map(|s| Override::parse(s).unwrap())
        .collect();
    Scenario::parse(&text, "bound", &o).unwrap()
}

#[test]
fn the_error_ends_inside_the_ultimate_bound_where_it_exists() {
    let mut checked = 0;
    for damping in [3000.0, 5000.0, 10000.0] {
        for load in [0.0, 4.9e6] {
            let base = vec![
                format!("plant.viscous_damping_n_s_per_m={damping}"),
                format!("load.coefficient={load}"),
                "amfc.z2_max=1.0".to_string(),
            ];
            // q22 at twice eqn 41's bound opens the window where Qtilde is positive definite.
            let probe = scenario(&base).design().unwrap();
            let mut with_q = base.clone();
            with_q.push(format!("amfc.q22={}", 2.0 * probe.q22_bound));
            let s = scenario(&with_q);
            let design = s.design().unwrap();
            let UltimateBound::Exists {
                v_level, vacuous, ..
            } = design.ultimate_bound
            else {
                continue;
            };
            let mut rec = MemoryRecorder::new();
            s.simulate(ControllerKind::Amfc, &mut rec).unwrap();
            let last = rec.samples.last().unwrap();
            let e = Vector2::new(
                last.v_model_m_per_s - last.v_m_per_s,
                last.a_model_m_per_s2 - last.a_m_per_s2,
            );
            let v = (e.transpose() * design.p * e)[(0, 0)];
            assert!(
                v <= v_level,
                "B = {damping}, C = {load}: V(e) = {v:e} > bound {v_level:e} (vacuous: {vacuous})"
            );
            // The min-max bound is conservative by orders of magnitude here (V(e) ~ 1e-6 against a
            // level ~ 1e2), and its ball reaches outside the law's unsaturated region, which the
            // report must say.
            assert!(
                vacuous,
                "B = {damping}, C = {load}: expected the report to flag the bound as vacuous"
            );
            checked += 1;
        }
    }
    assert!(checked >= 3, "the bound existed in only {checked} cases");
}
