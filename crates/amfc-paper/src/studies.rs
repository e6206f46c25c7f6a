//! The studies of the reproduction: the figures, the design report, the tuning, theta, the
//! printed P, RK4 accuracy and the reconstruction choices (docs/model.md §3-§8).

use nalgebra::Matrix2;
use serde::Serialize;

use super::record::{
    max_abs_difference, record_run, record_run_with_samples, DesignRecord, RunRecord,
};
use super::{ChoiceKey, Evidence, EvidenceKey, Fig, PaperScenarios, ReproduceSettings, Variant};
use amfc_core::design::{AmfcDesign, LyapunovWeight};
use amfc_core::linearize::operating_point;
use amfc_core::observe::{Observer, Sample};
use amfc_core::optimize::Rosenbrock;
use amfc_core::scenario::{ControllerKind, Scenario};
use amfc_core::tune::{tune_pid, tune_pid_nelder_mead, PidTuning, TuneSettings};
use amfc_core::{Num, Result};

/// One figure of the paper: its load and the runs of the model, the AMFC and the PID.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FigureRecord {
    /// Which figure.
    pub fig: Fig,
    /// The scenario's name.
    pub scenario: String,
    /// Load coefficient C0 (N/(m/s)^n).
    pub load_coefficient: f64,
    /// Load amplitude C1 (N/(m/s)^n).
    pub load_amplitude: f64,
    /// Load frequency (Hz).
    pub load_frequency_hz: f64,
    /// The reference r (m/s).
    pub reference_m_per_s: f64,
    /// The RK4 step dt (s).
    pub dt_s: f64,
    /// The duration T (s).
    pub duration_s: f64,
    /// Plant damping ratio z_p linearised at v* = r under C0 (eqn 7).
    pub z_p: f64,
    /// Load damping D = dF_l/dv at v* = r (N s/m).
    pub load_damping_n_s_per_m: f64,
    /// Steady current i* that holds v* = r (mA).
    pub steady_current_ma: f64,
    /// The AMFC's steady-state error predicted by docs/model.md §4.1 (% of r): the fixed point
    /// of e = i*(r (1 - e)) / (k p12 r), from u_ss = k p12 e1 at e2 = 0.
    pub predicted_ss_error_pct: f64,
    /// The reference model's run.
    pub model: RunRecord,
    /// The AMFC's run.
    pub amfc: RunRecord,
    /// The PID's run.
    pub pid: RunRecord,
}

/// The runs of Fig. 4(a)-(c) and Fig. 5.
pub fn figures(scenarios: &PaperScenarios) -> Result<Vec<FigureRecord>> {
    Fig::ALL
        .iter()
        .map(|&fig| figure_record(scenarios.get(fig), fig))
        .collect()
}

/// The AMFC's steady-state error predicted by docs/model.md §4.1 (% of r): at steady state
/// e2 = 0, so u_ss = k p12 e1 must equal the current i* that holds v = r - e1 under the load C0;
/// the fixed point of e = i*(r (1 - e)) / (k p12 r), iterated 100 times from e = 0.
pub fn predicted_ss_error_pct(s: &Scenario) -> Result<f64> {
    let r = s.reference().nominal_m_per_s();
    let design = s.design()?;
    let k_p12 = design.effective_gain * design.p[(0, 1)];
    let mut e = 0.0;
    for _ in 0..100 {
        e = operating_point(s.servo(), r * (1.0 - e))?.current_ma / (k_p12 * r);
    }
    Ok(e * 100.0)
}

fn figure_record(s: &Scenario, fig: Fig) -> Result<FigureRecord> {
    let r = s.reference().nominal_m_per_s();
    let lin = s.linearize(r)?;
    Ok(FigureRecord {
        fig,
        scenario: s.name().to_string(),
        load_coefficient: s.servo().load.coefficient,
        load_amplitude: s.servo().load.amplitude,
        load_frequency_hz: s.servo().load.frequency_hz,
        reference_m_per_s: r,
        dt_s: s.timing().dt_s,
        duration_s: s.timing().duration_s,
        z_p: lin.z_p,
        load_damping_n_s_per_m: lin.d,
        steady_current_ma: lin.point.current_ma,
        predicted_ss_error_pct: predicted_ss_error_pct(s)?,
        model: record_run(s, ControllerKind::Model)?,
        amfc: record_run(s, ControllerKind::Amfc)?,
        pid: record_run(s, ControllerKind::Pid)?,
    })
}

