//! The FMI 2.0 Co-Simulation C ABI: the only module with `unsafe`.
//!
//! It owns the instance, the FMI state machine (FMI 2.0 section 4.2.4) and the logger, checks
//! every argument, and forwards to [`crate::model::Model`], which does the physics. Every
//! exported function runs inside [`guard`], which catches a panic (a bug, never an expected path)
//! and turns it into `fmi2Fatal` with a log line, so no unwinding crosses the C boundary.

#![deny(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::todo,
    clippy::unimplemented
)]
#![deny(clippy::indexing_slicing)]

mod instance;
mod logging;

use std::ffi::{CStr, c_char, c_void};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::ptr;

use fmi::fmi2::binding::{
    fmi2Boolean, fmi2Byte, fmi2CallbackFunctions, fmi2Component, fmi2EventInfo, fmi2FMUstate,
    fmi2Integer, fmi2Real, fmi2Status, fmi2Status_fmi2Discard as DISCARD,
    fmi2Status_fmi2Error as ERROR, fmi2Status_fmi2Fatal as FATAL, fmi2Status_fmi2OK as OK,
    fmi2StatusKind, fmi2StatusKind_fmi2DoStepStatus, fmi2StatusKind_fmi2LastSuccessfulTime,
    fmi2StatusKind_fmi2PendingStatus, fmi2StatusKind_fmi2Terminated, fmi2String, fmi2Type,
    fmi2Type_fmi2CoSimulation, fmi2Type_fmi2ModelExchange, fmi2ValueReference,
};

pub use instance::{Instance, Kind, State};
use logging::Category;

use crate::model_description::{BaseType, GUID};

static TYPES_PLATFORM: &[u8] = b"default\0";
static VERSION: &[u8] = b"2.0\0";

/// Runs `body` on the instance behind `c`, catching panics. A null or foreign pointer is
/// refused with fmi2Error (there is no logger to tell).
fn guard(
    c: fmi2Component,
    function: &'static str,
    body: impl FnOnce(&mut Instance) -> fmi2Status,
) -> fmi2Status {
    // SAFETY: the importer passes the pointer fmi2Instantiate returned (or null/garbage, which
    // `from_component` detects as far as a magic number allows).
    let Some(instance) = (unsafe { Instance::from_component(c) }) else {
        return ERROR;
    };
    match catch_unwind(AssertUnwindSafe(|| {
        instance.log_call(function);
        body(instance)
    })) {
        Ok(status) => status,
        Err(_) => {
            instance.state = State::Fatal;
            instance.log(
                FATAL,
                Category::StatusFatal,
                &format!("{function}: internal error (panic); the instance is unusable"),
            );
            FATAL
        }
    }
}

/// A slice from a C array, `None` if it is null while `n > 0`.
///
/// # Safety
/// `ptr` must point to `n` valid elements if not null.
unsafe fn slice<'a, T>(ptr: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        Some(&[])
    } else if ptr.is_null() {
        None
    } else {
        // SAFETY: caller guarantees `n` valid elements.
        Some(unsafe { std::slice::from_raw_parts(ptr, n) })
    }
}

/// A mutable slice from a C array, `None` if it is null while `n > 0`.
///
/// # Safety
/// `ptr` must point to `n` valid, writable elements if not null.
unsafe fn slice_mut<'a, T>(ptr: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        Some(&mut [])
    } else if ptr.is_null() {
        None
    } else {
        // SAFETY: caller guarantees `n` valid elements.
        Some(unsafe { std::slice::from_raw_parts_mut(ptr, n) })
    }
}

/// An owned string from a C string; `None` for null, `Some(Err)` for invalid UTF-8.
///
/// # Safety
/// `s` must be null or a NUL-terminated string.
unsafe fn string(s: fmi2String) -> Option<Result<String, std::str::Utf8Error>> {
    if s.is_null() {
        None
    } else {
        // SAFETY: caller guarantees NUL termination.
        Some(unsafe { CStr::from_ptr(s) }.to_str().map(str::to_owned))
    }
}

// ---------------------------------------------------------------------------------------------
// Common functions
// ---------------------------------------------------------------------------------------------

#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    TYPES_PLATFORM.as_ptr().cast()
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    VERSION.as_ptr().cast()
}

