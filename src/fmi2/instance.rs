//! One FMU instance around any [`FmuModel`]: its state, logger, FMU states and the bodies of
//! the FMI calls. The guard in [`super::exports`] has already checked the state table when a
//! body runs; bodies return [`Error`], which the guard logs and turns into a status.

use std::collections::HashSet;
use std::sync::Arc;

use fmi::fmi2::binding::{
    fmi2CallbackFunctions, fmi2FMUstate, fmi2Status, fmi2Status_fmi2Error as ERROR,
    fmi2Status_fmi2OK as OK, fmi2Status_fmi2Warning as WARNING,
};

use super::calls::{Call, Cell, Condition, Kind, State};
use super::error::{Error, refuse};
use super::logging::{self, Category};
use super::model_api::{FmuModel, Scalar};
use super::published::Publisher;
use crate::model_description::{BaseType, Causality, Variability, VariableInfo};
use crate::state_format::{self, Fields, Value};

/// What is fixed at fmi2Instantiate: readable by any thread (the registry logs a refused
/// concurrent call with it while another thread owns the instance).
pub struct Header {
    pub kind: Kind,
    pub name: String,
    pub resource_location: String,
    pub callbacks: fmi2CallbackFunctions,
    pub visible: bool,
}

// SAFETY: a header is never written after fmi2Instantiate. Its only non-thread-safe parts are
// the importer's callback pointers, which FMI 2.0 lets the FMU call from whichever thread calls
// it; sharing the header between the importer's threads does not call them anywhere else.
unsafe impl Send for Header {}
// SAFETY: as above; all access is by shared reference.
unsafe impl Sync for Header {}

impl Header {
    /// Logs an error that is always reported (debug logging off or not).
    pub fn log_refusal(&self, message: &str) {
        logging::log_without_instance(&self.callbacks, &self.name, ERROR, message);
    }
}

/// A snapshot behind an `fmi2FMUstate`.
struct Snapshot<M> {
    model: M,
    state: State,
    terminate_requested: bool,
}

/// Most inputs one fmi2SetXXX call writes in place ([`Instance::set_inputs_in_place`]).
const IN_PLACE_INPUTS: usize = 8;

pub struct Instance<M: FmuModel> {
    pub header: Arc<Header>,
    /// The header's kind, here too: every call's state check reads it.
    kind: Kind,
    /// The log categories enabled, bit `Category::index` each.
    enabled: u32,
    pub state: State,
    pub model: M,
    terminate_requested: bool,
    /// Co-Simulation: an input was set, or a step left the outputs to the first read
    /// ([`FmuModel::outputs_pending`]), since the outputs were last computed. They are
    /// computed when next read ([`Self::refresh_stale_outputs`]) rather than at every
    /// fmi2SetReal or fmi2DoStep: an importer sets its inputs every step, and most steps of a
    /// sweep or a co-simulation read no output (or one, after the step), so most sets and
    /// steps would compute outputs nobody reads.
    outputs_stale: bool,
    /// Something read the outputs (or took an FMU state) since the last step. A step after
    /// which nothing was read leaves its outputs to the first read (a sweep that reads at the
    /// end computes them once); after a read they are computed in the step, where they cost
    /// less than a refresh later (a co-simulation master reads every step).
    outputs_read: bool,
    /// Addresses of the FMU states this instance handed out and has not freed.
    snapshots: HashSet<usize>,
    /// The values of the variables fmi2GetReal read last, published after a step or a read
    /// for the next reads to take without the busy bit ([`super::published`]).
    pub(super) publisher: Publisher,
}

impl<M: FmuModel> Instance<M> {
    pub fn new(header: Header, logging_on: bool) -> Self {
        Instance {
            kind: header.kind,
            header: Arc::new(header),
            enabled: if logging_on { ALL_CATEGORIES } else { 0 },
            state: State::Instantiated,
            model: M::new(),
            terminate_requested: false,
            outputs_stale: false,
            outputs_read: true,
            snapshots: HashSet::new(),
            publisher: Publisher::detached(),
        }
    }

    #[inline(always)]
    pub fn kind(&self) -> Kind {
        self.kind
    }

    #[inline(always)]
    fn is_enabled(&self, category: Category) -> bool {
        self.enabled & (bit(category) | bit(Category::All)) != 0
    }

