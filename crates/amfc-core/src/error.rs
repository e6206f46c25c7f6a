//! The crate's one error type, [`Error`].
//!
//! Variants carry numbers and dotted field names, not prose, so that the CLI and the Python module
//! print the same message and Python can map each variant to its exception.

/// Everything that can go wrong in amfc-core.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
#[allow(clippy::float_cmp)]
pub enum Error {
    /// A value is outside the range the physics or the numerics allow.
    #[error("{field} must be {bound} (got {})", Num(*.value))]
    OutOfRange {
        /// Dotted path of the offending value, as in a scenario file (`plant.mass_kg`).
        field: String,
        /// The bound it violates, written as a comparison (`> 0`, `finite`).
        bound: String,
        /// The value that was given.
        value: f64,
    },
    /// A key's value makes something impossible (an AMFC design, a positive definite Q); the
    /// message says what and why, naming the other values involved.
    #[error("{field} = {} {message}", Num(*.value))]
    Culprit {
        /// Dotted path of the value to blame, as in a scenario file (`plant.bulk_modulus_pa`).
        field: String,
        /// Its value.
        value: f64,
        /// What it makes impossible, and how (follows `field = value`).
        message: String,
    },
    /// Two values that must agree do not (e.g. duration / dt is not a whole number).
    #[error("{field}: {message}")]
    Inconsistent {
        /// Dotted path of the value that was checked last.
        field: String,
        /// What is inconsistent, with the numbers.
        message: String,
    },
    /// A scenario text could not be parsed: a TOML syntax error (with its line and column), or an
    /// unknown, missing or mistyped key (with its dotted path).
    #[error("{}{message}", location(*.line, *.column))]
    Parse {
        /// 1-based line of a syntax error, when known.
        line: Option<usize>,
        /// 1-based column of a syntax error, when known.
        column: Option<usize>,
        /// What is wrong.
        message: String,
    },
    /// A matrix that must be Hurwitz (every eigenvalue with negative real part) is not.
    #[error("{what} is not Hurwitz: max real part of eigenvalues is {} (must be < 0)", Num(*.max_re))]
    NotHurwitz {
        /// Which matrix (`A_m`, `A`).
        what: String,
        /// Largest real part among its eigenvalues (1/s).
        max_re: f64,
    },
    /// A matrix argument has the wrong shape.
    #[error("{what} must be {expected} (got {found})")]
    Shape {
        /// Which argument.
        what: String,
        /// The expected shape, as `n x n`.
        expected: String,
        /// The shape found.
        found: String,
    },
    /// The linear system of a Lyapunov equation is singular to working precision.
    #[error("Lyapunov equation is singular: A has eigenvalues lambda_i + lambda_j = 0 (smallest pivot {pivot})")]
    SingularLyapunov {
        /// Smallest pivot found in the elimination, relative to the largest.
        pivot: f64,
    },
    /// A discrete algebraic Riccati equation ([`crate::dare::dare`]) has no stabilizing
    /// solution that double precision can give.
    #[error(
        "the discrete Riccati equation has no stabilizing solution to working precision (relative residual {}, closed-loop spectral radius {}, must be < 1)",
        Num(*.residual), Num(*.spectral_radius)
    )]
    Riccati {
        /// The relative residual of the best X found (infinite where it broke down).
        residual: f64,
        /// The spectral radius of the closed loop A - B K it gives (NaN where there is none).
        spectral_radius: f64,
    },
    /// No steady state of the plant gives the requested velocity within its limits.
    #[error("{}", unreachable_message(*.velocity_m_per_s, *.current_ma, *.current_limit_ma, *.pressure_pa, *.supply_pressure_pa, *.max_velocity_m_per_s))]
    UnreachableOperatingPoint {
        /// The requested velocity (m/s).
        velocity_m_per_s: f64,
        /// The current it would need (mA); NaN when no current can hold it.
        current_ma: f64,
        /// The valve's current limit (mA).
        current_limit_ma: f64,
        /// The load pressure it would need (Pa).
        pressure_pa: f64,
        /// The supply pressure (Pa).
        supply_pressure_pa: f64,
        /// The largest steady speed the supply can drive with the current at its limit against
        /// the load (m/s), [`crate::linearize::max_steady_velocity_m_per_s`].
        max_velocity_m_per_s: f64,
    },
    /// The simulated state became NaN or infinite.
    #[error("simulation state became non-finite at t = {} s ({what}); try a smaller simulation.dt_s", Num(*.t_s))]
    NonFinite {
        /// Time of the step whose result is non-finite (s).
        t_s: f64,
        /// Which state variable.
        what: String,
    },
    /// The reference model the controller follows (its own, or the scenario's beside it)
    /// became NaN or infinite: its RK4 step at dt is unstable, and the run follows nothing.
    #[error(
        "the reference model became non-finite at t = {} s ({what}): RK4 keeps it stable only while its fastest rate x simulation.dt_s stays below about 2.7, here {} 1/s x {} s = {}; lower simulation.dt_s or model.natural_frequency_rad_per_s",
        Num(*.t_s), crate::format::significant(*.fastest_rate_per_s, 5, -4..6), Num(*.dt_s), crate::format::significant(*.fastest_rate_per_s * *.dt_s, 3, -4..6)
    )]
    ModelNonFinite {
        /// Time of the step whose result is non-finite (s).
        t_s: f64,
        /// Which of the model's states.
        what: String,
        /// The magnitude of the model's fastest eigenvalue (1/s).
        fastest_rate_per_s: f64,
        /// The run's time step (s).
        dt_s: f64,
    },
    /// The simulated state left any physically meaningful range (a numerical blow-up).
    #[error("{}", diverged_message(*.t_s, what, *.value, *.limit, *.suggested_dt_s, *.dt_s, culprit.as_ref()))]
    Diverged {
        /// Time of the step (s).
        t_s: f64,
        /// Which state variable.
        what: String,
        /// Its value.
        value: f64,
        /// The limit it crossed.
        limit: f64,
        /// A time step that keeps RK4 stable on the linearised plant (s).
        suggested_dt_s: f64,
        /// The time step of the run (s). A suggestion more than 1e9 times finer
        /// cannot be met (a run takes at most 1e9 steps), and the message says what to change
        /// instead of the step.
        dt_s: f64,
        /// The plant value farthest outside its typical range, if any (dotted key, value):
        /// what the message blames when no time step can help.
        culprit: Option<(String, f64)>,
    },
    /// The run diverged under a force on the piston beyond the most the actuator can produce,
    /// A Ps: the piston is driven back whatever the current, and no time step helps.
    #[error(
        "simulation diverged at t = {} s ({what} = {}, beyond {}): the external force reaches {} N (load.external_force), beyond A Ps = {} N, the most the actuator can push with (plant.piston_area_m2 x plant.supply_pressure_pa); no time step helps: lower the force, or raise the piston area or the supply pressure",
        Num(*.t_s), Num(*.value), Num(*.limit), crate::format::significant(*.force_n, 5, -4..6), crate::format::significant(*.capacity_n, 5, -4..6)
    )]
    Overpowered {
        /// Time of the step (s).
        t_s: f64,
        /// Which state variable.
        what: String,
        /// Its value (NaN when it is not a number).
        value: f64,
        /// The limit it crossed.
        limit: f64,
        /// The largest magnitude of the external force (N).
        force_n: f64,
        /// A Ps (N).
        capacity_n: f64,
    },
    /// An observer (a writer at the edge) failed; the run stops.
    #[error("{0}")]
    Observer(String),
    /// A sampled controller gave a current that is not a finite number.
    #[error("the controller's output at t = {} s is not a finite current (got {})", Num(*.t_s), Num(*.value))]
    ControllerOutput {
        /// Time of the sample (s).
        t_s: f64,
        /// What it returned.
        value: f64,
    },
    /// A sampled controller failed (a user's controller raised an error); the run is abandoned.
    #[error("the controller failed at t = {} s: {message}", Num(*.t_s))]
    ControllerFailed {
        /// Time of the sample (s).
        t_s: f64,
        /// What went wrong.
        message: String,
    },
    /// A PID tuning in which no trial ran to the end: there is no finite ISE to minimise.
    #[error("the PID tuning failed: none of its {evaluations} trials ran to the end (the first failed: {first_failure})")]
    TuningFailed {
        /// Trials run.
        evaluations: usize,
        /// Why the first trial failed (its error message).
        first_failure: String,
    },
    /// The run was interrupted by the user.
    #[error("interrupted at t = {} s", Num(*.t_s))]
    Interrupted {
        /// Time reached (s).
        t_s: f64,
    },
    /// An environment variable amfc reads has a value it cannot use (`AMFC_SIMD`, the lane
    /// engine's instruction set).
    #[error("{variable}={value:?}: {message}")]
    Environment {
        /// The variable's name.
        variable: String,
        /// Its value.
        value: String,
        /// Why it cannot be used, and what can.
        message: String,
    },
}