/// # Safety
/// Arguments as in FMI 2.0: `functions` must be null or point to a valid callback struct,
/// strings must be null or NUL-terminated.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Instantiate(
    instance_name: fmi2String,
    fmu_type: fmi2Type,
    fmu_guid: fmi2String,
    fmu_resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    catch_unwind(|| {
        if functions.is_null() {
            return ptr::null_mut();
        }
        // SAFETY: checked non-null; the struct is copied, the importer may free it.
        let callbacks = unsafe { *functions };
        // SAFETY: strings are NUL-terminated or null (FMI 2.0).
        let name = match unsafe { string(instance_name) } {
            Some(Ok(n)) if !n.is_empty() => n,
            _ => {
                logging::log_without_instance(&callbacks, "?", ERROR, "fmi2Instantiate: instanceName must be a non-empty UTF-8 string");
                return ptr::null_mut();
            }
        };
        let fail = |message: String| {
            logging::log_without_instance(&callbacks, &name, ERROR, &format!("fmi2Instantiate: {message}"));
            ptr::null_mut()
        };
        let kind = match fmu_type {
            t if t == fmi2Type_fmi2CoSimulation => Kind::CoSimulation,
            t if t == fmi2Type_fmi2ModelExchange => Kind::ModelExchange,
            _ => {
                return fail(format!(
                    "fmuType = {fmu_type} is not supported: it must be fmi2ModelExchange ({fmi2Type_fmi2ModelExchange}) or fmi2CoSimulation ({fmi2Type_fmi2CoSimulation})"
                ));
            }
        };
        // SAFETY: as above.
        match unsafe { string(fmu_guid) } {
            Some(Ok(g)) if g == GUID => {}
            Some(Ok(g)) => return fail(format!("GUID {g} does not match this FMU's GUID {GUID}")),
            _ => return fail(format!("fmuGUID must be the string {GUID}")),
        }
        // SAFETY: as above.
        let resource_location = match unsafe { string(fmu_resource_location) } {
            Some(Ok(r)) => r,
            None => String::new(),
            Some(Err(_)) => return fail("fmuResourceLocation is not valid UTF-8".into()),
        };
        let instance = Instance::new(kind, name, resource_location, callbacks, visible != 0, logging_on != 0);
        Box::into_raw(Box::new(instance)).cast::<c_void>()
    })
    .unwrap_or(ptr::null_mut())
}

/// # Safety
/// `c` must be null or an instance from fmi2Instantiate that was not freed yet.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
    let _ = catch_unwind(|| {
        // SAFETY: as documented; the magic number is cleared so a second free is refused.
        unsafe { Instance::free(c) }
    });
}

/// # Safety
/// FMI 2.0 arguments: `categories` points to `n_categories` C strings.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: fmi2Component,
    logging_on: fmi2Boolean,
    n_categories: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    guard(c, "fmi2SetDebugLogging", |inst| {
        if !inst.allow("fmi2SetDebugLogging", State::ANY_BUT_FATAL) {
            return ERROR;
        }
        // SAFETY: FMI 2.0 contract.
        let Some(names) = (unsafe { slice(categories, n_categories) }) else {
            return inst.error("fmi2SetDebugLogging: categories is null but nCategories > 0");
        };
        let mut parsed = Vec::with_capacity(names.len());
        for &name in names {
            // SAFETY: FMI 2.0 contract.
            match unsafe { string(name) } {
                Some(Ok(n)) => match Category::from_name(&n) {
                    Some(cat) => parsed.push(cat),
                    None => {
                        return inst.error(&format!(
                            "fmi2SetDebugLogging: unknown log category {n:?}; known categories: {}",
                            Category::all_names()
                        ));
                    }
                },
                _ => {
                    return inst.error("fmi2SetDebugLogging: a category name is null or not UTF-8");
                }
            }
        }
        inst.set_debug_logging(logging_on != 0, &parsed);
        OK
    })
}

