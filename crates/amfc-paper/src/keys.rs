//! The typed names of the report's parts: each claim ([`ClaimId`]), each reconstruction
//! choice ([`ChoiceKey`]) and each number of evidence ([`EvidenceKey`]). They serialise as the
//! snake_case keys of `numbers.json`; code finds a part by its variant, never by a string.

use std::borrow::Cow;

use amfc_core::scenario::ControllerKind;
use serde::Serialize;

use crate::robustness::Study;
use crate::Fig;

/// A claim of the paper, by its stable id; the doc is where the paper makes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ClaimId {
    /// Fig. 4(a).
    Fig4aLag,
    /// Fig. 4(a).
    Fig4aSsError,
    /// Fig. 4(a).
    Fig4aPid,
    /// Fig. 4(b).
    Fig4bAmfc,
    /// Fig. 4(b).
    Fig4bPid,
    /// Fig. 4(b).
    Fig4bCause,
    /// Fig. 4(c), 4(d).
    Fig4cSaturation,
    /// Fig. 4(c).
    Fig4cPidError,
    /// Fig. 4.
    SlowerWithLoad,
    /// Text, §4.2.
    DampingWithLoad,
    /// Fig. 5.
    Fig5Amfc,
    /// Fig. 5.
    Fig5Pid,
    /// Conclusions.
    Robust,
    /// Text, §4.1.
    Theta,
    /// Table 2.
    Table2P,
    /// Table 2, eqn 26.
    Table2XiB,
    /// Text, §4.1, §4.2.
    Reference,
    /// Text, §4.2.
    PidTuning,
    /// Text, §4.1.
    Rk4,
}

impl ClaimId {
    /// The id as it appears in `numbers.json`.
    pub fn as_str(&self) -> &'static str {
        match self {
            ClaimId::Fig4aLag => "fig4a_lag",
            ClaimId::Fig4aSsError => "fig4a_ss_error",
            ClaimId::Fig4aPid => "fig4a_pid",
            ClaimId::Fig4bAmfc => "fig4b_amfc",
            ClaimId::Fig4bPid => "fig4b_pid",
            ClaimId::Fig4bCause => "fig4b_cause",
            ClaimId::Fig4cSaturation => "fig4c_saturation",
            ClaimId::Fig4cPidError => "fig4c_pid_error",
            ClaimId::SlowerWithLoad => "slower_with_load",
            ClaimId::DampingWithLoad => "damping_with_load",
            ClaimId::Fig5Amfc => "fig5_amfc",
            ClaimId::Fig5Pid => "fig5_pid",
            ClaimId::Robust => "robust",
            ClaimId::Theta => "theta",
            ClaimId::Table2P => "table2_p",
            ClaimId::Table2XiB => "table2_xi_b",
            ClaimId::Reference => "reference",
            ClaimId::PidTuning => "pid_tuning",
            ClaimId::Rk4 => "rk4",
        }
    }
}

impl std::fmt::Display for ClaimId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A reconstruction choice of docs/model.md §8; the doc is the setting.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ChoiceKey {
    /// Xi_b, the bound of eqn 26.
    XiB,
    /// P, the Lyapunov matrix.
    P,
    /// Z1 used by the design.
    Z1,
    /// Controller sampling.
    Sampling,
    /// Reference velocity r.
    Reference,
    /// Valve flow gain K_i.
    FlowGain,
    /// Control law.
    Law,
    /// PID integrator.
    AntiWindup,
}

impl ChoiceKey {
    /// The key as it appears in `numbers.json`.
    pub fn as_str(&self) -> &'static str {
        match self {
            ChoiceKey::XiB => "xi_b",
            ChoiceKey::P => "p",
            ChoiceKey::Z1 => "z1",
            ChoiceKey::Sampling => "sampling",
            ChoiceKey::Reference => "reference",
            ChoiceKey::FlowGain => "flow_gain",
            ChoiceKey::Law => "law",
            ChoiceKey::AntiWindup => "anti_windup",
        }
    }
}

