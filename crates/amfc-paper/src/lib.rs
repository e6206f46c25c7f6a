//! The reproduction of Yun & Cho (1988): every number of the report `amfc reproduce` writes,
//! computed from the paper's four scenarios by [`reproduce`] into a [`Reproduction`].
//!
//! The parts, each with its own function so that a caller can compute one alone:
//! - [`figures()`](fn@figures): Fig. 4(a)-(c) and Fig. 5, the model, the AMFC and the PID on each
//!   ([`FigureRecord`]: the metrics of docs/model.md §6 and the extras of [`RunExtras`]);
//! - [`design_study`]: the design report of eqns 26-43 for the P in use, for the printed P and
//!   for the P of eqn 41, and a scan over q22 for a positive definite Qtilde;
//! - [`tuning_study`]: the PID's ISE tuning (Rosenbrock, Nelder-Mead, Rosenbrock with expansion 3);
//! - [`theta_study`]: the AMFC for theta = 100, 300, 1e3, 1e4 and the relay;
//! - [`printed_p_study`]: the AMFC with the P printed in Table 2, and with the P of eqn 41;
//! - [`accuracy_check`]: RK4 with 1 and 16 substeps under a 50 us controller, and held dt/16;
//! - [`pid_family`]: the grid of PID gains whose ISE is within 30 % / 1 % of the best;
//! - [`choices`]: each reconstruction choice of docs/model.md §8 against its alternative;
//! - [`claims`]: each claim of the paper, its evidence and a verdict computed from it;
//! - [`robustness`]: the AMFC against the PID in a real loop (valve dynamics, sensor noise, a
//!   differentiated acceleration, delay) and a verdict on the paper's conclusion there, with its
//!   report section ([`robustness_markdown`]) and figures as data ([`robustness_figures`]).
//!
//! Variants of a scenario are written as a [`Variant`] (keys to remove, dotted overrides to set),
//! so each one is stated in the report the way a user would run it. The result serialises with
//! serde; `amfc reproduce` writes it as `numbers.json`, and every number of its `REPRODUCTION.md`
//! comes from it. Deterministic: the same scenarios give the same numbers, bit for bit (the PID
//! family runs in parallel, each case on its own).

#![warn(missing_docs)]
#![deny(clippy::float_cmp)]
// `!(x > 0.0)` is deliberate throughout: it rejects NaN as well as the out-of-range values.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod claims;
mod family;
pub mod figures;
pub mod keys;
mod record;
pub mod report;
mod robustness;
mod studies;

use serde::Serialize;

use amfc_core::scenario::{ControllerKind, Override, Scenario, Value, PAPER_SCENARIOS};
use amfc_core::{Error, Result};

pub use claims::claims;
pub use family::{pid_family, FamilyGrid, FamilyMember, PidFamily};
pub use keys::{ChoiceKey, ClaimId, EvidenceKey};
pub use record::{
    matrix_rows, max_abs_difference, oscillation_hz, record_run, record_run_with_samples,
    DesignRecord, QtildeRecord, RunExtras, RunRecord,
};
pub use robustness::{
    robustness, robustness_figures, robustness_markdown, ControllerCurve, Failing, Robustness,
    RobustnessFigure, RobustnessPanel, RobustnessSeries, RobustnessSettings, Spread, Study,
    StudyPoint, StudyRecord,
};
pub use studies::{
    accuracy_check, choices, design_study, eqn41_variant, figures, predicted_ss_error_pct,
    printed_p_study, printed_p_variant, theta_study, theta_variant, tuning_study, AccuracyRow,
    Choice, ChoiceRow, DesignStudy, FigureRecord, PrintedPRow, PrintedPStudy, Q22Scan, ThetaRow,
    TuneRecord, TuningStudy,
};

/// One of the paper's figures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
pub enum Fig {
    /// Fig. 4(a): C = 4.9e6 N s^2/m^2.
    #[serde(rename = "fig4a")]
    Fig4a,
    /// Fig. 4(b): C = 0.
    #[serde(rename = "fig4b")]
    Fig4b,
    /// Fig. 4(c): C = 9.8e6 N s^2/m^2 (Fig. 4(d) is its current).
    #[serde(rename = "fig4c")]
    Fig4c,
    /// Fig. 5: C = 4.9e6 + 0.98e6 sin(40 pi t) N s^2/m^2.
    #[serde(rename = "fig5")]
    Fig5,
}