    pub fn log(&self, status: fmi2Status, category: Category, message: &str) {
        if self.is_enabled(category) || logging::always_reported(status) {
            logging::call_logger(
                &self.header.callbacks,
                &self.header.name,
                status,
                category.name(),
                message,
            );
        }
    }

    #[inline(always)]
    pub fn log_call(&self, call: Call) {
        if self.is_enabled(Category::Calls) {
            self.log_call_now(call);
        }
    }

    #[cold]
    #[inline(never)]
    fn log_call_now(&self, call: Call) {
        self.log(
            OK,
            Category::Calls,
            &format!("{} (state {})", call.name(), self.state.name()),
        );
    }

    /// The state table's verdict on `call` now: Ok, or the refusal that says which states
    /// would allow it.
    #[inline(always)]
    pub fn check_state(&self, call: Call) -> Result<(), Error> {
        // The common case in one load and a bit test: a cell that admits the call is a
        // function of this kind (its row is not empty).
        if call.admits(self.kind, self.state, !M::STATES.is_empty()) {
            return Ok(());
        }
        self.refusal(call)
    }

    /// Why the table refuses `call` now.
    #[cold]
    #[inline(never)]
    fn refusal(&self, call: Call) -> Result<(), Error> {
        let kind = self.kind();
        let has_states = !M::STATES.is_empty();
        if !call.belongs_to(kind) {
            let other = match kind {
                Kind::ModelExchange => Kind::CoSimulation,
                Kind::CoSimulation => Kind::ModelExchange,
            };
            refuse!(
                "{} is a {} function; this instance was instantiated for {}",
                call.name(),
                other.name(),
                kind.name()
            );
        }
        if call.cell(kind, self.state).admits_call(has_states) {
            return Ok(());
        }
        let allowed = call.allowed_states(kind, has_states);
        if allowed.is_empty() {
            refuse!(
                "{} must not be called in state {}: it is allowed only while an asynchronous step is \
                 in progress, and this FMU runs fmi2DoStep synchronously (canRunAsynchronuously = false)",
                call.name(),
                self.state.name()
            );
        }
        let names: Vec<&str> = allowed.iter().map(|s| s.name()).collect();
        refuse!(
            "{} must not be called in state {}; it is allowed in: {}",
            call.name(),
            self.state.name(),
            names.join(", ")
        )
    }

    pub fn set_debug_logging(&mut self, on: bool, categories: &[Category]) {
        if categories.is_empty() || categories.contains(&Category::All) {
            self.enabled = if on { ALL_CATEGORIES } else { 0 };
        }
        for &c in categories {
            if on {
                self.enabled |= bit(c);
            } else {
                self.enabled &= !bit(c);
            }
        }
    }

    pub fn reset(&mut self) {
        self.model = M::new();
        self.state = State::Instantiated;
        self.terminate_requested = false;
        self.outputs_stale = false;
        self.outputs_read = true;
    }

    /// Recomputes the outputs if an input was set or a step ran since they were (see
    /// `outputs_stale`): before anything reads them or takes them into an FMU state. The
    /// model's error, if the inputs leave it no valid outputs, is the reader's (as it was
    /// fmi2SetReal's).
    #[inline(always)]
    fn refresh_stale_outputs(&mut self) -> Result<(), Error> {
        self.outputs_read = true;
        if self.outputs_stale {
            return self.refresh_now();
        }
        Ok(())
    }

    // Out of line: the readers' loops stay small (it runs once per read after a step).
    #[inline(never)]
    fn refresh_now(&mut self) -> Result<(), Error> {
        self.model.refresh_outputs()?;
        self.outputs_stale = false;
        Ok(())
    }

    pub fn wants_to_terminate(&self) -> bool {
        self.terminate_requested
    }

    /// Initializes the model unless it is (a parameter changed since, or it never was); logs
    /// its notes. Every path that needs results in Initialization Mode comes through here.
    pub fn ensure_initialized(&mut self) -> Result<(), Error> {
        if self.model.is_initialized() {
            return Ok(());
        }
        for note in self.model.initialize()? {
            let (status, category) = if note.warning {
                (WARNING, Category::StatusWarning)
            } else {
                (OK, Category::Solver)
            };
            self.log(status, category, &note.message);
        }
        Ok(())
    }