/// # Safety
/// `c` as returned by fmi2Instantiate.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: fmi2Component,
    tolerance_defined: fmi2Boolean,
    tolerance: fmi2Real,
    start_time: fmi2Real,
    stop_time_defined: fmi2Boolean,
    stop_time: fmi2Real,
) -> fmi2Status {
    guard(c, "fmi2SetupExperiment", |inst| {
        if !inst.allow("fmi2SetupExperiment", &[State::Instantiated]) {
            return ERROR;
        }
        let _ = (tolerance_defined, tolerance); // fixed-step solver: the tolerance is not used
        if !start_time.is_finite() {
            return inst.error(&format!(
                "fmi2SetupExperiment: startTime = {start_time} must be finite"
            ));
        }
        let stop = if stop_time_defined != 0 {
            if !(stop_time.is_finite() && stop_time >= start_time) {
                return inst.error(&format!(
                    "fmi2SetupExperiment: stopTime = {stop_time} must be finite and >= startTime = {start_time}"
                ));
            }
            Some(stop_time)
        } else {
            None
        };
        inst.model.setup_experiment(start_time, stop);
        OK
    })
}

/// # Safety
/// `c` as returned by fmi2Instantiate.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
    guard(c, "fmi2EnterInitializationMode", |inst| {
        if !inst.allow("fmi2EnterInitializationMode", &[State::Instantiated]) {
            return ERROR;
        }
        inst.model.invalidate();
        inst.state = State::InitializationMode;
        OK
    })
}

/// # Safety
/// `c` as returned by fmi2Instantiate.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
    guard(c, "fmi2ExitInitializationMode", |inst| {
        if !inst.allow("fmi2ExitInitializationMode", &[State::InitializationMode]) {
            return ERROR;
        }
        if !inst.ensure_initialized("fmi2ExitInitializationMode") {
            return ERROR;
        }
        inst.state = match inst.kind {
            Kind::CoSimulation => State::StepComplete,
            Kind::ModelExchange => State::EventMode,
        };
        OK
    })
}

/// # Safety
/// `c` as returned by fmi2Instantiate.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
    guard(c, "fmi2Terminate", |inst| {
        let states = [
            State::StepComplete,
            State::StepFailed,
            State::EventMode,
            State::ContinuousTimeMode,
        ];
        if !inst.allow("fmi2Terminate", &states) {
            return ERROR;
        }
        inst.state = State::Terminated;
        OK
    })
}

/// # Safety
/// `c` as returned by fmi2Instantiate.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
    guard(c, "fmi2Reset", |inst| {
        if !inst.allow("fmi2Reset", State::ANY_BUT_FATAL) {
            return ERROR;
        }
        inst.reset();
        OK
    })
}

// ---------------------------------------------------------------------------------------------
// Getting and setting variables
// ---------------------------------------------------------------------------------------------

macro_rules! getter {
    ($name:ident, $c_type:ty, $base:expr, $read:expr) => {
        /// # Safety
        /// FMI 2.0 arguments: `vr` and `value` point to `nvr` elements.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            nvr: usize,
            value: *mut $c_type,
        ) -> fmi2Status {
            guard(c, stringify!($name), |inst| {
                // SAFETY: FMI 2.0 contract on vr / value.
                let (vrs, values) = unsafe { (slice(vr, nvr), slice_mut(value, nvr)) };
                inst.get_values(stringify!($name), $base, vrs, values, $read)
            })
        }
    };
}

macro_rules! setter {
    ($name:ident, $c_type:ty, $base:expr, $write:expr) => {
        /// # Safety
        /// FMI 2.0 arguments: `vr` and `value` point to `nvr` elements.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            nvr: usize,
            value: *const $c_type,
        ) -> fmi2Status {
            guard(c, stringify!($name), |inst| {
                // SAFETY: FMI 2.0 contract on vr / value.
                let (vrs, values) = unsafe { (slice(vr, nvr), slice(value, nvr)) };
                inst.set_values(stringify!($name), $base, vrs, values, $write)
            })
        }
    };
}

getter!(fmi2GetReal, fmi2Real, BaseType::Real, |vars, vr| vars
    .get_real(vr));
getter!(
    fmi2GetInteger,
    fmi2Integer,
    BaseType::Integer,
    |vars, vr| vars.get_integer(vr)
);
getter!(
    fmi2GetBoolean,
    fmi2Boolean,
    BaseType::Boolean,
    |vars, vr| vars.get_boolean(vr).map(fmi2Boolean::from)
);
setter!(fmi2SetReal, fmi2Real, BaseType::Real, instance::write_real);
setter!(
    fmi2SetInteger,
    fmi2Integer,
    BaseType::Integer,
    instance::write_integer
);
setter!(
    fmi2SetBoolean,
    fmi2Boolean,
    BaseType::Boolean,
    instance::write_boolean
);

