//! The valve-controlled cylinder of Yun & Cho (1988), eqns 1-4 and 45: [`ServoParams`], [`LoadLaw`]
//! and the nonlinear right-hand side [`Servo::derivatives`], written once over [`Real`] in
//! [`PlantCoefficients`] (f64 for one run, SIMD lanes for many).
//!
//! State (v, P_l): piston velocity v (m/s, the paper's "x dot") and load pressure P_l (Pa).
//!
//! ```text
//! Q_l = K_i i ssqrt(Ps - sgn(i) P_l),  |i| <= i_max                  (1)
//! Q_l = A v + C_t P_l + V_t / (4 beta) dP_l/dt                       (2)
//! A P_l = M dv/dt + B v + F_l + F_ext                                (3)
//! F_l = C(t) sgn(v) |v|^n,  C(t) = C0 + C1 sin(2 pi f t), or a table  (45)
//! ```
//! `ssqrt(x) = sgn(x) sqrt(|x|)`: when the valve's pressure drop reverses, so does the flow.
//! F_ext(t) is an external force from a table (positive opposes positive motion), absent in the
//! paper (docs/model.md §1).

use amfc_control::{Mask, Real, Real64};

use crate::error::{check_non_negative, check_positive, Result};
use crate::table::{LaneTables, TimeTable};

/// Physical parameters of the servo (docs/model.md §2, Table 1 of the paper). SI units, current in mA.
///
/// Build one and check it with [`ServoParams::validate`], or take [`ServoParams::paper`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoParams {
    /// Piston area A (m^2); paper 1.52e-3. Typical 1e-4 .. 1e-1.
    pub piston_area_m2: f64,
    /// Viscous damping coefficient B (N s/m); paper 88.2. Typical 0 .. 1e5.
    pub viscous_damping_n_s_per_m: f64,
    /// Total leakage coefficient C_t (m^5/(N s)); paper 2.24e-13. Typical 0 .. 1e-10.
    pub leakage_m5_per_n_s: f64,
    /// Valve flow gain K_i (m^4/(s mA sqrt(N))), Q = K_i i sqrt(dP); paper 1.62e-9.
    pub flow_gain: f64,
    /// Valve current limit i_max = u_max (mA); paper 15.
    pub current_limit_ma: f64,
    /// Moving mass M (kg); paper 53.4.
    pub mass_kg: f64,
    /// Supply pressure Ps (Pa); paper 6.86e6 (70 kgf/cm^2).
    pub supply_pressure_pa: f64,
    /// Total trapped oil volume V_t of both chambers and lines (m^3); paper 1.79e-3.
    pub total_volume_m3: f64,
    /// Effective bulk modulus beta of the oil (Pa); paper 3.43e8.
    pub bulk_modulus_pa: f64,
}

impl ServoParams {
    /// The paper's servo (docs/model.md §2; B, C_t and K_i reconstructed).
    pub const fn paper() -> Self {
        ServoParams {
            piston_area_m2: 1.52e-3,
            viscous_damping_n_s_per_m: 88.2,
            leakage_m5_per_n_s: 2.24e-13,
            flow_gain: 1.62e-9,
            current_limit_ma: 15.0,
            mass_kg: 53.4,
            supply_pressure_pa: 6.86e6,
            total_volume_m3: 1.79e-3,
            bulk_modulus_pa: 3.43e8,
        }
    }

    /// Validates every field: finite everywhere, `> 0` where the physics needs it, `>= 0` for B and C_t.
    /// The error names the field as in a scenario file (`plant.mass_kg`).
    pub fn validate(&self) -> Result<()> {
        check_positive("plant.piston_area_m2", self.piston_area_m2)?;
        check_non_negative(
            "plant.viscous_damping_n_s_per_m",
            self.viscous_damping_n_s_per_m,
        )?;
        check_non_negative("plant.leakage_m5_per_n_s", self.leakage_m5_per_n_s)?;
        check_positive("plant.flow_gain", self.flow_gain)?;
        check_positive("plant.current_limit_ma", self.current_limit_ma)?;
        check_positive("plant.mass_kg", self.mass_kg)?;
        check_positive("plant.supply_pressure_pa", self.supply_pressure_pa)?;
        check_positive("plant.total_volume_m3", self.total_volume_m3)?;
        check_positive("plant.bulk_modulus_pa", self.bulk_modulus_pa)?;
        Ok(())
    }