    #[cold]
    #[inline(never)]
    fn unknown(base: BaseType, vr: u32) -> Error {
        Error::Refused(format!(
            "{vr} is not the value reference of any {} variable of this FMU (see modelDescription.xml)",
            base.name()
        ))
    }

    fn lookup(base: BaseType, vr: u32) -> Result<&'static VariableInfo, Error> {
        match M::variable_index(base, vr).and_then(|i| M::VARIABLES.get(i)) {
            Some(info) => Ok(info),
            None => Err(Self::unknown(base, vr)),
        }
    }

    fn is_state(vr: u32) -> bool {
        M::STATES.iter().any(|&(state, _)| state == vr)
    }

    /// fmi2GetXXX: reads `vrs` into `out` through `convert`, in one pass without allocating
    /// (this is the hot path of every importer's output loop). The model is brought up to date
    /// once per call, before the first value that it computes: initialized in Initialization
    /// Mode, its outputs refreshed in Model Exchange (they follow the time and states the
    /// importer set). An unknown value reference is refused; `out` is then undefined, as FMI
    /// 2.0 allows for fmi2Error.
    #[inline]
    pub fn get_values<T>(
        &mut self,
        base: BaseType,
        vrs: Option<&[u32]>,
        out: Option<&mut [T]>,
        convert: impl Fn(Scalar) -> Option<T>,
    ) -> Result<(), Error> {
        let (Some(vrs), Some(out)) = (vrs, out) else {
            return Err(null_arrays());
        };
        self.refresh_stale_outputs()?;
        let mut up_to_date = !matches!(
            self.state,
            State::InitializationMode | State::EventMode | State::ContinuousTimeMode
        );
        for (&vr, slot) in vrs.iter().zip(out.iter_mut()) {
            let info = Self::lookup(base, vr)?;
            if !up_to_date
                && matches!(
                    info.causality,
                    Causality::Output | Causality::CalculatedParameter | Causality::Local
                )
            {
                self.bring_up_to_date()?;
                up_to_date = true;
            }
            match convert(self.model.read(info)?) {
                Some(v) => *slot = v,
                None => refuse!("{} cannot be read as {}", info.name, base.name()),
            }
        }
        Ok(())
    }

    /// fmi2GetReal, the hot path of every importer's output loop: outside Initialization Mode
    /// and Model Exchange's modes (the outputs are up to date) each value is one table lookup
    /// in the model ([`FmuModel::read_real`]); what that does not answer, and the other modes,
    /// take [`Self::get_values`], which gives the same values and refusals.
    #[inline(always)]
    pub fn get_reals(&mut self, vrs: Option<&[u32]>, out: Option<&mut [f64]>) -> Result<(), Error> {
        let (Some(vrs), Some(out)) = (vrs, out) else {
            return Err(null_arrays());
        };
        if matches!(
            self.state,
            State::InitializationMode | State::EventMode | State::ContinuousTimeMode
        ) {
            return self.get_reals_in_general(vrs, out);
        }
        self.refresh_stale_outputs()?;
        let mut publishable = true;
        for (&vr, slot) in vrs.iter().zip(out.iter_mut()) {
            *slot = match self.model.read_real(vr) {
                Some(v) => v,
                None => {
                    publishable = false;
                    self.read_one_real(vr)?
                }
            };
        }
        if publishable && self.may_publish() {
            self.publisher.want(vrs);
            self.publish();
        }
        Ok(())
    }

    /// Whether a read now gives [`FmuModel::read_real`]'s values with nothing else to do (no
    /// refresh, no log line), so that they may be published for reads without the busy bit.
    #[inline(always)]
    fn may_publish(&self) -> bool {
        self.kind == Kind::CoSimulation
            && self.state == State::StepComplete
            && !self.outputs_stale
            && !self.is_enabled(Category::Calls)
    }

    #[inline(never)]
    fn publish(&mut self) {
        let model = &self.model;
        self.publisher.publish(|vr| model.read_real(vr));
    }

    /// fmi2GetReal where the model may have to be brought up to date first.
    #[inline(never)]
    fn get_reals_in_general(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<(), Error> {
        self.get_values(BaseType::Real, Some(vrs), Some(out), real)
    }

    /// One value of fmi2GetReal that [`FmuModel::read_real`] did not answer.
    #[cold]
    #[inline(never)]
    fn read_one_real(&mut self, vr: u32) -> Result<f64, Error> {
        let mut value = [0.0];
        self.get_values(BaseType::Real, Some(&[vr]), Some(&mut value), real)?;
        Ok(value[0])
    }

    /// Before a computed value is read: initialize (Initialization Mode) or refresh the outputs
    /// at the importer's time and states (Model Exchange).
    #[cold]
    fn bring_up_to_date(&mut self) -> Result<(), Error> {
        match self.state {
            State::InitializationMode => self.ensure_initialized(),
            State::EventMode | State::ContinuousTimeMode => self.model.refresh_outputs(),
            _ => Ok(()),
        }
    }

    /// Whether the table's condition for `call` in this state lets the importer set `info`;
    /// the refusal says why not.
    fn check_settable(&self, call: Call, info: &VariableInfo) -> Result<(), Error> {
        let name = info.name;
        let state = self.state.name();
        let is_state = Self::is_state(info.value_reference);
        let what = match info.causality {
            Causality::Output if is_state => "n output (and a continuous state)",
            Causality::Output => "n output",
            Causality::CalculatedParameter => " calculated parameter",
            Causality::Local if is_state => " continuous state",
            _ => " local or independent variable",
        };
        let start_value = match info.causality {
            Causality::Parameter => info.variability != Variability::Constant,
            // Continuous states without causality carry initial = "exact".
            Causality::Local => is_state,
            Causality::Input => true,
            _ => false,
        };
        let condition = match call.cell(self.kind(), self.state) {
            Cell::If(condition) => condition,
            _ => return Ok(()),
        };
        let allowed = match condition {
            Condition::StartValue | Condition::ExactOrInput => start_value,
            Condition::InputOrTunable => {
                info.causality == Causality::Input
                    || (info.causality == Causality::Parameter
                        && info.variability == Variability::Tunable)
            }
            Condition::ContinuousInputOrState => {
                (info.causality == Causality::Input && info.variability == Variability::Continuous)
                    || is_state
            }
            _ => true,
        };
        if allowed {
            return Ok(());
        }
        match info.causality {
            Causality::Parameter => refuse!(
                "{name} is a fixed parameter; it can be set only before fmi2ExitInitializationMode \
                 (state is {state}); use fmi2Reset to change it"
            ),
            Causality::Input => refuse!(
                "{name} is a discrete input; in state {state} only continuous inputs can be set"
            ),
            Causality::Output if is_state => refuse!(
                "{name} is an output and a continuous state: it has no start value (initial = \
                 \"calculated\") and can be set only in Continuous-Time Mode, not in state {state}"
            ),
            _ if is_state => refuse!(
                "{name} is a continuous state; it can be set before fmi2ExitInitializationMode (as a \
                 start value, if it has initial = \"exact\") and in Continuous-Time Mode, not in state {state}"
            ),
            _ => refuse!("{name} is a{what} and cannot be set; only parameters and inputs can"),
        }
    }

    /// fmi2SetXXX, all or nothing: the values go into a copy that is committed only if every
    /// one was accepted.
    pub fn set_values<T: Copy>(
        &mut self,
        call: Call,
        base: BaseType,
        vrs: Option<&[u32]>,
        values: Option<&[T]>,
        convert: impl Fn(&VariableInfo, T) -> Result<Scalar, Error>,
    ) -> Result<(), Error> {
        let (Some(vrs), Some(values)) = (vrs, values) else {
            refuse!("vr or value is a null pointer while nvr > 0");
        };
        // An importer's every step: a few inputs between two steps of a Co-Simulation.
        if self.state == State::StepComplete
            && vrs.len() <= IN_PLACE_INPUTS
            && vrs.iter().all(|&vr| {
                Self::lookup(base, vr).is_ok_and(|info| info.causality == Causality::Input)
            })
        {
            return self.set_inputs_in_place(call, base, vrs, values, convert);
        }
        let mut updated = self.model.variables().clone();
        let mut parameters_changed = false;
        // Continuous-Time Mode: states go into the state vector (condition 5 of the ME table).
        let mut states = Vec::new();
        for (&vr, &value) in vrs.iter().zip(values.iter()) {
            let info = Self::lookup(base, vr)?;
            self.check_settable(call, info)?;
            let value = convert(info, value)?;
            let index = M::STATES.iter().position(|&(state, _)| state == vr);
            if let (State::ContinuousTimeMode, Some(i), Scalar::Real(v)) =
                (self.state, index, value)
            {
                if !v.is_finite() {
                    refuse!("{} = {v} is not allowed: values must be finite", info.name);
                }
                states.push((i, v));
                continue;
            }
            parameters_changed |= info.causality == Causality::Parameter;
            M::write(&mut updated, info, value)?;
        }
        self.model.set_variables(updated);
        if !states.is_empty() {
            let mut x = self.model.continuous_states().to_vec();
            for (i, v) in states {
                if let Some(slot) = x.get_mut(i) {
                    *slot = v;
                }
            }
            self.model.set_continuous_states(&x)?;
        }
        match self.state {
            State::Instantiated | State::InitializationMode => self.model.invalidate(),
            _ if parameters_changed => {
                self.model.invalidate();
                self.ensure_initialized()?;
            }
            // Co-Simulation: when next read (`outputs_stale`).
            _ if self.kind == Kind::CoSimulation => {
                self.model.inputs_set();
                self.outputs_stale = true;
            }
            _ => self.model.refresh_outputs()?,
        }
        Ok(())
    }

    /// [`Self::set_values`] of inputs only, in Co-Simulation between steps: each value is
    /// written in place and the ones already written are put back if a later one is refused,
    /// instead of writing into a copy of all the variables (all or nothing either way). An
    /// input's old value is its field's (inputs are no states), and it was accepted when it
    /// was set, so putting it back cannot fail.
    fn set_inputs_in_place<T: Copy>(
        &mut self,
        call: Call,
        base: BaseType,
        vrs: &[u32],
        values: &[T],
        convert: impl Fn(&VariableInfo, T) -> Result<Scalar, Error>,
    ) -> Result<(), Error> {
        let mut undo = [None; IN_PLACE_INPUTS];
        let mut result = Ok(());
        for ((&vr, &value), slot) in vrs.iter().zip(values).zip(undo.iter_mut()) {
            let written = Self::lookup(base, vr).and_then(|info| {
                self.check_settable(call, info)?;
                let value = convert(info, value)?;
                let old = self.model.read(info)?;
                M::write(self.model.variables_mut(), info, value)?;
                Ok((info, old))
            });
            match written {
                Ok(entry) => *slot = Some(entry),
                Err(e) => {
                    result = Err(e);
                    break;
                }
            }
        }
        if result.is_err() {
            for (info, old) in undo.iter().rev().flatten() {
                let _ = M::write(self.model.variables_mut(), info, *old);
            }
            return result;
        }
        // Co-Simulation: the outputs when next read (`outputs_stale`).
        self.model.inputs_set();
        self.outputs_stale = true;
        Ok(())
    }

    pub fn setup_experiment(
        &mut self,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<(), Error> {
        if !start_time.is_finite() {
            refuse!("startTime = {start_time} must be finite");
        }
        if let Some(stop) = stop_time
            && !(stop.is_finite() && stop >= start_time)
        {
            refuse!("stopTime = {stop} must be finite and >= startTime = {start_time}");
        }
        self.model.setup_experiment(start_time, stop_time)
    }

    pub fn exit_initialization_mode(&mut self) -> Result<(), Error> {
        self.ensure_initialized()?;
        self.state = match self.kind() {
            Kind::CoSimulation => State::StepComplete,
            Kind::ModelExchange => State::EventMode,
        };
        Ok(())
    }

    /// fmi2DoStep; inlined into it, so that a step that succeeds costs the layer a few
    /// comparisons.
    #[inline(always)]
    pub fn do_step(&mut self, current: f64, h: f64) -> Result<(), Error> {
        // h finite and > 0, and current + h finite; in comparisons (false for NaN) rather
        // than is_finite's bit tests, which cost more on this path than the rest of the layer.
        if !(h > 0.0 && h <= f64::MAX && (current + h).abs() <= f64::MAX) {
            return Err(invalid_step(h));
        }
        // Read since the last step, through the guarded call or the published values.
        let read = std::mem::replace(&mut self.outputs_read, false) | self.publisher.take_read();
        let result = self.model.do_step(current, h, !read);
        // A step that ran (or was cut by a Discard) left the outputs at its end, or to the
        // first read.
        if !matches!(result, Err(Error::Refused(_))) {
            self.outputs_stale = self.model.outputs_pending();
        }
        match result {
            Ok(substeps) => {
                if self.is_enabled(Category::Solver) {
                    self.log_step(current, h, substeps);
                }
                if read && self.publisher.wants_any() && self.may_publish() {
                    self.publish();
                }
                Ok(())
            }
            Err(e) => Err(self.step_failed(e)),
        }
    }

    #[cold]
    #[inline(never)]
    fn log_step(&self, current: f64, h: f64, substeps: usize) {
        self.log(
            OK,
            Category::Solver,
            &format!(
                "{}: t = {current} s to {} s in {substeps} RK4 substeps",
                Call::DoStep.name(),
                current + h
            ),
        );
    }

    /// A step the model did not complete: a Discard leaves the instance in StepFailed.
    #[cold]
    #[inline(never)]
    fn step_failed(&mut self, error: Error) -> Error {
        match error {
            Error::Discard(message) => {
                self.state = State::StepFailed;
                self.terminate_requested = true;
                Error::Discard(format!(
                    "{message} (fmi2GetRealStatus(fmi2LastSuccessfulTime)) and the FMU cannot continue"
                ))
            }
            e => e,
        }
    }

    pub fn set_input_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &[f64],
    ) -> Result<(), Error> {
        self.model.set_input_derivatives(vrs, orders, values)
    }

    /// fmi2GetRealOutputDerivatives: each reference must be a Real output; the model gives the
    /// derivatives it declares (maxOutputDerivativeOrder).
    pub fn output_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        out: &mut [f64],
    ) -> Result<(), Error> {
        for &r in vrs {
            let info = Self::lookup(BaseType::Real, r)?;
            if info.causality != Causality::Output {
                refuse!(
                    "{} (value reference {r}) is not an output: output derivatives are of outputs",
                    info.name
                );
            }
        }
        self.ensure_initialized()?;
        self.refresh_stale_outputs()?;
        self.model.output_derivatives(vrs, orders, out)
    }

    /// fmi2SetContinuousStates: exactly one finite value per state.
    pub fn set_continuous_states(&mut self, x: &[f64]) -> Result<(), Error> {
        let n = M::STATES.len();
        if x.len() != n {
            refuse!("nx = {} but this FMU has {n} continuous states", x.len());
        }
        let bad: Vec<String> = x
            .iter()
            .zip(M::STATES)
            .enumerate()
            .filter(|(_, (v, _))| !v.is_finite())
            .map(|(i, (v, &(state, _)))| {
                let name = Self::lookup(BaseType::Real, state).map_or("?", |info| info.name);
                format!("x[{i}] ({name}) = {v}")
            })
            .collect();
        if !bad.is_empty() {
            refuse!(
                "{} not finite; every continuous state must be",
                if bad.len() == 1 {
                    format!("{} is", bad.join(""))
                } else {
                    format!("{} are", bad.join(", "))
                }
            );
        }
        self.model.set_continuous_states(x)
    }

    /// fmi2GetDirectionalDerivative. Model Exchange: unknowns are state derivatives or outputs,
    /// knowns states or inputs; Co-Simulation: outputs with respect to inputs (FMI 2.0
    /// 3.2.2 and 4.2.1).
    pub fn directional_derivative(
        &mut self,
        unknowns: &[u32],
        knowns: &[u32],
        seed: &[f64],
        out: &mut [f64],
    ) -> Result<(), Error> {
        let kind = self.kind();
        for &known in knowns {
            let info = Self::lookup(BaseType::Real, known)?;
            let ok = info.causality == Causality::Input
                || (kind == Kind::ModelExchange && Self::is_state(known));
            if !ok {
                match kind {
                    Kind::CoSimulation => refuse!(
                        "{} (value reference {known}) cannot be a known: in Co-Simulation the knowns are inputs",
                        info.name
                    ),
                    Kind::ModelExchange => refuse!(
                        "{} (value reference {known}) cannot be a known: in Model Exchange the knowns are \
                         continuous states and inputs",
                        info.name
                    ),
                }
            }
        }
        for &unknown in unknowns {
            let info = Self::lookup(BaseType::Real, unknown)?;
            let is_derivative = M::STATES.iter().any(|&(_, d)| d == unknown);
            let ok = info.causality == Causality::Output
                || (kind == Kind::ModelExchange && is_derivative);
            if !ok {
                refuse!(
                    "{} (value reference {unknown}) cannot be an unknown: the unknowns are outputs{}",
                    info.name,
                    if kind == Kind::ModelExchange {
                        " and state derivatives"
                    } else {
                        ""
                    }
                );
            }
        }
        self.refresh_stale_outputs()?;
        self.model
            .directional_derivative(unknowns, knowns, seed, out)
    }

    pub fn new_discrete_states(&mut self) -> Result<Option<f64>, Error> {
        self.model.update_discrete_states()
    }

    /// The snapshot behind `state` if this instance handed it out and has not freed it; any
    /// other pointer (null, foreign, freed, garbage) is recognised without being dereferenced.
    fn snapshot(&mut self, state: fmi2FMUstate) -> Option<&mut Snapshot<M>> {
        if !self.snapshots.contains(&(state as usize)) {
            return None;
        }
        // SAFETY: the address is in the registry: it came from Box::into_raw below and has not
        // been freed (free_fmu_state removes it first).
        Some(unsafe { &mut *state.cast::<Snapshot<M>>() })
    }

    fn keep(&mut self, snapshot: Snapshot<M>) -> fmi2FMUstate {
        let state: fmi2FMUstate = Box::into_raw(Box::new(snapshot)).cast();
        self.snapshots.insert(state as usize);
        state
    }

    pub fn get_fmu_state(&mut self, slot: &mut fmi2FMUstate) -> Result<(), Error> {
        // A snapshot's outputs are those of its state and inputs.
        self.refresh_stale_outputs()?;
        let snapshot = Snapshot {
            model: self.model.clone(),
            state: self.state,
            terminate_requested: self.terminate_requested,
        };
        if slot.is_null() {
            *slot = self.keep(snapshot);
            return Ok(());
        }
        // FMI 2.0: a non-null *FMUstate is an earlier state to be overwritten.
        match self.snapshot(*slot) {
            Some(existing) => {
                *existing = snapshot;
                Ok(())
            }
            None => refuse!("*FMUstate is neither null nor a state of this instance"),
        }
    }

    pub fn set_fmu_state(&mut self, state: fmi2FMUstate) -> Result<(), Error> {
        let Some(snapshot) = self.snapshot(state) else {
            refuse!("FMUstate is null or not a state of this instance");
        };
        let (model, fmi_state, terminate) = (
            snapshot.model.clone(),
            snapshot.state,
            snapshot.terminate_requested,
        );
        self.model = model;
        self.state = fmi_state;
        self.terminate_requested = terminate;
        self.outputs_stale = false;
        Ok(())
    }

    pub fn free_fmu_state(&mut self, slot: &mut fmi2FMUstate) -> Result<(), Error> {
        if slot.is_null() {
            return Ok(()); // FMI 2.0: freeing a null state does nothing
        }
        if !self.snapshots.remove(&(*slot as usize)) {
            refuse!("*FMUstate is not a state of this instance (or was freed already)");
        }
        // SAFETY: the address was in the registry, so it came from Box::into_raw in `keep`.
        drop(unsafe { Box::from_raw((*slot).cast::<Snapshot<M>>()) });
        *slot = std::ptr::null_mut();
        Ok(())
    }

    pub fn serialized_state(&mut self, state: fmi2FMUstate) -> Result<Vec<u8>, Error> {
        let kind = self.kind();
        match self.snapshot(state) {
            Some(snapshot) => Ok(snapshot.serialize(kind)),
            None => refuse!("FMUstate is null or not a state of this instance"),
        }
    }

    pub fn deserialize_state(
        &mut self,
        bytes: &[u8],
        slot: &mut fmi2FMUstate,
    ) -> Result<(), Error> {
        let snapshot = Snapshot::<M>::deserialize(bytes, self.kind())?;
        match self.snapshot(*slot) {
            Some(existing) => *existing = snapshot,
            None => *slot = self.keep(snapshot),
        }
        Ok(())
    }
}