/// A scan of q22 for a Qtilde that is positive definite at Z2min (q11 and q12 as in the scenario).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Q22Scan {
    /// Smallest q22 scanned.
    pub q22_min: f64,
    /// Largest q22 scanned.
    pub q22_max: f64,
    /// Number of q22 values (log-spaced).
    pub points: usize,
    /// The q22 whose Qtilde at Z2min has the largest smallest eigenvalue.
    pub best_q22: f64,
    /// That eigenvalue (positive only if some q22 makes Qtilde positive definite at Z2min).
    pub best_min_eigenvalue: f64,
    /// How many q22 values give a positive definite Qtilde at Z2min.
    pub positive_definite_count: usize,
}

/// The design report (eqns 26-43) for the P in use, the printed P and the P of eqn 41.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DesignStudy {
    /// The design of the paper's scenarios (Fig. 4(a); the design does not see the load).
    pub paper: DesignRecord,
    /// The printed P of Table 2.
    pub printed_p: DesignRecord,
    /// How the printed P is set.
    pub printed_p_variant: String,
    /// The P of eqn 41: q22 at its bound.
    pub eqn41: DesignRecord,
    /// How the P of eqn 41 is set.
    pub eqn41_variant: String,
    /// The scan over q22.
    pub q22_scan: Q22Scan,
}

/// The variant with the P printed in Table 2 (`settings.printed_p`).
pub fn printed_p_variant(settings: &ReproduceSettings) -> Variant {
    let p = settings.printed_p;
    Variant::set(&[format!(
        "amfc.p=[[{}, {}], [{}, {}]]",
        Num(p[0][0]),
        Num(p[0][1]),
        Num(p[1][0]),
        Num(p[1][1])
    )])
    .without(&["amfc.q11", "amfc.q12", "amfc.q22"])
}

/// The variant with q22 at the bound of eqn 41 of `design`.
pub fn eqn41_variant(design: &AmfcDesign) -> Variant {
    Variant::set(&[format!("amfc.q22={}", Num(design.q22_bound))])
}

/// The design report of the paper's design and of its two alternative P matrices.
pub fn design_study(
    scenarios: &PaperScenarios,
    settings: &ReproduceSettings,
) -> Result<DesignStudy> {
    let s = scenarios.get(Fig::Fig4a);
    let paper = s.design()?;
    let printed_variant = printed_p_variant(settings);
    let printed = printed_variant.apply(s)?.design()?;
    let eqn41_variant = eqn41_variant(&paper);
    let eqn41 = eqn41_variant.apply(s)?.design()?;
    let q = paper.q;
    let (lo, hi, points) = (-8.0, 4.0, 241);
    let mut scan = Q22Scan {
        q22_min: 10f64.powf(lo),
        q22_max: 10f64.powf(hi),
        points,
        best_q22: f64::NAN,
        best_min_eigenvalue: f64::NEG_INFINITY,
        positive_definite_count: 0,
    };
    for i in 0..points {
        let q22 = 10f64.powf(lo + (hi - lo) * i as f64 / (points - 1) as f64);
        let mut amfc = *s.amfc_settings();
        amfc.weight = LyapunovWeight::Q(Matrix2::new(q[(0, 0)], q[(0, 1)], q[(1, 0)], q22));
        let d = AmfcDesign::compute(
            s.servo(),
            s.model(),
            &amfc,
            s.reference(),
            s.timing().dt_s,
            s.timing().duration_s,
            s.timing().controller_period_s(),
        )?;
        let min = d.qtilde[0].eigenvalues[0];
        if min > 0.0 {
            scan.positive_definite_count += 1;
        }
        if min > scan.best_min_eigenvalue {
            scan.best_min_eigenvalue = min;
            scan.best_q22 = q22;
        }
    }
    Ok(DesignStudy {
        paper: (&paper).into(),
        printed_p: (&printed).into(),
        printed_p_variant: printed_variant.describe(),
        eqn41: (&eqn41).into(),
        eqn41_variant: eqn41_variant.describe(),
        q22_scan: scan,
    })
}