impl Error {
    /// Shorthand for [`Error::OutOfRange`].
    pub fn out_of_range(field: impl Into<String>, bound: impl Into<String>, value: f64) -> Self {
        Error::OutOfRange {
            field: field.into(),
            bound: bound.into(),
            value,
        }
    }

    /// A parse error without a location.
    pub fn parse(message: impl Into<String>) -> Self {
        Error::Parse {
            line: None,
            column: None,
            message: message.into(),
        }
    }

    /// True for errors caused by the input (a scenario or an argument), false for failed runs.
    pub fn is_input_error(&self) -> bool {
        !matches!(
            self,
            Error::NonFinite { .. }
                | Error::ModelNonFinite { .. }
                | Error::Diverged { .. }
                | Error::Overpowered { .. }
                | Error::ControllerOutput { .. }
                | Error::ControllerFailed { .. }
                | Error::TuningFailed { .. }
                | Error::Observer(_)
                | Error::Interrupted { .. }
        )
    }
}

/// A controller parameter out of range, named as in a scenario file.
impl From<amfc_control::ParamError> for Error {
    fn from(e: amfc_control::ParamError) -> Self {
        Error::out_of_range(e.field, e.bound, e.value)
    }
}

/// The message of [`Error::UnreachableOperatingPoint`]: what the velocity would need, and the
/// largest steady velocity the supply can drive.
fn unreachable_message(
    v: f64,
    current_ma: f64,
    current_limit_ma: f64,
    pressure_pa: f64,
    supply_pressure_pa: f64,
    max_velocity_m_per_s: f64,
) -> String {
    let g5 = |x: f64| crate::format::significant(x, 5, -4..6);
    let need = if current_ma.is_nan() {
        format!(
            "it needs a load pressure P_l* = {} Pa, beyond the supply",
            g5(pressure_pa)
        )
    } else {
        format!(
            "it needs i* = {} mA (at P_l* = {} Pa), beyond the current limit",
            g5(current_ma),
            g5(pressure_pa)
        )
    };
    format!(
        "operating point v* = {} m/s is unreachable: {need}; the largest steady speed the supply \
         (plant.supply_pressure_pa = {} Pa) can drive against the load with the current at \
         plant.current_limit_ma = {} mA is {} m/s",
        Num(v),
        Num(supply_pressure_pa),
        Num(current_limit_ma),
        g5(max_velocity_m_per_s)
    )
}

