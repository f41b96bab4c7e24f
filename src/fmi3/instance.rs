//! One FMI 3.0 instance: the FMI 3.0 state machine, argument checks and the logger, around the
//! same [`Model`] the FMI 2.0 layer drives.

use std::collections::HashSet;
use std::ffi::CString;

use fmi::fmi3::binding::{
    fmi3FMUState, fmi3InstanceEnvironment, fmi3LogMessageCallback, fmi3Status,
    fmi3Status_fmi3Discard as DISCARD, fmi3Status_fmi3Error as ERROR,
    fmi3Status_fmi3Fatal as FATAL, fmi3Status_fmi3OK as OK, fmi3Status_fmi3Warning as WARNING,
};

use super::model_description::{ENUMERATIONS, EVENT_INDICATORS, TIME};
use crate::fmi2::FmuModel;
use crate::fmi2::model_api::Scalar;
use crate::fmi2::published::{Published, Publisher};
use crate::fmi2::registry::{RefusalLog, Registered};
use crate::model::{Model, ModelError};
use crate::model_description::{
    BaseType, Causality, GUID, LOG_CATEGORIES, STATES, VARIABLES, Variability, VariableInfo,
    Variables, variable_index,
};
use crate::state_format::{self, Fields, Value};

/// The FMI standard recorded in serialized states: (major, minor).
pub const STANDARD: [i64; 2] = [3, 0];

/// FMI 3.0 states (section 2.3 of the standard; no configuration or clock modes: the FMU has no
/// structural parameters and no clocks). `Error` is entered when the model cannot go on (the air
/// bag collapsed at an event), `Fatal` after an internal error.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum State {
    Instantiated,
    InitializationMode,
    EventMode,
    StepMode,
    ContinuousTimeMode,
    Terminated,
    Error,
    Fatal,
}

impl State {
    pub const ANY_BUT_FATAL: &'static [State] = &[
        State::Instantiated,
        State::InitializationMode,
        State::EventMode,
        State::StepMode,
        State::ContinuousTimeMode,
        State::Terminated,
        State::Error,
    ];
    pub const GET_VALUES: &'static [State] = &[
        State::InitializationMode,
        State::EventMode,
        State::StepMode,
        State::ContinuousTimeMode,
        State::Terminated,
        State::Error,
    ];
    pub const SET_VALUES: &'static [State] = &[
        State::Instantiated,
        State::InitializationMode,
        State::EventMode,
        State::StepMode,
        State::ContinuousTimeMode,
    ];
    /// Model Exchange evaluations: derivatives, event indicators, states.
    pub const ME_EVALUATED: &'static [State] = &[
        State::InitializationMode,
        State::EventMode,
        State::ContinuousTimeMode,
        State::Terminated,
        State::Error,
    ];

    pub fn name(self) -> &'static str {
        match self {
            State::Instantiated => "Instantiated",
            State::InitializationMode => "InitializationMode",
            State::EventMode => "EventMode",
            State::StepMode => "StepMode",
            State::ContinuousTimeMode => "ContinuousTimeMode",
            State::Terminated => "Terminated",
            State::Error => "Error",
            State::Fatal => "Fatal",
        }
    }

    fn code(self) -> i64 {
        self as i64
    }

    fn from_code(code: i64) -> Option<State> {
        Self::ANY_BUT_FATAL
            .iter()
            .copied()
            .find(|s| s.code() == code)
    }
}

/// The interface an instance was created for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    ModelExchange,
    CoSimulation,
}

impl Kind {
    fn code(self) -> i64 {
        match self {
            Kind::ModelExchange => 1,
            Kind::CoSimulation => 2,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Kind::ModelExchange => "Model Exchange",
            Kind::CoSimulation => "Co-Simulation",
        }
    }
}

/// FMI 3.0 variable types this FMU uses (the others have no variables).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Type3 {
    Float64,
    Int32,
    /// Enumerations are read and written with fmi3GetInt64 / fmi3SetInt64.
    Int64,
    Boolean,
}

impl Type3 {
    pub fn name(self) -> &'static str {
        match self {
            Type3::Float64 => "Float64",
            Type3::Int32 => "Int32",
            Type3::Int64 => "Int64 (Enumeration)",
            Type3::Boolean => "Boolean",
        }
    }
}

/// What a value reference names in FMI 3.0.
#[derive(Clone, Copy)]
enum Target {
    Variable(&'static VariableInfo),
    Time,
    EventIndicator(usize),
}

fn type_of(info: &VariableInfo) -> Type3 {
    match info.base_type {
        BaseType::Real => Type3::Float64,
        BaseType::Integer if ENUMERATIONS.contains(&info.value_reference) => Type3::Int64,
        BaseType::Integer => Type3::Int32,
        BaseType::Boolean | BaseType::String => Type3::Boolean,
    }
}

/// The variable with this reference, whatever its FMI 3.0 type.
fn any_variable(r: u32) -> Option<&'static VariableInfo> {
    [BaseType::Real, BaseType::Integer, BaseType::Boolean]
        .into_iter()
        .find_map(|b| variable_index(b, r).and_then(|i| VARIABLES.get(i)))
}