    /// Hydraulic natural frequency in the paper's form, w_p = sqrt(4 beta A^2 / (V_t M)) (rad/s).
    pub fn hydraulic_natural_frequency_rad_per_s(&self) -> f64 {
        (4.0 * self.bulk_modulus_pa * self.piston_area_m2.powi(2)
            / (self.total_volume_m3 * self.mass_kg))
            .sqrt()
    }

    /// Valve load flow Q_l (m^3/s) of eqn 1 at current `i_ma` (clamped to +-i_max) and load pressure `p_l_pa`.
    #[inline]
    pub fn load_flow_m3_per_s(&self, i_ma: f64, p_l_pa: f64) -> f64 {
        PlantCoefficients::new(self, &LoadLaw::quadratic(0.0)).load_flow_m3_per_s(i_ma, p_l_pa)
    }
}

/// `sgn(x)` with `sgn(0) = 0` (unlike `f64::signum`, which gives 1 at +0).
#[inline]
pub fn sign(x: f64) -> f64 {
    Real::sign(x)
}

/// The load of eqn 45, F_l = C(t) sgn(v) |v|^n, opposing the motion, with a coefficient
/// C(t) = C0 + C1 sin(2 pi f t) or from a table; and an optional external force F_ext(t) (N),
/// positive against positive motion, from a table (docs/model.md §1).
#[derive(Debug, Clone, PartialEq)]
pub struct LoadLaw<T = f64> {
    /// Mean coefficient C0 (N/(m/s)^n); the paper's 4.9e6 at n = 2 is N s^2/m^2. `>= 0`. With a
    /// coefficient table, its last value (the operating point's coefficient).
    pub coefficient: T,
    /// Exponent n of |v| (dimensionless); the paper's 2. `> 0`.
    pub exponent: T,
    /// Amplitude C1 of the coefficient's sinusoidal part (N/(m/s)^n); `>= 0`, at most C0 keeps C(t) >= 0.
    pub amplitude: T,
    /// Frequency f of the coefficient's sinusoidal part (Hz); `>= 0`. The paper's Fig. 5 uses 20 Hz.
    pub frequency_hz: T,
    /// C(t) (N/(m/s)^n) from a table (`[load] kind = "table"`) instead of C0 + C1 sin(2 pi f t);
    /// None for the power law of eqn 45 (the paper's).
    pub coefficient_table: Option<LaneTables>,
    /// F_ext(t) (N) from a table (`[load.external_force]`); None for no external force.
    pub external_force: Option<LaneTables>,
}

impl LoadLaw<f64> {
    /// A constant coefficient `coefficient` with the paper's exponent n = 2.
    pub const fn quadratic(coefficient: f64) -> Self {
        LoadLaw {
            coefficient,
            exponent: 2.0,
            amplitude: 0.0,
            frequency_hz: 0.0,
            coefficient_table: None,
            external_force: None,
        }
    }

    /// C(t) from `table` (N/(m/s)^n, every value >= 0) with the exponent `exponent`, and C0 its
    /// last value.
    pub fn from_table(table: TimeTable, exponent: f64) -> Self {
        LoadLaw {
            coefficient: table.last_value(),
            exponent,
            amplitude: 0.0,
            frequency_hz: 0.0,
            coefficient_table: Some(LaneTables::uniform(table)),
            external_force: None,
        }
    }

    /// The same law with the external force F_ext(t) of `table` (N).
    pub fn with_external_force(mut self, table: TimeTable) -> Self {
        self.external_force = Some(LaneTables::uniform(table));
        self
    }

    /// Validates: finite, C0 >= 0, n > 0, C1 >= 0, f >= 0, a coefficient table's values >= 0.
    /// The names are the scenario's `load.*` keys.
    pub fn validate(&self) -> Result<()> {
        check_non_negative("load.coefficient", self.coefficient)?;
        check_positive("load.exponent", self.exponent)?;
        check_non_negative("load.amplitude", self.amplitude)?;
        check_non_negative("load.frequency_hz", self.frequency_hz)?;
        if let Some(t) = self.coefficient_table() {
            if let Some(i) = t.values().iter().position(|c| !(*c >= 0.0)) {
                return Err(crate::Error::out_of_range(
                    format!("load.coefficients[{i}]"),
                    "finite and >= 0 (the load opposes the motion)",
                    t.values()[i],
                ));
            }
        }
        Ok(())
    }

