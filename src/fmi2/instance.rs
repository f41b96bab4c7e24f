//! One FMU instance: the FMI state machine, argument checks and the logger, around a `Model`.

use std::collections::HashSet;

use fmi::fmi2::binding::{
    fmi2Boolean, fmi2CallbackFunctions, fmi2Component, fmi2FMUstate, fmi2Status,
    fmi2Status_fmi2Discard as DISCARD, fmi2Status_fmi2Error as ERROR, fmi2Status_fmi2OK as OK,
    fmi2Status_fmi2Warning as WARNING,
};

use super::logging::{self, Category};
use crate::model::{Model, ModelError};
use crate::model_description::GUID;
use crate::model_description::{
    BaseType, Causality, VARIABLES, Variability, VariableInfo, Variables, variable_index,
};
use crate::state_format::{self, Fields, Value};

/// Tells a live instance from a freed or foreign pointer.
const MAGIC: u64 = 0x5143_4153_4650_4d55; // "QCASFPMU"

/// FMI 2.0 Co-Simulation states (section 4.2.4). stepInProgress and stepCanceled never occur:
/// steps run synchronously.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum State {
    Instantiated,
    InitializationMode,
    StepComplete,
    StepFailed,
    Terminated,
    Error,
    Fatal,
    /// Model Exchange.
    EventMode,
    /// Model Exchange.
    ContinuousTimeMode,
}

/// The interface an instance was created for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    ModelExchange,
    CoSimulation,
}

impl State {
    pub const ANY_BUT_FATAL: &'static [State] = &[
        State::Instantiated,
        State::InitializationMode,
        State::StepComplete,
        State::StepFailed,
        State::Terminated,
        State::Error,
        State::EventMode,
        State::ContinuousTimeMode,
    ];
    pub const GET_VALUES: &'static [State] = &[
        State::InitializationMode,
        State::StepComplete,
        State::StepFailed,
        State::Terminated,
        State::Error,
        State::EventMode,
        State::ContinuousTimeMode,
    ];
    pub const SET_VALUES: &'static [State] = &[
        State::Instantiated,
        State::InitializationMode,
        State::StepComplete,
        State::EventMode,
        State::ContinuousTimeMode,
    ];
    /// Model Exchange: fmi2GetDerivatives, fmi2GetEventIndicators, fmi2GetContinuousStates.
    pub const ME_EVALUATED: &'static [State] = &[
        State::EventMode,
        State::ContinuousTimeMode,
        State::Terminated,
        State::Error,
    ];
    pub const GET_SET_STATE: &'static [State] = Self::ANY_BUT_FATAL;

    pub fn name(self) -> &'static str {
        match self {
            State::Instantiated => "Instantiated",
            State::InitializationMode => "InitializationMode",
            State::StepComplete => "StepComplete",
            State::StepFailed => "StepFailed",
            State::Terminated => "Terminated",
            State::Error => "Error",
            State::Fatal => "Fatal",
            State::EventMode => "EventMode",
            State::ContinuousTimeMode => "ContinuousTimeMode",
        }
    }
}

impl State {
    fn code(self) -> i64 {
        self as i64
    }

    /// A saved state is any but Fatal (FMU states cannot be taken in Fatal).
    fn from_code(code: i64) -> Option<State> {
        Self::ANY_BUT_FATAL
            .iter()
            .copied()
            .find(|s| s.code() == code)
    }
}

/// A snapshot behind an `fmi2FMUstate`.
struct Snapshot {
    model: Model,
    state: State,
    terminate_requested: bool,
}

pub struct Instance {
    magic: u64,
    pub kind: Kind,
    pub name: String,
    pub resource_location: String,
    callbacks: fmi2CallbackFunctions,
    pub visible: bool,
    enabled: [bool; Category::ALL.len()],
    pub state: State,
    pub model: Model,
    terminate_requested: bool,
    /// Addresses of the FMU states this instance handed out and has not freed.
    snapshots: HashSet<usize>,
}

