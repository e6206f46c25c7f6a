//! The loop check of `amfc design` (docs/model.md §14): will the AMFC's fast loop, or the PID's
//! loop, oscillate with this valve, sensor delay, acceleration source and controller period?
//! [`LoopCheck::compute`] linearises the scenario at the operating point v* (the command's
//! nominal value, as `amfc bode`) and gives, for each loop, the gain and phase margins with
//! their frequencies, the closed loop's rightmost pole, a [`Verdict`] and the slowest
//! second-order valve that would give a 6 dB gain margin ([`ValveRequirement`]); an unstable
//! loop gives a [`LoopWarning`] with a stable id.
//!
//! ```text
//! L_amfc(s) = V(s) G_p(s) k (p12 + p22 A(s)) H(s) e^(-s T/2)      k = theta (w_m^2 - xi_b)
//! L_pid(s)  = V(s) G_p(s) (Kp + KI/s + Kd A(s)) H(s) e^(-s T/2)
//! V, G_p, A, H = e^(-s D T) as in docs/model.md §12; T the controller period, its hold a delay
//! of T/2 (none for per-stage sampling)
//! margins:  the crossings of the exact loop (the delays as e^(-j w tau)) on §12's grid; phase
//!           crossovers only below pi / tau, where the delays alone lag 180 degrees
//! Nyquist:  N = 2 sum over phase crossovers with |L| > 1 of (+1 if Im L rises through 0, else -1)
//! poles:    roots of den + num of L with e^(-s tau) as its (3, 3) Pade approximant
//! verdict:  unstable when N != 0 and a pole has Re > 0; stable when N = 0, no pole has Re >= 0,
//!           GM >= 6 dB and PM >= 30 deg; small margin otherwise (a disagreement included)
//! ```

use nalgebra::Complex;
use serde::ser::{Serialize, SerializeMap, Serializer};
use serde::Serialize as DeriveSerialize;

use crate::error::{check_finite, Result};
use crate::format::significant;
use crate::frequency::{crossings, linear_loop, phase_margin_deg, CrossingKind, LinearLoop};
use crate::linearize::OperatingPoint;
use crate::plant::ValveModel;
use crate::poly::{pade_delay, Poly, Rational};
use crate::scenario::{ControllerKind, Scenario};
use crate::sim::Sampling;

type C64 = Complex<f64>;

/// The order of the Pade approximant of the delays in the closed loop's characteristic polynomial.
pub const PADE_ORDER: usize = 3;

/// Below this gain margin (dB) a stable loop has a "small margin"; it is also the gain margin
/// the [`ValveRequirement`] asks for.
pub const SMALL_GAIN_MARGIN_DB: f64 = 6.0;

/// Below this phase margin (deg) a stable loop has a "small margin".
pub const SMALL_PHASE_MARGIN_DEG: f64 = 30.0;

/// The damping ratio of the second-order valve of the [`ValveRequirement`] when the scenario's
/// valve is not second order: a two-stage servo valve's (docs/model.md §11).
pub const DEFAULT_VALVE_DAMPING_RATIO: f64 = 0.7;

/// The valve bandwidths the [`ValveRequirement`] searches: from the first to the second (rad/s),
/// with this many log-spaced points per decade before the bisection.
pub const VALVE_SEARCH_RAD_PER_S: (f64, f64, usize) = (10.0, 1e7, 10);

/// The stable id of the warning for an unstable AMFC fast loop.
pub const AMFC_FAST_LOOP_UNSTABLE: &str = "amfc_fast_loop_unstable";

/// The stable id of the warning for an unstable PID loop.
pub const PID_LOOP_UNSTABLE: &str = "pid_loop_unstable";

/// The settings of [`LoopCheck::compute`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LoopCheckSettings {
    /// The operating point v* (m/s), finite; None: the command's nominal value (docs/model.md §9).
    pub velocity_m_per_s: Option<f64>,
}

impl LoopCheckSettings {
    /// Checks that v*, when given, is finite.
    pub fn validate(&self) -> Result<()> {
        if let Some(v) = self.velocity_m_per_s {
            check_finite("velocity_m_per_s", v)?;
        }
        Ok(())
    }
}

/// What the check concludes about one loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Stable with a gain margin >= 6 dB and a phase margin >= 30 degrees.
    Stable,
    /// Stable with a smaller margin, or the two stability tests disagree (at the edge).
    SmallMargin,
    /// Unstable by both tests: the linear loop's oscillation grows until the current limits
    /// hold it.
    Unstable,
}

impl Verdict {
    /// The short name in JSON: `stable`, `small_margin`, `unstable`.
    pub fn name(&self) -> &'static str {
        match self {
            Verdict::Stable => "stable",
            Verdict::SmallMargin => "small_margin",
            Verdict::Unstable => "unstable",
        }
    }

    /// The verdict as the report writes it.
    pub fn text(&self) -> &'static str {
        match self {
            Verdict::Stable => "stable",
            Verdict::SmallMargin => "small margin",
            Verdict::Unstable => "unstable: expect a limit cycle between the current limits",
        }
    }
}

/// The second-order valves (of the scenario's damping ratio, or 0.7) with which the loop, all
/// else unchanged, is stable with a gain margin of at least 6 dB ([`SMALL_GAIN_MARGIN_DB`]),
/// searched over [`VALVE_SEARCH_RAD_PER_S`] and refined by bisection.
#[derive(Debug, Clone, PartialEq, DeriveSerialize)]
pub struct ValveRequirement {
    /// The valve's damping ratio z_v.
    pub damping_ratio: f64,
    /// The gain margin asked for (dB).
    pub target_gain_margin_db: f64,
    /// The smallest w_v (rad/s) from which on every faster valve, and the ideal one, gives the
    /// target; None when the ideal valve or the fastest searched does not.
    pub natural_frequency_rad_per_s: Option<f64>,
    /// The bands [w_lo, w_hi] (rad/s) of w_v that give the target, ascending; the last ends at
    /// `inf` when every faster valve and the ideal one do too. A band's lower edge is the
    /// search's bottom when it starts there.
    pub passing_bands_rad_per_s: Vec<[f64; 2]>,
    /// When no valve gives the target: the best gain margin (dB) over the valves searched and
    /// the ideal valve (for an unstable loop, the negative gain change that would make it
    /// stable).
    pub best_gain_margin_db: Option<f64>,
    /// Where that best margin is: w_v (rad/s), `inf` for the ideal valve.
    pub best_natural_frequency_rad_per_s: Option<f64>,
}