impl Fig {
    /// The four, in the paper's order.
    pub const ALL: [Fig; 4] = [Fig::Fig4a, Fig::Fig4b, Fig::Fig4c, Fig::Fig5];

    /// `fig4a`, ..., as the scenario files are named.
    pub fn name(&self) -> &'static str {
        match self {
            Fig::Fig4a => "fig4a",
            Fig::Fig4b => "fig4b",
            Fig::Fig4c => "fig4c",
            Fig::Fig5 => "fig5",
        }
    }

    /// `Fig. 4(a)`, ..., as the paper writes it.
    pub fn title(&self) -> &'static str {
        match self {
            Fig::Fig4a => "Fig. 4(a)",
            Fig::Fig4b => "Fig. 4(b)",
            Fig::Fig4c => "Fig. 4(c)",
            Fig::Fig5 => "Fig. 5",
        }
    }

    fn index(self) -> usize {
        match self {
            Fig::Fig4a => 0,
            Fig::Fig4b => 1,
            Fig::Fig4c => 2,
            Fig::Fig5 => 3,
        }
    }
}

impl std::fmt::Display for Fig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The paper's four scenarios (`scenarios/fig4a.toml`, ...), each comparing the model, the AMFC
/// and the PID.
#[derive(Debug, Clone)]
pub struct PaperScenarios {
    scenarios: [Scenario; 4],
}

impl PaperScenarios {
    /// The scenarios of Fig. 4(a), 4(b), 4(c) and 5, in that order. Each must compare `model`,
    /// `amfc` and `pid`.
    pub fn new(fig4a: Scenario, fig4b: Scenario, fig4c: Scenario, fig5: Scenario) -> Result<Self> {
        let scenarios = [fig4a, fig4b, fig4c, fig5];
        for (s, fig) in scenarios.iter().zip(Fig::ALL) {
            for kind in [
                ControllerKind::Model,
                ControllerKind::Amfc,
                ControllerKind::Pid,
            ] {
                if !s.controllers().contains(&kind) {
                    return Err(Error::Inconsistent {
                        field: "controllers".into(),
                        message: format!(
                            "the {} scenario {:?} must compare model, amfc and pid (it lacks {kind})",
                            fig.title(),
                            s.name()
                        ),
                    });
                }
            }
        }
        Ok(PaperScenarios { scenarios })
    }

    /// Parses the four scenario texts (TOML) of Fig. 4(a), 4(b), 4(c) and 5.
    pub fn parse(texts: [&str; 4]) -> Result<Self> {
        let [a, b, c, d] = texts;
        let parse = |text: &str, fig: Fig| Scenario::parse(text, fig.name(), &[]);
        Self::new(
            parse(a, Fig::Fig4a)?,
            parse(b, Fig::Fig4b)?,
            parse(c, Fig::Fig4c)?,
            parse(d, Fig::Fig5)?,
        )
    }

    /// The scenario of `fig`.
    pub fn get(&self, fig: Fig) -> &Scenario {
        &self.scenarios[fig.index()]
    }
}

/// A variant of a scenario: keys removed from its table (so they take their defaults), then
/// dotted overrides set, e.g. the printed P: without `amfc.q11`, `amfc.q12`, `amfc.q22`, with
/// `amfc.p=[[76.62, 0.005], [0.005, 0.0024]]`.
///
/// ```
/// # use amfc_paper::Variant;
/// # use amfc_core::scenario::Scenario;
/// # fn main() -> amfc_core::Result<()> {
/// # let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/fig4a.toml");
/// # let text = std::fs::read_to_string(path).unwrap();
/// let fig4a = Scenario::parse(&text, "fig4a", &[])?;
/// let eqn26 = Variant::none().without(&["amfc.xi_b"]).apply(&fig4a)?;
/// assert_eq!(eqn26.amfc_settings().xi_b, None);
/// let relay = Variant::set(&["amfc.theta=inf"]).apply(&fig4a)?;
/// assert!(relay.amfc_settings().theta.is_infinite());
/// assert_eq!(Variant::set(&["amfc.theta=inf"]).without(&["amfc.z1"]).describe(),
///            "without `amfc.z1`; `amfc.theta=inf`");
/// # Ok(())
/// # }
/// ```
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Variant {
    /// Dotted keys removed from the scenario's table.
    pub remove: Vec<String>,
    /// `key.path=value` assignments applied after the removal.
    pub set: Vec<String>,
}

