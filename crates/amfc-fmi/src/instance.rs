//! One FMU instance ([`Instance`]): its state machine, the values the master set, the part
//! built from them, and the FMU states saved from it. All of it is safe Rust; the C boundary
//! ([`crate::boundary`]) checks pointers and hands in slices.
//!
//! The state machine is FMI 2.0's for co-simulation ([`MachineState`]):
//!
//! ```text
//! fmi2Instantiate -> instantiated --EnterInitializationMode--> initializationMode
//!   --ExitInitializationMode--> stepComplete --DoStep--> stepComplete --Terminate--> terminated
//! any state --Reset--> instantiated; a step or an initialisation that fails --> error
//! ```
//!
//! Each call checks that it is allowed in the current state and its arguments; a refused call
//! returns `fmi2Error` with the reason logged and leaves the instance as it was (the master may
//! correct the call). A failure of the model itself (a parameter that does not validate at
//! `fmi2ExitInitializationMode`, a step that diverges) also puts the instance in the error
//! state, from which `fmi2Reset`, `fmi2SetFMUstate` or `fmi2FreeInstance` go on.
//!
//! Parameters set by `fmi2SetReal` are stored and applied as `--set` overrides
//! (`Scenario::with_overrides`) when the part is built: at `fmi2ExitInitializationMode`, or
//! earlier when an output is read in initialisation mode.

use std::collections::BTreeMap;
use std::ffi::c_void;

use amfc_core::scenario::{describe_error, Override, Scenario, Value};
use amfc_core::Num;

use crate::export::Export;
use crate::ffi::Fmi2Status;
use crate::log::Logger;
use crate::parts::{Inputs, PartModel, StepError};
use crate::variables::{Causality, Role, VariableTable};

/// Where an instance is in FMI 2.0's co-simulation state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MachineState {
    /// After `fmi2Instantiate` or `fmi2Reset`: parameters and inputs may be set.
    Instantiated,
    /// Between `fmi2EnterInitializationMode` and `fmi2ExitInitializationMode`.
    InitializationMode,
    /// Ready for `fmi2DoStep`.
    StepComplete,
    /// After `fmi2Terminate`: values may still be read.
    Terminated,
    /// After a failure of the model: only reset, restore or free.
    Error,
}

impl MachineState {
    /// The standard's name of the state.
    pub fn name(self) -> &'static str {
        match self {
            MachineState::Instantiated => "instantiated",
            MachineState::InitializationMode => "initializationMode",
            MachineState::StepComplete => "stepComplete",
            MachineState::Terminated => "terminated",
            MachineState::Error => "error",
        }
    }
}

use MachineState::{Error as Failed, InitializationMode, Instantiated, StepComplete, Terminated};

/// Every state.
const ANY: &[MachineState] = &[
    Instantiated,
    InitializationMode,
    StepComplete,
    Terminated,
    Failed,
];
/// Where values may be read.
const READABLE: &[MachineState] = &[InitializationMode, StepComplete, Terminated, Failed];

/// What an FMU state saves: everything of the instance that changes.
#[derive(Debug, Clone)]
struct Values {
    state: MachineState,
    /// Parameters set by `fmi2SetReal`, by value reference.
    set: BTreeMap<u32, f64>,
    inputs: Inputs,
    /// The part, once built.
    model: Option<PartModel>,
    /// `fmi2SetupExperiment`'s stop time, if defined.
    stop_time_s: Option<f64>,
}

impl Values {
    fn initial(table: &VariableTable) -> Self {
        let mut inputs = Inputs::default();
        for v in table.iter().filter(|v| v.causality == Causality::Input) {
            if let (Role::Signal(s), Some(start)) = (&v.role, v.start) {
                inputs.set(*s, start);
            }
        }
        Values {
            state: Instantiated,
            set: BTreeMap::new(),
            inputs,
            model: None,
            stop_time_s: None,
        }
    }
}