/// The margins, poles and verdict of one loop.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopMargins {
    /// The gain margin (dB): for a stable loop the one closest to instability (the smallest
    /// |gain margin| over the phase crossovers, as docs/model.md §12); for an unstable loop
    /// -20 log10 of the largest |L| at a phase crossover (< 0: the gain change that would make
    /// it stable). None without a phase crossover.
    pub gain_margin_db: Option<f64>,
    /// Where L crosses the negative real axis for that gain margin (rad/s).
    pub phase_crossover_rad_per_s: Option<f64>,
    /// The phase margin (deg, in (-180, 180]) at the gain crossover with the smallest |margin|.
    pub phase_margin_deg: Option<f64>,
    /// Where |L| = 1 for that phase margin (rad/s).
    pub gain_crossover_rad_per_s: Option<f64>,
    /// N, the clockwise encirclements of -1 by L(j w) (the Nyquist criterion: the closed loop has
    /// N poles in the right half plane); None when the open loop itself is not stable.
    pub encirclements: Option<i32>,
    /// The real part (1/s) of the closed loop's rightmost pole (the delays as a Pade approximant);
    /// None when the roots could not be found to their check.
    pub rightmost_pole_re_per_s: Option<f64>,
    /// Its imaginary part (rad/s, >= 0 for a complex pair).
    pub rightmost_pole_im_rad_per_s: Option<f64>,
    /// How many closed-loop poles have Re >= 0.
    pub right_half_plane_poles: Option<usize>,
    /// The verdict.
    pub verdict: Verdict,
    /// Why the verdict is not plain: the two stability tests disagree, or one is missing.
    pub note: Option<String>,
    /// The valve that would give 6 dB.
    pub valve_for_6_db: ValveRequirement,
}

/// One loop's check, or why it does not exist.
// Two per check, made once per `amfc design`: boxing the margins would buy nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum LoopResult {
    /// The loop does not exist or cannot be linearised.
    Absent {
        /// Why.
        reason: String,
    },
    /// The loop's margins, poles and verdict.
    Checked(LoopMargins),
}

impl LoopResult {
    /// The margins, when the loop was checked.
    pub fn margins(&self) -> Option<&LoopMargins> {
        match self {
            LoopResult::Absent { .. } => None,
            LoopResult::Checked(m) => Some(m),
        }
    }

    /// The verdict, when the loop was checked.
    pub fn verdict(&self) -> Option<Verdict> {
        self.margins().map(|m| m.verdict)
    }
}

/// A warning of the loop check: its stable id ([`AMFC_FAST_LOOP_UNSTABLE`],
/// [`PID_LOOP_UNSTABLE`]) and its message (one line, naming the loop, the margin and the
/// valve that would do).
#[derive(Debug, Clone, PartialEq, Eq, DeriveSerialize)]
pub struct LoopWarning {
    /// The stable id.
    pub id: &'static str,
    /// The message.
    pub message: String,
}

impl std::fmt::Display for LoopWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

/// The loop check of a scenario (module documentation): the operating point, the delays, and
/// the AMFC's fast loop and the PID's loop. Its one serialisation is the `loop_check` key of
/// `amfc design --json` and of Python's `amfc.design()`.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopCheck {
    /// The operating point v*, P_l*, i*; None when it is unreachable (both loops then absent).
    pub operating_point: Option<OperatingPoint>,
    /// The controller period T (s).
    pub controller_period_s: f64,
    /// The hold's delay (s): T/2 with held sampling, 0 per stage.
    pub hold_delay_s: f64,
    /// The sensor delay D T (s).
    pub sensor_delay_s: f64,
    /// The order of the Pade approximant of the delays ([`PADE_ORDER`]).
    pub pade_order: usize,
    /// Phase crossovers are looked for below this frequency, pi / (hold + sensor delay)
    /// (rad/s); None without a delay.
    pub phase_crossover_limit_rad_per_s: Option<f64>,
    /// The AMFC's fast loop.
    pub amfc_fast_loop: LoopResult,
    /// The PID's loop.
    pub pid_loop: LoopResult,
}

/// An open loop L(s) = V(s) R(s) e^(-s tau): the valve, the rest (plant and controller) and the
/// delays, with the frequency below which its phase crossovers count.
#[derive(Debug, Clone)]
struct OpenLoop {
    valve: Rational,
    rest: Rational,
    delay_s: f64,
    phase_limit_rad_per_s: f64,
}

/// What the frequency response says about an open loop.
#[derive(Debug, Clone, Copy)]
struct FrequencyFacts {
    /// (gain margin dB, phase crossover rad/s), by the rule of [`LoopMargins::gain_margin_db`].
    gain: Option<(f64, f64)>,
    /// (phase margin deg, gain crossover rad/s).
    phase: Option<(f64, f64)>,
    /// Clockwise encirclements of -1.
    encirclements: i32,
}

/// What the closed loop's poles say.
#[derive(Debug, Clone, Copy)]
struct PoleFacts {
    rightmost: C64,
    right_half_plane: usize,
}

impl OpenLoop {
    /// L(j w).
    fn at(&self, w_rad_per_s: f64) -> C64 {
        let s = C64::new(0.0, w_rad_per_s);
        self.valve.eval(s) * self.rest.eval(s) * (-s * self.delay_s).exp()
    }

    /// The same loop with another valve.
    fn with_valve(&self, valve: Rational) -> OpenLoop {
        OpenLoop {
            valve,
            ..self.clone()
        }
    }

    /// Margins and encirclements from the crossings of the exact loop.
    fn frequency_facts(&self) -> FrequencyFacts {
        let mut phase = None::<(f64, f64)>;
        // (|L|, w, upward) at each crossing of the negative real axis below the limit.
        let mut negative = Vec::new();
        for c in crossings(|w| self.at(w)) {
            match c.kind {
                CrossingKind::Gain => {
                    let pm = phase_margin_deg(c.l);
                    if pm.is_finite() && phase.is_none_or(|(p, _)| pm.abs() < p.abs()) {
                        phase = Some((pm, c.w_rad_per_s));
                    }
                }
                CrossingKind::RealAxis { upward } => {
                    if c.l.re < 0.0 && c.w_rad_per_s < self.phase_limit_rad_per_s {
                        negative.push((c.l.norm(), c.w_rad_per_s, upward));
                    }
                }
            }
        }
        let encirclements: i32 = 2 * negative
            .iter()
            .filter(|(m, _, _)| *m > 1.0)
            .map(|(_, _, up)| if *up { 1 } else { -1 })
            .sum::<i32>();
        let db = |m: f64| -20.0 * m.log10();
        let gain = if encirclements == 0 {
            let mut best = None::<(f64, f64)>;
            for &(m, w, _) in &negative {
                let g = db(m);
                if g.is_finite() && best.is_none_or(|(b, _)| g.abs() < b.abs()) {
                    best = Some((g, w));
                }
            }
            best
        } else {
            negative
                .iter()
                .max_by(|a, b| a.0.total_cmp(&b.0))
                .map(|&(m, w, _)| (db(m), w))
                .filter(|(g, _)| g.is_finite())
        };
        FrequencyFacts {
            gain,
            phase,
            encirclements,
        }
    }

    /// The closed loop's poles with the delays as their Pade approximant.
    fn pole_facts(&self) -> Option<PoleFacts> {
        let l = self
            .valve
            .mul(&self.rest)
            .mul(&pade_delay(self.delay_s, PADE_ORDER));
        let poles = l.closed_loop_characteristic().roots()?;
        let rightmost = poles
            .iter()
            .copied()
            .max_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)))?;
        Some(PoleFacts {
            rightmost: C64::new(rightmost.re, rightmost.im.abs()),
            right_half_plane: poles.iter().filter(|p| p.re >= 0.0).count(),
        })
    }
}