impl Variant {
    /// No change.
    pub fn none() -> Self {
        Variant {
            remove: Vec::new(),
            set: Vec::new(),
        }
    }

    /// The variant that sets `assignments` (`key.path=value`).
    pub fn set<S: AsRef<str>>(assignments: &[S]) -> Self {
        Variant {
            remove: Vec::new(),
            set: assignments.iter().map(|s| s.as_ref().to_string()).collect(),
        }
    }

    /// The same variant, also removing `keys` (before the assignments).
    pub fn without<S: AsRef<str>>(mut self, keys: &[S]) -> Self {
        self.remove
            .extend(keys.iter().map(|s| s.as_ref().to_string()));
        self
    }

    /// The scenario with this variant applied, validated again (built from its TOML,
    /// [`Scenario::to_toml`]).
    pub fn apply(&self, scenario: &Scenario) -> Result<Scenario> {
        let overrides = self
            .set
            .iter()
            .map(|s| Override::parse(s))
            .collect::<Result<Vec<_>>>()?;
        if self.remove.is_empty() {
            return scenario.with_overrides(&overrides);
        }
        let mut table: toml::Table = scenario
            .to_toml()
            .parse()
            .map_err(|e: toml::de::Error| Error::parse(e.message().to_string()))?;
        for key in &self.remove {
            remove_key(&mut table, key);
        }
        let text = toml::to_string(&table).map_err(|e| Error::parse(e.to_string()))?;
        Scenario::parse(&text, scenario.name(), &overrides)
    }

    /// The variant as the report states it: "without `k`; `a=b`" (empty for no change).
    pub fn describe(&self) -> String {
        let mut parts = Vec::new();
        if !self.remove.is_empty() {
            let keys: Vec<String> = self.remove.iter().map(|k| format!("`{k}`")).collect();
            parts.push(format!("without {}", keys.join(", ")));
        }
        parts.extend(self.set.iter().map(|s| format!("`{s}`")));
        parts.join("; ")
    }
}

fn remove_key(table: &mut toml::Table, dotted: &str) {
    let parts: Vec<&str> = dotted.split('.').collect();
    let Some((last, parents)) = parts.split_last() else {
        return;
    };
    let mut current = table;
    for p in parents {
        match current.get_mut(*p) {
            Some(Value::Table(t)) => current = t,
            _ => return,
        }
    }
    current.remove(*last);
}

/// A number the report shows as evidence: a key for machine readers, a label, the value (None
/// when it does not exist) and its unit.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Evidence {
    /// A stable snake_case key.
    pub key: EvidenceKey,
    /// What it is, for a reader.
    pub label: String,
    /// The value; None when it does not exist (no rise, relay gain).
    pub value: Option<f64>,
    /// Its unit (`%`, `ms`, `m/s`; empty for a pure number).
    pub unit: String,
}

impl Evidence {
    /// Evidence `key` = `value` `unit`, described by `label`.
    pub fn new(key: EvidenceKey, label: &str, value: Option<f64>, unit: &str) -> Self {
        Evidence {
            key,
            label: label.into(),
            value,
            unit: unit.into(),
        }
    }
}

/// Whether the reconstruction reproduces a claim.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// The measured numbers show what the paper says.
    Reproduced,
    /// Part of the claim holds, part does not (the reason says which).
    Partly,
    /// The measured numbers contradict the claim.
    NotReproduced,
}

impl Verdict {
    /// `reproduced`, `partly reproduced`, `not reproduced`.
    pub fn label(&self) -> &'static str {
        match self {
            Verdict::Reproduced => "reproduced",
            Verdict::Partly => "partly reproduced",
            Verdict::NotReproduced => "not reproduced",
        }
    }
}