/// A snapshot behind an `fmi3FMUState`.
struct Snapshot {
    model: Model,
    state: State,
    kind: Kind,
    terminate_requested: bool,
}

pub struct Instance {
    pub kind: Kind,
    pub name: String,
    pub resource_path: String,
    environment: fmi3InstanceEnvironment,
    logger: fmi3LogMessageCallback,
    enabled: [bool; 7],
    pub state: State,
    pub model: Model,
    /// Co-Simulation: the importer asked for Event Mode (fmi3InstantiateCoSimulation).
    pub event_mode_used: bool,
    terminate_requested: bool,
    /// Co-Simulation: an input was set, or a step left the outputs to the first read
    /// (`Model::outputs_pending`), since the outputs were last computed; they are computed
    /// when next read (as FMI 2.0's `Instance::outputs_stale`).
    outputs_stale: bool,
    /// Something read the outputs since the last step (as FMI 2.0's `Instance::outputs_read`):
    /// the next step computes them, else it leaves them to the first read.
    outputs_read: bool,
    snapshots: HashSet<usize>,
    /// The values of the variables fmi3GetFloat64 read last, published for reads without the
    /// busy bit (as FMI 2.0's, `crate::fmi2::published`).
    pub publisher: Publisher,
}

/// The FMI 3.0 instance is held by the same registry as FMI 2.0's (`crate::fmi2::registry`):
/// an instance pointer is recognised by arithmetic, never read when freed or foreign, and a
/// concurrent call is refused by the entry's busy bit. Its tag is distinct from the FMI 2.0
/// models' (asserted in `crate::fmi3`).
impl Registered for Instance {
    const TAG: u8 = 3;
    fn attach(&mut self, block: &'static Published, identity: u64) {
        self.publisher.attach(block, identity);
    }
}

/// An instance's logger, copied for the registry's log lines of refused calls.
pub struct RefusalLogger {
    logger: fmi3LogMessageCallback,
    environment: fmi3InstanceEnvironment,
    name: String,
}

// SAFETY: written once, at instantiation, and only read afterwards. FMI 3.0 lets the FMU call
// the importer's logMessage from whichever thread calls the FMU, with its environment pointer,
// which the FMU only passes back.
unsafe impl Send for RefusalLogger {}
// SAFETY: as above; all access is by shared reference.
unsafe impl Sync for RefusalLogger {}

impl RefusalLog for RefusalLogger {
    fn log_refusal(&self, message: &str) {
        call_logger(
            self.logger,
            self.environment,
            ERROR,
            "logStatusError",
            &format!("{message} ({})", self.name),
        );
    }
}

fn c_string(s: &str) -> CString {
    CString::new(s.replace('\0', " ")).unwrap_or_default()
}

/// Calls the importer's logMessage (FMI 3.0: not variadic, the message is plain text).
pub fn call_logger(
    logger: fmi3LogMessageCallback,
    environment: fmi3InstanceEnvironment,
    status: fmi3Status,
    category: &str,
    message: &str,
) {
    let Some(log) = logger else { return };
    let category = c_string(category);
    let message = c_string(message);
    // SAFETY: the importer's callback; both strings are NUL-terminated and outlive the call.
    unsafe { log(environment, status, category.as_ptr(), message.as_ptr()) }
}

fn category_for(status: fmi3Status) -> &'static str {
    #[allow(non_upper_case_globals)]
    match status {
        WARNING => "logStatusWarning",
        DISCARD => "logStatusDiscard",
        ERROR => "logStatusError",
        FATAL => "logStatusFatal",
        _ => "logSolver",
    }
}

impl Instance {
    pub fn new(
        kind: Kind,
        name: String,
        resource_path: String,
        environment: fmi3InstanceEnvironment,
        logger: fmi3LogMessageCallback,
        logging_on: bool,
        event_mode_used: bool,
    ) -> Self {
        Instance {
            kind,
            name,
            resource_path,
            environment,
            logger,
            enabled: [logging_on; 7],
            state: State::Instantiated,
            model: Model::new(),
            event_mode_used,
            terminate_requested: false,
            outputs_stale: false,
            outputs_read: true,
            snapshots: HashSet::new(),
            publisher: Publisher::detached(),
        }
    }

    /// Where a refused call on this instance is logged: its logger, reachable while another
    /// thread uses the instance (see the registry).
    pub fn refusal_log(&self) -> RefusalLogger {
        RefusalLogger {
            logger: self.logger,
            environment: self.environment,
            name: self.name.clone(),
        }
    }