/// The valve V(s) as a rational function.
fn valve_rational(valve: &ValveModel) -> Rational {
    match valve {
        ValveModel::Ideal => Rational::constant(1.0),
        ValveModel::FirstOrder(v) => {
            Rational::new(Poly::constant(1.0), Poly::new(vec![1.0, v.time_constant_s]))
        }
        ValveModel::SecondOrder(v) => {
            second_order_valve(v.natural_frequency_rad_per_s, v.damping_ratio)
        }
    }
}

/// w_v^2 / (s^2 + 2 z_v w_v s + w_v^2).
fn second_order_valve(w_v: f64, z_v: f64) -> Rational {
    Rational::new(
        Poly::constant(w_v * w_v),
        Poly::new(vec![w_v * w_v, 2.0 * z_v * w_v, 1.0]),
    )
}

/// G_p(s) = [1 0] (s I - A_p)^-1 B_p for the 2 x 2 pair of the linearisation.
fn plant_rational(lp: &LinearLoop) -> Rational {
    let (a, b) = (&lp.a_p, &lp.b_p);
    // adj(s I - A) = [[s - a22, a12], [a21, s - a11]]; det = s^2 - tr(A) s + det(A).
    let num = Poly::new(vec![-a[(1, 1)] * b[0] + a[(0, 1)] * b[1], b[0]]);
    let den = Poly::new(vec![
        a[(0, 0)] * a[(1, 1)] - a[(0, 1)] * a[(1, 0)],
        -(a[(0, 0)] + a[(1, 1)]),
        1.0,
    ]);
    Rational::new(num, den)
}

/// A(s) = s, or s / (tau_d s + 1).
fn acceleration_rational(lp: &LinearLoop) -> Rational {
    let den = match lp.differentiator_s {
        None => Poly::constant(1.0),
        Some(tau) => Poly::new(vec![1.0, tau]),
    };
    Rational::new(Poly::new(vec![0.0, 1.0]), den)
}

/// k (p12 + p22 A(s)).
fn amfc_rational(lp: &LinearLoop, (k, p12, p22): (f64, f64, f64)) -> Rational {
    let a = acceleration_rational(lp);
    let num = a
        .den
        .mul(&Poly::constant(k * p12))
        .add(&a.num.mul(&Poly::constant(k * p22)));
    Rational::new(num, a.den)
}

/// Kp + KI/s + Kd A(s) (without the 1/s when KI = 0).
fn pid_rational(lp: &LinearLoop) -> Rational {
    let a = acceleration_rational(lp);
    let pd = a
        .den
        .mul(&Poly::constant(lp.kp))
        .add(&a.num.mul(&Poly::constant(lp.kd)));
    if lp.ki == 0.0 {
        return Rational::new(pd, a.den);
    }
    let s = Poly::new(vec![0.0, 1.0]);
    let num = pd.mul(&s).add(&a.den.mul(&Poly::constant(lp.ki)));
    Rational::new(num, a.den.mul(&s))
}

/// One significant-digit style for the check's numbers: 4 digits, plain for 1e-4 <= |x| < 1e6.
fn g4(x: f64) -> String {
    significant(x, 4, -4..6)
}

impl LoopCheck {
    /// The check of `scenario` at the operating point of `settings` (module documentation).
    /// Errors only for invalid settings; a loop that does not exist or cannot be linearised is
    /// [`LoopResult::Absent`] with the reason.
    pub fn compute(scenario: &Scenario, settings: &LoopCheckSettings) -> Result<LoopCheck> {
        settings.validate()?;
        Ok(Self::compute_valid(scenario, settings))
    }

    /// [`LoopCheck::compute`] with settings already valid.
    pub(crate) fn compute_valid(scenario: &Scenario, settings: &LoopCheckSettings) -> LoopCheck {
        let Setup {
            mut check,
            amfc,
            pid,
            open_loop_stable,
            z_v,
        } = setup(scenario, settings);
        let checked = |l: Result<OpenLoop, String>| match l {
            Ok(l) => LoopResult::Checked(check_loop(&l, open_loop_stable, z_v)),
            Err(reason) => LoopResult::Absent { reason },
        };
        check.amfc_fast_loop = checked(amfc);
        check.pid_loop = checked(pid);
        check
    }

    /// The warnings of every loop whose verdict is [`Verdict::Unstable`], AMFC first.
    pub fn warnings(&self) -> Vec<LoopWarning> {
        self.warnings_for(&[ControllerKind::Amfc, ControllerKind::Pid])
    }

    /// The warnings of the unstable loops of the controllers in `kinds` (the AMFC's fast loop for
    /// `amfc`, the PID's loop for `pid`), AMFC first.
    pub fn warnings_for(&self, kinds: &[ControllerKind]) -> Vec<LoopWarning> {
        let v = self.operating_point.map(|p| p.velocity_m_per_s);
        [
            (ControllerKind::Amfc, &self.amfc_fast_loop),
            (ControllerKind::Pid, &self.pid_loop),
        ]
        .into_iter()
        .filter(|(kind, _)| kinds.contains(kind))
        .filter_map(|(kind, r)| r.margins().and_then(|m| warning(kind, v, m)))
        .collect()
    }

    /// The readable section `amfc design` prints after the design report.
    pub fn report_text(&self) -> String {
        let mut text = String::from("Loop check (docs/model.md §14)");
        if let Some(p) = self.operating_point {
            text.push_str(&format!(" at v* = {} m/s", g4(p.velocity_m_per_s)));
        }
        text.push_str(&format!(
            ": the hold as a delay of {} s, sensor delay {} s",
            g4(self.hold_delay_s),
            g4(self.sensor_delay_s)
        ));
        if let Some(w) = self.phase_crossover_limit_rad_per_s {
            text.push_str(&format!(", phase crossovers below {} rad/s", g4(w)));
        }
        text.push_str("\n\n");
        for (name, formula, result) in [
            (
                "AMFC fast loop",
                "V G_p k (p12 + p22 A) H e^(-sT/2)",
                &self.amfc_fast_loop,
            ),
            (
                "PID loop",
                "V G_p (Kp + KI/s + Kd A) H e^(-sT/2)",
                &self.pid_loop,
            ),
        ] {
            match result {
                LoopResult::Absent { reason } => {
                    text.push_str(&format!("  {name:<16}absent: {reason}\n"));
                }
                LoopResult::Checked(m) => {
                    text.push_str(&format!("  {name:<16}{formula}\n"));
                    let mut row = |label: &str, value: String| {
                        text.push_str(&format!("    {label:<16}{value}\n"));
                    };
                    row(
                        "gain margin",
                        match (m.gain_margin_db, m.phase_crossover_rad_per_s) {
                            (Some(g), Some(w)) => format!("{} dB at {} rad/s", g4(g), g4(w)),
                            _ => "none (no phase crossover)".into(),
                        },
                    );
                    row(
                        "phase margin",
                        match (m.phase_margin_deg, m.gain_crossover_rad_per_s) {
                            (Some(p), Some(w)) => format!("{} deg at {} rad/s", g4(p), g4(w)),
                            _ => "none (no gain crossover)".into(),
                        },
                    );
                    row(
                        "rightmost pole",
                        match (
                            m.rightmost_pole_re_per_s,
                            m.rightmost_pole_im_rad_per_s,
                            m.right_half_plane_poles,
                        ) {
                            (Some(re), Some(im), Some(n)) => format!(
                                "{} ({n} in the right half plane; Nyquist: {})",
                                pole_text(re, im),
                                m.encirclements.map_or("not applicable".into(), |n| format!(
                                    "{n} encirclements of -1"
                                ))
                            ),
                            _ => "not found".into(),
                        },
                    );
                    row("verdict", m.verdict.text().into());
                    if let Some(note) = &m.note {
                        row("note", note.clone());
                    }
                    row("for 6 dB", valve_text(&m.valve_for_6_db));
                }
            }
        }
        let warnings = self.warnings();
        if !warnings.is_empty() {
            text.push('\n');
            for w in warnings {
                text.push_str(&format!("warning: {w}\n"));
            }
        }
        text
    }
}