    /// The coefficient table (`[load] kind = "table"`), if any.
    pub fn coefficient_table(&self) -> Option<&TimeTable> {
        self.coefficient_table.as_ref().and_then(|t| t.lane(0))
    }

    /// The external force's table (`[load.external_force]`), if any.
    pub fn external_force_table(&self) -> Option<&TimeTable> {
        self.external_force.as_ref().and_then(|t| t.lane(0))
    }

    /// The largest C(t) (N/(m/s)^n): C0 + C1, or the table's largest value.
    pub fn max_coefficient(&self) -> f64 {
        match self.coefficient_table() {
            Some(t) => t.max_abs_value(),
            None => self.coefficient + self.amplitude,
        }
    }

    /// F_ext at the operating point (N): the table's last value, 0 without one.
    pub fn nominal_external_force_n(&self) -> f64 {
        self.external_force_table()
            .map_or(0.0, TimeTable::last_value)
    }

    /// The same law in every lane of `T`.
    pub fn splat<T: Real64>(&self) -> LoadLaw<T> {
        LoadLaw {
            coefficient: T::splat(self.coefficient),
            exponent: T::splat(self.exponent),
            amplitude: T::splat(self.amplitude),
            frequency_hz: T::splat(self.frequency_hz),
            coefficient_table: self.coefficient_table.clone(),
            external_force: self.external_force.clone(),
        }
    }
}

/// Which branches of eqn 45 every lane of a [`LoadLaw`] takes, decided once ([`LoadLaw::shape`];
/// per batch for the lanes, in [`PlantCoefficients`]) instead of in every RK4 stage. Where the
/// lanes differ, the stage decides per lane as before ([`CoefficientShape::Mixed`],
/// [`ExponentShape::Mixed`]); either way each lane gets the numbers its own run gets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LoadShape {
    /// How C(t) is found.
    pub coefficient: CoefficientShape,
    /// How |v|^n is found.
    pub exponent: ExponentShape,
}

/// How C(t) is found in every lane.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CoefficientShape {
    /// C0: no table and C1 = 0 in every lane (the paper's constant load).
    Constant,
    /// C0 + C1 sin(2 pi f t): no table and C1 != 0 in every lane.
    Sine,
    /// A table's value: a coefficient table in every lane.
    Table,
    /// Some lanes one way, some another: decided per lane at each stage.
    Mixed,
}

/// How |v|^n is found in every lane.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExponentShape {
    /// `v * v`: n = 2 in every lane (the paper's).
    Square,
    /// `powf(|v|, n)`: n != 2 in every lane.
    Power,
    /// Some lanes n = 2, others not: decided per lane at each stage.
    Mixed,
}

impl<T: Real64> LoadLaw<T> {
    /// What every lane has in common: the branches [`LoadLaw::force_shaped_n`] takes.
    pub fn shape(&self) -> LoadShape {
        let zero = T::splat(0.0);
        let constant = self.amplitude.eq(zero);
        let coefficient = match &self.coefficient_table {
            Some(table) if table.every_lane() => CoefficientShape::Table,
            Some(_) => CoefficientShape::Mixed,
            None if constant.all() => CoefficientShape::Constant,
            None if !constant.any() => CoefficientShape::Sine,
            None => CoefficientShape::Mixed,
        };
        let square = self.exponent.eq(T::splat(2.0));
        let exponent = if square.all() {
            ExponentShape::Square
        } else if !square.any() {
            ExponentShape::Power
        } else {
            ExponentShape::Mixed
        };
        LoadShape {
            coefficient,
            exponent,
        }
    }

    /// C(t) (N/(m/s)^n).
    #[inline(always)]
    pub fn coefficient_at(&self, t_s: f64) -> T {
        self.coefficient_shaped(self.shape().coefficient, t_s)
    }

    /// C(t) (N/(m/s)^n) for a law of coefficient shape `shape` (its [`LoadLaw::shape`]).
    #[inline(always)]
    fn coefficient_shaped(&self, shape: CoefficientShape, t_s: f64) -> T {
        match (shape, &self.coefficient_table) {
            (CoefficientShape::Constant, _) => self.coefficient,
            (CoefficientShape::Sine, _) => self.sine_coefficient(t_s),
            (_, Some(table)) => table.value_or(
                t_s,
                #[inline(always)]
                || self.power_law_coefficient(t_s),
            ),
            (_, None) => self.power_law_coefficient(t_s),
        }
    }