    /// Inlined: with a constant category the search folds to two loads.
    #[inline(always)]
    fn is_enabled(&self, category: &str) -> bool {
        let on = |name: &str| {
            LOG_CATEGORIES
                .iter()
                .position(|c| *c == name)
                .and_then(|i| self.enabled.get(i))
                .copied()
                .unwrap_or(false)
        };
        on(category) || on("logAll")
    }

    pub fn log(&self, status: fmi3Status, category: &str, message: &str) {
        let always = matches!(status, DISCARD | ERROR | FATAL);
        if always || self.is_enabled(category) {
            call_logger(self.logger, self.environment, status, category, message);
        }
    }

    #[inline(always)]
    pub fn log_call(&self, function: &str) {
        if self.is_enabled("logCalls") {
            self.log_call_now(function);
        }
    }

    #[cold]
    #[inline(never)]
    fn log_call_now(&self, function: &str) {
        self.log(
            OK,
            "logCalls",
            &format!("{function} (state {})", self.state.name()),
        );
    }

    /// Logs an error and returns fmi3Error; the instance stays in its state.
    pub fn error(&self, message: &str) -> fmi3Status {
        self.log(ERROR, category_for(ERROR), message);
        ERROR
    }

    pub fn discard(&self, message: &str) -> fmi3Status {
        self.log(DISCARD, category_for(DISCARD), message);
        DISCARD
    }

    pub fn fatal(&mut self, message: &str) -> fmi3Status {
        self.state = State::Fatal;
        self.log(FATAL, category_for(FATAL), message);
        FATAL
    }

    pub fn unsupported(&self, function: &str, why: &str) -> fmi3Status {
        self.error(&format!("{function} is not supported by this FMU: {why}"))
    }

    /// True if the current state allows `function`; otherwise logs the state it is in and the
    /// states that allow it.
    #[inline(always)]
    pub fn allow(&self, function: &str, states: &[State]) -> bool {
        states.contains(&self.state) || self.refuse_state(function, states)
    }

    #[cold]
    #[inline(never)]
    fn refuse_state(&self, function: &str, states: &[State]) -> bool {
        let allowed: Vec<&str> = states.iter().map(|s| s.name()).collect();
        self.error(&format!(
            "{function} must not be called in state {}; it is allowed in: {}",
            self.state.name(),
            allowed.join(", ")
        ));
        false
    }

    /// True if this instance is of `kind`; otherwise logs that `function` belongs to the other
    /// interface.
    #[inline(always)]
    pub fn only(&self, kind: Kind, function: &str) -> bool {
        self.kind == kind || self.other_kind(kind, function)
    }

    #[cold]
    #[inline(never)]
    fn other_kind(&self, kind: Kind, function: &str) -> bool {
        self.error(&format!(
            "{function} is a {} function; this instance was instantiated for {}",
            kind.name(),
            self.kind.name()
        ));
        false
    }

    /// fmi3SetDebugLogging; unknown categories are refused before anything changes.
    pub fn set_debug_logging(&mut self, on: bool, categories: &[String]) -> fmi3Status {
        let mut indices = Vec::with_capacity(categories.len());
        for c in categories {
            match LOG_CATEGORIES.iter().position(|k| k == c) {
                Some(i) => indices.push(i),
                None => {
                    return self.error(&format!(
                        "fmi3SetDebugLogging: unknown log category {c:?}; known categories: {}",
                        LOG_CATEGORIES.join(", ")
                    ));
                }
            }
        }
        let all = LOG_CATEGORIES.iter().position(|c| *c == "logAll");
        if indices.is_empty() || indices.iter().any(|&i| Some(i) == all) {
            self.enabled = [on; 7];
        } else {
            for i in indices {
                if let Some(slot) = self.enabled.get_mut(i) {
                    *slot = on;
                }
            }
        }
        OK
    }

    pub fn reset(&mut self) {
        self.model = Model::new();
        self.state = State::Instantiated;
        self.terminate_requested = false;
        self.outputs_stale = false;
        self.outputs_read = true;
    }

    /// Recomputes the outputs if an input was set since they were (`outputs_stale`); false,
    /// with the model's reason logged, if the inputs leave it no valid outputs.
    #[inline(always)]
    fn refresh_stale_outputs(&mut self, function: &str) -> bool {
        self.outputs_read = true;
        !self.outputs_stale || self.refresh_now(function)
    }

    // Out of line: the readers stay small (it runs once per read after a step).
    #[inline(never)]
    fn refresh_now(&mut self, function: &str) -> bool {
        if let Err(e) = self.model.refresh_outputs() {
            self.error(&format!("{function}: {e}"));
            return false;
        }
        self.outputs_stale = false;
        true
    }

    /// Initializes the model if a parameter changed since the last time; logs the notes.
    pub fn ensure_initialized(&mut self, function: &str) -> bool {
        if self.model.is_initialized() {
            return true;
        }
        match self.model.initialize() {
            Ok(notes) => {
                for note in notes {
                    if note.contains("repeats") {
                        self.log(WARNING, "logStatusWarning", &note);
                    } else {
                        self.log(OK, "logSolver", &note);
                    }
                }
                true
            }
            Err(e) => {
                self.error(&format!("{function}: {e}"));
                false
            }
        }
    }

