//! Each reconstruction choice of docs/model.md §8 against its alternatives.

use serde::Serialize;

use crate::record::{max_abs_difference, record_run_with_samples, DesignRecord, RunRecord};
use crate::{ChoiceKey, Evidence, EvidenceKey, Fig, PaperScenarios, ReproduceSettings, Variant};
use amfc_core::observe::Sample;
use amfc_core::scenario::ControllerKind;
use amfc_core::{Num, Result};

use super::*;

/// One figure's run with the default choice and with the alternative.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ChoiceRow {
    /// Which figure.
    pub fig: Fig,
    /// The default run.
    pub default: RunRecord,
    /// The alternative's run.
    pub alternative: RunRecord,
    /// Largest |v| difference between the two at the same samples (m/s); None on different grids.
    pub max_velocity_difference_m_per_s: Option<f64>,
}

/// A reconstruction choice of docs/model.md §8 against its alternative.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Choice {
    /// A stable key (`xi_b`).
    pub key: ChoiceKey,
    /// The setting, in words.
    pub setting: String,
    /// The default (the paper scenarios'), in words.
    pub default: String,
    /// The alternative, in words.
    pub alternative: String,
    /// How the alternative is set.
    pub variant: String,
    /// Numbers of the two designs or settings.
    pub evidence: Vec<Evidence>,
    /// One row per figure and controller.
    pub rows: Vec<ChoiceRow>,
}

struct ChoiceSpec<'a> {
    key: ChoiceKey,
    setting: &'a str,
    default: &'a str,
    alternative: &'a str,
    variant: Variant,
    /// (default controller, alternative controller) pairs.
    kinds: &'a [(ControllerKind, ControllerKind)],
}

fn run_choice(
    scenarios: &PaperScenarios,
    spec: ChoiceSpec<'_>,
    evidence: Vec<Evidence>,
) -> Result<Choice> {
    let mut rows = Vec::new();
    for &(default_kind, alt_kind) in spec.kinds {
        for fig in Fig::ALL {
            let s = scenarios.get(fig);
            let alt = spec.variant.apply(s)?;
            let (default, a) = record_run_with_samples(s, default_kind)?;
            let (alternative, b) = record_run_with_samples(&alt, alt_kind)?;
            let v = |x: &[Sample]| x.iter().map(|s| s.v_m_per_s).collect::<Vec<_>>();
            rows.push(ChoiceRow {
                fig,
                default,
                alternative,
                max_velocity_difference_m_per_s: max_abs_difference(&v(&a), &v(&b)),
            });
        }
    }
    Ok(Choice {
        key: spec.key,
        setting: spec.setting.into(),
        default: spec.default.into(),
        alternative: spec.alternative.into(),
        variant: spec.variant.describe(),
        evidence,
        rows,
    })
}