    /// C0 + C1 sin(2 pi f t), per lane: C0 where C1 = 0.
    #[inline(always)]
    fn power_law_coefficient(&self, t_s: f64) -> T {
        T::choose(
            self.amplitude.eq(T::splat(0.0)),
            #[inline(always)]
            || self.coefficient,
            #[inline(always)]
            || self.sine_coefficient(t_s),
        )
    }

    /// C0 + C1 sin(2 pi f t).
    #[inline(always)]
    fn sine_coefficient(&self, t_s: f64) -> T {
        let two_pi = T::splat(2.0 * core::f64::consts::PI);
        self.coefficient + self.amplitude * (two_pi * self.frequency_hz * T::splat(t_s)).sin()
    }

    /// F_ext(t) (N), or None without an external force.
    #[inline(always)]
    pub fn external_force_n(&self, t_s: f64) -> Option<T> {
        self.external_force.as_ref().map(
            #[inline(always)]
            |f| f.value_or(t_s, || T::splat(0.0)),
        )
    }

    /// F_l (N) at velocity `v_m_per_s` for the coefficient `c` (from [`LoadLaw::coefficient_at`]).
    #[inline(always)]
    pub fn force_with_coefficient_n(&self, c: T, v_m_per_s: T) -> T {
        self.force_with_coefficient_shaped_n(self.shape().exponent, c, v_m_per_s)
    }

    #[inline(always)]
    fn force_with_coefficient_shaped_n(&self, shape: ExponentShape, c: T, v_m_per_s: T) -> T {
        let zero = T::splat(0.0);
        let at_rest = v_m_per_s.eq(zero);
        if T::LANES == 1 {
            // One run: a branch around the product.
            T::choose(
                at_rest,
                #[inline(always)]
                || zero,
                #[inline(always)]
                || self.moving_force_n(shape, c, v_m_per_s),
            )
        } else {
            // Lanes: a select of the same values (a `choose` would test the lanes at every
            // stage, and they rarely agree at the start).
            T::select(at_rest, zero, self.moving_force_n(shape, c, v_m_per_s))
        }
    }

    /// F_l (N) of a moving piston: `c sgn(v) |v|^n`.
    #[inline(always)]
    fn moving_force_n(&self, shape: ExponentShape, c: T, v_m_per_s: T) -> T {
        // n = 2 (the paper's) takes a multiply instead of powf.
        let magnitude = match shape {
            ExponentShape::Square => v_m_per_s * v_m_per_s,
            ExponentShape::Power => v_m_per_s.abs().powf(self.exponent),
            ExponentShape::Mixed => T::choose(
                self.exponent.eq(T::splat(2.0)),
                #[inline(always)]
                || v_m_per_s * v_m_per_s,
                #[inline(always)]
                || v_m_per_s.abs().powf(self.exponent),
            ),
        };
        c * v_m_per_s.sign() * magnitude
    }

    /// F_l (N) at time `t_s` and velocity `v_m_per_s`.
    #[inline(always)]
    pub fn force_n(&self, t_s: f64, v_m_per_s: T) -> T {
        self.force_shaped_n(&self.shape(), t_s, v_m_per_s)
    }

    /// F_l (N) at time `t_s` and velocity `v_m_per_s`, for a law of shape `shape` (its
    /// [`LoadLaw::shape`], decided once): what [`LoadLaw::force_n`] gives, without testing the
    /// lanes' coefficients again.
    #[inline(always)]
    pub fn force_shaped_n(&self, shape: &LoadShape, t_s: f64, v_m_per_s: T) -> T {
        let c = self.coefficient_shaped(shape.coefficient, t_s);
        self.force_with_coefficient_shaped_n(shape.exponent, c, v_m_per_s)
    }
}

/// Plant state: piston velocity and load pressure.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantState<T = f64> {
    /// Piston velocity v (m/s).
    pub v_m_per_s: T,
    /// Load pressure P_l (Pa).
    pub p_l_pa: T,
}

/// The servo: its parameters and the load that acts on it.
#[derive(Debug, Clone, PartialEq)]
pub struct Servo {
    /// Physical parameters.
    pub params: ServoParams,
    /// Load law F_l(t, v).
    pub load: LoadLaw,
}

impl Servo {
    /// Validates both parts and wraps them.
    pub fn new(params: ServoParams, load: LoadLaw) -> Result<Self> {
        params.validate()?;
        load.validate()?;
        Ok(Servo { params, load })
    }