    fn lookup(&self, function: &str, ty: Type3, r: u32) -> Result<Target, fmi3Status> {
        if ty == Type3::Float64 {
            if r == TIME {
                return Ok(Target::Time);
            }
            if let Some(i) = EVENT_INDICATORS.iter().position(|e| e.1 == r) {
                return Ok(Target::EventIndicator(i));
            }
        }
        match any_variable(r) {
            Some(info) if type_of(info) == ty => Ok(Target::Variable(info)),
            Some(info) => Err(self.error(&format!(
                "{function}: {} (value reference {r}) is a {} variable, not {}; use fmi3Get{t}/fmi3Set{t}",
                info.name,
                type_of(info).name(),
                ty.name(),
                t = match type_of(info) {
                    Type3::Int64 => "Int64",
                    other => other.name(),
                }
            ))),
            None => Err(self.error(&format!(
                "{function}: {r} is not the value reference of any {} variable of this FMU (see modelDescription.xml)",
                ty.name()
            ))),
        }
    }

    /// Checks the array arguments of fmi3Get*/fmi3Set*: non-null when counts are positive and
    /// one value per scalar reference.
    #[inline]
    pub fn check_counts(&self, function: &str, n_refs: usize, n_values: usize) -> bool {
        n_refs == n_values || self.counts_differ(function, n_refs, n_values)
    }

    #[cold]
    #[inline(never)]
    fn counts_differ(&self, function: &str, n_refs: usize, n_values: usize) -> bool {
        self.error(&format!(
            "{function}: nValues = {n_values} but nValueReferences = {n_refs}; every variable of this FMU is a scalar, so they must be equal"
        ));
        false
    }

    /// fmi3GetFloat64, the hot path of every importer's output loop: in Step Mode, Terminated
    /// and Error (no output to bring up to date first) each value is one table lookup in the
    /// model ([`FmuModel::read_real`], as for fmi2GetReal). Time, the event indicators, what
    /// the table does not answer and the other states take [`Self::get_values`], which gives
    /// the same values and refusals.
    #[inline]
    pub fn get_float64s(&mut self, vrs: Option<&[u32]>, values: Option<&mut [f64]>) -> fmi3Status {
        const FUNCTION: &str = "fmi3GetFloat64";
        let real = |v| match v {
            Scalar::Real(x) => Some(x),
            _ => None,
        };
        let (Some(vrs), Some(values)) = (vrs, values) else {
            return self.get_values(FUNCTION, Type3::Float64, None, None::<&mut [f64]>, real);
        };
        if !self.refresh_stale_outputs(FUNCTION) {
            return ERROR;
        }
        if matches!(
            self.state,
            State::StepMode | State::Terminated | State::Error
        ) && vrs.iter().zip(values.iter_mut()).all(|(&r, slot)| {
            match FmuModel::read_real(&self.model, r) {
                Some(v) => {
                    *slot = v;
                    true
                }
                None => false,
            }
        }) {
            if self.may_publish() {
                self.publisher.want(vrs);
                self.publish();
            }
            return OK;
        }
        self.get_values(FUNCTION, Type3::Float64, Some(vrs), Some(values), real)
    }

    /// Whether a read now gives [`FmuModel::read_real`]'s values with nothing else to do (no
    /// refresh, no log line), so that they may be published for reads without the busy bit.
    #[inline(always)]
    fn may_publish(&self) -> bool {
        self.kind == Kind::CoSimulation
            && self.state == State::StepMode
            && !self.outputs_stale
            && !self.is_enabled("logCalls")
    }

    #[inline(never)]
    fn publish(&mut self) {
        let model = &self.model;
        self.publisher.publish(|vr| FmuModel::read_real(model, vr));
    }