/// # Safety
/// FMI 2.0 arguments.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    guard(c, "fmi2GetString", |inst| {
        // SAFETY: FMI 2.0 contract.
        let (vrs, values) = unsafe { (slice(vr, nvr), slice_mut(value, nvr)) };
        inst.get_values::<fmi2String>("fmi2GetString", BaseType::String, vrs, values, |_, _| None)
    })
}

/// # Safety
/// FMI 2.0 arguments.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status {
    guard(c, "fmi2SetString", |inst| {
        // SAFETY: FMI 2.0 contract.
        let (vrs, values) = unsafe { (slice(vr, nvr), slice(value, nvr)) };
        inst.set_values::<fmi2String>("fmi2SetString", BaseType::String, vrs, values, |_, _, _| {
            Err("this FMU has no String variables".into())
        })
    })
}

// ---------------------------------------------------------------------------------------------
// FMU state
// ---------------------------------------------------------------------------------------------

/// # Safety
/// `state` must point to writable storage for one pointer.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetFMUstate(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    guard(c, "fmi2GetFMUstate", |inst| {
        if !inst.allow("fmi2GetFMUstate", State::GET_SET_STATE) {
            return ERROR;
        }
        if state.is_null() {
            return inst.error("fmi2GetFMUstate: FMUstate is a null pointer");
        }
        // SAFETY: checked non-null; the importer owns the pointee.
        let slot = unsafe { &mut *state };
        inst.get_fmu_state(slot)
    })
}

/// # Safety
/// `state` must be a snapshot from fmi2GetFMUstate of this FMU.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    guard(c, "fmi2SetFMUstate", |inst| {
        if !inst.allow("fmi2SetFMUstate", State::GET_SET_STATE) {
            return ERROR;
        }
        inst.set_fmu_state(state)
    })
}

/// # Safety
/// `state` must point to a pointer that is null or a snapshot from fmi2GetFMUstate.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeFMUstate(
    c: fmi2Component,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    guard(c, "fmi2FreeFMUstate", |inst| {
        if state.is_null() {
            return inst.error("fmi2FreeFMUstate: FMUstate is a null pointer");
        }
        // SAFETY: checked non-null.
        let slot = unsafe { &mut *state };
        inst.free_fmu_state(slot)
    })
}

/// # Safety
/// FMI 2.0 arguments: `size` points to writable storage.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: fmi2Component,
    state: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    guard(c, "fmi2SerializedFMUstateSize", |inst| {
        if !inst.allow("fmi2SerializedFMUstateSize", State::GET_SET_STATE) {
            return ERROR;
        }
        if size.is_null() {
            return inst.error("fmi2SerializedFMUstateSize: size is a null pointer");
        }
        match inst.serialized_state("fmi2SerializedFMUstateSize", state) {
            Ok(bytes) => {
                // SAFETY: checked non-null.
                unsafe { *size = bytes.len() };
                OK
            }
            Err(status) => status,
        }
    })
}

/// # Safety
/// FMI 2.0 arguments: `serialized_state` points to `size` writable bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: fmi2Component,
    state: fmi2FMUstate,
    serialized_state: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    guard(c, "fmi2SerializeFMUstate", |inst| {
        if !inst.allow("fmi2SerializeFMUstate", State::GET_SET_STATE) {
            return ERROR;
        }
        let bytes = match inst.serialized_state("fmi2SerializeFMUstate", state) {
            Ok(bytes) => bytes,
            Err(status) => return status,
        };
        if size < bytes.len() {
            return inst.error(&format!(
                "fmi2SerializeFMUstate: the buffer holds {size} bytes but the state needs {} (fmi2SerializedFMUstateSize)",
                bytes.len()
            ));
        }
        // SAFETY: FMI 2.0 contract on the buffer.
        let Some(buffer) = (unsafe { slice_mut(serialized_state.cast::<u8>(), size) }) else {
            return inst.error("fmi2SerializeFMUstate: serializedState is a null pointer");
        };
        if let Some(target) = buffer.get_mut(..bytes.len()) {
            target.copy_from_slice(&bytes);
        }
        OK
    })
}