/// A pole as `re +- im j 1/s` (or `re 1/s` when real).
fn pole_text(re: f64, im: f64) -> String {
    if im > 0.0 {
        format!("{} +- {}j 1/s", g4(re), g4(im))
    } else {
        format!("{} 1/s", g4(re))
    }
}

/// The valve requirement in words.
fn valve_text(r: &ValveRequirement) -> String {
    let valve = format!("a second-order valve (z_v = {})", g4(r.damping_ratio));
    let target = format!("{} dB of gain margin", g4(r.target_gain_margin_db));
    let slower: Vec<String> = r
        .passing_bands_rad_per_s
        .iter()
        .filter(|b| b[1].is_finite())
        .map(|b| format!("{} to {} rad/s", g4(b[0]), g4(b[1])))
        .collect();
    match r.natural_frequency_rad_per_s {
        Some(w) if w <= VALVE_SEARCH_RAD_PER_S.0 => {
            format!("{valve} of any w_v from {} rad/s gives {target}", g4(w))
        }
        Some(w) if slower.is_empty() => {
            format!("{valve} needs w_v >= {} rad/s for {target}", g4(w))
        }
        Some(w) => format!(
            "{valve} needs w_v >= {} rad/s for {target} (w_v from {} gives it too)",
            g4(w),
            slower.join(" or ")
        ),
        None if !slower.is_empty() => format!(
            "{valve} gives {target} only for w_v from {}, no faster valve and not the ideal one",
            slower.join(" or ")
        ),
        None => {
            let best = match (r.best_gain_margin_db, r.best_natural_frequency_rad_per_s) {
                (Some(g), Some(w)) if w.is_infinite() => {
                    format!("; the best is {} dB, with the ideal valve", g4(g))
                }
                (Some(g), Some(w)) => {
                    format!("; the best is {} dB, at w_v = {} rad/s", g4(g), g4(w))
                }
                _ => String::new(),
            };
            format!(
                "no valve bandwidth from {} to {} rad/s, nor the ideal valve, gives {target} at these settings{best}",
                g4(VALVE_SEARCH_RAD_PER_S.0),
                g4(VALVE_SEARCH_RAD_PER_S.1)
            )
        }
    }
}

/// Why the AMFC's fast loop does not exist, if it does not: no design, the relay, no control.
fn amfc_absence(scenario: &Scenario) -> Option<String> {
    match scenario.design() {
        Err(e) => Some(format!("no AMFC design: {e}")),
        Ok(d) if d.theta.is_infinite() => {
            Some("theta = inf: the relay (eqn 27) has no linear region".into())
        }
        Ok(d) if d.xi_b >= d.w_m_rad_per_s.powi(2) => Some(format!(
            "xi_b = {} >= w_m^2 = {}: the min-max law gives u = 0, it has no linear region",
            g4(d.xi_b),
            g4(d.w_m_rad_per_s.powi(2))
        )),
        Ok(_) => None,
    }
}

/// Whether the loop is stable (by the Nyquist count when the open loop is stable, else by the
/// Pade loop's poles) and its gain margin.
fn stable_and_margin(l: &OpenLoop, open_loop_stable: bool) -> (Option<bool>, Option<f64>) {
    let f = l.frequency_facts();
    let stable = if open_loop_stable {
        Some(f.encirclements == 0)
    } else {
        l.pole_facts().map(|p| p.right_half_plane == 0)
    };
    (stable, f.gain.map(|g| g.0))
}

/// Stable with at least [`SMALL_GAIN_MARGIN_DB`] (no phase crossover: an infinite margin).
fn meets_target(l: &OpenLoop, open_loop_stable: bool) -> bool {
    let (stable, gm) = stable_and_margin(l, open_loop_stable);
    stable == Some(true) && gm.is_none_or(|g| g >= SMALL_GAIN_MARGIN_DB)
}

/// The [`ValveRequirement`] of `l` with second-order valves of damping `z_v`: every valve of the
/// log grid of [`VALVE_SEARCH_RAD_PER_S`] and the ideal one, then each edge between a passing
/// and a failing grid valve by bisection (to 1e-9 relative).
fn valve_requirement(l: &OpenLoop, open_loop_stable: bool, z_v: f64) -> ValveRequirement {
    let (lo, hi, per_decade) = VALVE_SEARCH_RAD_PER_S;
    let n = ((hi / lo).log10() * per_decade as f64).round() as usize;
    let grid: Vec<f64> = (0..=n)
        .map(|i| lo * 10f64.powf(i as f64 / per_decade as f64))
        .collect();
    let with = |w: f64| l.with_valve(second_order_valve(w, z_v));
    let passes = |w: f64| meets_target(&with(w), open_loop_stable);
    // The edge between a failing and a passing valve: the passing side.
    let edge = |mut fail: f64, mut pass: f64| {
        while (pass / fail - 1.0).abs() > 1e-9 {
            let mid = (fail * pass).sqrt();
            if passes(mid) {
                pass = mid;
            } else {
                fail = mid;
            }
        }
        pass
    };
    let ideal = l.with_valve(Rational::constant(1.0));
    let ideal_passes = meets_target(&ideal, open_loop_stable);
    let pass: Vec<bool> = grid.iter().map(|&w| passes(w)).collect();
    let mut bands = Vec::new();
    let mut i = 0;
    while i <= n {
        if !pass[i] {
            i += 1;
            continue;
        }
        let start = i;
        while i <= n && pass[i] {
            i += 1;
        }
        let end = i - 1;
        let w_lo = if start == 0 {
            grid[0]
        } else {
            edge(grid[start - 1], grid[start])
        };
        let w_hi = match (end == n, ideal_passes) {
            (true, true) => f64::INFINITY,
            (true, false) => grid[n],
            (false, _) => edge(grid[end + 1], grid[end]),
        };
        bands.push([w_lo, w_hi]);
    }
    let natural_frequency_rad_per_s = bands.last().filter(|b| b[1].is_infinite()).map(|b| b[0]);
    let mut best = None::<(f64, f64)>;
    if bands.is_empty() {
        let candidates = grid
            .iter()
            .map(|&w| (w, with(w)))
            .chain([(f64::INFINITY, ideal)]);
        for (w, loop_) in candidates {
            if let Some(g) = stable_and_margin(&loop_, open_loop_stable).1 {
                if best.is_none_or(|(b, _)| g > b) {
                    best = Some((g, w));
                }
            }
        }
    }
    ValveRequirement {
        damping_ratio: z_v,
        target_gain_margin_db: SMALL_GAIN_MARGIN_DB,
        natural_frequency_rad_per_s,
        passing_bands_rad_per_s: bands,
        best_gain_margin_db: best.map(|b| b.0),
        best_natural_frequency_rad_per_s: best.map(|b| b.1),
    }
}