impl Instance {
    pub fn new(
        kind: Kind,
        name: String,
        resource_location: String,
        callbacks: fmi2CallbackFunctions,
        visible: bool,
        logging_on: bool,
    ) -> Self {
        Instance {
            magic: MAGIC,
            kind,
            name,
            resource_location,
            callbacks,
            visible,
            enabled: [logging_on; Category::ALL.len()],
            state: State::Instantiated,
            model: Model::new(),
            terminate_requested: false,
            snapshots: HashSet::new(),
        }
    }

    /// # Safety
    /// `c` must be null or a pointer from `fmi2Instantiate`; a freed or foreign pointer is
    /// detected only as far as its memory still reads as a wrong magic number.
    pub unsafe fn from_component<'a>(c: fmi2Component) -> Option<&'a mut Instance> {
        if c.is_null() || !(c as usize).is_multiple_of(std::mem::align_of::<Instance>()) {
            return None;
        }
        // SAFETY: non-null and aligned; the importer passes what fmi2Instantiate returned.
        let instance = unsafe { &mut *c.cast::<Instance>() };
        (instance.magic == MAGIC).then_some(instance)
    }

    /// # Safety
    /// As `from_component`; `c` must not be used afterwards.
    pub unsafe fn free(c: fmi2Component) {
        // SAFETY: as documented.
        if let Some(instance) = unsafe { Self::from_component(c) } {
            instance.magic = 0;
            // SAFETY: the pointer came from Box::into_raw in fmi2Instantiate.
            drop(unsafe { Box::from_raw(c.cast::<Instance>()) });
        }
    }

    fn is_enabled(&self, category: Category) -> bool {
        self.enabled.get(category.index()).copied().unwrap_or(false)
    }

    pub fn log(&self, status: fmi2Status, category: Category, message: &str) {
        if self.is_enabled(category)
            || self.is_enabled(Category::All)
            || logging::always_reported(status)
        {
            logging::call_logger(
                &self.callbacks,
                &self.name,
                status,
                category.name(),
                message,
            );
        }
    }

    pub fn log_call(&self, function: &str) {
        if self.is_enabled(Category::Calls) {
            self.log(
                OK,
                Category::Calls,
                &format!("{function} (state {})", self.state.name()),
            );
        }
    }

    /// Logs an error and returns fmi2Error; the instance stays in its state (the call had no
    /// effect), so the importer may correct the call.
    pub fn error(&self, message: &str) -> fmi2Status {
        self.log(ERROR, Category::StatusError, message);
        ERROR
    }

    pub fn unsupported(&self, function: &str, capability: &str) -> fmi2Status {
        self.error(&format!(
            "{function} is not supported by this FMU ({capability} is not declared in its modelDescription.xml)"
        ))
    }

    /// True if the current state allows `function`; otherwise logs which state it is in and
    /// which states allow it.
    pub fn allow(&self, function: &str, states: &[State]) -> bool {
        if states.contains(&self.state) {
            return true;
        }
        let allowed: Vec<&str> = states.iter().map(|s| s.name()).collect();
        self.error(&format!(
            "{function} must not be called in state {}; it is allowed in: {}",
            self.state.name(),
            allowed.join(", ")
        ));
        false
    }

    pub fn set_debug_logging(&mut self, on: bool, categories: &[Category]) {
        if categories.is_empty() {
            self.enabled = [on; Category::ALL.len()];
        } else {
            for &c in categories {
                if c == Category::All {
                    self.enabled = [on; Category::ALL.len()];
                } else {
                    if let Some(slot) = self.enabled.get_mut(c.index()) {
                        *slot = on;
                    }
                }
            }
        }
    }

    pub fn reset(&mut self) {
        self.model = Model::new();
        self.state = State::Instantiated;
        self.terminate_requested = false;
    }

    pub fn wants_to_terminate(&self) -> bool {
        self.terminate_requested
    }