    /// Piston acceleration dv/dt (m/s^2) from eqn 3: (A P_l - B v - F_l - F_ext) / M.
    #[inline]
    pub fn acceleration_m_per_s2(&self, t_s: f64, x: PlantState) -> f64 {
        let k = self.coefficients();
        k.acceleration_at_m_per_s2(t_s, x, k.load_force_n(t_s, x.v_m_per_s))
    }

    /// Right-hand side of eqns 1-3: (dv/dt in m/s^2, dP_l/dt in Pa/s) at time `t_s`, state `x`,
    /// valve current `i_ma` (clamped to +-i_max).
    #[inline]
    pub fn derivatives(&self, t_s: f64, x: PlantState, i_ma: f64) -> (f64, f64) {
        let k = self.coefficients();
        let f_l = k.load_force_n(t_s, x.v_m_per_s);
        (
            k.acceleration_at_m_per_s2(t_s, x, f_l),
            k.pressure_rate_pa_per_s(x, i_ma),
        )
    }

    /// The right-hand side's constants, folded once (1/M, 4 beta / V_t) for the step loop.
    #[inline]
    pub fn coefficients(&self) -> PlantCoefficients {
        PlantCoefficients::new(&self.params, &self.load)
    }

    /// Stored energy E = M v^2 / 2 + V_t P_l^2 / (8 beta) (J): kinetic plus compressed oil.
    /// With zero current and no external force dE/dt = -B v^2 - C_t P_l^2 - F_l v <= 0.
    pub fn stored_energy_j(&self, x: PlantState) -> f64 {
        let p = &self.params;
        0.5 * p.mass_kg * x.v_m_per_s.powi(2)
            + p.total_volume_m3 * x.p_l_pa.powi(2) / (8.0 * p.bulk_modulus_pa)
    }
}

/// The plant's right-hand side with its constants folded, over [`Real`]: what
/// [`Servo::derivatives`] computes, split so the simulation can reuse the load force between the
/// measurement and the stages. One value per lane for SIMD lanes ([`PlantCoefficients::gather`]).
#[derive(Debug, Clone, PartialEq)]
pub struct PlantCoefficients<T = f64> {
    /// Piston area A (m^2).
    pub piston_area_m2: T,
    /// Viscous damping B (N s/m).
    pub viscous_damping_n_s_per_m: T,
    /// Leakage C_t (m^5/(N s)).
    pub leakage_m5_per_n_s: T,
    /// Valve flow gain K_i (m^4/(s mA sqrt(N))).
    pub flow_gain: T,
    /// Current limit i_max (mA).
    pub current_limit_ma: T,
    /// Supply pressure Ps (Pa).
    pub supply_pressure_pa: T,
    /// The load law.
    pub load: LoadLaw<T>,
    /// 1 / M (1/kg).
    pub inv_mass_per_kg: T,
    /// 4 beta / V_t (Pa/m^3).
    pub stiffness_pa_per_m3: T,
    /// `load`'s shape, decided once here (for the lanes, once per batch): the branches of the
    /// load law every stage takes. Set it to `load.shape()` again after changing `load`.
    pub load_shape: LoadShape,
}

impl PlantCoefficients<f64> {
    /// The folded constants of `params` and `load`.
    pub fn new(params: &ServoParams, load: &LoadLaw) -> Self {
        PlantCoefficients {
            piston_area_m2: params.piston_area_m2,
            viscous_damping_n_s_per_m: params.viscous_damping_n_s_per_m,
            leakage_m5_per_n_s: params.leakage_m5_per_n_s,
            flow_gain: params.flow_gain,
            current_limit_ma: params.current_limit_ma,
            supply_pressure_pa: params.supply_pressure_pa,
            load: load.clone(),
            inv_mass_per_kg: 1.0 / params.mass_kg,
            stiffness_pa_per_m3: 4.0 * params.bulk_modulus_pa / params.total_volume_m3,
            load_shape: load.shape(),
        }
    }
}