/// One PID tuning and how its gains behave away from Fig. 4(a).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TuneRecord {
    /// What was run (`rosenbrock`, `nelder_mead`, `rosenbrock, expansion 3`).
    pub label: String,
    /// The method's name.
    pub method: String,
    /// Kp (mA/(m/s)).
    pub kp: f64,
    /// KI (mA/m).
    pub ki: f64,
    /// Kd (mA s^2/m).
    pub kd: f64,
    /// ISE at Fig. 4(a) ((m/s)^2 s).
    pub ise: f64,
    /// Cost evaluations.
    pub evaluations: usize,
    /// Stages (Rosenbrock) or iterations (Nelder-Mead).
    pub stages: usize,
    /// Why it stopped.
    pub stop: String,
    /// False when the evaluation budget ran out.
    pub converged: bool,
    /// Ripple of these gains at Fig. 4(b), C = 0 (%); None if the run fails.
    pub fig4b_ripple_pct: Option<f64>,
    /// Steady-state error of these gains at Fig. 4(c) (%).
    pub fig4c_ss_error_pct: Option<f64>,
    /// Ripple of these gains at Fig. 5 (%).
    pub fig5_ripple_pct: Option<f64>,
}

/// The ISE tuning of the PID (docs/model.md §5) and the gains of the scenarios.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TuningStudy {
    /// Rosenbrock with the paper's settings.
    pub rosenbrock: TuneRecord,
    /// The Nelder-Mead cross-check.
    pub nelder_mead: TuneRecord,
    /// Rosenbrock with another expansion factor.
    pub rosenbrock_alternative: TuneRecord,
    /// The expansion factor of the alternative.
    pub alternative_expansion: f64,
    /// The scenarios' gains (5 significant digits of the Rosenbrock result): Kp (mA/(m/s)).
    pub scenario_kp: f64,
    /// KI (mA/m).
    pub scenario_ki: f64,
    /// Kd (mA s^2/m).
    pub scenario_kd: f64,
}

fn pid_metric(
    s: &Scenario,
    gains: amfc_core::control::PidGains,
    f: impl Fn(&amfc_core::metrics::Metrics) -> Option<f64>,
) -> Option<f64> {
    s.simulate_continuous(s.pid_with(gains).ok()?, &mut amfc_core::observe::NoObserver)
        .ok()
        .and_then(|m| f(&m))
}

fn tune_record(label: &str, t: &PidTuning, scenarios: &PaperScenarios) -> TuneRecord {
    TuneRecord {
        label: label.into(),
        method: t.method.name().into(),
        kp: t.gains.kp,
        ki: t.gains.ki,
        kd: t.gains.kd,
        ise: t.ise,
        evaluations: t.evaluations,
        stages: t.stages,
        stop: t.stop.name().into(),
        converged: t.stop.converged(),
        fig4b_ripple_pct: pid_metric(scenarios.get(Fig::Fig4b), t.gains, |m| m.ripple_pct),
        fig4c_ss_error_pct: pid_metric(scenarios.get(Fig::Fig4c), t.gains, |m| m.ss_error_pct),
        fig5_ripple_pct: pid_metric(scenarios.get(Fig::Fig5), t.gains, |m| m.ripple_pct),
    }
}