/// One claim of the paper with its evidence and a verdict computed from it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Claim {
    /// A short stable id (`fig4a_lag`).
    pub id: ClaimId,
    /// Where the paper makes it (`Fig. 4(a)`, `Table 2`, `text`).
    pub source: String,
    /// What the paper says, paraphrased.
    pub paper: String,
    /// The measured numbers that decide it.
    pub evidence: Vec<Evidence>,
    /// The verdict, computed from the evidence.
    pub verdict: Verdict,
    /// Why, in words (the numbers are in the evidence).
    pub reason: String,
}

/// What [`reproduce`] varies, with the paper's values by default ([`ReproduceSettings::paper`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReproduceSettings {
    /// The theta values of the theta study (> 0; infinity is the relay).
    pub thetas: Vec<f64>,
    /// The PID gain grid of the ISE-flatness study.
    pub family: FamilyGrid,
    /// Relative ISE tolerances of the family: members within the first and within the second
    /// (e.g. 0.30 and 0.01) of the best ISE.
    pub family_tolerances: [f64; 2],
    /// Ripple above which a run at C = 0 counts as oscillating (%).
    pub oscillation_ripple_pct: f64,
    /// RK4 substeps of the accuracy check (the fine step is dt / this).
    pub fine_substeps: usize,
    /// The P printed in Table 2, row by row.
    pub printed_p: [[f64; 2]; 2],
    /// The steady-state error the paper states for Fig. 4(a) (% of r).
    pub paper_ss_error_pct: f64,
    /// The reference velocity the paper's text states (m/s).
    pub paper_text_reference_m_per_s: f64,
    /// The alternative valve flow gain K_i of docs/model.md §2 (m^4/(s mA sqrt(N))).
    pub alternative_flow_gain: f64,
    /// The Rosenbrock expansion of the alternative tuning (docs/model.md §5: 3).
    pub alternative_expansion: f64,
    /// The real-loop robustness study.
    pub robustness: RobustnessSettings,
}

impl ReproduceSettings {
    /// docs/model.md §5-§8: theta in {100, 300, 1e3, 1e4, inf}; the PID grid Kp 1e3..1e7 and
    /// KI 1e2..1e6 in half decades, Kd 1e-2..1e2 in decades; tolerances 30 % and 1 %; oscillation
    /// above 20 % ripple; 16 substeps; P = [[76.62, 0.005], [0.005, 0.0024]]; the paper's 0.8 %
    /// error and 0.0015 m/s reference; K_i = 1.62e-8; expansion 3.
    pub fn paper() -> Self {
        ReproduceSettings {
            thetas: vec![100.0, 300.0, 1e3, 1e4, f64::INFINITY],
            family: FamilyGrid::paper(),
            family_tolerances: [0.30, 0.01],
            oscillation_ripple_pct: 20.0,
            fine_substeps: 16,
            printed_p: [[76.62, 0.005], [0.005, 0.0024]],
            paper_ss_error_pct: 0.8,
            paper_text_reference_m_per_s: 0.0015,
            alternative_flow_gain: 1.62e-8,
            alternative_expansion: 3.0,
            robustness: RobustnessSettings::paper(),
        }
    }

    /// Checks the settings (theta > 0, a non-empty grid, tolerances in (0, 1], >= 1 substep).
    pub fn validate(&self) -> Result<()> {
        for &t in &self.thetas {
            if !(t > 0.0) {
                return Err(Error::out_of_range("reproduce.thetas", "> 0", t));
            }
        }
        self.family.validate()?;
        for &t in &self.family_tolerances {
            if !(t > 0.0 && t <= 1.0) {
                return Err(Error::out_of_range(
                    "reproduce.family_tolerances",
                    "in (0, 1]",
                    t,
                ));
            }
        }
        if self.fine_substeps == 0 {
            return Err(Error::out_of_range("reproduce.fine_substeps", ">= 1", 0.0));
        }
        if !(self.alternative_flow_gain > 0.0) {
            return Err(Error::out_of_range(
                "reproduce.alternative_flow_gain",
                "> 0",
                self.alternative_flow_gain,
            ));
        }
        self.robustness.validate()?;
        Ok(())
    }
}