/// The finest refinement of a run's time step a suggestion may ask for: a run takes at least
/// one step and at most 1e9 ([`crate::sim::Timing::validate`]), so a step more than 1e9 times
/// finer than the run's own cannot be taken.
pub const MAX_REFINEMENT: f64 = 1e9;

/// The message of [`Error::Diverged`]: the state that crossed its limit, and a time step that
/// keeps RK4 stable, or, when no step a run may take is that small, what to change instead.
fn diverged_message(
    t_s: f64,
    what: &str,
    value: f64,
    limit: f64,
    suggested_dt_s: f64,
    dt_s: f64,
    culprit: Option<&(String, f64)>,
) -> String {
    let head = format!(
        "simulation diverged at t = {} s: {what} = {} exceeds {}",
        Num(t_s),
        Num(value),
        Num(limit)
    );
    if suggested_dt_s > 0.0 && suggested_dt_s * MAX_REFINEMENT >= dt_s {
        return format!(
            "{head}; RK4 at this dt may be unstable for the plant (try simulation.dt_s <= {})",
            Num(suggested_dt_s)
        );
    }
    let need = if suggested_dt_s > 0.0 {
        format!(
            "RK4 would need simulation.dt_s <= {} s, more than 1e9 times finer than the run's {} s, and a run takes at most 1e9 steps",
            crate::format::significant(suggested_dt_s, 3, 0..0),
            Num(dt_s)
        )
    } else {
        "no time step keeps RK4 stable on this plant (its fastest rate is beyond f64)".to_string()
    };
    let blame = culprit
        .and_then(|(key, value)| {
            let outside = crate::plausibility::typical_range(key)?.outside(*value)?;
            Some(format!("{key} = {} {outside}", Num(*value)))
        })
        .unwrap_or_else(|| {
            "check the [plant] and [load] values (docs/scenario.md lists their typical ranges)"
                .into()
        });
    format!("{head}; {need}: the plant is too stiff for any step, so change it instead: {blame}")
}

fn location(line: Option<usize>, column: Option<usize>) -> String {
    match (line, column) {
        (Some(l), Some(c)) => format!("line {l}, column {c}: "),
        (Some(l), None) => format!("line {l}: "),
        _ => String::new(),
    }
}

pub use crate::format::Num;

/// `Result` with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Checks that `value` is finite and `> 0`.
pub(crate) fn check_positive(field: &str, value: f64) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(Error::out_of_range(field, "finite and > 0", value))
    }
}

/// Checks that `value` is finite and `>= 0`.
pub(crate) fn check_non_negative(field: &str, value: f64) -> Result<f64> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(Error::out_of_range(field, "finite and >= 0", value))
    }
}

/// Checks that `value` is finite.
pub(crate) fn check_finite(field: &str, value: f64) -> Result<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(Error::out_of_range(field, "finite", value))
    }
}