/// The scenario's loops at the operating point, before they are checked: the check's header
/// (its loops still absent), each loop or why it is absent, whether the open loop is stable
/// and the damping ratio of the valves the requirement tries.
struct Setup {
    check: LoopCheck,
    amfc: std::result::Result<OpenLoop, String>,
    pid: std::result::Result<OpenLoop, String>,
    open_loop_stable: bool,
    z_v: f64,
}

/// The [`Setup`] of `scenario` at the operating point of `settings`.
fn setup(scenario: &Scenario, settings: &LoopCheckSettings) -> Setup {
    let timing = scenario.timing();
    let period = timing.controller_period_s();
    let hold = match timing.sampling {
        Sampling::Held => period / 2.0,
        Sampling::PerStage => 0.0,
    };
    let sensor_delay = scenario.sensor().delay_periods as f64 * period;
    let delay = hold + sensor_delay;
    let limit = if delay > 0.0 {
        std::f64::consts::PI / delay
    } else {
        f64::INFINITY
    };
    let absent = |reason: &str| LoopResult::Absent {
        reason: reason.into(),
    };
    let mut setup = Setup {
        check: LoopCheck {
            operating_point: None,
            controller_period_s: period,
            hold_delay_s: hold,
            sensor_delay_s: sensor_delay,
            pade_order: PADE_ORDER,
            phase_crossover_limit_rad_per_s: limit.is_finite().then_some(limit),
            amfc_fast_loop: absent("not checked"),
            pid_loop: absent("not checked"),
        },
        amfc: Err(String::new()),
        pid: Err(String::new()),
        open_loop_stable: false,
        z_v: DEFAULT_VALVE_DAMPING_RATIO,
    };
    let (lin, lp, _) = match linear_loop(scenario, settings.velocity_m_per_s) {
        Ok(x) => x,
        Err(e) => {
            let reason = format!("no linearisation: {e}");
            setup.amfc = Err(reason.clone());
            setup.pid = Err(reason);
            return setup;
        }
    };
    setup.check.operating_point = Some(lin.point);
    if let ValveModel::SecondOrder(v) = lp.valve {
        setup.z_v = v.damping_ratio;
    }
    // The Nyquist count needs an open loop without poles in the closed right half plane (the
    // PID's integrator, an exact zero, is the usual indentation); the valve's and the
    // differentiator's poles are stable by validation, so the plant decides.
    let plant = plant_rational(&lp);
    setup.open_loop_stable = plant
        .den
        .roots()
        .is_some_and(|p| p.iter().all(|p| p.re < 0.0));
    let build = |controller: Rational| OpenLoop {
        valve: valve_rational(&lp.valve),
        rest: plant.mul(&controller),
        delay_s: delay,
        phase_limit_rad_per_s: limit,
    };
    setup.amfc = match (amfc_absence(scenario), lp.amfc) {
        (Some(reason), _) => Err(reason),
        (None, Some(gains)) => Ok(build(amfc_rational(&lp, gains))),
        (None, None) => {
            Err("the AMFC's gain k = theta (w_m^2 - xi_b) is not finite and > 0".into())
        }
    };
    setup.pid = Ok(build(pid_rational(&lp)));
    setup
}

/// The warnings of [`LoopCheck::warnings_for`] for `scenario` at the command's nominal value,
/// computing only what they need: each loop's verdict, and the valve requirement of the
/// unstable ones ([`Scenario::loop_warnings`]).
pub(crate) fn scenario_warnings(scenario: &Scenario, kinds: &[ControllerKind]) -> Vec<LoopWarning> {
    let Setup {
        check,
        amfc,
        pid,
        open_loop_stable,
        z_v,
    } = setup(scenario, &LoopCheckSettings::default());
    let v = check.operating_point.map(|p| p.velocity_m_per_s);
    [(ControllerKind::Amfc, amfc), (ControllerKind::Pid, pid)]
        .into_iter()
        .filter(|(kind, _)| kinds.contains(kind))
        .filter_map(|(kind, l)| {
            let l = l.ok()?;
            (assess(&l, open_loop_stable).verdict == Verdict::Unstable)
                .then(|| warning(kind, v, &check_loop(&l, open_loop_stable, z_v)))
                .flatten()
        })
        .collect()
}

/// The warning of an unstable loop (None for any other verdict).
fn warning(kind: ControllerKind, v_m_per_s: Option<f64>, m: &LoopMargins) -> Option<LoopWarning> {
    if m.verdict != Verdict::Unstable {
        return None;
    }
    let (id, name) = match kind {
        ControllerKind::Pid => (PID_LOOP_UNSTABLE, "the PID's loop"),
        _ => (AMFC_FAST_LOOP_UNSTABLE, "the AMFC's fast loop"),
    };
    let at = v_m_per_s.map_or(String::new(), |v| format!(" at v* = {} m/s", g4(v)));
    let margin = match (m.gain_margin_db, m.phase_crossover_rad_per_s) {
        (Some(g), Some(w)) => format!("gain margin {} dB at {} rad/s", g4(g), g4(w)),
        _ => "no phase crossover".into(),
    };
    let pole = match (m.rightmost_pole_re_per_s, m.rightmost_pole_im_rad_per_s) {
        (Some(re), Some(im)) => format!(", rightmost pole {}", pole_text(re, im)),
        _ => String::new(),
    };
    Some(LoopWarning {
        id,
        message: format!(
            "{name} is unstable{at} ({margin}{pole}): expect a limit cycle between the current limits; {}",
            valve_text(&m.valve_for_6_db)
        ),
    })
}

/// What the two stability tests and the margins say about one loop.
struct Assessment {
    facts: FrequencyFacts,
    poles: Option<PoleFacts>,
    verdict: Verdict,
    note: Option<String>,
}

/// The verdict of one loop (module documentation), with a note when the two tests disagree or
/// one of them is missing.
fn assess(l: &OpenLoop, open_loop_stable: bool) -> Assessment {
    let facts = l.frequency_facts();
    let poles = l.pole_facts();
    let by_nyquist = open_loop_stable.then_some(facts.encirclements == 0);
    let by_poles = poles.map(|p| p.right_half_plane == 0);
    let margins_ok = facts.gain.is_none_or(|(g, _)| g >= SMALL_GAIN_MARGIN_DB)
        && facts.phase.is_none_or(|(p, _)| p >= SMALL_PHASE_MARGIN_DEG);
    let graded = |stable: bool| match (stable, margins_ok) {
        (false, _) => Verdict::Unstable,
        (true, true) => Verdict::Stable,
        (true, false) => Verdict::SmallMargin,
    };
    let says = |stable: bool| if stable { "stable" } else { "unstable" };
    let (verdict, note) = match (by_nyquist, by_poles) {
        (Some(a), Some(b)) if a == b => (graded(a), None),
        (Some(a), Some(b)) => (
            Verdict::SmallMargin,
            Some(format!(
                "the Nyquist count of the exact loop says {} and the Pade loop's poles say {}: the loop is at the edge of stability",
                says(a),
                says(b)
            )),
        ),
        (None, Some(b)) => (
            graded(b),
            Some("the open loop is not stable, so the verdict rests on the Pade loop's poles alone".into()),
        ),
        (Some(a), None) => (
            graded(a),
            Some("the closed loop's poles were not found, so the verdict rests on the Nyquist count alone".into()),
        ),
        (None, None) => (
            Verdict::SmallMargin,
            Some("neither the Nyquist count nor the poles could decide".into()),
        ),
    };
    Assessment {
        facts,
        poles,
        verdict,
        note,
    }
}