impl Default for ReproduceSettings {
    fn default() -> Self {
        Self::paper()
    }
}

/// Every number of the reproduction report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Reproduction {
    /// The settings it was computed with.
    pub settings: ReproduceSettings,
    /// Fig. 4(a)-(c), Fig. 5.
    pub figures: Vec<FigureRecord>,
    /// The design report (eqns 26-43) and its alternatives.
    pub design: DesignStudy,
    /// The PID's ISE tuning.
    pub tuning: TuningStudy,
    /// The theta study.
    pub theta: Vec<ThetaRow>,
    /// The printed P (and the P of eqn 41) in simulation.
    pub printed_p: PrintedPStudy,
    /// RK4 accuracy.
    pub accuracy: Vec<AccuracyRow>,
    /// The ISE-flat PID family.
    pub pid_family: PidFamily,
    /// The reconstruction choices and their alternatives.
    pub choices: Vec<Choice>,
    /// The paper's claims.
    pub claims: Vec<Claim>,
    /// How many claims got each verdict.
    pub summary: ClaimSummary,
    /// The real-loop robustness study and its verdict on the paper's conclusion.
    pub robustness: Robustness,
}

/// How many claims got each verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct ClaimSummary {
    /// Claims checked.
    pub claims: usize,
    /// Reproduced.
    pub reproduced: usize,
    /// Partly reproduced.
    pub partly: usize,
    /// Not reproduced.
    pub not_reproduced: usize,
}

impl ClaimSummary {
    /// The counts of `claims`.
    pub fn of(claims: &[Claim]) -> Self {
        let count = |v: Verdict| claims.iter().filter(|c| c.verdict == v).count();
        ClaimSummary {
            claims: claims.len(),
            reproduced: count(Verdict::Reproduced),
            partly: count(Verdict::Partly),
            not_reproduced: count(Verdict::NotReproduced),
        }
    }
}

impl Reproduction {
    /// The record of `fig`.
    pub fn figure(&self, fig: Fig) -> &FigureRecord {
        &self.figures[fig.index()]
    }
}

/// Computes the whole reproduction from the paper's scenarios.
pub fn reproduce(scenarios: &PaperScenarios, settings: &ReproduceSettings) -> Result<Reproduction> {
    settings.validate()?;
    let figures = figures(scenarios)?;
    let design = design_study(scenarios, settings)?;
    let tuning = tuning_study(scenarios, settings)?;
    let theta = theta_study(scenarios, settings)?;
    let printed_p = printed_p_study(scenarios, settings)?;
    let accuracy = accuracy_check(scenarios, settings)?;
    let pid_family = pid_family(scenarios, settings)?;
    let choices = choices(scenarios, settings)?;
    let robustness = robustness(scenarios, &settings.robustness)?;
    let mut r = Reproduction {
        settings: settings.clone(),
        figures,
        design,
        tuning,
        theta,
        printed_p,
        accuracy,
        pid_family,
        choices,
        claims: Vec::new(),
        summary: ClaimSummary::default(),
        robustness,
    };
    r.claims = claims(&r);
    r.summary = ClaimSummary::of(&r.claims);
    Ok(r)
}

/// The paper's scenarios as built into the crate: (file name, text).
pub const SCENARIO_FILES: [(&str, &str); 4] = [
    ("scenarios/fig4a.toml", PAPER_SCENARIOS[0].1),
    ("scenarios/fig4b.toml", PAPER_SCENARIOS[1].1),
    ("scenarios/fig4c.toml", PAPER_SCENARIOS[2].1),
    ("scenarios/fig5.toml", PAPER_SCENARIOS[3].1),
];