/// Tunes the PID at Fig. 4(a) three ways and runs each result at Fig. 4(b), 4(c) and 5.
pub fn tuning_study(
    scenarios: &PaperScenarios,
    settings: &ReproduceSettings,
) -> Result<TuningStudy> {
    let s = scenarios.get(Fig::Fig4a);
    // The paper's searches had no gain bounds.
    let paper = TuneSettings::paper().without_bounds();
    let rosenbrock = tune_pid(s, &paper)?;
    let nelder_mead = tune_pid_nelder_mead(s, &paper)?;
    let alternative = tune_pid(
        s,
        &paper.clone().with_rosenbrock(
            Rosenbrock::new(paper.rosenbrock().initial_steps().to_vec())?
                .with_expansion(settings.alternative_expansion)?,
        )?,
    )?;
    Ok(TuningStudy {
        rosenbrock: tune_record("rosenbrock", &rosenbrock, scenarios),
        nelder_mead: tune_record("nelder_mead", &nelder_mead, scenarios),
        rosenbrock_alternative: tune_record(
            &format!(
                "rosenbrock, expansion {}",
                Num(settings.alternative_expansion)
            ),
            &alternative,
            scenarios,
        ),
        alternative_expansion: settings.alternative_expansion,
        scenario_kp: s.pid_gains().kp,
        scenario_ki: s.pid_gains().ki,
        scenario_kd: s.pid_gains().kd,
    })
}

/// The AMFC at one theta on one figure.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ThetaRow {
    /// Which figure.
    pub fig: Fig,
    /// theta (None for the relay, theta = inf).
    pub theta: Option<f64>,
    /// theta as the scenario writes it (`100`, `inf`).
    pub theta_label: String,
    /// The variant.
    pub variant: String,
    /// k = theta (w_m^2 - xi_b) (None for the relay).
    pub effective_gain: Option<f64>,
    /// G = b k p22 dt (None for the relay).
    pub fast_loop_gain: Option<f64>,
    /// The AMFC's run.
    pub amfc: RunRecord,
}

/// The variant with theta = `theta`.
pub fn theta_variant(theta: f64) -> Variant {
    Variant::set(&[format!("amfc.theta={}", Num(theta))])
}

/// The AMFC for each theta of the settings, at Fig. 4(a) and Fig. 5.
pub fn theta_study(
    scenarios: &PaperScenarios,
    settings: &ReproduceSettings,
) -> Result<Vec<ThetaRow>> {
    let mut rows = Vec::new();
    for fig in [Fig::Fig4a, Fig::Fig5] {
        for &theta in &settings.thetas {
            let v = theta_variant(theta);
            let s = v.apply(scenarios.get(fig))?;
            let d = DesignRecord::from(&s.design()?);
            rows.push(ThetaRow {
                fig,
                theta: theta.is_finite().then_some(theta),
                theta_label: Num(theta).to_string(),
                variant: v.describe(),
                effective_gain: d.effective_gain(),
                fast_loop_gain: d.fast_loop_gain(),
                amfc: record_run(&s, ControllerKind::Amfc)?,
            });
        }
    }
    Ok(rows)
}

/// The AMFC of one figure with the P in use, the printed P and the P of eqn 41.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PrintedPRow {
    /// Which figure.
    pub fig: Fig,
    /// With the P in use (p22 = 2.4e-5).
    pub used: RunRecord,
    /// With the printed P.
    pub printed: RunRecord,
    /// With the P of eqn 41.
    pub eqn41: RunRecord,
}

/// Why the printed P chatters at 50 us (docs/model.md §4.3).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PrintedPStudy {
    /// The printed-P variant.
    pub variant: String,
    /// The eqn-41 variant.
    pub eqn41_variant: String,
    /// The steady-state error a smooth sampled loop (G < 2) would need with the printed P (%):
    /// the invariant G (e1/v) over 2.
    pub smooth_loop_error_needed_pct: f64,
    /// The same for the P in use (%).
    pub smooth_loop_error_needed_used_pct: f64,
    /// One row per figure.
    pub rows: Vec<PrintedPRow>,
}