impl std::fmt::Display for ChoiceKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A number of evidence; the doc is its label. Serialises as its key ([`EvidenceKey::name`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum EvidenceKey {
    /// How many points of a robustness study a controller is acceptable at
    /// (`amfc_acceptable_points_a_fig4a`).
    AcceptablePoints {
        /// The AMFC or the PID.
        controller: ControllerKind,
        /// The study.
        study: Study,
        /// The figure.
        fig: Fig,
    },
    /// The largest change of v that more RK4 substeps under the same controller period make.
    SubstepsMaxDv,
    /// The largest change of the AMFC's v at a shorter step held per step (its period shortened too).
    HeldAmfcMaxDv,
    /// AMFC rise time.
    AmfcRiseMs,
    /// Model rise time.
    ModelRiseMs,
    /// AMFC ISE(v_m - v).
    AmfcIseModel,
    /// AMFC ISE(v_m - v) / model ISE(r - v_m).
    IseModelOverModelIse,
    /// AMFC max abs(v_m - v).
    AmfcMaxModelError,
    /// The paper's value.
    PaperPct,
    /// AMFC steady-state error.
    MeasuredPct,
    /// Predicted by docs/model.md §4.1 (u_ss = k p12 e1).
    PredictedPct,
    /// Measured / paper.
    Ratio,
    /// K_i that would give the paper's value (the error goes as 1/K_i).
    KIForPaperValue,
    /// Predicted by §4.1 with the alternative K_i.
    AltKIPredictedPct,
    /// Fast-loop gain G with the alternative K_i.
    AltKIG,
    /// Simulated AMFC steady-state error with the alternative K_i.
    AltKIErrorPct,
    /// Its current's sign-change fraction, last 50 ms.
    AltKISignChange,
    /// PID rise time.
    PidRiseMs,
    /// PID steady-state error.
    PidSsErrorPct,
    /// PID ISE(r - v).
    PidIse,
    /// AMFC ISE(r - v).
    AmfcIse,
    /// AMFC steady-state error.
    AmfcSsErrorPct,
    /// PID ripple, last 50 ms.
    PidRipplePct,
    /// PID saturated fraction.
    PidSaturatedFraction,
    /// PID min v, last 50 ms.
    PidVMin,
    /// PID max v, last 50 ms.
    PidVMax,
    /// PID oscillation frequency.
    PidOscillationHz,
    /// Z_p at C = 0 (v* = r).
    ZPC0,
    /// Z_p at C = 4.9e6 (v* = r).
    ZPFig4a,
    /// PID gain sets within the wide ISE tolerance.
    FamilyWithinWide,
    /// Of them, oscillating at C = 0.
    FamilyWithinWideOscillating,
    /// AMFC rise time at C = 4.9e6.
    AmfcRiseFig4aMs,
    /// AMFC ISE(v_m - v) at C = 4.9e6.
    AmfcIseModelFig4a,
    /// First sample at 15 mA.
    SaturationFirstMs,
    /// Last sample at 15 mA.
    SaturationLastMs,
    /// Saturated fraction at C = 9.8e6.
    SaturatedFraction,
    /// Saturated fraction at C = 4.9e6.
    SaturatedFractionFig4a,
    /// PID gain sets within the narrow ISE tolerance.
    FamilyWithinNarrow,
    /// Of them, with the larger error at C = 9.8e6.
    FamilyErrorAboveAmfc,
    /// AMFC rise time, C = 0.
    RiseC0Ms,
    /// AMFC rise time, C = 4.9e6.
    RiseC49Ms,
    /// AMFC rise time, C = 9.8e6.
    RiseC98Ms,
    /// Z_p, C = 4.9e6.
    ZPC49,
    /// Z_p, C = 9.8e6.
    ZPC98,
    /// AMFC ISE(v_m - v), C = 0.
    IseModelC0,
    /// AMFC ISE(v_m - v), C = 4.9e6.
    IseModelC49,
    /// AMFC ISE(v_m - v), C = 9.8e6.
    IseModelC98,
    /// AMFC ripple, last 50 ms.
    AmfcRipplePct,
    /// AMFC oscillation frequency.
    AmfcOscillationHz,
    /// Load frequency.
    LoadFrequencyHz,
    /// PID gain sets within the narrow ISE tolerance with a larger Fig. 5 ripple than the AMFC.
    FamilyRippleAboveAmfc,
    /// The family member with the largest Fig. 5 ripple: its ripple.
    ExampleFig5RipplePct,
    /// Its steady-state error at C = 4.9e6.
    ExampleFig4aSsErrorPct,
    /// Smallest AMFC steady-state error over the four figures.
    SsErrorMinPct,
    /// Largest.
    SsErrorMaxPct,
    /// Largest AMFC ripple.
    RippleMaxPct,
    /// The PID's ripple at C = 0, for contrast.
    PidFig4bRipplePct,
    /// Smallest theta.
    ThetaFirst,
    /// Its steady-state error (Fig. 4(a)).
    SsErrorFirstPct,
    /// Its fast-loop gain G.
    GFirst,
    /// Largest finite theta.
    ThetaLast,
    /// Its steady-state error.
    SsErrorLastPct,
    /// Its fast-loop gain G.
    GLast,
    /// Its current's sign-change fraction, last 50 ms.
    SignChangeLast,
    /// The relay's current sign-change fraction.
    SignChangeRelay,
    /// Q12 that the printed P implies.
    Q12Printed,
    /// P11 that q12 = 0 would force.
    P11ForQ12Zero,
    /// Smallest eigenvalue of Qtilde at Z2min, printed P.
    PrintedQtildeMinEig,
    /// Fast-loop gain G, printed P.
    PrintedG,
    /// AMFC steady-state error with the printed P (Fig. 4(a)).
    PrintedSsErrorPct,
    /// Its current's sign-change fraction, last 50 ms.
    PrintedSignChange,
    /// Its current's period, last 50 ms.
    PrintedChatterPeriod,
    /// P11 of the eqn-41 P.
    Eqn41P11,
    /// Smallest eigenvalue of Qtilde at Z2min, eqn-41 P.
    Eqn41QtildeMinEig,
    /// Best smallest eigenvalue at Z2min over the q22 scan.
    Q22ScanBestMinEig,
    /// Fast-loop gain G, P in use.
    UsedG,
    /// Xi_b printed.
    XiBPrinted,
    /// Xi_b from eqn 26.
    XiBEqn26,
    /// Smallest xi_b eqn 26 gives for any K_i or unit of u.
    XiBFloor,
    /// R of the text.
    RText,
    /// R in use.
    RUsed,
    /// AMFC saturated fraction at C = 9.8e6, r of the text.
    Fig4cSaturatedFractionText,
    /// The same, r in use.
    Fig4cSaturatedFractionUsed,
    /// Peak load force at C = 9.8e6, r of the text.
    Fig4cPeakLoadText,
    /// The same, r in use.
    Fig4cPeakLoadUsed,
    /// Rosenbrock ISE.
    RosenbrockIse,
    /// Its evaluations.
    RosenbrockEvaluations,
    /// Its Kd.
    RosenbrockKd,
    /// Nelder-Mead ISE.
    NelderMeadIse,
    /// Its Kd.
    NelderMeadKd,
    /// Rosenbrock (alternative expansion) ISE.
    AlternativeIse,
    /// Its Kd.
    AlternativeKd,
    /// Largest relative ISE difference between the three.
    IseSpread,
    /// Effective gain k, printed xi_b.
    KPrinted,
    /// Effective gain k, eqn-26 xi_b.
    KEqn26,
    /// P22 in use.
    P22Used,
    /// P22 printed.
    P22Printed,
    /// Fast-loop gain G, P in use.
    GUsed,
    /// Fast-loop gain G, printed P.
    GPrinted,
    /// Z1 printed.
    Z1Printed,
    /// Z1 computed.
    Z1Computed,
    /// Smallest eigenvalue of Qtilde at Z2min, printed Z1.
    QtildeMinEigPrinted,
    /// Smallest eigenvalue of Qtilde at Z2min, computed Z1.
    QtildeMinEigComputed,
    /// K_i in use.
    KIUsed,
    /// K_i alternative.
    KIAlt,
    /// Fast-loop gain G, alternative K_i.
    GAlt,
    /// AMFC steady-state error at Fig. 4(a) predicted by §4.1, K_i in use.
    PredictedSsErrorUsedPct,
    /// The same, alternative K_i.
    PredictedSsErrorAltPct,
}

impl EvidenceKey {
    /// The key as it appears in `numbers.json`.
    pub fn name(&self) -> Cow<'static, str> {
        Cow::Borrowed(match self {
            EvidenceKey::AcceptablePoints {
                controller,
                study,
                fig,
            } => {
                return Cow::Owned(format!(
                    "{controller}_acceptable_points_{}_{}",
                    study.letter(),
                    fig.name()
                ))
            }
            EvidenceKey::SubstepsMaxDv => "substeps_max_dv",
            EvidenceKey::HeldAmfcMaxDv => "held_amfc_max_dv",
            EvidenceKey::AmfcRiseMs => "amfc_rise_ms",
            EvidenceKey::ModelRiseMs => "model_rise_ms",
            EvidenceKey::AmfcIseModel => "amfc_ise_model",
            EvidenceKey::IseModelOverModelIse => "ise_model_over_model_ise",
            EvidenceKey::AmfcMaxModelError => "amfc_max_model_error",
            EvidenceKey::PaperPct => "paper_pct",
            EvidenceKey::MeasuredPct => "measured_pct",
            EvidenceKey::PredictedPct => "predicted_pct",
            EvidenceKey::Ratio => "ratio",
            EvidenceKey::KIForPaperValue => "k_i_for_paper_value",
            EvidenceKey::AltKIPredictedPct => "alt_k_i_predicted_pct",
            EvidenceKey::AltKIG => "alt_k_i_g",
            EvidenceKey::AltKIErrorPct => "alt_k_i_error_pct",
            EvidenceKey::AltKISignChange => "alt_k_i_sign_change",
            EvidenceKey::PidRiseMs => "pid_rise_ms",
            EvidenceKey::PidSsErrorPct => "pid_ss_error_pct",
            EvidenceKey::PidIse => "pid_ise",
            EvidenceKey::AmfcIse => "amfc_ise",
            EvidenceKey::AmfcSsErrorPct => "amfc_ss_error_pct",
            EvidenceKey::PidRipplePct => "pid_ripple_pct",
            EvidenceKey::PidSaturatedFraction => "pid_saturated_fraction",
            EvidenceKey::PidVMin => "pid_v_min",
            EvidenceKey::PidVMax => "pid_v_max",
            EvidenceKey::PidOscillationHz => "pid_oscillation_hz",
            EvidenceKey::ZPC0 => "z_p_c0",
            EvidenceKey::ZPFig4a => "z_p_fig4a",
            EvidenceKey::FamilyWithinWide => "family_within_wide",
            EvidenceKey::FamilyWithinWideOscillating => "family_within_wide_oscillating",
            EvidenceKey::AmfcRiseFig4aMs => "amfc_rise_fig4a_ms",
            EvidenceKey::AmfcIseModelFig4a => "amfc_ise_model_fig4a",
            EvidenceKey::SaturationFirstMs => "saturation_first_ms",
            EvidenceKey::SaturationLastMs => "saturation_last_ms",
            EvidenceKey::SaturatedFraction => "saturated_fraction",
            EvidenceKey::SaturatedFractionFig4a => "saturated_fraction_fig4a",
            EvidenceKey::FamilyWithinNarrow => "family_within_narrow",
            EvidenceKey::FamilyErrorAboveAmfc => "family_error_above_amfc",
            EvidenceKey::RiseC0Ms => "rise_c0_ms",
            EvidenceKey::RiseC49Ms => "rise_c49_ms",
            EvidenceKey::RiseC98Ms => "rise_c98_ms",
            EvidenceKey::ZPC49 => "z_p_c49",
            EvidenceKey::ZPC98 => "z_p_c98",
            EvidenceKey::IseModelC0 => "ise_model_c0",
            EvidenceKey::IseModelC49 => "ise_model_c49",
            EvidenceKey::IseModelC98 => "ise_model_c98",
            EvidenceKey::AmfcRipplePct => "amfc_ripple_pct",
            EvidenceKey::AmfcOscillationHz => "amfc_oscillation_hz",
            EvidenceKey::LoadFrequencyHz => "load_frequency_hz",
            EvidenceKey::FamilyRippleAboveAmfc => "family_ripple_above_amfc",
            EvidenceKey::ExampleFig5RipplePct => "example_fig5_ripple_pct",
            EvidenceKey::ExampleFig4aSsErrorPct => "example_fig4a_ss_error_pct",
            EvidenceKey::SsErrorMinPct => "ss_error_min_pct",
            EvidenceKey::SsErrorMaxPct => "ss_error_max_pct",
            EvidenceKey::RippleMaxPct => "ripple_max_pct",
            EvidenceKey::PidFig4bRipplePct => "pid_fig4b_ripple_pct",
            EvidenceKey::ThetaFirst => "theta_first",
            EvidenceKey::SsErrorFirstPct => "ss_error_first_pct",
            EvidenceKey::GFirst => "g_first",
            EvidenceKey::ThetaLast => "theta_last",
            EvidenceKey::SsErrorLastPct => "ss_error_last_pct",
            EvidenceKey::GLast => "g_last",
            EvidenceKey::SignChangeLast => "sign_change_last",
            EvidenceKey::SignChangeRelay => "sign_change_relay",
            EvidenceKey::Q12Printed => "q12_printed",
            EvidenceKey::P11ForQ12Zero => "p11_for_q12_zero",
            EvidenceKey::PrintedQtildeMinEig => "printed_qtilde_min_eig",
            EvidenceKey::PrintedG => "printed_g",
            EvidenceKey::PrintedSsErrorPct => "printed_ss_error_pct",
            EvidenceKey::PrintedSignChange => "printed_sign_change",
            EvidenceKey::PrintedChatterPeriod => "printed_chatter_period",
            EvidenceKey::Eqn41P11 => "eqn41_p11",
            EvidenceKey::Eqn41QtildeMinEig => "eqn41_qtilde_min_eig",
            EvidenceKey::Q22ScanBestMinEig => "q22_scan_best_min_eig",
            EvidenceKey::UsedG => "used_g",
            EvidenceKey::XiBPrinted => "xi_b_printed",
            EvidenceKey::XiBEqn26 => "xi_b_eqn26",
            EvidenceKey::XiBFloor => "xi_b_floor",
            EvidenceKey::RText => "r_text",
            EvidenceKey::RUsed => "r_used",
            EvidenceKey::Fig4cSaturatedFractionText => "fig4c_saturated_fraction_text",
            EvidenceKey::Fig4cSaturatedFractionUsed => "fig4c_saturated_fraction_used",
            EvidenceKey::Fig4cPeakLoadText => "fig4c_peak_load_text",
            EvidenceKey::Fig4cPeakLoadUsed => "fig4c_peak_load_used",
            EvidenceKey::RosenbrockIse => "rosenbrock_ise",
            EvidenceKey::RosenbrockEvaluations => "rosenbrock_evaluations",
            EvidenceKey::RosenbrockKd => "rosenbrock_kd",
            EvidenceKey::NelderMeadIse => "nelder_mead_ise",
            EvidenceKey::NelderMeadKd => "nelder_mead_kd",
            EvidenceKey::AlternativeIse => "alternative_ise",
            EvidenceKey::AlternativeKd => "alternative_kd",
            EvidenceKey::IseSpread => "ise_spread",
            EvidenceKey::KPrinted => "k_printed",
            EvidenceKey::KEqn26 => "k_eqn26",
            EvidenceKey::P22Used => "p22_used",
            EvidenceKey::P22Printed => "p22_printed",
            EvidenceKey::GUsed => "g_used",
            EvidenceKey::GPrinted => "g_printed",
            EvidenceKey::Z1Printed => "z1_printed",
            EvidenceKey::Z1Computed => "z1_computed",
            EvidenceKey::QtildeMinEigPrinted => "qtilde_min_eig_printed",
            EvidenceKey::QtildeMinEigComputed => "qtilde_min_eig_computed",
            EvidenceKey::KIUsed => "k_i_used",
            EvidenceKey::KIAlt => "k_i_alt",
            EvidenceKey::GAlt => "g_alt",
            EvidenceKey::PredictedSsErrorUsedPct => "predicted_ss_error_used_pct",
            EvidenceKey::PredictedSsErrorAltPct => "predicted_ss_error_alt_pct",
        })
    }
}

impl std::fmt::Display for EvidenceKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.name())
    }
}

impl Serialize for EvidenceKey {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(&self.name())
    }
}