impl<M: FmuModel> Drop for Instance<M> {
    /// States the importer did not free go with their instance.
    fn drop(&mut self) {
        for address in self.snapshots.drain() {
            // SAFETY: every registered address came from Box::into_raw in `keep`.
            drop(unsafe { Box::from_raw(address as *mut Snapshot<M>) });
        }
    }
}

impl<M: FmuModel> Snapshot<M> {
    /// The serialized form (see `state_format`): the model's fields, the FMI state and the kind
    /// of instance it belongs to.
    fn serialize(&self, kind: Kind) -> Vec<u8> {
        let mut fields = self.model.save();
        fields.push(("fmi.kind".into(), Value::Integers(vec![kind.code()])));
        fields.push(("fmi.state".into(), Value::Integers(vec![self.state.code()])));
        fields.push((
            "fmi.terminate_requested".into(),
            Value::Booleans(vec![self.terminate_requested]),
        ));
        state_format::encode(M::GUID, &fields)
    }

    /// A snapshot for an instance of `kind`: refused if it was taken from the other kind, is
    /// in a state that kind cannot have, or holds a value no set call could have made.
    fn deserialize(bytes: &[u8], kind: Kind) -> Result<Snapshot<M>, Error> {
        let fields = Fields(state_format::decode(bytes, M::GUID)?);
        let code = fields.integer("fmi.kind")?;
        let Some(saved_kind) = Kind::from_code(code) else {
            refuse!("fmi.kind = {code} is neither Model Exchange (0) nor Co-Simulation (1)");
        };
        if saved_kind != kind {
            refuse!(
                "the state was taken from a {} instance; this instance is {}",
                saved_kind.name(),
                kind.name()
            );
        }
        let code = fields.integer("fmi.state")?;
        let state = State::from_code(code)
            .filter(|s| kind.states().contains(s))
            .ok_or_else(|| {
                Error::Refused(format!(
                    "fmi.state = {code} is no state of a {} instance",
                    kind.name()
                ))
            })?;
        let model = M::restore(&fields)?;
        check_finite(&model)?;
        Ok(Snapshot {
            model,
            state,
            terminate_requested: fields.boolean("fmi.terminate_requested")?,
        })
    }
}