/// The AMFC with the printed P and with the P of eqn 41 at every figure.
pub fn printed_p_study(
    scenarios: &PaperScenarios,
    settings: &ReproduceSettings,
) -> Result<PrintedPStudy> {
    let printed = printed_p_variant(settings);
    let base = scenarios.get(Fig::Fig4a).design()?;
    let eqn41 = eqn41_variant(&base);
    let invariant = |d: &AmfcDesign| DesignRecord::from(d).invariant_g_times_error;
    let printed_design = printed.apply(scenarios.get(Fig::Fig4a))?.design()?;
    let mut rows = Vec::new();
    for fig in Fig::ALL {
        let s = scenarios.get(fig);
        rows.push(PrintedPRow {
            fig,
            used: record_run(s, ControllerKind::Amfc)?,
            printed: record_run(&printed.apply(s)?, ControllerKind::Amfc)?,
            eqn41: record_run(&eqn41.apply(s)?, ControllerKind::Amfc)?,
        });
    }
    Ok(PrintedPStudy {
        variant: printed.describe(),
        eqn41_variant: eqn41.describe(),
        smooth_loop_error_needed_pct: invariant(&printed_design) / 2.0 * 100.0,
        smooth_loop_error_needed_used_pct: invariant(&base) / 2.0 * 100.0,
        rows,
    })
}

/// Keeps v of every `every`-th sample.
struct VelocityEvery {
    every: usize,
    v: Vec<f64>,
}

impl Observer for VelocityEvery {
    fn on_sample(&mut self, k: usize, sample: &Sample) -> Result<()> {
        if k.is_multiple_of(self.every) {
            self.v.push(sample.v_m_per_s);
        }
        Ok(())
    }
}

fn velocities(s: &Scenario, kind: ControllerKind, every: usize) -> Result<Vec<f64>> {
    let mut o = VelocityEvery {
        every,
        v: Vec::with_capacity(s.timing().n_steps() / every + 1),
    };
    s.simulate(kind, &mut o)?;
    Ok(o.v)
}

/// RK4 accuracy of one run (docs/model.md §10).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AccuracyRow {
    /// Which figure.
    pub fig: Fig,
    /// Which controller.
    pub controller: String,
    /// The fine RK4 step (s).
    pub fine_dt_s: f64,
    /// The controller period of the substep check (s).
    pub controller_period_s: f64,
    /// Largest |v| difference at the common times between 1 and `fine_substeps` RK4 substeps
    /// under the same controller period (m/s): the integration error.
    pub substeps_max_dv_m_per_s: f64,
    /// Largest |v| difference at the common times between dt and dt / `fine_substeps` with the
    /// controller held over one step (m/s): this also shortens the controller period, so it
    /// changes the closed loop itself.
    pub held_max_dv_m_per_s: f64,
}

/// Each figure's AMFC and PID at dt with 1 and with `fine_substeps` RK4 substeps per 50 us
/// controller period, and at dt / `fine_substeps` held.
pub fn accuracy_check(
    scenarios: &PaperScenarios,
    settings: &ReproduceSettings,
) -> Result<Vec<AccuracyRow>> {
    let n = settings.fine_substeps;
    let mut rows = Vec::new();
    for fig in Fig::ALL {
        let s = scenarios.get(fig);
        let dt = s.timing().dt_s;
        let period = s.timing().controller_period_s();
        let fine_dt = dt / n as f64;
        let substeps = Variant::set(&[
            format!("simulation.dt_s={}", Num(fine_dt)),
            format!("simulation.controller_period_s={}", Num(period)),
        ])
        .apply(s)?;
        let held = Variant::set(&[format!("simulation.dt_s={}", Num(fine_dt))]).apply(s)?;
        for kind in [ControllerKind::Amfc, ControllerKind::Pid] {
            let base = velocities(s, kind, 1)?;
            let diff = |fine: &Scenario| -> Result<f64> {
                let v = velocities(fine, kind, n)?;
                Ok(max_abs_difference(&base, &v).unwrap_or(f64::NAN))
            };
            rows.push(AccuracyRow {
                fig,
                controller: kind.name().into(),
                fine_dt_s: fine_dt,
                controller_period_s: period,
                substeps_max_dv_m_per_s: diff(&substeps)?,
                held_max_dv_m_per_s: diff(&held)?,
            });
        }
    }
    Ok(rows)
}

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

#[cfg(test)]
#[allow(clippy::float_cmp)] // identical runs give identical numbers
mod tests {
    use super::super::tests::paper;
    use super::*;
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
}