/// One instance of an FMU.
#[derive(Debug)]
pub struct Instance {
    logger: Logger,
    export: Export,
    table: VariableTable,
    values: Values,
    /// FMU states saved from this instance and not yet freed; the master holds their addresses.
    // Boxed so each keeps its address while the list grows and shrinks.
    #[allow(clippy::vec_box)]
    saved: Vec<Box<Values>>,
}

/// Where the scenario comes from, in messages.
const ORIGIN: &str = "resources/scenario.toml";

impl Instance {
    /// A new instance of `export`, in the instantiated state, logging to `logger`.
    pub fn new(export: Export, logger: Logger) -> Self {
        let table = export.variables();
        let values = Values::initial(&table);
        Instance {
            logger,
            export,
            table,
            values,
            saved: Vec::new(),
        }
    }

    /// The logger.
    pub fn logger(&self) -> &Logger {
        &self.logger
    }

    /// The variable table.
    pub fn variables(&self) -> &VariableTable {
        &self.table
    }

    /// The current state.
    pub fn state(&self) -> MachineState {
        self.values.state
    }

    /// Logs `message` as an error of `func` and returns `fmi2Error`; the instance is unchanged.
    pub fn refuse(&self, func: &str, message: &str) -> Fmi2Status {
        self.logger.error(&format!("{func}: {message}"));
        Fmi2Status::Error
    }

    /// Logs a failure of the model in `func`, enters the error state, returns `fmi2Error`.
    fn fail(&mut self, func: &str, message: &str) -> Fmi2Status {
        self.values.state = Failed;
        self.refuse(func, message)
    }

    /// After a panic caught at the boundary: logs it as fatal and enters the error state.
    pub fn fatal(&mut self, func: &str, message: &str) {
        self.values.state = Failed;
        self.logger
            .fatal(&format!("{func}: internal error: {message}"));
    }

    /// An unsupported function: `fmi2Error`, with `why` logged.
    pub fn unsupported(&self, func: &str, why: &str) -> Fmi2Status {
        self.refuse(func, &format!("not supported: {why}"))
    }

    /// True when `func` may be called now; otherwise the refusal is logged.
    fn allowed(&self, func: &str, states: &[MachineState]) -> bool {
        let now = self.values.state;
        if states.contains(&now) {
            self.logger
                .call(|| format!("{func} in state {}", now.name()));
            return true;
        }
        let names: Vec<&str> = states.iter().map(|s| s.name()).collect();
        self.refuse(
            func,
            &format!(
                "not allowed in state {} (only in {})",
                now.name(),
                names.join(", ")
            ),
        );
        false
    }

    /// `fmi2SetDebugLogging`.
    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> Fmi2Status {
        match self.logger.set_debug_logging(on, categories) {
            Ok(()) => Fmi2Status::Ok,
            Err(msg) => self.refuse("fmi2SetDebugLogging", &msg),
        }
    }

    /// `fmi2SetupExperiment`: the start time must be 0 (the scenario's runs start there); the
    /// tolerance is ignored (the step is fixed); a stop time bounds `fmi2DoStep`.
    pub fn setup_experiment(&mut self, start_s: f64, stop_s: Option<f64>) -> Fmi2Status {
        const F: &str = "fmi2SetupExperiment";
        if !self.allowed(F, &[Instantiated]) {
            return Fmi2Status::Error;
        }
        if start_s != 0.0 {
            return self.refuse(
                F,
                &format!(
                    "startTime must be 0 (the scenario's run starts at t = 0), got {}",
                    Num(start_s)
                ),
            );
        }
        if let Some(stop) = stop_s {
            if !(stop > 0.0) {
                return self.refuse(F, &format!("stopTime must be > 0, got {}", Num(stop)));
            }
        }
        self.values.stop_time_s = stop_s;
        Fmi2Status::Ok
    }