impl<T: Real64> PlantCoefficients<T> {
    /// One lane type from one set of constants per lane: lane `i` of every field is `lane(i)`'s.
    pub fn gather(lane: impl Fn(usize) -> PlantCoefficients<f64>) -> Self {
        let field = |f: &dyn Fn(&PlantCoefficients<f64>) -> f64| T::from_fn(|i| f(&lane(i)));
        let load = LoadLaw {
            coefficient: field(&|k| k.load.coefficient),
            exponent: field(&|k| k.load.exponent),
            amplitude: field(&|k| k.load.amplitude),
            frequency_hz: field(&|k| k.load.frequency_hz),
            coefficient_table: gather_tables(T::LANES, |i| {
                lane(i).load.coefficient_table().cloned()
            }),
            external_force: gather_tables(T::LANES, |i| {
                lane(i).load.external_force_table().cloned()
            }),
        };
        PlantCoefficients {
            piston_area_m2: field(&|k| k.piston_area_m2),
            viscous_damping_n_s_per_m: field(&|k| k.viscous_damping_n_s_per_m),
            leakage_m5_per_n_s: field(&|k| k.leakage_m5_per_n_s),
            flow_gain: field(&|k| k.flow_gain),
            current_limit_ma: field(&|k| k.current_limit_ma),
            supply_pressure_pa: field(&|k| k.supply_pressure_pa),
            load_shape: load.shape(),
            load,
            inv_mass_per_kg: field(&|k| k.inv_mass_per_kg),
            stiffness_pa_per_m3: field(&|k| k.stiffness_pa_per_m3),
        }
    }

    /// F_l(t, v) (N), taking the branches of [`PlantCoefficients::load_shape`].
    #[inline(always)]
    pub fn load_force_n(&self, t_s: f64, v_m_per_s: T) -> T {
        self.load.force_shaped_n(&self.load_shape, t_s, v_m_per_s)
    }

    /// The net force A P_l - B v - F_l (N) for the load force `f_load_n` (eqn 3 without F_ext).
    #[inline(always)]
    pub fn net_force_n(&self, x: PlantState<T>, f_load_n: T) -> T {
        self.piston_area_m2 * x.p_l_pa - self.viscous_damping_n_s_per_m * x.v_m_per_s - f_load_n
    }

    /// dv/dt = (A P_l - B v - F_l) / M (m/s^2), for the load force `f_load_n` (no F_ext).
    #[inline(always)]
    pub fn acceleration_m_per_s2(&self, x: PlantState<T>, f_load_n: T) -> T {
        self.net_force_n(x, f_load_n) * self.inv_mass_per_kg
    }

    /// dv/dt = (A P_l - B v - F_l - F_ext(t)) / M (m/s^2) at time `t_s`, for the load force
    /// `f_load_n`; without an external force exactly [`PlantCoefficients::acceleration_m_per_s2`].
    #[inline(always)]
    pub fn acceleration_at_m_per_s2(&self, t_s: f64, x: PlantState<T>, f_load_n: T) -> T {
        let net = self.net_force_n(x, f_load_n);
        match self.load.external_force_n(t_s) {
            None => net * self.inv_mass_per_kg,
            Some(f_ext) => (net - f_ext) * self.inv_mass_per_kg,
        }
    }

    /// Valve load flow Q_l (m^3/s) of eqn 1 at current `i_ma` (clamped to +-i_max) and load
    /// pressure `p_l_pa`.
    #[inline(always)]
    pub fn load_flow_m3_per_s(&self, i_ma: T, p_l_pa: T) -> T {
        let i = i_ma.clamp(-self.current_limit_ma, self.current_limit_ma);
        let drop = self.supply_pressure_pa - i.sign() * p_l_pa;
        self.flow_gain * i * drop.signed_sqrt()
    }

    /// dP_l/dt = (4 beta / V_t) (Q_l(i, P_l) - A v - C_t P_l) (Pa/s).
    #[inline(always)]
    pub fn pressure_rate_pa_per_s(&self, x: PlantState<T>, i_ma: T) -> T {
        let q_l = self.load_flow_m3_per_s(i_ma, x.p_l_pa);
        self.stiffness_pa_per_m3
            * (q_l - self.piston_area_m2 * x.v_m_per_s - self.leakage_m5_per_n_s * x.p_l_pa)
    }

    /// The valve terms of current `i_ma` (clamped to +-i_max).
    #[inline(always)]
    pub fn held_valve(&self, i_ma: T) -> HeldValve<T> {
        let i = i_ma.clamp(-self.current_limit_ma, self.current_limit_ma);
        HeldValve {
            sign_i: i.sign(),
            gain: self.stiffness_pa_per_m3 * self.flow_gain * i,
        }
    }