/// Why the report could not be made: the scenarios or a run ([`Error`]), a figure, or the JSON.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A scenario is invalid, or a run failed.
    #[error(transparent)]
    Core(#[from] Error),
    /// A figure could not be drawn.
    #[error(transparent)]
    Plot(#[from] amfc_plot::PlotError),
    /// numbers.json could not be written.
    #[error("writing numbers.json: {0}")]
    Json(#[from] serde_json::Error),
}

/// The reproduction and the files of its report, computed from the built-in scenarios
/// ([`SCENARIO_FILES`]): `(file name, text)` for every figure (SVG), `numbers.json` and
/// `REPRODUCTION.md`, in that order. Nothing is written: the caller does.
pub fn report_files(
    settings: &ReproduceSettings,
) -> std::result::Result<(Reproduction, Vec<(String, String)>), ReportError> {
    let scenarios = PaperScenarios::parse(SCENARIO_FILES.map(|(_, text)| text))?;
    let r = reproduce(&scenarios, settings)?;
    let mut files: Vec<(String, String)> = Vec::new();
    let mut captions: Vec<(String, String)> = Vec::new();
    for (name, caption, svg) in figures::figures(&scenarios, settings, &r)? {
        captions.push((name.clone(), caption));
        files.push((name, svg));
    }
    let inputs = report::ReportInputs {
        design_reports: figures::design_reports(&scenarios, settings)?,
        figures: captions,
        scenario_files: SCENARIO_FILES.iter().map(|(f, _)| f.to_string()).collect(),
    };
    files.push((
        "numbers.json".into(),
        amfc_core::json::to_string_pretty(&r)? + "\n",
    ));
    files.push(("REPRODUCTION.md".into(), report::markdown(&r, &inputs)));
    Ok((r, files))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub(crate) fn paper() -> PaperScenarios {
        PaperScenarios::parse([
            include_str!("../../../scenarios/fig4a.toml"),
            include_str!("../../../scenarios/fig4b.toml"),
            include_str!("../../../scenarios/fig4c.toml"),
            include_str!("../../../scenarios/fig5.toml"),
        ])
        .unwrap()
    }

    #[test]
    fn variants_remove_then_set() {
        let s = paper();
        let fig4a = s.get(Fig::Fig4a);
        let printed = Variant::set(&["amfc.p=[[76.62, 0.005], [0.005, 0.0024]]"])
            .without(&["amfc.q11", "amfc.q12", "amfc.q22"])
            .apply(fig4a)
            .unwrap();
        let d = printed.design().unwrap();
        assert!((d.p[(1, 1)] - 0.0024).abs() < 1e-15);
        assert_eq!(printed.name(), "fig4a");
        // Removing a key that is not there is no change.
        let same = Variant::none().without(&["amfc.nothing", "nothing.at.all"]);
        assert_eq!(
            same.apply(fig4a).unwrap().amfc_settings(),
            fig4a.amfc_settings()
        );
        assert_eq!(Variant::set(&["a=1", "b=2"]).describe(), "`a=1`; `b=2`");
        let err = Variant::set(&["plant.mass_kg=-1"])
            .apply(fig4a)
            .unwrap_err();
        assert_eq!(
            err.to_string(),
            "plant.mass_kg must be finite and > 0 (got -1)"
        );
    }

    #[test]
    fn the_paper_scenarios_must_compare_all_three() {
        let s = paper();
        let only_amfc = s
            .get(Fig::Fig4a)
            .with_overrides(&[Override::parse("controllers=[\"amfc\"]").unwrap()])
            .unwrap();
        let err = PaperScenarios::new(
            only_amfc,
            s.get(Fig::Fig4b).clone(),
            s.get(Fig::Fig4c).clone(),
            s.get(Fig::Fig5).clone(),
        )
        .unwrap_err();
        assert!(err.to_string().contains("lacks model"), "{err}");
    }

    #[test]
    fn settings_are_validated() {
        assert!(ReproduceSettings::paper().validate().is_ok());
        let mut s = ReproduceSettings::paper();
        s.thetas.push(0.0);
        assert_eq!(
            s.validate().unwrap_err().to_string(),
            "reproduce.thetas must be > 0 (got 0)"
        );
        let mut s = ReproduceSettings::paper();
        s.family_tolerances = [0.3, 0.0];
        assert!(s.validate().is_err());
        let mut s = ReproduceSettings::paper();
        s.fine_substeps = 0;
        assert!(s.validate().is_err());
    }
}