/// # Safety
/// FMI 2.0 arguments: `serialized_state` points to `size` bytes, `state` to writable storage.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: fmi2Component,
    serialized_state: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    guard(c, "fmi2DeSerializeFMUstate", |inst| {
        if !inst.allow("fmi2DeSerializeFMUstate", State::GET_SET_STATE) {
            return ERROR;
        }
        if state.is_null() {
            return inst.error("fmi2DeSerializeFMUstate: FMUstate is a null pointer");
        }
        // SAFETY: FMI 2.0 contract on the buffer.
        let Some(bytes) = (unsafe { slice(serialized_state.cast::<u8>(), size) }) else {
            return inst.error("fmi2DeSerializeFMUstate: serializedState is a null pointer");
        };
        // SAFETY: checked non-null.
        inst.deserialize_state(bytes, unsafe { &mut *state })
    })
}

/// # Safety
/// FMI 2.0 arguments: the reference arrays and `dv_known` have `n_known` / `n_unknown` elements.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: fmi2Component,
    v_unknown_ref: *const fmi2ValueReference,
    n_unknown: usize,
    v_known_ref: *const fmi2ValueReference,
    n_known: usize,
    dv_known: *const fmi2Real,
    dv_unknown: *mut fmi2Real,
) -> fmi2Status {
    guard(c, "fmi2GetDirectionalDerivative", |inst| {
        if !inst.allow("fmi2GetDirectionalDerivative", State::GET_VALUES) {
            return ERROR;
        }
        // SAFETY: FMI 2.0 contract.
        let arrays = unsafe {
            (
                slice(v_unknown_ref, n_unknown),
                slice(v_known_ref, n_known),
                slice(dv_known, n_known),
                slice_mut(dv_unknown, n_unknown),
            )
        };
        let (Some(unknowns), Some(knowns), Some(seed), Some(out)) = arrays else {
            return inst.error(
                "fmi2GetDirectionalDerivative: a reference or value array is a null pointer",
            );
        };
        inst.directional_derivative(unknowns, knowns, seed, out)
    })
}

// ---------------------------------------------------------------------------------------------
// Model Exchange
// ---------------------------------------------------------------------------------------------

fn model_exchange_only(inst: &Instance, function: &str) -> bool {
    if inst.kind == Kind::ModelExchange {
        return true;
    }
    inst.error(&format!(
        "{function} is a Model Exchange function; this instance was instantiated for Co-Simulation"
    ));
    false
}

/// # Safety
/// `c` as returned by fmi2Instantiate.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2EnterEventMode(c: fmi2Component) -> fmi2Status {
    guard(c, "fmi2EnterEventMode", |inst| {
        if !model_exchange_only(inst, "fmi2EnterEventMode")
            || !inst.allow(
                "fmi2EnterEventMode",
                &[State::ContinuousTimeMode, State::EventMode],
            )
        {
            return ERROR;
        }
        inst.state = State::EventMode;
        OK
    })
}

/// # Safety
/// `event_info` must point to writable storage.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2NewDiscreteStates(
    c: fmi2Component,
    event_info: *mut fmi2EventInfo,
) -> fmi2Status {
    guard(c, "fmi2NewDiscreteStates", |inst| {
        if !model_exchange_only(inst, "fmi2NewDiscreteStates")
            || !inst.allow("fmi2NewDiscreteStates", &[State::EventMode])
        {
            return ERROR;
        }
        if event_info.is_null() {
            return inst.error("fmi2NewDiscreteStates: fmi2EventInfo is a null pointer");
        }
        let next = match inst.handle_event() {
            Ok(next) => next,
            Err(status) => return status,
        };
        // SAFETY: checked non-null; FMI 2.0 contract.
        let info = unsafe { &mut *event_info };
        info.newDiscreteStatesNeeded = 0;
        info.terminateSimulation = 0;
        info.nominalsOfContinuousStatesChanged = 0;
        info.valuesOfContinuousStatesChanged = 0;
        info.nextEventTimeDefined = fmi2Boolean::from(next.is_some());
        info.nextEventTime = next.unwrap_or(0.0);
        OK
    })
}