    /// `fmi2EnterInitializationMode`.
    pub fn enter_initialization_mode(&mut self) -> Fmi2Status {
        if !self.allowed("fmi2EnterInitializationMode", &[Instantiated]) {
            return Fmi2Status::Error;
        }
        self.values.state = InitializationMode;
        Fmi2Status::Ok
    }

    /// `fmi2ExitInitializationMode`: builds the part with the parameters set (an error, with
    /// the CLI's message, when they do not validate).
    pub fn exit_initialization_mode(&mut self) -> Fmi2Status {
        const F: &str = "fmi2ExitInitializationMode";
        if !self.allowed(F, &[InitializationMode]) {
            return Fmi2Status::Error;
        }
        if let Err(msg) = self.build() {
            return self.fail(F, &msg);
        }
        self.values.state = StepComplete;
        Fmi2Status::Ok
    }

    /// `fmi2Terminate`.
    pub fn terminate(&mut self) -> Fmi2Status {
        if !self.allowed("fmi2Terminate", &[StepComplete]) {
            return Fmi2Status::Error;
        }
        self.values.state = Terminated;
        Fmi2Status::Ok
    }

    /// `fmi2Reset`: back to the instantiated state with the start values; saved FMU states
    /// stay valid.
    pub fn reset(&mut self) -> Fmi2Status {
        if !self.allowed("fmi2Reset", ANY) {
            return Fmi2Status::Error;
        }
        self.values = Values::initial(&self.table);
        Fmi2Status::Ok
    }

    /// The scenario with the parameters set applied, as `--set` would apply them.
    fn effective_scenario(&self) -> amfc_core::Result<Scenario> {
        let overrides: Vec<Override> = self
            .values
            .set
            .iter()
            .filter_map(|(vr, x)| match &self.table.get(*vr)?.role {
                Role::Parameter(key) => Some(Override {
                    path: key.clone(),
                    value: Value::Float(*x),
                }),
                Role::Signal(_) => None,
            })
            .collect();
        if overrides.is_empty() {
            Ok(self.export.scenario().clone())
        } else {
            self.export.scenario().with_overrides(&overrides)
        }
    }

    /// Builds the part if it is not built; the error is the CLI's message.
    fn build(&mut self) -> Result<(), String> {
        if self.values.model.is_some() {
            return Ok(());
        }
        let model = self
            .effective_scenario()
            .and_then(|s| {
                PartModel::build(
                    &s,
                    self.export.part(),
                    self.export.controller(),
                    self.export.real_loop(),
                )
            })
            .map_err(|e| describe_error(ORIGIN, &e))?;
        self.values.model = Some(model);
        Ok(())
    }

    /// `fmi2GetReal`: parameters, inputs and outputs, in any state where values are readable.
    pub fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Fmi2Status {
        const F: &str = "fmi2GetReal";
        if !self.allowed(F, READABLE) {
            return Fmi2Status::Error;
        }
        let needs_model = vrs.iter().any(|vr| {
            self.table
                .get(*vr)
                .is_some_and(|v| v.causality == Causality::Output)
        });
        if needs_model {
            if self.values.state == InitializationMode {
                if let Err(msg) = self.build() {
                    return self.refuse(F, &msg);
                }
            } else if self.values.model.is_none() {
                return self.refuse(F, "the outputs are unavailable: the part was never built");
            }
        }
        for (vr, slot) in vrs.iter().zip(out.iter_mut()) {
            let Some(v) = self.table.get(*vr) else {
                return self.refuse(F, &format!("unknown value reference {vr}"));
            };
            let value = match (&v.role, v.causality) {
                (Role::Parameter(_), _) => self.values.set.get(vr).copied().or(v.start),
                (Role::Signal(s), Causality::Input) => self.values.inputs.get(*s),
                (Role::Signal(s), _) => self
                    .values
                    .model
                    .as_ref()
                    .and_then(|m| m.output(*s, &self.values.inputs)),
            };
            match value {
                Some(x) => *slot = x,
                None => return self.refuse(F, &format!("{} has no value", v.name)),
            }
        }
        Fmi2Status::Ok
    }