    /// dP_l/dt (Pa/s) with the valve terms of a held current: the same equation as
    /// [`PlantCoefficients::pressure_rate_pa_per_s`], grouped so the square root is the only
    /// long operation on the pressure's dependency chain (rounding may differ in the last bit).
    #[inline(always)]
    pub fn pressure_rate_held_pa_per_s(&self, x: PlantState<T>, valve: &HeldValve<T>) -> T {
        let root = (self.supply_pressure_pa - valve.sign_i * x.p_l_pa).signed_sqrt();
        let losses = self.piston_area_m2 * x.v_m_per_s + self.leakage_m5_per_n_s * x.p_l_pa;
        valve.gain * root - self.stiffness_pa_per_m3 * losses
    }
}

/// The lanes' tables: None when no lane has one.
fn gather_tables(lanes: usize, table: impl Fn(usize) -> Option<TimeTable>) -> Option<LaneTables> {
    let tables: Vec<Option<TimeTable>> = (0..lanes).map(table).collect();
    tables
        .iter()
        .any(Option::is_some)
        .then(|| LaneTables::per_lane(tables))
}

/// The valve's terms while a current is held over a step: sgn(i) and (4 beta / V_t) K_i i, so a
/// stage's dP_l/dt costs one square root and three multiply-adds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeldValve<T = f64> {
    /// sgn(i) of the clamped current.
    pub sign_i: T,
    /// (4 beta / V_t) K_i i (Pa/(s sqrt(Pa))).
    pub gain: T,
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact results (0, limits, copies) are compared exactly
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn paper_params_validate_and_give_the_printed_hydraulic_frequency() {
        let p = ServoParams::paper();
        p.validate().unwrap();
        // docs/model.md §3: w_p = 182.11 rad/s.
        assert_relative_eq!(
            p.hydraulic_natural_frequency_rad_per_s(),
            182.11,
            max_relative = 5e-5
        );
    }

    #[test]
    fn validation_names_the_field_the_bound_and_the_value() {
        let mut p = ServoParams::paper();
        p.mass_kg = -2.0;
        assert_eq!(
            p.validate().unwrap_err().to_string(),
            "plant.mass_kg must be finite and > 0 (got -2)"
        );
        let mut p = ServoParams::paper();
        p.leakage_m5_per_n_s = f64::NAN;
        assert_eq!(
            p.validate().unwrap_err().to_string(),
            "plant.leakage_m5_per_n_s must be finite and >= 0 (got NaN)"
        );
        let mut p = ServoParams::paper();
        p.leakage_m5_per_n_s = 0.0;
        p.viscous_damping_n_s_per_m = 0.0;
        p.validate().unwrap();
        let load = LoadLaw {
            exponent: 0.0,
            ..LoadLaw::quadratic(1.0)
        };
        assert_eq!(
            load.validate().unwrap_err().to_string(),
            "load.exponent must be finite and > 0 (got 0)"
        );
    }

    #[test]
    fn orifice_flow_follows_eqn_1_and_saturates_the_current() {
        let p = ServoParams::paper();
        let q = p.load_flow_m3_per_s(5.0, 1.0e6);
        assert_relative_eq!(q, 1.62e-9 * 5.0 * (5.86e6f64).sqrt(), max_relative = 1e-14);
        // Negative current: the drop is Ps + P_l.
        let q = p.load_flow_m3_per_s(-5.0, 1.0e6);
        assert_relative_eq!(q, -1.62e-9 * 5.0 * (7.86e6f64).sqrt(), max_relative = 1e-14);
        // Clamped at i_max.
        assert_relative_eq!(
            p.load_flow_m3_per_s(40.0, 0.0),
            p.load_flow_m3_per_s(15.0, 0.0),
            max_relative = 1e-15
        );
        // Load pressure beyond supply reverses the flow (signed root).
        let q = p.load_flow_m3_per_s(5.0, 8.86e6);
        assert_relative_eq!(q, -1.62e-9 * 5.0 * (2.0e6f64).sqrt(), max_relative = 1e-14);
        assert_eq!(p.load_flow_m3_per_s(0.0, 3.0e6), 0.0);
    }

    #[test]
    fn held_valve_form_equals_the_plain_right_hand_side() {
        let servo = Servo::new(ServoParams::paper(), LoadLaw::quadratic(4.9e6)).unwrap();
        let k = servo.coefficients();
        for &(v, pl, i) in &[
            (0.01, 2e5, 6.0),
            (-0.02, -3e6, -15.0),
            (0.0, 9e6, 4.0),
            (0.01, 1e6, 0.0),
            (0.01, 1e6, 40.0),
        ] {
            let x = PlantState {
                v_m_per_s: v,
                p_l_pa: pl,
            };
            let plain = k.pressure_rate_pa_per_s(x, i);
            let held = k.pressure_rate_held_pa_per_s(x, &k.held_valve(i));
            assert!(
                (plain - held).abs() <= 1e-12 * plain.abs().max(1.0),
                "{plain} vs {held}"
            );
        }
    }

    #[test]
    fn load_opposes_motion_with_a_time_varying_coefficient() {
        let load = LoadLaw {
            coefficient: 4.9e6,
            exponent: 2.0,
            amplitude: 0.98e6,
            frequency_hz: 20.0,
            ..LoadLaw::quadratic(0.0)
        };
        assert_relative_eq!(load.force_n(0.0, 0.01), 490.0, max_relative = 1e-14);
        assert_relative_eq!(load.force_n(0.0, -0.01), -490.0, max_relative = 1e-14);
        // Quarter period of 20 Hz: C = C0 + C1.
        assert_relative_eq!(load.force_n(0.0125, 0.01), 588.0, max_relative = 1e-12);
        let cubic = LoadLaw {
            exponent: 3.0,
            ..LoadLaw::quadratic(2.0)
        };
        assert_relative_eq!(cubic.force_n(0.0, -0.5), -0.25, max_relative = 1e-14);
    }

    #[test]
    fn a_load_shape_names_what_every_lane_shares_and_the_shaped_force_is_the_plain_one() {
        use amfc_control::F64Lanes;
        let table = TimeTable::new(
            vec![0.0, 0.1],
            vec![1e6, 2e6],
            crate::table::TableKeys {
                times: "load.times_s",
                values: "load.coefficients",
            },
        )
        .unwrap();
        let sine = LoadLaw {
            amplitude: 1e6,
            frequency_hz: 20.0,
            ..LoadLaw::quadratic(4.9e6)
        };
        let cubic = LoadLaw {
            exponent: 3.0,
            ..LoadLaw::quadratic(4.9e6)
        };
        let tabled = LoadLaw::from_table(table, 2.0);
        let quadratic = LoadLaw::quadratic(4.9e6);
        let shape = |laws: [&LoadLaw; 2]| {
            let k = PlantCoefficients::<F64Lanes<2>>::gather(|i| {
                PlantCoefficients::new(&ServoParams::paper(), laws[i])
            });
            (k.load_shape.coefficient, k.load_shape.exponent, k)
        };
        use CoefficientShape as C;
        use ExponentShape as E;
        for (laws, coefficient, exponent) in [
            ([&quadratic, &quadratic], C::Constant, E::Square),
            ([&sine, &sine], C::Sine, E::Square),
            ([&tabled, &tabled], C::Table, E::Square),
            ([&cubic, &cubic], C::Constant, E::Power),
            ([&quadratic, &sine], C::Mixed, E::Square),
            ([&tabled, &quadratic], C::Mixed, E::Square),
            ([&cubic, &quadratic], C::Constant, E::Mixed),
        ] {
            let (c, e, k) = shape(laws);
            assert_eq!((c, e), (coefficient, exponent));
            // Each lane of the shaped force is the lane's own law's force, bit for bit.
            for (t, v) in [(0.0, 0.01), (0.0125, -0.02), (0.05, 0.0), (0.2, 1e-3)] {
                let lanes = k.load_force_n(t, F64Lanes([v, v]));
                for (i, law) in laws.iter().enumerate() {
                    assert_eq!(lanes.0[i].to_bits(), law.force_n(t, v).to_bits());
                }
            }
        }
    }

    #[test]
    fn right_hand_side_matches_eqns_2_and_3_by_hand() {
        let servo = Servo::new(ServoParams::paper(), LoadLaw::quadratic(4.9e6)).unwrap();
        let x = PlantState {
            v_m_per_s: 0.01,
            p_l_pa: 2.0e5,
        };
        let (dv, dp) = servo.derivatives(0.0, x, 6.0);
        let expect_dv = (1.52e-3 * 2.0e5 - 88.2 * 0.01 - 4.9e6 * 1e-4) / 53.4;
        let q = 1.62e-9 * 6.0 * (6.86e6f64 - 2.0e5).sqrt();
        let expect_dp = 4.0 * 3.43e8 / 1.79e-3 * (q - 1.52e-3 * 0.01 - 2.24e-13 * 2.0e5);
        assert_relative_eq!(dv, expect_dv, max_relative = 1e-14);
        assert_relative_eq!(dp, expect_dp, max_relative = 1e-14);
    }
}