/// A restored model must hold only finite numbers: time, states and every Real variable it can
/// report (else fmi2GetReal would answer NaN with fmi2OK).
fn check_finite<M: FmuModel>(model: &M) -> Result<(), Error> {
    let time = model.time();
    if !time.is_finite() {
        refuse!("the state's time {time} is not finite");
    }
    for (&x, &(state, _)) in model.continuous_states().iter().zip(M::STATES) {
        if !x.is_finite() {
            let name = M::variable_index(BaseType::Real, state)
                .and_then(|i| M::VARIABLES.get(i))
                .map_or("?", |info| info.name);
            refuse!("the state's {name} = {x} is not finite");
        }
    }
    for info in M::VARIABLES
        .iter()
        .filter(|i| i.base_type == BaseType::Real)
    {
        if let Ok(Scalar::Real(v)) = model.read(info)
            && !v.is_finite()
        {
            refuse!("the state's {} = {v} is not finite", info.name);
        }
    }
    Ok(())
}

/// Every log category enabled.
const ALL_CATEGORIES: u32 = (1 << Category::ALL.len()) - 1;
const _: () = assert!(Category::ALL.len() < 32);

/// The bit of `category` in [`Instance`]'s enabled categories.
#[inline(always)]
fn bit(category: Category) -> u32 {
    1 << category.index()
}

/// fmi2GetReal's conversion of a value read.
fn real(value: Scalar) -> Option<f64> {
    match value {
        Scalar::Real(x) => Some(x),
        _ => None,
    }
}

#[cold]
#[inline(never)]
fn null_arrays() -> Error {
    Error::Refused("vr or value is a null pointer while nvr > 0".into())
}

#[cold]
#[inline(never)]
fn invalid_step(h: f64) -> Error {
    Error::Refused(format!(
        "communicationStepSize = {h} is invalid: it must be finite and > 0"
    ))
}