    pub fn get_values<T>(
        &mut self,
        function: &str,
        ty: Type3,
        vrs: Option<&[u32]>,
        values: Option<&mut [T]>,
        convert: impl Fn(Scalar) -> Option<T>,
    ) -> fmi3Status {
        if !self.allow(function, State::GET_VALUES) || !self.refresh_stale_outputs(function) {
            return ERROR;
        }
        let (Some(vrs), Some(values)) = (vrs, values) else {
            return self.error(&format!(
                "{function}: valueReferences or values is a null pointer while nValueReferences > 0"
            ));
        };
        let mut targets = Vec::with_capacity(vrs.len());
        for &r in vrs {
            match self.lookup(function, ty, r) {
                Ok(t) => targets.push(t),
                Err(status) => return status,
            }
        }
        let computed = targets.iter().any(|t| match t {
            Target::Variable(i) => matches!(
                i.causality,
                Causality::Output | Causality::CalculatedParameter
            ),
            Target::EventIndicator(_) => true,
            Target::Time => false,
        });
        if computed && self.state == State::InitializationMode && !self.ensure_initialized(function)
        {
            return ERROR;
        }
        if computed
            && matches!(self.state, State::EventMode | State::ContinuousTimeMode)
            && let Err(e) = self.model.refresh_outputs()
        {
            return self.error(&format!("{function}: {e}"));
        }
        let indicators = if targets
            .iter()
            .any(|t| matches!(t, Target::EventIndicator(_)))
        {
            match self.model.event_indicators() {
                Ok(z) => Some(z),
                Err(e) => return self.error(&format!("{function}: {e}")),
            }
        } else {
            None
        };
        for (target, slot) in targets.iter().zip(values.iter_mut()) {
            // Variables are read through the FMI layer's model trait, the same reading the
            // FMI 2.0 interface does (states and their derivatives come from the state vector).
            let value = match *target {
                Target::Variable(info) => match FmuModel::read(&self.model, info) {
                    Ok(v) => convert(v),
                    Err(e) => return self.error(&format!("{function}: {}", e.message())),
                },
                Target::Time => convert(Scalar::Real(self.model.time())),
                Target::EventIndicator(i) => indicators
                    .and_then(|z| z.get(i).copied())
                    .and_then(|v| convert(Scalar::Real(v))),
            };
            match value {
                Some(v) => *slot = v,
                None => {
                    return self.error(&format!(
                        "{function}: a value reference cannot be read as {}",
                        ty.name()
                    ));
                }
            }
        }
        OK
    }