    /// Initializes the model if a parameter changed since the last time; logs the notes.
    pub fn ensure_initialized(&mut self, function: &str) -> bool {
        if self.model.is_initialized() {
            return true;
        }
        match self.model.initialize() {
            Ok(notes) => {
                for note in notes {
                    let status = if note.contains("repeats") {
                        WARNING
                    } else {
                        OK
                    };
                    let category = if status == WARNING {
                        Category::StatusWarning
                    } else {
                        Category::Solver
                    };
                    self.log(status, category, &note);
                }
                true
            }
            Err(e) => {
                self.error(&format!("{function}: {e}"));
                false
            }
        }
    }

    fn lookup(
        &self,
        function: &str,
        base: BaseType,
        vr: u32,
    ) -> Result<&'static VariableInfo, fmi2Status> {
        match variable_index(base, vr).and_then(|i| VARIABLES.get(i)) {
            Some(info) => Ok(info),
            None => Err(self.error(&format!(
                "{function}: {vr} is not the value reference of any {} variable of this FMU (see modelDescription.xml)",
                base.name()
            ))),
        }
    }

    pub fn get_values<T>(
        &mut self,
        function: &str,
        base: BaseType,
        vrs: Option<&[u32]>,
        values: Option<&mut [T]>,
        read: impl Fn(&Variables, u32) -> Option<T>,
    ) -> fmi2Status {
        if !self.allow(function, State::GET_VALUES) {
            return ERROR;
        }
        let (Some(vrs), Some(values)) = (vrs, values) else {
            return self.error(&format!(
                "{function}: vr or value is a null pointer while nvr > 0"
            ));
        };
        let mut infos = Vec::with_capacity(vrs.len());
        for &vr in vrs {
            match self.lookup(function, base, vr) {
                Ok(info) => infos.push(info),
                Err(status) => return status,
            }
        }
        let computed = infos.iter().any(|i| {
            matches!(
                i.causality,
                Causality::Output | Causality::CalculatedParameter
            )
        });
        if computed && self.state == State::InitializationMode && !self.ensure_initialized(function)
        {
            return ERROR;
        }
        // Model Exchange: outputs follow the time and states the importer set.
        if computed
            && matches!(self.state, State::EventMode | State::ContinuousTimeMode)
            && let Err(e) = self.model.refresh_outputs()
        {
            return self.error(&format!("{function}: {e}"));
        }
        for (info, slot) in infos.iter().zip(values.iter_mut()) {
            match read(&self.model.variables, info.value_reference) {
                Some(v) => *slot = v,
                None => {
                    return self.error(&format!(
                        "{function}: {} cannot be read as {}",
                        info.name,
                        base.name()
                    ));
                }
            }
        }
        OK
    }

    pub fn set_values<T: Copy>(
        &mut self,
        function: &str,
        base: BaseType,
        vrs: Option<&[u32]>,
        values: Option<&[T]>,
        write: impl Fn(&mut Variables, &VariableInfo, T) -> Result<(), String>,
    ) -> fmi2Status {
        if !self.allow(function, State::SET_VALUES) {
            return ERROR;
        }
        let (Some(vrs), Some(values)) = (vrs, values) else {
            return self.error(&format!(
                "{function}: vr or value is a null pointer while nvr > 0"
            ));
        };
        // All or nothing: write into a copy and commit only if every value was accepted.
        let mut updated = self.model.variables.clone();
        let mut parameters_changed = false;
        for (&vr, &value) in vrs.iter().zip(values.iter()) {
            let info = match self.lookup(function, base, vr) {
                Ok(info) => info,
                Err(status) => return status,
            };
            let before_init = matches!(self.state, State::Instantiated | State::InitializationMode);
            match (info.causality, info.variability) {
                (Causality::Input, _) => {}
                (Causality::Parameter, Variability::Tunable) => parameters_changed = true,
                (Causality::Parameter, _) if before_init => parameters_changed = true,
                (Causality::Parameter, _) => {
                    return self.error(&format!(
                        "{function}: {} is a fixed parameter; it can be set only before fmi2ExitInitializationMode \
                         (state is {}); use fmi2Reset to change it",
                        info.name,
                        self.state.name()
                    ));
                }
                (causality, _) => {
                    return self.error(&format!(
                        "{function}: {} is a{} and cannot be set; only parameters and inputs can",
                        info.name,
                        match causality {
                            Causality::Output => "n output",
                            Causality::CalculatedParameter => " calculated parameter",
                            _ => " local or independent variable",
                        }
                    ));
                }
            }
            if let Err(message) = write(&mut updated, info, value) {
                return self.error(&format!("{function}: {message}"));
            }
        }
        self.model.variables = updated;
        match self.state {
            State::Instantiated | State::InitializationMode => self.model.invalidate(),
            _ => {
                if parameters_changed {
                    self.model.invalidate();
                    if !self.ensure_initialized(function) {
                        return ERROR;
                    }
                } else if let Err(e) = self.model.refresh_outputs() {
                    return self.error(&format!("{function}: {e}"));
                }
            }
        }
        OK
    }

    pub fn do_step(&mut self, current: f64, h: f64) -> fmi2Status {
        if self.kind != Kind::CoSimulation {
            return self.error(
                "fmi2DoStep is a Co-Simulation function; this instance was instantiated for Model Exchange",
            );
        }
        if !self.allow("fmi2DoStep", &[State::StepComplete]) {
            return ERROR;
        }
        if !(h.is_finite() && h > 0.0 && (current + h).is_finite()) {
            return self.error(&format!(
                "fmi2DoStep: communicationStepSize = {h} is invalid: it must be finite and > 0"
            ));
        }
        // The model checks the communication point (absolute tolerance tied to the substep),
        // the work of the call and the clock's resolution.
        match self.model.do_step_at(current, h) {
            Ok(substeps) => {
                if self.is_enabled(Category::Solver) || self.is_enabled(Category::All) {
                    self.log(
                        OK,
                        Category::Solver,
                        &format!(
                            "fmi2DoStep: t = {current} s to {} s in {substeps} RK4 substeps",
                            current + h
                        ),
                    );
                }
                OK
            }
            Err(ModelError::Discard {
                message,
                last_successful_time,
            }) => {
                self.state = State::StepFailed;
                self.terminate_requested = true;
                self.log(
                    DISCARD,
                    Category::StatusDiscard,
                    &format!(
                        "fmi2DoStep: {message}; the step was cut at t = {last_successful_time} s \
                         (fmi2GetRealStatus(fmi2LastSuccessfulTime)) and the FMU cannot continue"
                    ),
                );
                DISCARD
            }
            Err(e) => self.error(&format!("fmi2DoStep: {e}")),
        }
    }

    /// Logs a Discard (the importer may retry, e.g. with a smaller step) and returns it.
    pub fn discard(&self, message: &str) -> fmi2Status {
        self.log(DISCARD, Category::StatusDiscard, message);
        DISCARD
    }

    /// fmi2NewDiscreteStates: checks the air-bag volume (collapse is an error at its event),
    /// refreshes the outputs, samples the peak, and returns the next time event.
    pub fn handle_event(&mut self) -> Result<Option<f64>, fmi2Status> {
        match self.model.event_indicators() {
            Ok([_, volume]) if volume <= 0.0 => {
                self.state = State::Error;
                return Err(self.error(&format!(
                    "fmi2NewDiscreteStates: the air-bag volume reached {volume:.3e} m3 at t = {} s: \
                     the bag collapsed (bump stops are not modelled); the simulation cannot continue",
                    self.model.time()
                )));
            }
            Ok(_) => {}
            Err(e) => return Err(self.error(&format!("fmi2NewDiscreteStates: {e}"))),
        }
        if let Err(e) = self
            .model
            .refresh_outputs()
            .and_then(|()| self.model.record_peak())
        {
            return Err(self.error(&format!("fmi2NewDiscreteStates: {e}")));
        }
        Ok(self.model.next_time_event())
    }

    /// fmi2GetDirectionalDerivative: seeds `seed` on the `knowns` (states or the inputs q_in,
    /// dq_in) and returns the derivatives of the `unknowns` (state derivatives or outputs).
    pub fn directional_derivative(
        &mut self,
        unknowns: &[u32],
        knowns: &[u32],
        seed: &[f64],
        out: &mut [f64],
    ) -> fmi2Status {
        use crate::model_description::{STATES, vr};
        let function = "fmi2GetDirectionalDerivative";
        let mut d_states = nalgebra::SVector::<f64, { crate::model::STATES }>::zeros();
        let mut d_inputs = [0.0; 2];
        for (&known, &value) in knowns.iter().zip(seed) {
            if let Some(i) = STATES.iter().position(|&(state, _)| state == known) {
                if let Some(slot) = d_states.get_mut(i) {
                    *slot += value;
                }
            } else if known == vr::q_in {
                d_inputs[0] += value;
            } else if known == vr::dq_in {
                d_inputs[1] += value;
            } else {
                return self.error(&format!(
                    "{function}: value reference {known} is neither a continuous state nor the input q_in or dq_in"
                ));
            }
        }
        if let Err(e) = self.model.refresh_outputs() {
            return self.error(&format!("{function}: {e}"));
        }
        let derivative = match self.model.directional_derivative(&d_states, d_inputs) {
            Ok(f) => f,
            Err(e) => return self.error(&format!("{function}: {e}")),
        };
        for (&unknown, slot) in unknowns.iter().zip(out.iter_mut()) {
            match derivative(unknown) {
                Some(value) => *slot = value,
                None => {
                    return self.error(&format!(
                        "{function}: value reference {unknown} has no directional derivative (it is discrete, \
                         not a function of the states and inputs, or not a Real)"
                    ));
                }
            }
        }
        OK
    }

    /// The snapshot behind `state` if this instance handed it out and has not freed it; any
    /// other pointer (null, foreign, freed, garbage) is recognised without being dereferenced.
    fn snapshot(&mut self, state: fmi2FMUstate) -> Option<&mut Snapshot> {
        if !self.snapshots.contains(&(state as usize)) {
            return None;
        }
        // SAFETY: the address is in the registry: it came from Box::into_raw below and has not
        // been freed (free_fmu_state removes it first).
        Some(unsafe { &mut *state.cast::<Snapshot>() })
    }

    fn keep(&mut self, snapshot: Snapshot) -> fmi2FMUstate {
        let state: fmi2FMUstate = Box::into_raw(Box::new(snapshot)).cast();
        self.snapshots.insert(state as usize);
        state
    }

    pub fn get_fmu_state(&mut self, slot: &mut fmi2FMUstate) -> fmi2Status {
        let snapshot = Snapshot {
            model: self.model.clone(),
            state: self.state,
            terminate_requested: self.terminate_requested,
        };
        if slot.is_null() {
            *slot = self.keep(snapshot);
            return OK;
        }
        // FMI 2.0: a non-null *FMUstate is an earlier state to be overwritten.
        match self.snapshot(*slot) {
            Some(existing) => {
                *existing = snapshot;
                OK
            }
            None => self
                .error("fmi2GetFMUstate: *FMUstate is neither null nor a state of this instance"),
        }
    }

    pub fn serialized_state(
        &mut self,
        function: &str,
        state: fmi2FMUstate,
    ) -> Result<Vec<u8>, fmi2Status> {
        match self.snapshot(state) {
            Some(snapshot) => Ok(snapshot.serialize()),
            None => Err(self.error(&format!(
                "{function}: FMUstate is null or not a state of this instance"
            ))),
        }
    }

    pub fn deserialize_state(&mut self, bytes: &[u8], slot: &mut fmi2FMUstate) -> fmi2Status {
        let snapshot = match Snapshot::deserialize(bytes) {
            Ok(s) => s,
            Err(message) => return self.error(&format!("fmi2DeSerializeFMUstate: {message}")),
        };
        match self.snapshot(*slot) {
            Some(existing) => *existing = snapshot,
            None => *slot = self.keep(snapshot),
        }
        OK
    }

    pub fn free_fmu_state(&mut self, slot: &mut fmi2FMUstate) -> fmi2Status {
        if slot.is_null() {
            return OK; // FMI 2.0: freeing a null state does nothing
        }
        if !self.snapshots.remove(&(*slot as usize)) {
            return self.error("fmi2FreeFMUstate: *FMUstate is not a state of this instance (or was freed already)");
        }
        // SAFETY: the address was in the registry, so it came from Box::into_raw in `keep`.
        drop(unsafe { Box::from_raw((*slot).cast::<Snapshot>()) });
        *slot = std::ptr::null_mut();
        OK
    }

    pub fn set_input_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &[f64],
    ) -> fmi2Status {
        let saved = self.model.input_derivatives();
        for ((&r, &order), &value) in vrs.iter().zip(orders).zip(values) {
            if let Err(message) = self.model.set_input_derivative(r, order, value) {
                self.model.restore_input_derivatives(saved);
                return self.error(&format!("fmi2SetRealInputDerivatives: {message}"));
            }
        }
        OK
    }

    pub fn set_fmu_state(&mut self, state: fmi2FMUstate) -> fmi2Status {
        match self.snapshot(state) {
            Some(snapshot) => {
                let (model, fmi_state, terminate) = (
                    snapshot.model.clone(),
                    snapshot.state,
                    snapshot.terminate_requested,
                );
                self.model = model;
                self.state = fmi_state;
                self.terminate_requested = terminate;
                OK
            }
            None => self.error("fmi2SetFMUstate: FMUstate is null or not a state of this instance"),
        }
    }
}