/// # Safety
/// `c` as returned by fmi2Instantiate.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2EnterContinuousTimeMode(c: fmi2Component) -> fmi2Status {
    guard(c, "fmi2EnterContinuousTimeMode", |inst| {
        if !model_exchange_only(inst, "fmi2EnterContinuousTimeMode")
            || !inst.allow("fmi2EnterContinuousTimeMode", &[State::EventMode])
        {
            return ERROR;
        }
        inst.state = State::ContinuousTimeMode;
        OK
    })
}

/// # Safety
/// The two result pointers must be null or point to writable storage.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2CompletedIntegratorStep(
    c: fmi2Component,
    no_set_fmu_state_prior_to_current_point: fmi2Boolean,
    enter_event_mode: *mut fmi2Boolean,
    terminate_simulation: *mut fmi2Boolean,
) -> fmi2Status {
    let _ = no_set_fmu_state_prior_to_current_point;
    guard(c, "fmi2CompletedIntegratorStep", |inst| {
        if !model_exchange_only(inst, "fmi2CompletedIntegratorStep")
            || !inst.allow("fmi2CompletedIntegratorStep", &[State::ContinuousTimeMode])
        {
            return ERROR;
        }
        if enter_event_mode.is_null() || terminate_simulation.is_null() {
            return inst.error("fmi2CompletedIntegratorStep: enterEventMode or terminateSimulation is a null pointer");
        }
        if let Err(e) = inst.model.record_peak() {
            return inst.error(&format!("fmi2CompletedIntegratorStep: {e}"));
        }
        // SAFETY: checked non-null.
        unsafe {
            *enter_event_mode = 0;
            *terminate_simulation = 0;
        }
        OK
    })
}

/// # Safety
/// `c` as returned by fmi2Instantiate.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetTime(c: fmi2Component, time: fmi2Real) -> fmi2Status {
    guard(c, "fmi2SetTime", |inst| {
        if !model_exchange_only(inst, "fmi2SetTime")
            || !inst.allow(
                "fmi2SetTime",
                &[State::EventMode, State::ContinuousTimeMode],
            )
        {
            return ERROR;
        }
        match inst.model.set_time(time) {
            Ok(()) => OK,
            Err(e) => inst.error(&format!("fmi2SetTime: {e}")),
        }
    })
}

/// # Safety
/// `x` points to `nx` values.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetContinuousStates(
    c: fmi2Component,
    x: *const fmi2Real,
    nx: usize,
) -> fmi2Status {
    guard(c, "fmi2SetContinuousStates", |inst| {
        if !model_exchange_only(inst, "fmi2SetContinuousStates")
            || !inst.allow("fmi2SetContinuousStates", &[State::ContinuousTimeMode])
        {
            return ERROR;
        }
        // SAFETY: FMI 2.0 contract.
        let Some(values) = (unsafe { slice(x, nx) }) else {
            return inst.error("fmi2SetContinuousStates: x is a null pointer");
        };
        match inst.model.set_continuous_states(values) {
            Ok(()) => OK,
            Err(e) => inst.error(&format!("fmi2SetContinuousStates: {e}")),
        }
    })
}

/// Copies `values` into the importer's array of `n` after checking the count.
fn copy_out(
    inst: &Instance,
    function: &str,
    values: &[f64],
    out: Option<&mut [f64]>,
) -> fmi2Status {
    match out {
        Some(out) if out.len() == values.len() => {
            out.copy_from_slice(values);
            OK
        }
        Some(out) => inst.error(&format!(
            "{function}: {} values asked for, this FMU has {}",
            out.len(),
            values.len()
        )),
        None => inst.error(&format!("{function}: the array is a null pointer")),
    }
}

/// # Safety
/// `derivatives` points to `nx` writable values.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetDerivatives(
    c: fmi2Component,
    derivatives: *mut fmi2Real,
    nx: usize,
) -> fmi2Status {
    guard(c, "fmi2GetDerivatives", |inst| {
        if !model_exchange_only(inst, "fmi2GetDerivatives")
            || !inst.allow("fmi2GetDerivatives", State::ME_EVALUATED)
        {
            return ERROR;
        }
        match inst.model.derivatives() {
            // SAFETY: FMI 2.0 contract.
            Ok(dx) => copy_out(inst, "fmi2GetDerivatives", dx.as_slice(), unsafe {
                slice_mut(derivatives, nx)
            }),
            Err(e) => inst.discard(&format!("fmi2GetDerivatives: {e}; reduce the step")),
        }
    })
}