/// Each reconstruction choice of docs/model.md §8 with its alternative, at every figure.
pub fn choices(scenarios: &PaperScenarios, settings: &ReproduceSettings) -> Result<Vec<Choice>> {
    use ControllerKind::{Amfc, Hgmfc, Pid};
    let s = scenarios.get(Fig::Fig4a);
    let d = DesignRecord::from(&s.design()?);
    let design_of = |v: &Variant| -> Result<DesignRecord> { Ok((&v.apply(s)?.design()?).into()) };
    let mut out = Vec::new();

    let v = Variant::none().without(&["amfc.xi_b"]);
    let alt = design_of(&v)?;
    out.push(run_choice(
        scenarios,
        ChoiceSpec {
            key: ChoiceKey::XiB,
            setting: "xi_b, the bound of eqn 26",
            default: "as printed in Table 2",
            alternative: "from eqn 26 over the K_q range of eqn 33 (u in mA)",
            variant: v,
            kinds: &[(Amfc, Amfc)],
        },
        vec![
            Evidence::new(
                EvidenceKey::XiBPrinted,
                "xi_b as printed",
                Some(d.design.xi_b),
                "1/s^2",
            ),
            Evidence::new(
                EvidenceKey::XiBEqn26,
                "xi_b from eqn 26",
                Some(alt.design.xi_b),
                "1/s^2",
            ),
            Evidence::new(
                EvidenceKey::XiBFloor,
                "smallest xi_b eqn 26 gives for any K_i or unit of u",
                Some(d.xi_b_floor),
                "1/s^2",
            ),
            Evidence::new(
                EvidenceKey::KPrinted,
                "effective gain k, printed xi_b",
                d.effective_gain(),
                "mA",
            ),
            Evidence::new(
                EvidenceKey::KEqn26,
                "effective gain k, eqn-26 xi_b",
                alt.effective_gain(),
                "mA",
            ),
        ],
    )?);

    let v = printed_p_variant(settings);
    let alt = design_of(&v)?;
    out.push(run_choice(
        scenarios,
        ChoiceSpec {
            key: ChoiceKey::P,
            setting: "P, the Lyapunov matrix",
            default: "solved from Q = diag(q11, q22) with the scenarios' q11 and q22",
            alternative: "as printed in Table 2",
            variant: v,
            kinds: &[(Amfc, Amfc)],
        },
        vec![
            Evidence::new(
                EvidenceKey::P22Used,
                "p22 in use",
                Some(d.design.p[(1, 1)]),
                "",
            ),
            Evidence::new(
                EvidenceKey::P22Printed,
                "p22 printed",
                Some(alt.design.p[(1, 1)]),
                "",
            ),
            Evidence::new(
                EvidenceKey::GUsed,
                "fast-loop gain G, P in use",
                d.fast_loop_gain(),
                "",
            ),
            Evidence::new(
                EvidenceKey::GPrinted,
                "fast-loop gain G, printed P",
                alt.fast_loop_gain(),
                "",
            ),
            Evidence::new(
                EvidenceKey::Q12Printed,
                "q12 implied by the printed P",
                Some(alt.design.q[(0, 1)]),
                "",
            ),
        ],
    )?);

    let v = Variant::none().without(&["amfc.z1"]);
    let alt = design_of(&v)?;
    out.push(run_choice(
        scenarios,
        ChoiceSpec {
            key: ChoiceKey::Z1,
            setting: "Z1 used by the design",
            default: "as printed in Table 2",
            alternative: "w_p / w_m computed from the plant",
            variant: v,
            kinds: &[(Amfc, Amfc)],
        },
        vec![
            Evidence::new(EvidenceKey::Z1Printed, "Z1 printed", Some(d.design.z1), ""),
            Evidence::new(
                EvidenceKey::Z1Computed,
                "Z1 computed",
                Some(alt.design.z1),
                "",
            ),
            Evidence::new(
                EvidenceKey::QtildeMinEigPrinted,
                "smallest eigenvalue of Qtilde at Z2min, printed Z1",
                Some(d.design.qtilde[0].eigenvalues[0]),
                "",
            ),
            Evidence::new(
                EvidenceKey::QtildeMinEigComputed,
                "smallest eigenvalue of Qtilde at Z2min, computed Z1",
                Some(alt.design.qtilde[0].eigenvalues[0]),
                "",
            ),
        ],
    )?);

    out.push(run_choice(
        scenarios,
        ChoiceSpec {
            key: ChoiceKey::Sampling,
            setting: "controller sampling",
            default: "held: u computed at the start of each step, held over the RK4 stages",
            alternative:
                "per stage: u recomputed in every RK4 stage (a continuous-time controller)",
            variant: Variant::set(&["simulation.sampling=\"per_stage\""]),
            kinds: &[(Amfc, Amfc), (Pid, Pid)],
        },
        Vec::new(),
    )?);

    let v_alt = settings.paper_text_reference_m_per_s;
    out.push(run_choice(
        scenarios,
        ChoiceSpec {
            key: ChoiceKey::Reference,
            setting: "reference velocity r",
            default: "the value that fits the axes of Fig. 4 and 5",
            alternative: "the value of the paper's text",
            variant: Variant::set(&[format!("reference.velocity_m_per_s={}", Num(v_alt))]),
            kinds: &[(Amfc, Amfc), (Pid, Pid)],
        },
        vec![
            Evidence::new(
                EvidenceKey::RUsed,
                "r in use",
                Some(s.reference().nominal_m_per_s()),
                "m/s",
            ),
            Evidence::new(EvidenceKey::RText, "r of the text", Some(v_alt), "m/s"),
        ],
    )?);

    let ki = settings.alternative_flow_gain;
    let v = Variant::set(&[format!("plant.flow_gain={}", Num(ki))]);
    let alt = design_of(&v)?;
    let predicted_alt = predicted_ss_error_pct(&v.apply(s)?)?;
    out.push(run_choice(
        scenarios,
        ChoiceSpec {
            key: ChoiceKey::FlowGain,
            setting: "valve flow gain K_i",
            default: "the reconstructed value",
            alternative: "the larger valve of docs/model.md §2",
            variant: v,
            kinds: &[(Amfc, Amfc)],
        },
        vec![
            Evidence::new(
                EvidenceKey::KIUsed,
                "K_i in use",
                Some(s.servo().params.flow_gain),
                "m^4/(s mA sqrt(N))",
            ),
            Evidence::new(
                EvidenceKey::KIAlt,
                "K_i alternative",
                Some(ki),
                "m^4/(s mA sqrt(N))",
            ),
            Evidence::new(
                EvidenceKey::GUsed,
                "fast-loop gain G, K_i in use",
                d.fast_loop_gain(),
                "",
            ),
            Evidence::new(
                EvidenceKey::GAlt,
                "fast-loop gain G, alternative K_i",
                alt.fast_loop_gain(),
                "",
            ),
            Evidence::new(
                EvidenceKey::PredictedSsErrorUsedPct,
                "AMFC steady-state error at Fig. 4(a) predicted by §4.1, K_i in use",
                Some(predicted_ss_error_pct(s)?),
                "%",
            ),
            Evidence::new(
                EvidenceKey::PredictedSsErrorAltPct,
                "the same, alternative K_i",
                Some(predicted_alt),
                "%",
            ),
        ],
    )?);

    out.push(run_choice(
        scenarios,
        ChoiceSpec {
            key: ChoiceKey::Law,
            setting: "control law",
            default: "eqn 28: the min-max relay with a linear portion of slope theta",
            alternative: "eqn 27: the HGMFC relay u = u_max sgn(f_e)",
            variant: Variant::none(),
            kinds: &[(Amfc, Hgmfc)],
        },
        Vec::new(),
    )?);

    out.push(run_choice(
        scenarios,
        ChoiceSpec {
            key: ChoiceKey::AntiWindup,
            setting: "PID integrator",
            default: "no anti-windup",
            alternative: "clamping while saturated",
            variant: Variant::set(&["pid.anti_windup=true"]),
            kinds: &[(Pid, Pid)],
        },
        Vec::new(),
    )?);
    Ok(out)
}