    pub fn set_values<T: Copy>(
        &mut self,
        function: &str,
        ty: Type3,
        vrs: Option<&[u32]>,
        values: Option<&[T]>,
        write: impl Fn(&mut Variables, &VariableInfo, T) -> Result<(), String>,
    ) -> fmi3Status {
        if !self.allow(function, State::SET_VALUES) {
            return ERROR;
        }
        let (Some(vrs), Some(values)) = (vrs, values) else {
            return self.error(&format!(
                "{function}: valueReferences or values is a null pointer while nValueReferences > 0"
            ));
        };
        // All or nothing: write into a copy and commit only if every value was accepted.
        let mut updated = self.model.variables.clone();
        let mut parameters_changed = false;
        for (&r, &value) in vrs.iter().zip(values.iter()) {
            let info = match self.lookup(function, ty, r) {
                Ok(Target::Variable(info)) => info,
                Ok(Target::Time) => {
                    return self.error(&format!(
                        "{function}: time is the independent variable and cannot be set; \
                         Model Exchange sets it with fmi3SetTime, Co-Simulation with fmi3DoStep"
                    ));
                }
                Ok(Target::EventIndicator(i)) => {
                    return self.error(&format!(
                        "{function}: {} is an event indicator (computed) and cannot be set",
                        EVENT_INDICATORS.get(i).map_or("?", |e| e.0)
                    ));
                }
                Err(status) => return status,
            };
            let before_init = matches!(self.state, State::Instantiated | State::InitializationMode);
            match (info.causality, info.variability) {
                (Causality::Input, _) => {}
                (Causality::Parameter, Variability::Tunable) => parameters_changed = true,
                (Causality::Parameter, _) if before_init => parameters_changed = true,
                (Causality::Parameter, _) => {
                    return self.error(&format!(
                        "{function}: {} is a fixed parameter; it can be set only in Instantiated or \
                         InitializationMode (state is {}); use fmi3Reset to change it",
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
                } else if self.kind == Kind::CoSimulation {
                    // Recomputed when next read: most sets are followed by a step.
                    self.model.inputs_set();
                    self.outputs_stale = true;
                } else if let Err(e) = self.model.refresh_outputs() {
                    return self.error(&format!("{function}: {e}"));
                }
            }
        }
        OK
    }

    /// fmi3DoStep: returns the status and (eventHandlingNeeded, terminateSimulation,
    /// earlyReturn, lastSuccessfulTime).
    /// fmi3DoStep; inlined into it, so that a step that succeeds costs the layer a few
    /// comparisons (the refusals and the log line are out of line).
    #[inline(always)]
    pub fn do_step(&mut self, current: f64, h: f64) -> (fmi3Status, [bool; 3], f64) {
        let function = "fmi3DoStep";
        let unchanged = |inst: &Self, status| (status, [false, false, false], inst.model.time());
        if !self.only(Kind::CoSimulation, function) || !self.allow(function, &[State::StepMode]) {
            return unchanged(self, ERROR);
        }
        // h finite and > 0, and current + h finite, in comparisons (false for NaN).
        if !(h > 0.0 && h <= f64::MAX && (current + h).abs() <= f64::MAX) {
            return unchanged(self, self.invalid_step(h));
        }
        // The model checks the communication point (an absolute tolerance tied to the
        // substep), the work of one call and the clock's resolution.
        // Read since the last step, through the guarded call or the published values.
        let read = std::mem::replace(&mut self.outputs_read, false) | self.publisher.take_read();
        let result = if read {
            self.model.do_step_at(current, h)
        } else {
            self.model.do_step_leaving_outputs(current, h)
        };
        // A step that ran (or was cut by a Discard) left the outputs at its end, or to the
        // first read (`outputs_stale`).
        if matches!(result, Ok(_) | Err(ModelError::Discard { .. })) {
            self.outputs_stale = self.model.outputs_pending();
        }
        match result {
            Ok(substeps) => {
                if self.is_enabled("logSolver") {
                    self.log_step(current, h, substeps);
                }
                if read && self.publisher.wants_any() && self.may_publish() {
                    self.publish();
                }
                (OK, [false, false, false], self.model.time())
            }
            Err(e) => self.step_failed(e),
        }
    }

    #[cold]
    #[inline(never)]
    fn invalid_step(&self, h: f64) -> fmi3Status {
        self.error(&format!(
            "fmi3DoStep: communicationStepSize = {h} is invalid: it must be finite and > 0"
        ))
    }

    #[cold]
    #[inline(never)]
    fn log_step(&self, current: f64, h: f64, substeps: usize) {
        self.log(
            OK,
            "logSolver",
            &format!(
                "fmi3DoStep: t = {current} s to {} s in {substeps} RK4 substeps",
                current + h
            ),
        );
    }

    /// A step the model did not complete: a Discard sets terminateSimulation.
    #[cold]
    #[inline(never)]
    fn step_failed(&mut self, error: ModelError) -> (fmi3Status, [bool; 3], f64) {
        let function = "fmi3DoStep";
        let unchanged = |inst: &Self, status| (status, [false, false, false], inst.model.time());
        match error {
            ModelError::Discard {
                message,
                last_successful_time,
            } => {
                self.terminate_requested = true;
                let status = self.discard(&format!(
                    "{function}: {message}; the step was cut at lastSuccessfulTime = {last_successful_time} s \
                     and terminateSimulation is set: the FMU cannot continue"
                ));
                (status, [false, true, false], self.model.time())
            }
            e => {
                let status = self.error(&format!("{function}: {e}"));
                unchanged(self, status)
            }
        }
    }

    /// fmi3UpdateDiscreteStates. Model Exchange: checks the air-bag volume (collapse is an
    /// error), refreshes the outputs, samples the peak, and returns the next time event.
    /// Co-Simulation has no discrete states the importer must update.
    pub fn update_discrete_states(&mut self) -> Result<Option<f64>, fmi3Status> {
        let function = "fmi3UpdateDiscreteStates";
        if self.kind == Kind::CoSimulation {
            return Ok(None);
        }
        match self.model.event_indicators() {
            Ok([_, volume]) if volume <= 0.0 => {
                self.state = State::Error;
                return Err(self.error(&format!(
                    "{function}: the air-bag volume reached {volume:.3e} m3 at t = {} s: \
                     the bag collapsed (bump stops are not modelled); the simulation cannot continue",
                    self.model.time()
                )));
            }
            Ok(_) => {}
            Err(e) => return Err(self.error(&format!("{function}: {e}"))),
        }
        if let Err(e) = self
            .model
            .refresh_outputs()
            .and_then(|()| self.model.record_peak())
        {
            return Err(self.error(&format!("{function}: {e}")));
        }
        Ok(self.model.next_time_event())
    }

    /// The derivative of every unknown with respect to one direction in the knowns.
    fn jacobian_column(
        &mut self,
        function: &str,
        unknowns: &[u32],
        knowns: &[u32],
        seed: &[f64],
    ) -> Result<Vec<f64>, fmi3Status> {
        let mut d_states = nalgebra::SVector::<f64, { crate::model::STATES }>::zeros();
        let mut d_inputs = [0.0; crate::model::REAL_INPUTS.len()];
        for (&known, &value) in knowns.iter().zip(seed) {
            if let Some(i) = STATES.iter().position(|&(state, _)| state == known) {
                if let Some(slot) = d_states.get_mut(i) {
                    *slot += value;
                }
            } else if let Some(i) = crate::model::real_input_index(known) {
                if let Some(slot) = d_inputs.get_mut(i) {
                    *slot += value;
                }
            } else {
                return Err(self.error(&format!(
                    "{function}: value reference {known} is neither a continuous state nor a Float64 input \
                     (q_in, dq_in, z_body, vz_body, F_act)"
                )));
            }
        }
        let derivative = match self.model.directional_derivative(&d_states, d_inputs) {
            Ok(f) => f,
            Err(e) => return Err(self.error(&format!("{function}: {e}"))),
        };
        let mut out = Vec::with_capacity(unknowns.len());
        for &unknown in unknowns {
            match derivative(unknown) {
                Some(v) => out.push(v),
                None => {
                    return Err(self.error(&format!(
                        "{function}: value reference {unknown} has no partial derivative (it is discrete, \
                         not a function of the states and inputs, or not a Float64)"
                    )));
                }
            }
        }
        Ok(out)
    }

    fn prepare_jacobian(&mut self, function: &str) -> bool {
        if self.state == State::InitializationMode && !self.ensure_initialized(function) {
            return false;
        }
        self.outputs_read = true;
        if let Err(e) = self.model.refresh_outputs() {
            self.error(&format!("{function}: {e}"));
            return false;
        }
        self.outputs_stale = false;
        true
    }

    /// fmi3GetDirectionalDerivative: sensitivity = J seed.
    pub fn directional_derivative(
        &mut self,
        unknowns: &[u32],
        knowns: &[u32],
        seed: &[f64],
        sensitivity: &mut [f64],
    ) -> fmi3Status {
        let function = "fmi3GetDirectionalDerivative";
        if !self.prepare_jacobian(function) {
            return ERROR;
        }
        match self.jacobian_column(function, unknowns, knowns, seed) {
            Ok(column) => {
                sensitivity.copy_from_slice(&column);
                OK
            }
            Err(status) => status,
        }
    }

    /// fmi3GetAdjointDerivative: sensitivity = seed^T J, one column of the same analytic
    /// Jacobian per known.
    pub fn adjoint_derivative(
        &mut self,
        unknowns: &[u32],
        knowns: &[u32],
        seed: &[f64],
        sensitivity: &mut [f64],
    ) -> fmi3Status {
        let function = "fmi3GetAdjointDerivative";
        if !self.prepare_jacobian(function) {
            return ERROR;
        }
        for (j, slot) in sensitivity.iter_mut().enumerate() {
            let Some(known) = knowns.get(j..=j) else {
                return self.error(&format!("{function}: internal size mismatch"));
            };
            match self.jacobian_column(function, unknowns, known, &[1.0]) {
                Ok(column) => *slot = column.iter().zip(seed).map(|(d, s)| d * s).sum(),
                Err(status) => return status,
            }
        }
        OK
    }

    fn snapshot(&mut self, state: fmi3FMUState) -> Option<&mut Snapshot> {
        if !self.snapshots.contains(&(state as usize)) {
            return None;
        }
        // SAFETY: the address is in the registry: it came from Box::into_raw in `keep` and has
        // not been freed (free_fmu_state removes it first).
        Some(unsafe { &mut *state.cast::<Snapshot>() })
    }

    fn keep(&mut self, snapshot: Snapshot) -> fmi3FMUState {
        let state: fmi3FMUState = Box::into_raw(Box::new(snapshot)).cast();
        self.snapshots.insert(state as usize);
        state
    }

    fn take_snapshot(&self) -> Snapshot {
        Snapshot {
            model: self.model.clone(),
            state: self.state,
            kind: self.kind,
            terminate_requested: self.terminate_requested,
        }
    }

    pub fn get_fmu_state(&mut self, slot: &mut fmi3FMUState) -> fmi3Status {
        // A snapshot's outputs are those of its state and inputs.
        if !self.refresh_stale_outputs("fmi3GetFMUState") {
            return ERROR;
        }
        let snapshot = self.take_snapshot();
        if slot.is_null() {
            *slot = self.keep(snapshot);
            return OK;
        }
        match self.snapshot(*slot) {
            Some(existing) => {
                *existing = snapshot;
                OK
            }
            None => self
                .error("fmi3GetFMUState: *FMUState is neither null nor a state of this instance"),
        }
    }

    pub fn set_fmu_state(&mut self, state: fmi3FMUState) -> fmi3Status {
        let kind = self.kind;
        match self.snapshot(state) {
            Some(s) if s.kind != kind => {
                let saved = s.kind.name();
                self.error(&format!(
                    "fmi3SetFMUState: the state was taken from a {saved} instance; this one is {}",
                    kind.name()
                ))
            }
            Some(s) => {
                let (model, fmi_state, terminate) =
                    (s.model.clone(), s.state, s.terminate_requested);
                self.model = model;
                self.state = fmi_state;
                self.terminate_requested = terminate;
                self.outputs_stale = false;
                OK
            }
            None => self.error("fmi3SetFMUState: FMUState is null or not a state of this instance"),
        }
    }

    pub fn free_fmu_state(&mut self, slot: &mut fmi3FMUState) -> fmi3Status {
        if slot.is_null() {
            return OK;
        }
        if !self.snapshots.remove(&(*slot as usize)) {
            return self.error(
                "fmi3FreeFMUState: *FMUState is not a state of this instance (or was freed already)",
            );
        }
        // SAFETY: the address was in the registry, so it came from Box::into_raw in `keep`.
        drop(unsafe { Box::from_raw((*slot).cast::<Snapshot>()) });
        *slot = std::ptr::null_mut();
        OK
    }

    pub fn serialized_state(
        &mut self,
        function: &str,
        state: fmi3FMUState,
    ) -> Result<Vec<u8>, fmi3Status> {
        match self.snapshot(state) {
            Some(snapshot) => Ok(snapshot.serialize()),
            None => Err(self.error(&format!(
                "{function}: FMUState is null or not a state of this instance"
            ))),
        }
    }

    pub fn deserialize_state(&mut self, bytes: &[u8], slot: &mut fmi3FMUState) -> fmi3Status {
        let snapshot = match Snapshot::deserialize(bytes) {
            Ok(s) if s.kind != self.kind => {
                return self.error(&format!(
                    "fmi3DeserializeFMUState: the state was saved by a {} instance; this one is {}",
                    s.kind.name(),
                    self.kind.name()
                ));
            }
            Ok(s) => s,
            Err(message) => return self.error(&format!("fmi3DeserializeFMUState: {message}")),
        };
        match self.snapshot(*slot) {
            Some(existing) => *existing = snapshot,
            None => *slot = self.keep(snapshot),
        }
        OK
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
    /// The FMI 2.0 state format (same model fields, same GUID check and CRC) with the standard
    /// recorded as `fmi.standard = [3, 0]` and the FMI 3.0 state under its own name, so neither
    /// interface can mistake the other's state for its own.
    fn serialize(&self) -> Vec<u8> {
        let mut fields = self.model.state_fields();
        fields.push(("fmi.standard".into(), Value::Integers(STANDARD.to_vec())));
        fields.push((
            "fmi3.state".into(),
            Value::Integers(vec![self.state.code()]),
        ));
        fields.push(("fmi3.kind".into(), Value::Integers(vec![self.kind.code()])));
        fields.push((
            "fmi.terminate_requested".into(),
            Value::Booleans(vec![self.terminate_requested]),
        ));
        state_format::encode(GUID, &fields)
    }

    fn deserialize(bytes: &[u8]) -> Result<Snapshot, String> {
        let fields = Fields(state_format::decode(bytes, GUID).map_err(|e| e.to_string())?);
        let standard = match fields.0.get("fmi.standard") {
            Some(Value::Integers(v)) => v.clone(),
            _ => {
                return Err(
                    "the state records no FMI standard: it was saved through the FMI 2.0 \
                     interface, whose state machine differs; restore it with the FMI 2.0 FMU"
                        .into(),
                );
            }
        };
        if standard != STANDARD {
            return Err(format!(
                "the state was saved for FMI {standard:?}; this interface restores FMI 3.0 states"
            ));
        }
        let model = Model::from_state_fields(&fields).map_err(|e| e.to_string())?;
        let code = fields.integer("fmi3.state").map_err(|e| e.to_string())?;
        let state = State::from_code(code)
            .ok_or_else(|| format!("fmi3.state = {code} is no FMI 3.0 state"))?;
        let kind = match fields.integer("fmi3.kind").map_err(|e| e.to_string())? {
            1 => Kind::ModelExchange,
            2 => Kind::CoSimulation,
            other => return Err(format!("fmi3.kind = {other} is neither 1 (ME) nor 2 (CS)")),
        };
        Ok(Snapshot {
            model,
            state,
            kind,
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

pub fn write_int32(vars: &mut Variables, info: &VariableInfo, value: i32) -> Result<(), String> {
    if info.enumeration_items.is_none() {
        info.check_range(f64::from(value))?;
    }
    match vars.set_integer(info.value_reference, value) {
        Ok(true) => Ok(()),
        Ok(false) => Err(format!("{} cannot be set", info.name)),
        Err(()) => Err(format!(
            "{} = {value} is not an item of its switch; allowed: {}",
            info.name,
            info.enumeration_items.unwrap_or("")
        )),
    }
}

pub fn write_enumeration(
    vars: &mut Variables,
    info: &VariableInfo,
    value: i64,
) -> Result<(), String> {
    let allowed = info.enumeration_items.unwrap_or("");
    let item = i32::try_from(value)
        .map_err(|_| format!("{} = {value} is not an item; allowed: {allowed}", info.name))?;
    match vars.set_integer(info.value_reference, item) {
        Ok(true) => Ok(()),
        Ok(false) => Err(format!("{} cannot be set", info.name)),
        Err(()) => Err(format!(
            "{} = {value} is not an item of its enumeration; allowed: {allowed}",
            info.name
        )),
    }
}

pub fn write_boolean(vars: &mut Variables, info: &VariableInfo, value: u8) -> Result<(), String> {
    let value = match value {
        0 => false,
        1 => true,
        other => {
            return Err(format!(
                "{} = {other} is not a Boolean: fmi3Boolean is false (0) or true (1)",
                info.name
            ));
        }
    };
    if vars.set_boolean(info.value_reference, value) {
        Ok(())
    } else {
        Err(format!("{} cannot be set", info.name))
    }
}