/// # Safety
/// `indicators` points to `ni` writable values.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetEventIndicators(
    c: fmi2Component,
    indicators: *mut fmi2Real,
    ni: usize,
) -> fmi2Status {
    guard(c, "fmi2GetEventIndicators", |inst| {
        if !model_exchange_only(inst, "fmi2GetEventIndicators")
            || !inst.allow("fmi2GetEventIndicators", State::ME_EVALUATED)
        {
            return ERROR;
        }
        match inst.model.event_indicators() {
            // SAFETY: FMI 2.0 contract.
            Ok(z) => copy_out(inst, "fmi2GetEventIndicators", &z, unsafe {
                slice_mut(indicators, ni)
            }),
            Err(e) => inst.error(&format!("fmi2GetEventIndicators: {e}")),
        }
    })
}

/// # Safety
/// `x` points to `nx` writable values.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetContinuousStates(
    c: fmi2Component,
    x: *mut fmi2Real,
    nx: usize,
) -> fmi2Status {
    guard(c, "fmi2GetContinuousStates", |inst| {
        if !model_exchange_only(inst, "fmi2GetContinuousStates")
            || !inst.allow("fmi2GetContinuousStates", State::ME_EVALUATED)
        {
            return ERROR;
        }
        let states = inst.model.continuous_states().to_vec();
        // SAFETY: FMI 2.0 contract.
        copy_out(inst, "fmi2GetContinuousStates", &states, unsafe {
            slice_mut(x, nx)
        })
    })
}

/// # Safety
/// `x_nominal` points to `nx` writable values.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetNominalsOfContinuousStates(
    c: fmi2Component,
    x_nominal: *mut fmi2Real,
    nx: usize,
) -> fmi2Status {
    guard(c, "fmi2GetNominalsOfContinuousStates", |inst| {
        if !model_exchange_only(inst, "fmi2GetNominalsOfContinuousStates")
            || !inst.allow("fmi2GetNominalsOfContinuousStates", State::ANY_BUT_FATAL)
        {
            return ERROR;
        }
        let nominals = inst.model.nominals();
        // SAFETY: FMI 2.0 contract.
        copy_out(
            inst,
            "fmi2GetNominalsOfContinuousStates",
            &nominals,
            unsafe { slice_mut(x_nominal, nx) },
        )
    })
}

// ---------------------------------------------------------------------------------------------
// Co-Simulation
// ---------------------------------------------------------------------------------------------

/// # Safety
/// FMI 2.0 arguments: `vr`, `order` and `value` point to `nvr` elements.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *const fmi2Real,
) -> fmi2Status {
    guard(c, "fmi2SetRealInputDerivatives", |inst| {
        if !inst.allow("fmi2SetRealInputDerivatives", State::SET_VALUES) {
            return ERROR;
        }
        // SAFETY: FMI 2.0 contract.
        let arrays = unsafe { (slice(vr, nvr), slice(order, nvr), slice(value, nvr)) };
        let (Some(vrs), Some(orders), Some(values)) = arrays else {
            return inst.error(
                "fmi2SetRealInputDerivatives: vr, order or value is a null pointer while nvr > 0",
            );
        };
        inst.set_input_derivatives(vrs, orders, values)
    })
}

/// # Safety
/// FMI 2.0 arguments.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *mut fmi2Real,
) -> fmi2Status {
    let _ = (vr, nvr, order, value);
    guard(c, "fmi2GetRealOutputDerivatives", |inst| {
        inst.unsupported(
            "fmi2GetRealOutputDerivatives",
            "maxOutputDerivativeOrder > 0",
        )
    })
}

/// # Safety
/// `c` as returned by fmi2Instantiate.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2DoStep(
    c: fmi2Component,
    current_communication_point: fmi2Real,
    communication_step_size: fmi2Real,
    no_set_fmu_state_prior_to_current_point: fmi2Boolean,
) -> fmi2Status {
    let _ = no_set_fmu_state_prior_to_current_point;
    guard(c, "fmi2DoStep", |inst| {
        inst.do_step(current_communication_point, communication_step_size)
    })
}