    /// `fmi2SetReal`: parameters before `fmi2ExitInitializationMode`, inputs until the end.
    /// Every value reference is checked before any value is set.
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Fmi2Status {
        const F: &str = "fmi2SetReal";
        if !self.allowed(F, &[Instantiated, InitializationMode, StepComplete]) {
            return Fmi2Status::Error;
        }
        let before_init = matches!(self.values.state, Instantiated | InitializationMode);
        for vr in vrs {
            let Some(v) = self.table.get(*vr) else {
                return self.refuse(F, &format!("unknown value reference {vr}"));
            };
            match v.causality {
                Causality::Output => {
                    return self.refuse(F, &format!("{} is an output; it cannot be set", v.name))
                }
                Causality::Parameter if !before_init => {
                    return self.refuse(
                        F,
                        &format!(
                            "{} is a fixed parameter: set it before fmi2ExitInitializationMode",
                            v.name
                        ),
                    )
                }
                _ => {}
            }
        }
        for (vr, x) in vrs.iter().zip(values) {
            let Some(v) = self.table.get(*vr) else {
                continue;
            };
            match &v.role {
                Role::Parameter(_) => {
                    self.values.set.insert(*vr, *x);
                    // Built with the old values (an output read in initialisation mode).
                    self.values.model = None;
                }
                Role::Signal(s) => {
                    self.values.inputs.set(*s, *x);
                }
            }
        }
        Fmi2Status::Ok
    }

    /// Get or set of a type the FMU has no variables of (Integer, Boolean, String): nothing to
    /// do for no value references, an unknown value reference otherwise.
    pub fn no_variables(
        &self,
        func: &str,
        type_name: &str,
        vrs: &[u32],
        setting: bool,
    ) -> Fmi2Status {
        let states: &[MachineState] = if setting {
            &[Instantiated, InitializationMode, StepComplete]
        } else {
            READABLE
        };
        if !self.allowed(func, states) {
            return Fmi2Status::Error;
        }
        match vrs.first() {
            None => Fmi2Status::Ok,
            Some(vr) => self.refuse(
                func,
                &format!("unknown value reference {vr}: this FMU has no {type_name} variables"),
            ),
        }
    }

    /// `fmi2DoStep` from `t_s` over `h_s`: `t_s` must be the instance's time (within 1e-9 of
    /// the step), `h_s` a whole number of the part's unit (RK4 steps, or controller periods),
    /// and the step must end by the stop time.
    pub fn do_step(&mut self, t_s: f64, h_s: f64) -> Fmi2Status {
        const F: &str = "fmi2DoStep";
        if !self.allowed(F, &[StepComplete]) {
            return Fmi2Status::Error;
        }
        if !(h_s > 0.0 && h_s.is_finite()) {
            return self.refuse(
                F,
                &format!(
                    "communicationStepSize must be finite and > 0, got {}",
                    Num(h_s)
                ),
            );
        }
        let Some(model) = self.values.model.as_ref() else {
            return self.refuse(F, "the part was never built");
        };
        let now = model.t_s();
        let tolerance = 1e-9 * h_s.max(model.dt_s());
        if !((t_s - now).abs() <= tolerance) {
            return self.refuse(
                F,
                &format!(
                    "currentCommunicationPoint = {} s is not the instance's time {} s",
                    Num(t_s),
                    Num(now)
                ),
            );
        }
        if let Some(stop) = self.values.stop_time_s {
            if now + h_s > stop + tolerance {
                return self.refuse(
                    F,
                    &format!(
                        "the step to {} s goes past the stop time {} s",
                        Num(now + h_s),
                        Num(stop)
                    ),
                );
            }
        }
        let inputs = self.values.inputs;
        let result = self.values.model.as_mut().map(|m| m.do_step(h_s, &inputs));
        match result {
            Some(Ok(())) | None => Fmi2Status::Ok,
            Some(Err(StepError::Grid(msg))) => self.refuse(F, &msg),
            Some(Err(StepError::Model(e))) => {
                self.fail(F, &format!("step from t = {} s failed: {e}", Num(now)))
            }
        }
    }