/// The margins, poles, verdict and valve requirement of one loop.
fn check_loop(l: &OpenLoop, open_loop_stable: bool, z_v: f64) -> LoopMargins {
    let Assessment {
        facts: f,
        poles,
        verdict,
        note,
    } = assess(l, open_loop_stable);
    LoopMargins {
        gain_margin_db: f.gain.map(|g| g.0),
        phase_crossover_rad_per_s: f.gain.map(|g| g.1),
        phase_margin_deg: f.phase.map(|p| p.0),
        gain_crossover_rad_per_s: f.phase.map(|p| p.1),
        encirclements: open_loop_stable.then_some(f.encirclements),
        rightmost_pole_re_per_s: poles.map(|p| p.rightmost.re),
        rightmost_pole_im_rad_per_s: poles.map(|p| p.rightmost.im),
        right_half_plane_poles: poles.map(|p| p.right_half_plane),
        verdict,
        note,
        valve_for_6_db: valve_requirement(l, open_loop_stable, z_v),
    }
}

impl Serialize for Verdict {
    fn serialize<S: Serializer>(&self, serializer: S) -> std::result::Result<S::Ok, S::Error> {
        serializer.serialize_str(self.name())
    }
}

impl Serialize for LoopResult {
    fn serialize<S: Serializer>(&self, serializer: S) -> std::result::Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(None)?;
        match self {
            LoopResult::Absent { reason } => {
                map.serialize_entry("exists", &false)?;
                map.serialize_entry("reason", reason)?;
            }
            LoopResult::Checked(m) => {
                map.serialize_entry("exists", &true)?;
                map.serialize_entry("gain_margin_db", &m.gain_margin_db)?;
                map.serialize_entry("phase_crossover_rad_per_s", &m.phase_crossover_rad_per_s)?;
                map.serialize_entry("phase_margin_deg", &m.phase_margin_deg)?;
                map.serialize_entry("gain_crossover_rad_per_s", &m.gain_crossover_rad_per_s)?;
                map.serialize_entry("encirclements", &m.encirclements)?;
                map.serialize_entry("rightmost_pole_re_per_s", &m.rightmost_pole_re_per_s)?;
                map.serialize_entry(
                    "rightmost_pole_im_rad_per_s",
                    &m.rightmost_pole_im_rad_per_s,
                )?;
                map.serialize_entry("right_half_plane_poles", &m.right_half_plane_poles)?;
                map.serialize_entry("verdict", &m.verdict)?;
                map.serialize_entry("verdict_text", m.verdict.text())?;
                map.serialize_entry("note", &m.note)?;
                map.serialize_entry("valve_for_6_db", &m.valve_for_6_db)?;
            }
        }
        map.end()
    }
}

impl Serialize for LoopCheck {
    fn serialize<S: Serializer>(&self, serializer: S) -> std::result::Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(None)?;
        map.serialize_entry("operating_point", &self.operating_point)?;
        map.serialize_entry("controller_period_s", &self.controller_period_s)?;
        map.serialize_entry("hold_delay_s", &self.hold_delay_s)?;
        map.serialize_entry("sensor_delay_s", &self.sensor_delay_s)?;
        map.serialize_entry("pade_order", &self.pade_order)?;
        map.serialize_entry(
            "phase_crossover_limit_rad_per_s",
            &self.phase_crossover_limit_rad_per_s,
        )?;
        map.serialize_entry("amfc_fast_loop", &self.amfc_fast_loop)?;
        map.serialize_entry("pid_loop", &self.pid_loop)?;
        map.serialize_entry("warnings", &self.warnings())?;
        map.end()
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact results (0, None, given values) are compared exactly
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    use crate::testing::fig4a as scenario;

    /// L(s) = K e^(-s tau) / s: |L| = K / w, arg L = -90 deg - w tau.
    fn integrator_with_delay(k: f64, tau_s: f64) -> OpenLoop {
        OpenLoop {
            valve: Rational::constant(1.0),
            rest: Rational::new(Poly::constant(k), Poly::new(vec![0.0, 1.0])),
            delay_s: tau_s,
            phase_limit_rad_per_s: std::f64::consts::PI / tau_s,
        }
    }

    /// The root of s + K e^(-s tau) = 0 (the exact closed loop) that Newton's method reaches from s0.
    fn exact_root(k: f64, tau: f64, mut s: C64) -> C64 {
        for _ in 0..60 {
            let e = (-s * tau).exp();
            s -= (s + e * k) / (C64::from(1.0) - e * (k * tau));
        }
        s
    }

    #[test]
    fn an_integrator_with_a_delay_has_its_margins_in_closed_form() {
        // Phase crossover where w tau = pi/2: |L| = 2 K tau / pi. Gain crossover at w = K:
        // PM = 90 deg - K tau.
        let (k, tau) = (100.0, 1e-3);
        let m = check_loop(&integrator_with_delay(k, tau), true, 0.7);
        let w_pc = std::f64::consts::PI / (2.0 * tau);
        assert_relative_eq!(
            m.gain_margin_db.unwrap(),
            -20.0 * (2.0 * k * tau / std::f64::consts::PI).log10(),
            epsilon = 1e-9
        );
        assert_relative_eq!(
            m.phase_crossover_rad_per_s.unwrap(),
            w_pc,
            max_relative = 1e-12
        );
        assert_relative_eq!(
            m.phase_margin_deg.unwrap(),
            90.0 - (k * tau).to_degrees(),
            epsilon = 1e-9
        );
        assert_relative_eq!(m.gain_crossover_rad_per_s.unwrap(), k, max_relative = 1e-12);
        assert_eq!(m.encirclements, Some(0));
        assert_eq!(m.right_half_plane_poles, Some(0));
        assert_eq!(m.verdict, Verdict::Stable);
        // The Pade loop's rightmost pole against the exact root of s + K e^(-s tau) = 0 (real,
        // |s tau| ~ 0.11, where the approximant is good to ~1e-12).
        let re = m.rightmost_pole_re_per_s.unwrap();
        assert_eq!(m.rightmost_pole_im_rad_per_s, Some(0.0));
        let exact = exact_root(k, tau, C64::from(re));
        assert_relative_eq!(re, exact.re, max_relative = 1e-9);
        assert!(
            exact.im.abs() < 1e-9 && (-112.0..-111.0).contains(&re),
            "{re}"
        );

        // K tau = 2 > pi/2: unstable, one pair of right-half-plane poles, N = 2, and the gain
        // margin the reduction that would stabilise it, -20 log10(2 K tau / pi) < 0.
        let (k, tau) = (2000.0, 1e-3);
        let m = check_loop(&integrator_with_delay(k, tau), true, 0.7);
        assert_relative_eq!(
            m.gain_margin_db.unwrap(),
            -20.0 * (4.0 / std::f64::consts::PI).log10(),
            epsilon = 1e-9
        );
        assert_eq!(m.encirclements, Some(2));
        assert_eq!(m.right_half_plane_poles, Some(2));
        assert_eq!(m.verdict, Verdict::Unstable);
        assert!(m.note.is_none());
        let pole = C64::new(
            m.rightmost_pole_re_per_s.unwrap(),
            m.rightmost_pole_im_rad_per_s.unwrap(),
        );
        let exact = exact_root(k, tau, pole);
        assert!(exact.re > 0.0, "{exact}");
        assert!(
            (pole - exact).norm() < 5e-4 * exact.norm(),
            "{pole} vs {exact}"
        );

        // K tau = 10: the crossings at w tau = 5 pi / 2, 9 pi / 2, ... are the delay's own,
        // beyond pi / tau; only the first (|L| = 20 / pi) counts, so N = 2.
        let m = check_loop(&integrator_with_delay(1e4, 1e-3), true, 0.7);
        assert_eq!(m.encirclements, Some(2));
        assert!(m.phase_crossover_rad_per_s.unwrap() < std::f64::consts::PI / 1e-3);
        assert_relative_eq!(
            m.gain_margin_db.unwrap(),
            -20.0 * (20.0 / std::f64::consts::PI).log10(),
            epsilon = 1e-9
        );
    }