/// # Safety
/// `c` as returned by fmi2Instantiate.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
    guard(c, "fmi2CancelStep", |inst| {
        inst.error(&format!(
            "fmi2CancelStep: no step is in progress (state {}): this FMU runs fmi2DoStep synchronously \
             (canRunAsynchronuously = false), so there is never a step to cancel",
            inst.state.name()
        ))
    })
}

fn status_kind_name(kind: fmi2StatusKind) -> &'static str {
    #[allow(non_upper_case_globals)]
    match kind {
        fmi2StatusKind_fmi2DoStepStatus => "fmi2DoStepStatus",
        fmi2StatusKind_fmi2PendingStatus => "fmi2PendingStatus",
        fmi2StatusKind_fmi2LastSuccessfulTime => "fmi2LastSuccessfulTime",
        fmi2StatusKind_fmi2Terminated => "fmi2Terminated",
        _ => "an unknown fmi2StatusKind",
    }
}

/// Per FMI 2.0 4.2.3, a status that is not available is answered with fmi2Discard.
fn status_unavailable(
    inst: &mut Instance,
    function: &str,
    kind: fmi2StatusKind,
    what: &str,
) -> fmi2Status {
    inst.log(
        DISCARD,
        Category::StatusDiscard,
        &format!(
            "{function}: {} is not available from {function}: {what}",
            status_kind_name(kind)
        ),
    );
    DISCARD
}

const STATUS_STATES: &[State] = &[State::StepComplete, State::StepFailed, State::Terminated];

/// # Safety
/// `value` must point to writable storage.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetStatus(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Status,
) -> fmi2Status {
    let _ = value;
    guard(c, "fmi2GetStatus", |inst| {
        if !inst.allow("fmi2GetStatus", STATUS_STATES) {
            return ERROR;
        }
        status_unavailable(
            inst,
            "fmi2GetStatus",
            kind,
            "fmi2DoStep never returns fmi2Pending (no asynchronous steps)",
        )
    })
}

/// # Safety
/// `value` must point to writable storage.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetRealStatus(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Real,
) -> fmi2Status {
    guard(c, "fmi2GetRealStatus", |inst| {
        if !inst.allow("fmi2GetRealStatus", STATUS_STATES) {
            return ERROR;
        }
        if kind != fmi2StatusKind_fmi2LastSuccessfulTime {
            return status_unavailable(
                inst,
                "fmi2GetRealStatus",
                kind,
                "only fmi2LastSuccessfulTime is a Real status",
            );
        }
        if value.is_null() {
            return inst.error("fmi2GetRealStatus: value is a null pointer");
        }
        // SAFETY: checked non-null; FMI 2.0 contract.
        unsafe { *value = inst.model.time() };
        OK
    })
}

/// # Safety
/// `value` must point to writable storage.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Integer,
) -> fmi2Status {
    let _ = value;
    guard(c, "fmi2GetIntegerStatus", |inst| {
        if !inst.allow("fmi2GetIntegerStatus", STATUS_STATES) {
            return ERROR;
        }
        status_unavailable(
            inst,
            "fmi2GetIntegerStatus",
            kind,
            "FMI 2.0 defines no Integer status",
        )
    })
}

/// # Safety
/// `value` must point to writable storage.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    guard(c, "fmi2GetBooleanStatus", |inst| {
        if !inst.allow("fmi2GetBooleanStatus", STATUS_STATES) {
            return ERROR;
        }
        if kind != fmi2StatusKind_fmi2Terminated {
            return status_unavailable(
                inst,
                "fmi2GetBooleanStatus",
                kind,
                "only fmi2Terminated is a Boolean status",
            );
        }
        if value.is_null() {
            return inst.error("fmi2GetBooleanStatus: value is a null pointer");
        }
        // SAFETY: checked non-null.
        unsafe { *value = fmi2Boolean::from(inst.wants_to_terminate()) };
        OK
    })
}

/// # Safety
/// `value` must point to writable storage.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2String,
) -> fmi2Status {
    let _ = value;
    guard(c, "fmi2GetStringStatus", |inst| {
        if !inst.allow("fmi2GetStringStatus", STATUS_STATES) {
            return ERROR;
        }
        status_unavailable(
            inst,
            "fmi2GetStringStatus",
            kind,
            "there is no pending asynchronous step",
        )
    })
}