    /// `fmi2GetRealStatus(fmi2LastSuccessfulTime)`: the instance's time.
    pub fn last_successful_time(&self) -> Result<f64, Fmi2Status> {
        const F: &str = "fmi2GetRealStatus";
        if !self.allowed(F, &[StepComplete, Terminated, Failed]) {
            return Err(Fmi2Status::Error);
        }
        match &self.values.model {
            Some(m) => Ok(m.t_s()),
            None => Err(self.refuse(F, "the part was never built")),
        }
    }

    /// `fmi2GetBooleanStatus(fmi2Terminated)`: false (the FMU never asks to stop).
    pub fn terminated(&self) -> Result<bool, Fmi2Status> {
        if !self.allowed("fmi2GetBooleanStatus", &[StepComplete, Terminated, Failed]) {
            return Err(Fmi2Status::Error);
        }
        Ok(false)
    }

    /// The address of saved state `ptr` in `self.saved`, if it is one of them.
    fn saved_index(&self, ptr: *mut c_void) -> Option<usize> {
        self.saved
            .iter()
            .position(|b| std::ptr::eq(&**b as *const Values as *const c_void, ptr))
    }

    /// `fmi2GetFMUstate`: saves the instance into `existing` (a state of this instance, which is
    /// overwritten) or, when that is null, into a new state; returns the state's address.
    pub fn get_fmu_state(&mut self, existing: *mut c_void) -> Result<*mut c_void, Fmi2Status> {
        const F: &str = "fmi2GetFMUstate";
        if !self.allowed(
            F,
            &[Instantiated, InitializationMode, StepComplete, Terminated],
        ) {
            return Err(Fmi2Status::Error);
        }
        let snapshot = Box::new(self.values.clone());
        if existing.is_null() {
            self.saved.push(snapshot);
        } else {
            let Some(i) = self.saved_index(existing) else {
                return Err(self.refuse(F, "*FMUstate is not an FMU state of this instance"));
            };
            *self.saved[i] = *snapshot;
        }
        let last = if existing.is_null() {
            self.saved.len() - 1
        } else {
            self.saved_index(existing).unwrap_or(0)
        };
        Ok(&mut *self.saved[last] as *mut Values as *mut c_void)
    }

    /// `fmi2SetFMUstate`: puts back the state saved at `ptr` (one of this instance's).
    pub fn set_fmu_state(&mut self, ptr: *mut c_void) -> Fmi2Status {
        const F: &str = "fmi2SetFMUstate";
        if !self.allowed(F, ANY) {
            return Fmi2Status::Error;
        }
        match self.saved_index(ptr) {
            Some(i) => {
                self.values = (*self.saved[i]).clone();
                Fmi2Status::Ok
            }
            None => self.refuse(F, "FMUstate is not an FMU state of this instance"),
        }
    }

    /// `fmi2FreeFMUstate`: frees the state saved at `ptr` (null: nothing to do).
    pub fn free_fmu_state(&mut self, ptr: *mut c_void) -> Fmi2Status {
        const F: &str = "fmi2FreeFMUstate";
        if !self.allowed(F, ANY) {
            return Fmi2Status::Error;
        }
        if ptr.is_null() {
            return Fmi2Status::Ok;
        }
        match self.saved_index(ptr) {
            Some(i) => {
                self.saved.swap_remove(i);
                Fmi2Status::Ok
            }
            None => self.refuse(F, "*FMUstate is not an FMU state of this instance"),
        }
    }
}