    #[test]
    fn the_loops_polynomials_are_the_closed_forms_of_the_bode_loop() {
        // A second-order valve, a differentiated acceleration and a sensor delay: L of the check
        // is §12's PID open loop times the hold e^(-j w T/2), and the AMFC's likewise.
        let s = scenario(&[
            "valve.model=\"second_order\"",
            "valve.natural_frequency_rad_per_s=900",
            "valve.damping_ratio=0.6",
            "sensor.acceleration=\"differentiate\"",
            "sensor.differentiator_time_constant_s=5e-4",
            "sensor.delay_s=1e-4",
        ]);
        let setup = setup(&s, &LoopCheckSettings::default());
        let (_, lp, _) = linear_loop(&s, None).unwrap();
        let (k, p12, p22) = lp.amfc.unwrap();
        let hold = 25e-6;
        assert_relative_eq!(setup.check.hold_delay_s, hold, max_relative = 1e-12);
        assert_relative_eq!(setup.check.sensor_delay_s, 1e-4, max_relative = 1e-12);
        let (amfc, pid) = (setup.amfc.unwrap(), setup.pid.unwrap());
        for w in [0.3, 10.0, 182.0, 900.0, 5e3, 6e4] {
            let jw = C64::new(0.0, w);
            let h = (-jw * hold).exp();
            let pid_bode = lp.pid_open_loop(jw) * h;
            assert!(
                (pid.at(w) - pid_bode).norm() <= 1e-12 * pid_bode.norm(),
                "w = {w}"
            );
            let amfc_bode = lp.plant(jw) * k * (lp.acceleration(jw) * p22 + p12) * lp.delay(jw) * h;
            assert!(
                (amfc.at(w) - amfc_bode).norm() <= 1e-12 * amfc_bode.norm(),
                "w = {w}"
            );
        }
    }

    #[test]
    fn the_paper_loop_is_stable_and_its_pid_has_a_small_margin() {
        let c = scenario(&[]).loop_check();
        let amfc = c.amfc_fast_loop.margins().unwrap();
        assert_eq!(amfc.verdict, Verdict::Stable);
        // Ideal valve: -90 deg at high frequency, so the hold alone makes the phase crossover,
        // at w T/2 = pi/2 nearly (w = 6.3e4 rad/s), some 21 dB below |L| = 1.
        assert!((21.0..22.5).contains(&amfc.gain_margin_db.unwrap()));
        assert_relative_eq!(
            amfc.phase_crossover_rad_per_s.unwrap(),
            6.44e4,
            max_relative = 0.01
        );
        // The PID: §12's 23.5 deg without the hold, about 9 deg less with it, at ~1 kHz.
        let pid = c.pid_loop.margins().unwrap();
        assert_eq!(pid.verdict, Verdict::SmallMargin);
        let pm = pid.phase_margin_deg.unwrap();
        let wc = pid.gain_crossover_rad_per_s.unwrap();
        let bode = crate::frequency::frequency_response(&scenario(&[]), &Default::default())
            .unwrap()
            .margins;
        assert_relative_eq!(bode.phase_margin_deg.unwrap(), 23.5, epsilon = 0.05);
        assert_relative_eq!(
            pm,
            bode.phase_margin_deg.unwrap() - (wc * 25e-6).to_degrees(),
            epsilon = 1e-6
        );
        assert!(c.warnings().is_empty());
        assert_eq!(
            c.phase_crossover_limit_rad_per_s,
            Some(std::f64::consts::PI / 25e-6)
        );
    }

    #[test]
    fn a_628_rad_per_s_valve_at_no_load_makes_the_fast_loop_unstable() {
        // The numbers checked outside the project (docs/model.md §14): -23.1 dB at C = 0,
        // -0.05 at 2.45e6, +9.6 at 4.9e6, +20.4 at 9.8e6; at C = 0 -55.6 dB at 300 rad/s,
        // -11.0 at 1500 and +0.02 at 5000.
        let valve = |w: f64, c: f64| {
            scenario(&[
                "valve.model=\"second_order\"",
                &format!("valve.natural_frequency_rad_per_s={w}"),
                "valve.damping_ratio=0.7",
                &format!("load.coefficient={c}"),
            ])
        };
        for (w, c, gm) in [
            (628.0, 0.0, -23.1),
            (628.0, 2.45e6, -0.05),
            (628.0, 4.9e6, 9.6),
            (628.0, 9.8e6, 20.4),
            (300.0, 0.0, -55.6),
            (1500.0, 0.0, -11.0),
            (5000.0, 0.0, 0.02),
        ] {
            let check = valve(w, c).loop_check();
            let m = check.amfc_fast_loop.margins().unwrap();
            let got = m.gain_margin_db.unwrap();
            assert!(
                (got - gm).abs() < 0.05,
                "w_v {w}, C {c}: {got} dB, outside {gm}"
            );
            // The Nyquist count and the poles agree away from the boundary.
            assert_eq!(m.verdict == Verdict::Unstable, gm < 0.0, "w_v {w}, C {c}");
            assert!(m.note.is_none(), "{:?}", m.note);
        }
        let s = valve(628.0, 0.0);
        let check = s.loop_check();
        let ids: Vec<&str> = check.warnings().iter().map(|w| w.id).collect();
        assert_eq!(ids, [AMFC_FAST_LOOP_UNSTABLE, PID_LOOP_UNSTABLE]);
        let kinds = [ControllerKind::Amfc, ControllerKind::Pid];
        assert_eq!(s.loop_warnings(&kinds), check.warnings_for(&kinds));
        assert_eq!(
            s.loop_warnings(&[ControllerKind::Pid])
                .iter()
                .map(|w| w.id)
                .collect::<Vec<_>>(),
            [PID_LOOP_UNSTABLE]
        );
        assert!(s.loop_warnings(&[ControllerKind::Hgmfc]).is_empty());
        let m = check.amfc_fast_loop.margins().unwrap();
        assert_eq!(m.encirclements, Some(2));
        assert_eq!(m.right_half_plane_poles, Some(2));
        // The valve that gives 6 dB: at it, 6 dB; a little slower, less.
        let w6 = m.valve_for_6_db.natural_frequency_rad_per_s.unwrap();
        assert!((5000.0..20000.0).contains(&w6), "{w6}");
        let at = |w: f64| {
            valve(w, 0.0)
                .loop_check()
                .amfc_fast_loop
                .margins()
                .unwrap()
                .gain_margin_db
                .unwrap()
        };
        assert_relative_eq!(at(w6), SMALL_GAIN_MARGIN_DB, epsilon = 1e-6);
        assert!(at(0.999 * w6) < SMALL_GAIN_MARGIN_DB);
        let message = &check.warnings()[0].message;
        assert!(
            message.starts_with(
                "the AMFC's fast loop is unstable at v* = 0.015 m/s (gain margin -23.1"
            ) && message.contains("expect a limit cycle between the current limits")
                && message.contains("needs w_v >= "),
            "{message}"
        );
    }