impl Drop for Instance {
    /// States the importer did not free go with their instance.
    fn drop(&mut self) {
        for address in self.snapshots.drain() {
            // SAFETY: every registered address came from Box::into_raw in `keep`.
            drop(unsafe { Box::from_raw(address as *mut Snapshot) });
        }
    }
}

impl Snapshot {
    /// The serialized form (see `state_format`): the model's fields and the FMI state.
    fn serialize(&self) -> Vec<u8> {
        let mut fields = self.model.state_fields();
        fields.push(("fmi.state".into(), Value::Integers(vec![self.state.code()])));
        fields.push((
            "fmi.terminate_requested".into(),
            Value::Booleans(vec![self.terminate_requested]),
        ));
        state_format::encode(GUID, &fields)
    }

    fn deserialize(bytes: &[u8]) -> Result<Snapshot, String> {
        let fields = Fields(state_format::decode(bytes, GUID).map_err(|e| e.to_string())?);
        let model = Model::from_state_fields(&fields).map_err(|e| e.to_string())?;
        let code = fields.integer("fmi.state").map_err(|e| e.to_string())?;
        let state =
            State::from_code(code).ok_or_else(|| format!("fmi.state = {code} is no FMI state"))?;
        Ok(Snapshot {
            model,
            state,
            terminate_requested: fields
                .boolean("fmi.terminate_requested")
                .map_err(|e| e.to_string())?,
        })
    }
}

pub fn write_real(vars: &mut Variables, info: &VariableInfo, value: f64) -> Result<(), String> {
    if !value.is_finite() {
        return Err(format!(
            "{} = {value} is not allowed: values must be finite",
            info.name
        ));
    }
    info.check_range(value)?;
    if vars.set_real(info.value_reference, value) {
        Ok(())
    } else {
        Err(format!("{} cannot be set", info.name))
    }
}

pub fn write_integer(vars: &mut Variables, info: &VariableInfo, value: i32) -> Result<(), String> {
    if info.enumeration_items.is_none() {
        info.check_range(f64::from(value))?;
    }
    match vars.set_integer(info.value_reference, value) {
        Ok(true) => Ok(()),
        Ok(false) => Err(format!("{} cannot be set", info.name)),
        Err(()) => Err(format!(
            "{} = {value} is not an item of its enumeration; allowed: {}",
            info.name,
            info.enumeration_items.unwrap_or("")
        )),
    }
}

pub fn write_boolean(
    vars: &mut Variables,
    info: &VariableInfo,
    value: fmi2Boolean,
) -> Result<(), String> {
    if vars.set_boolean(info.value_reference, value != 0) {
        Ok(())
    } else {
        Err(format!("{} cannot be set", info.name))
    }
}