    #[test]
    fn the_valve_requirement_lists_every_band_that_passes() {
        // At Fig. 4(a) the gain margin dips just below 6 dB for w_v near 3000 rad/s: faster
        // valves pass, and so do those from about 134 rad/s to about 2250.
        let c = scenario(&[]).loop_check();
        let r = &c.amfc_fast_loop.margins().unwrap().valve_for_6_db;
        let bands = &r.passing_bands_rad_per_s;
        assert_eq!(bands.len(), 2, "{bands:?}");
        assert!(bands[1][1].is_infinite());
        assert_eq!(r.natural_frequency_rad_per_s, Some(bands[1][0]));
        for w in [bands[0][0], bands[0][1], bands[1][0]] {
            let g = scenario(&[
                "valve.model=\"second_order\"",
                &format!("valve.natural_frequency_rad_per_s={w}"),
                "valve.damping_ratio=0.7",
            ])
            .loop_check()
            .amfc_fast_loop
            .margins()
            .unwrap()
            .gain_margin_db
            .unwrap();
            assert_relative_eq!(g, SMALL_GAIN_MARGIN_DB, epsilon = 1e-6);
        }
        assert!(r.best_gain_margin_db.is_none());
        // The paper's PID at C = 0 fails with every valve: the best margin is reported instead.
        let c = scenario(&["load.coefficient=0"]).loop_check();
        let r = &c.pid_loop.margins().unwrap().valve_for_6_db;
        assert!(r.passing_bands_rad_per_s.is_empty() && r.natural_frequency_rad_per_s.is_none());
        assert!(r.best_gain_margin_db.unwrap() < SMALL_GAIN_MARGIN_DB);
        assert!(r.best_natural_frequency_rad_per_s.is_some());
        assert!(valve_text(r).starts_with("no valve bandwidth from 10 to 1e7 rad/s"));
    }

    #[test]
    fn a_loop_that_does_not_exist_is_absent_with_the_reason() {
        let relay = scenario(&["amfc.theta=inf"]).loop_check();
        match &relay.amfc_fast_loop {
            LoopResult::Absent { reason } => {
                assert!(reason.starts_with("theta = inf: the relay"), "{reason}")
            }
            other => panic!("{other:?}"),
        }
        assert!(relay.pid_loop.margins().is_some());
        let no_control = scenario(&["amfc.xi_b=3e4"]).loop_check();
        assert!(matches!(&no_control.amfc_fast_loop,
            LoopResult::Absent { reason } if reason.starts_with("xi_b = 30000 >= w_m^2 = 27370: ")));
        // A command the servo cannot hold: no operating point, both loops absent, and the
        // design report still exists.
        let s = scenario(&["reference.velocity_m_per_s=0.05"]);
        let c = s.loop_check();
        assert!(c.operating_point.is_none());
        for r in [&c.amfc_fast_loop, &c.pid_loop] {
            assert!(matches!(r, LoopResult::Absent { reason }
                if reason.starts_with("no linearisation: operating point v* = 0.05 m/s is unreachable")));
        }
        assert!(s.design_report().is_ok());
        assert!(c.report_text().contains("absent: no linearisation"));
    }

    #[test]
    fn per_stage_sampling_has_no_hold_and_no_phase_crossover() {
        let c = scenario(&["simulation.sampling=\"per_stage\""]).loop_check();
        assert_eq!(c.hold_delay_s, 0.0);
        assert_eq!(c.phase_crossover_limit_rad_per_s, None);
        let amfc = c.amfc_fast_loop.margins().unwrap();
        // -90 deg at high frequency and no delay: the phase never reaches -180.
        assert_eq!(amfc.gain_margin_db, None);
        assert_eq!(amfc.phase_crossover_rad_per_s, None);
        assert_eq!(amfc.verdict, Verdict::Stable);
        // The PID's margins are then §12's exactly (the same grid and bisection).
        let bode = crate::frequency::frequency_response(
            &scenario(&["simulation.sampling=\"per_stage\""]),
            &Default::default(),
        )
        .unwrap()
        .margins;
        let pid = c.pid_loop.margins().unwrap();
        assert_relative_eq!(
            pid.phase_margin_deg.unwrap(),
            bode.phase_margin_deg.unwrap(),
            epsilon = 1e-12
        );
        assert_eq!(pid.gain_margin_db, None);
        assert_eq!(bode.gain_margin_db, None);
    }

    #[test]
    fn the_serialisation_has_no_nan_and_says_what_is_absent() {
        for sets in [
            vec![],
            vec!["amfc.theta=inf"],
            vec!["reference.velocity_m_per_s=0.05"],
            vec![
                "load.coefficient=0",
                "valve.model=\"first_order\"",
                "valve.time_constant_s=2e-3",
            ],
        ] {
            let c = scenario(&sets).loop_check();
            let json = crate::json::to_string(&c).unwrap();
            assert!(!json.to_lowercase().contains("nan"), "{json}");
            let v: serde_json::Value = serde_json::from_str(&json).unwrap();
            for key in ["amfc_fast_loop", "pid_loop"] {
                let exists = v[key]["exists"].as_bool().unwrap();
                assert_eq!(exists, v[key].get("reason").is_none(), "{sets:?} {key}");
            }
            assert!(v["warnings"].is_array());
        }
        let json = crate::json::to_string(&scenario(&[]).loop_check()).unwrap();
        let v: serde_json::Value = serde_json::from_str(&json).unwrap();
        assert_eq!(v["amfc_fast_loop"]["verdict"], "stable");
        assert_eq!(v["pid_loop"]["verdict"], "small_margin");
        assert_eq!(v["pid_loop"]["verdict_text"], "small margin");
        assert_eq!(v["pade_order"], 3);
    }

    #[test]
    fn settings_are_validated() {
        let s = scenario(&[]);
        let bad = LoopCheckSettings {
            velocity_m_per_s: Some(f64::NAN),
        };
        assert_eq!(
            LoopCheck::compute(&s, &bad).unwrap_err().to_string(),
            "velocity_m_per_s must be finite (got NaN)"
        );
        let at = LoopCheck::compute(
            &s,
            &LoopCheckSettings {
                velocity_m_per_s: Some(0.01),
            },
        )
        .unwrap();
        assert_eq!(at.operating_point.unwrap().velocity_m_per_s, 0.01);
    }
}
