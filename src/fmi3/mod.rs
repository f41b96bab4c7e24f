//! The FMI 3.0 C ABI (Co-Simulation and Model Exchange) over the same [`crate::model::Model`]
//! the FMI 2.0 layer drives: one binary exports both `fmi2*` and `fmi3*` symbols.
//!
//! It owns the FMI 3.0 state machine (Instantiated, InitializationMode, EventMode, StepMode,
//! ContinuousTimeMode, Terminated), checks every argument and does no physics. Every exported
//! function runs inside [`guard`]: a panic (a bug, never an expected path) becomes `fmi3Fatal`
//! with a log line, so no unwinding crosses the C boundary. Booleans coming from the importer
//! are read as bytes (a C `bool` holding anything but 0 or 1 would be undefined behaviour in
//! Rust).

#![deny(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::todo,
    clippy::unimplemented
)]
#![deny(clippy::indexing_slicing)]

mod instance;
pub mod model_description;

use std::ffi::{c_char, c_void};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::ptr;

use fmi::fmi3::binding::{
    fmi3Byte, fmi3FMUState, fmi3Float32, fmi3Float64, fmi3Instance, fmi3InstanceEnvironment,
    fmi3Int8, fmi3Int16, fmi3Int32, fmi3Int64, fmi3IntermediateUpdateCallback,
    fmi3LogMessageCallback, fmi3Status, fmi3Status_fmi3Error as ERROR, fmi3Status_fmi3OK as OK,
    fmi3String, fmi3UInt8, fmi3UInt16, fmi3UInt32, fmi3UInt64, fmi3ValueReference,
};

pub use instance::{Instance, Kind, STANDARD, State};
use instance::{Type3, call_logger};

use crate::c_args::{slice, slice_mut, string};
use crate::fmi2::model_api::Scalar;
use crate::fmi2::registry::{self, Refusal, Registered};
use crate::model_description::GUID;
use model_description::EVENT_INDICATORS;

/// `fmi3Boolean` as it arrives from C: one byte, read without assuming 0 or 1.
type Bool = u8;

static VERSION: &[u8] = b"3.0\0";

fn guard(
    c: fmi3Instance,
    function: &'static str,
    body: impl FnOnce(&mut Instance) -> fmi3Status,
) -> fmi3Status {
    guard_as(c, function, false, body)
}

/// [`guard`] for a call that only reads (the Int32, Int64 and Boolean getters): it leaves
/// the published values in place unless it fails (as `crate::fmi2::calls::Call::reads_only`).
fn guard_reading(
    c: fmi3Instance,
    function: &'static str,
    body: impl FnOnce(&mut Instance) -> fmi3Status,
) -> fmi3Status {
    guard_as(c, function, true, body)
}

#[inline(always)]
fn guard_as(
    c: fmi3Instance,
    function: &'static str,
    reads_only: bool,
    body: impl FnOnce(&mut Instance) -> fmi3Status,
) -> fmi3Status {
    // The registry recognises the pointer by arithmetic (null, freed, foreign and FMI 2.0
    // instances are refused unread) and takes the entry's busy bit for this call.
    let lease = match registry::acquire(c) {
        Ok(held) => match held.lease_as::<Instance>() {
            Ok(lease) => lease,
            Err(_) => return ERROR,
        },
        Err(refusal) => return refused(function, refusal),
    };
    let instance = lease.instance();
    // A call may change what a read gives: readers without the busy bit fall back to this
    // guarded path until a read or a step publishes again (`crate::fmi2::published`). A call
    // that only reads leaves the published values, unless it fails.
    if !reads_only {
        instance.publisher.withdraw();
    }
    let status = match catch_unwind(AssertUnwindSafe(|| {
        instance.log_call(function);
        body(instance)
    })) {
        Ok(status) => status,
        Err(_) => instance.fatal(&format!(
            "{function}: internal error (panic); the instance is unusable"
        )),
    };
    if reads_only && status != OK {
        instance.publisher.withdraw();
    }
    status
}

/// A call on a pointer the registry refused: a concurrent call is logged to the instance's
/// logger; an unknown pointer has no logger to reach.
#[cold]
#[inline(never)]
fn refused(function: &str, refusal: Refusal) -> fmi3Status {
    if let Refusal::Busy(log) = refusal {
        log.log_refusal(&format!(
            "{function}: another call on this instance is running in another thread; FMI 3.0 \
             forbids concurrent calls on one instance, so this one was refused and changed nothing"
        ));
    }
    ERROR
}

// One tag per instance type the registry holds.
const _: () = assert!(
    <Instance as Registered>::TAG != <crate::model::Model as registry::Tagged>::TAG
        && <Instance as Registered>::TAG != <crate::body::BodyModel as registry::Tagged>::TAG
);

/// Writes `value` through an output pointer; false if it is null.
///
/// # Safety
/// `ptr` must be null or point to writable storage.
unsafe fn put<T>(ptr: *mut T, value: T) -> bool {
    if ptr.is_null() {
        return false;
    }
    // SAFETY: checked non-null; the caller guarantees it is writable.
    unsafe { ptr.write(value) };
    true
}

// ---------------------------------------------------------------------------------------------
// Inquire version, instantiate, free, logging
// ---------------------------------------------------------------------------------------------

#[unsafe(no_mangle)]
pub extern "C" fn fmi3GetVersion() -> *const c_char {
    VERSION.as_ptr().cast()
}

/// Shared part of the instantiate functions.
///
/// # Safety
/// Strings must be null or NUL-terminated.
#[allow(clippy::too_many_arguments)]
unsafe fn instantiate(
    function: &str,
    kind: Kind,
    instance_name: fmi3String,
    token: fmi3String,
    resource_path: fmi3String,
    logging_on: Bool,
    event_mode_used: bool,
    environment: fmi3InstanceEnvironment,
    logger: fmi3LogMessageCallback,
) -> fmi3Instance {
    let log = |name: &str, message: String| {
        call_logger(
            logger,
            environment,
            ERROR,
            "logStatusError",
            &format!("{function}: {message} ({name})"),
        )
    };
    // SAFETY: FMI 3.0: NUL-terminated strings or null.
    let name = match unsafe { string(instance_name) } {
        Some(Ok(n)) if !n.is_empty() => n,
        _ => {
            log("?", "instanceName must be a non-empty UTF-8 string".into());
            return ptr::null_mut();
        }
    };
    // SAFETY: as above.
    match unsafe { string(token) } {
        Some(Ok(t)) if t == GUID => {}
        Some(Ok(t)) => {
            log(
                &name,
                format!("instantiationToken {t} does not match this FMU's {GUID}"),
            );
            return ptr::null_mut();
        }
        _ => {
            log(
                &name,
                format!("instantiationToken must be the string {GUID}"),
            );
            return ptr::null_mut();
        }
    }
    // SAFETY: as above.
    let resources = match unsafe { string(resource_path) } {
        Some(Ok(r)) => r,
        None => String::new(),
        Some(Err(_)) => {
            log(&name, "resourcePath is not valid UTF-8".into());
            return ptr::null_mut();
        }
    };
    let instance = Instance::new(
        kind,
        name,
        resources,
        environment,
        logger,
        logging_on != 0,
        event_mode_used,
    );
    let log = std::sync::Arc::new(instance.refusal_log());
    registry::register_as(instance, log, (function, "fmi3FreeInstance")).unwrap_or(ptr::null_mut())
}

/// # Safety
/// FMI 3.0 arguments: strings null or NUL-terminated.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3InstantiateModelExchange(
    instance_name: fmi3String,
    instantiation_token: fmi3String,
    resource_path: fmi3String,
    visible: Bool,
    logging_on: Bool,
    instance_environment: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
) -> fmi3Instance {
    let _ = visible;
    catch_unwind(|| {
        // SAFETY: FMI 3.0 contract.
        unsafe {
            instantiate(
                "fmi3InstantiateModelExchange",
                Kind::ModelExchange,
                instance_name,
                instantiation_token,
                resource_path,
                logging_on,
                false,
                instance_environment,
                log_message,
            )
        }
    })
    .unwrap_or(ptr::null_mut())
}

/// # Safety
/// FMI 3.0 arguments: strings null or NUL-terminated, `required_intermediate_variables` points
/// to `n_required` references.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
    instance_name: fmi3String,
    instantiation_token: fmi3String,
    resource_path: fmi3String,
    visible: Bool,
    logging_on: Bool,
    event_mode_used: Bool,
    early_return_allowed: Bool,
    required_intermediate_variables: *const fmi3ValueReference,
    n_required: usize,
    instance_environment: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
    intermediate_update: fmi3IntermediateUpdateCallback,
) -> fmi3Instance {
    // Intermediate update is not provided (providesIntermediateUpdate = false): the callback is
    // never called, and early return never happens.
    let _ = (visible, early_return_allowed, intermediate_update);
    catch_unwind(|| {
        if n_required > 0 {
            call_logger(
                log_message,
                instance_environment,
                ERROR,
                "logStatusError",
                &format!(
                    "fmi3InstantiateCoSimulation: {n_required} requiredIntermediateVariables given ({:?}), \
                     but this FMU provides no intermediate update (providesIntermediateUpdate = false)",
                    // SAFETY: FMI 3.0 contract.
                    unsafe { slice(required_intermediate_variables, n_required) }.unwrap_or(&[])
                ),
            );
            return ptr::null_mut();
        }
        // SAFETY: FMI 3.0 contract.
        unsafe {
            instantiate(
                "fmi3InstantiateCoSimulation",
                Kind::CoSimulation,
                instance_name,
                instantiation_token,
                resource_path,
                logging_on,
                event_mode_used != 0,
                instance_environment,
                log_message,
            )
        }
    })
    .unwrap_or(ptr::null_mut())
}

/// Scheduled Execution is not offered (no `<ScheduledExecution>` in the model description).
///
/// # Safety
/// FMI 3.0 arguments.
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
    instance_name: fmi3String,
    instantiation_token: fmi3String,
    resource_path: fmi3String,
    visible: Bool,
    logging_on: Bool,
    instance_environment: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
    clock_update: *const c_void,
    lock_preemption: *const c_void,
    unlock_preemption: *const c_void,
) -> fmi3Instance {
    let _ = (
        instance_name,
        instantiation_token,
        resource_path,
        visible,
        logging_on,
    );
    let _ = (clock_update, lock_preemption, unlock_preemption);
    let _ = catch_unwind(|| {
        call_logger(
            log_message,
            instance_environment,
            ERROR,
            "logStatusError",
            "fmi3InstantiateScheduledExecution: this FMU supports Co-Simulation and Model Exchange only",
        )
    });
    ptr::null_mut()
}

/// # Safety
/// Any pointer: one the registry does not hold as a live FMI 3.0 instance (null, freed,
/// foreign, an FMI 2.0 instance) is ignored unread.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3FreeInstance(instance: fmi3Instance) {
    let _ = catch_unwind(|| match registry::acquire(instance) {
        Ok(held) => {
            if let Ok(lease) = held.lease_as::<Instance>() {
                lease.free();
            }
        }
        Err(Refusal::Busy(log)) => log.log_refusal(
            "fmi3FreeInstance: another call on this instance is running (FMI 3.0 forbids \
             concurrent calls on one instance); the instance was not freed",
        ),
        Err(Refusal::Unknown) => {}
    });
}

/// # Safety
/// FMI 3.0 arguments: `categories` points to `n_categories` C strings.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetDebugLogging(
    instance: fmi3Instance,
    logging_on: Bool,
    n_categories: usize,
    categories: *const fmi3String,
) -> fmi3Status {
    guard(instance, "fmi3SetDebugLogging", |inst| {
        if !inst.allow("fmi3SetDebugLogging", State::ANY_BUT_FATAL) {
            return ERROR;
        }
        // SAFETY: FMI 3.0 contract.
        let Some(names) = (unsafe { slice(categories, n_categories) }) else {
            return inst.error("fmi3SetDebugLogging: categories is null but nCategories > 0");
        };
        let mut parsed = Vec::with_capacity(names.len());
        for &name in names {
            // SAFETY: FMI 3.0 contract.
            match unsafe { string(name) } {
                Some(Ok(n)) => parsed.push(n),
                _ => {
                    return inst.error("fmi3SetDebugLogging: a category name is null or not UTF-8");
                }
            }
        }
        inst.set_debug_logging(logging_on != 0, &parsed)
    })
}

// ---------------------------------------------------------------------------------------------
// Initialization, termination, reset
// ---------------------------------------------------------------------------------------------

/// # Safety
/// `instance` as returned by an fmi3Instantiate function.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3EnterInitializationMode(
    instance: fmi3Instance,
    tolerance_defined: Bool,
    tolerance: fmi3Float64,
    start_time: fmi3Float64,
    stop_time_defined: Bool,
    stop_time: fmi3Float64,
) -> fmi3Status {
    guard(instance, "fmi3EnterInitializationMode", |inst| {
        if !inst.allow("fmi3EnterInitializationMode", &[State::Instantiated]) {
            return ERROR;
        }
        let _ = (tolerance_defined, tolerance); // fixed-step solver: the tolerance is not used
        if !start_time.is_finite() {
            return inst.error(&format!(
                "fmi3EnterInitializationMode: startTime = {start_time} must be finite"
            ));
        }
        let stop = if stop_time_defined != 0 {
            if !(stop_time.is_finite() && stop_time >= start_time) {
                return inst.error(&format!(
                    "fmi3EnterInitializationMode: stopTime = {stop_time} must be finite and >= startTime = {start_time}"
                ));
            }
            Some(stop_time)
        } else {
            None
        };
        inst.model.setup_experiment(start_time, stop);
        inst.model.invalidate();
        inst.state = State::InitializationMode;
        OK
    })
}

/// # Safety
/// `instance` as returned by an fmi3Instantiate function.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3ExitInitializationMode(instance: fmi3Instance) -> fmi3Status {
    guard(instance, "fmi3ExitInitializationMode", |inst| {
        if !inst.allow("fmi3ExitInitializationMode", &[State::InitializationMode])
            || !inst.ensure_initialized("fmi3ExitInitializationMode")
        {
            return ERROR;
        }
        inst.state = match inst.kind {
            Kind::CoSimulation if !inst.event_mode_used => State::StepMode,
            _ => State::EventMode,
        };
        OK
    })
}

/// # Safety
/// `instance` as returned by an fmi3Instantiate function.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3EnterEventMode(instance: fmi3Instance) -> fmi3Status {
    guard(instance, "fmi3EnterEventMode", |inst| {
        let from = match inst.kind {
            Kind::ModelExchange => State::ContinuousTimeMode,
            Kind::CoSimulation if inst.event_mode_used => State::StepMode,
            Kind::CoSimulation => {
                return inst.error(
                    "fmi3EnterEventMode: this Co-Simulation instance was created with eventModeUsed = false",
                );
            }
        };
        if !inst.allow("fmi3EnterEventMode", &[from]) {
            return ERROR;
        }
        inst.state = State::EventMode;
        OK
    })
}

/// # Safety
/// `instance` as returned by an fmi3Instantiate function.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3Terminate(instance: fmi3Instance) -> fmi3Status {
    guard(instance, "fmi3Terminate", |inst| {
        let states = [State::EventMode, State::StepMode, State::ContinuousTimeMode];
        if !inst.allow("fmi3Terminate", &states) {
            return ERROR;
        }
        inst.state = State::Terminated;
        OK
    })
}

/// # Safety
/// `instance` as returned by an fmi3Instantiate function.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3Reset(instance: fmi3Instance) -> fmi3Status {
    guard(instance, "fmi3Reset", |inst| {
        if !inst.allow("fmi3Reset", State::ANY_BUT_FATAL) {
            return ERROR;
        }
        inst.reset();
        OK
    })
}

// ---------------------------------------------------------------------------------------------
// Getting and setting variable values
// ---------------------------------------------------------------------------------------------

macro_rules! getter {
    ($name:ident, $c_type:ty, $ty:expr, $convert:expr) => {
        /// # Safety
        /// FMI 3.0 arguments: `vr` points to `nvr` references, `values` to `n_values` elements.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name(
            instance: fmi3Instance,
            vr: *const fmi3ValueReference,
            nvr: usize,
            values: *mut $c_type,
            n_values: usize,
        ) -> fmi3Status {
            guard_reading(instance, stringify!($name), |inst| {
                if !inst.check_counts(stringify!($name), nvr, n_values) {
                    return ERROR;
                }
                // SAFETY: FMI 3.0 contract on the arrays.
                let (vrs, values) = unsafe { (slice(vr, nvr), slice_mut(values, n_values)) };
                inst.get_values(stringify!($name), $ty, vrs, values, $convert)
            })
        }
    };
}

macro_rules! setter {
    ($name:ident, $c_type:ty, $ty:expr, $write:expr) => {
        /// # Safety
        /// FMI 3.0 arguments: `vr` points to `nvr` references, `values` to `n_values` elements.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name(
            instance: fmi3Instance,
            vr: *const fmi3ValueReference,
            nvr: usize,
            values: *const $c_type,
            n_values: usize,
        ) -> fmi3Status {
            guard(instance, stringify!($name), |inst| {
                if !inst.check_counts(stringify!($name), nvr, n_values) {
                    return ERROR;
                }
                // SAFETY: FMI 3.0 contract on the arrays.
                let (vrs, values) = unsafe { (slice(vr, nvr), slice(values, n_values)) };
                inst.set_values(stringify!($name), $ty, vrs, values, $write)
            })
        }
    };
}

/// # Safety
/// FMI 3.0 arguments: `vr` points to `nvr` references, `values` to `n_values` elements.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetFloat64(
    instance: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *mut fmi3Float64,
    n_values: usize,
) -> fmi3Status {
    // The values the instance published after its last step or read, if no call changed
    // anything since (`crate::fmi2::published`); else the guarded call, which publishes them.
    let fmi3 = |tag| tag == <Instance as Registered>::TAG;
    // SAFETY: FMI 3.0 contract on the arrays (nvr elements each); a count mismatch is the
    // guarded call's to report.
    if nvr == n_values && unsafe { registry::get_published(instance, fmi3, vr, nvr, values) } {
        return OK;
    }
    // SAFETY: as the caller's.
    unsafe { get_float64s_guarded(instance, vr, nvr, values, n_values) }
}

/// fmi3GetFloat64 through the guard (which publishes the values again for the next call).
///
/// # Safety
/// As fmi3GetFloat64.
#[inline(never)]
unsafe fn get_float64s_guarded(
    instance: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *mut fmi3Float64,
    n_values: usize,
) -> fmi3Status {
    guard(instance, "fmi3GetFloat64", |inst| {
        if !inst.check_counts("fmi3GetFloat64", nvr, n_values) {
            return ERROR;
        }
        // SAFETY: FMI 3.0 contract on the arrays.
        let (vrs, values) = unsafe { (slice(vr, nvr), slice_mut(values, n_values)) };
        inst.get_float64s(vrs, values)
    })
}
getter!(fmi3GetInt32, fmi3Int32, Type3::Int32, |v| match v {
    Scalar::Integer(x) => Some(x),
    _ => None,
});
getter!(fmi3GetInt64, fmi3Int64, Type3::Int64, |v| match v {
    Scalar::Integer(x) => Some(i64::from(x)),
    _ => None,
});
getter!(fmi3GetBoolean, Bool, Type3::Boolean, |v| match v {
    Scalar::Boolean(x) => Some(u8::from(x)),
    _ => None,
});
setter!(
    fmi3SetFloat64,
    fmi3Float64,
    Type3::Float64,
    instance::write_real
);
setter!(fmi3SetInt32, fmi3Int32, Type3::Int32, instance::write_int32);
setter!(
    fmi3SetInt64,
    fmi3Int64,
    Type3::Int64,
    instance::write_enumeration
);
setter!(
    fmi3SetBoolean,
    Bool,
    Type3::Boolean,
    instance::write_boolean
);

/// Types without variables in this FMU: any reference is unknown, nValueReferences = 0 is OK.
fn no_variables_of(
    inst: &Instance,
    function: &str,
    type_name: &str,
    state_ok: bool,
    nvr: usize,
) -> fmi3Status {
    if !state_ok {
        return ERROR;
    }
    if nvr == 0 {
        return OK;
    }
    inst.error(&format!(
        "{function}: this FMU has no {type_name} variables (its types are Float64, Int32, Boolean and Enumerations, read as Int64)"
    ))
}

macro_rules! no_such_type {
    ($get:ident, $set:ident, $c_type:ty, $type_name:expr) => {
        /// # Safety
        /// FMI 3.0 arguments.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $get(
            instance: fmi3Instance,
            vr: *const fmi3ValueReference,
            nvr: usize,
            values: *mut $c_type,
            n_values: usize,
        ) -> fmi3Status {
            let _ = (vr, values, n_values);
            guard(instance, stringify!($get), |inst| {
                let ok = inst.allow(stringify!($get), State::GET_VALUES);
                no_variables_of(inst, stringify!($get), $type_name, ok, nvr)
            })
        }
        /// # Safety
        /// FMI 3.0 arguments.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $set(
            instance: fmi3Instance,
            vr: *const fmi3ValueReference,
            nvr: usize,
            values: *const $c_type,
            n_values: usize,
        ) -> fmi3Status {
            let _ = (vr, values, n_values);
            guard(instance, stringify!($set), |inst| {
                let ok = inst.allow(stringify!($set), State::SET_VALUES);
                no_variables_of(inst, stringify!($set), $type_name, ok, nvr)
            })
        }
    };
}

no_such_type!(fmi3GetFloat32, fmi3SetFloat32, fmi3Float32, "Float32");
no_such_type!(fmi3GetInt8, fmi3SetInt8, fmi3Int8, "Int8");
no_such_type!(fmi3GetUInt8, fmi3SetUInt8, fmi3UInt8, "UInt8");
no_such_type!(fmi3GetInt16, fmi3SetInt16, fmi3Int16, "Int16");
no_such_type!(fmi3GetUInt16, fmi3SetUInt16, fmi3UInt16, "UInt16");
no_such_type!(fmi3GetUInt32, fmi3SetUInt32, fmi3UInt32, "UInt32");
no_such_type!(fmi3GetUInt64, fmi3SetUInt64, fmi3UInt64, "UInt64");
no_such_type!(fmi3GetString, fmi3SetString, fmi3String, "String");

/// # Safety
/// FMI 3.0 arguments.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetBinary(
    instance: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    value_sizes: *mut usize,
    values: *mut *const fmi3Byte,
    n_values: usize,
) -> fmi3Status {
    let _ = (vr, value_sizes, values, n_values);
    guard(instance, "fmi3GetBinary", |inst| {
        let ok = inst.allow("fmi3GetBinary", State::GET_VALUES);
        no_variables_of(inst, "fmi3GetBinary", "Binary", ok, nvr)
    })
}

/// # Safety
/// FMI 3.0 arguments.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetBinary(
    instance: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    value_sizes: *const usize,
    values: *const *const fmi3Byte,
    n_values: usize,
) -> fmi3Status {
    let _ = (vr, value_sizes, values, n_values);
    guard(instance, "fmi3SetBinary", |inst| {
        let ok = inst.allow("fmi3SetBinary", State::SET_VALUES);
        no_variables_of(inst, "fmi3SetBinary", "Binary", ok, nvr)
    })
}

/// # Safety
/// FMI 3.0 arguments.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetClock(
    instance: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *mut Bool,
) -> fmi3Status {
    let _ = (vr, values);
    guard(instance, "fmi3GetClock", |inst| {
        no_variables_of(inst, "fmi3GetClock", "Clock", true, nvr)
    })
}

/// # Safety
/// FMI 3.0 arguments.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetClock(
    instance: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *const Bool,
) -> fmi3Status {
    let _ = (vr, values);
    guard(instance, "fmi3SetClock", |inst| {
        no_variables_of(inst, "fmi3SetClock", "Clock", true, nvr)
    })
}

// ---------------------------------------------------------------------------------------------
// Variable dependencies, configuration mode, clocks: not provided
// ---------------------------------------------------------------------------------------------

macro_rules! unsupported {
    ($name:ident, ($($arg:ident: $t:ty),*), $why:expr) => {
        /// Not provided by this FMU; returns fmi3Error with a log line saying why.
        ///
        /// # Safety
        /// `instance` as returned by an fmi3Instantiate function.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name(instance: fmi3Instance, $($arg: $t),*) -> fmi3Status {
            let _ = ($($arg),*);
            guard(instance, stringify!($name), |inst| inst.unsupported(stringify!($name), $why))
        }
    };
}

unsupported!(
    fmi3GetNumberOfVariableDependencies,
    (vr: fmi3ValueReference, n: *mut usize),
    "providesPerElementDependencies = false; the dependencies are in ModelStructure"
);
unsupported!(
    fmi3GetVariableDependencies,
    (dependent: fmi3ValueReference, a: *mut usize, b: *mut fmi3ValueReference, c: *mut usize, d: *mut u32, n: usize),
    "providesPerElementDependencies = false; the dependencies are in ModelStructure"
);
unsupported!(
    fmi3EnterConfigurationMode,
    (),
    "the FMU has no structural parameters"
);
unsupported!(
    fmi3ExitConfigurationMode,
    (),
    "the FMU has no structural parameters"
);
unsupported!(
    fmi3GetIntervalDecimal,
    (vr: *const fmi3ValueReference, n: usize, i: *mut f64, q: *mut u32),
    "the FMU has no clocks"
);
unsupported!(
    fmi3GetIntervalFraction,
    (vr: *const fmi3ValueReference, n: usize, c: *mut u64, r: *mut u64, q: *mut u32),
    "the FMU has no clocks"
);
unsupported!(fmi3GetShiftDecimal, (vr: *const fmi3ValueReference, n: usize, s: *mut f64), "the FMU has no clocks");
unsupported!(
    fmi3GetShiftFraction,
    (vr: *const fmi3ValueReference, n: usize, c: *mut u64, r: *mut u64),
    "the FMU has no clocks"
);
unsupported!(fmi3SetIntervalDecimal, (vr: *const fmi3ValueReference, n: usize, i: *const f64), "the FMU has no clocks");
unsupported!(
    fmi3SetIntervalFraction,
    (vr: *const fmi3ValueReference, n: usize, c: *const u64, r: *const u64),
    "the FMU has no clocks"
);
unsupported!(fmi3SetShiftDecimal, (vr: *const fmi3ValueReference, n: usize, s: *const f64), "the FMU has no clocks");
unsupported!(
    fmi3SetShiftFraction,
    (vr: *const fmi3ValueReference, n: usize, c: *const u64, r: *const u64),
    "the FMU has no clocks"
);
unsupported!(
    fmi3EvaluateDiscreteStates,
    (),
    "providesEvaluateDiscreteStates = false"
);
unsupported!(
    fmi3ActivateModelPartition,
    (clock: fmi3ValueReference, t: fmi3Float64),
    "Scheduled Execution is not offered"
);
unsupported!(
    fmi3GetOutputDerivatives,
    (vr: *const fmi3ValueReference, nvr: usize, orders: *const fmi3Int32, values: *mut f64, n_values: usize),
    "maxOutputDerivativeOrder = 0"
);

// ---------------------------------------------------------------------------------------------
// FMU state
// ---------------------------------------------------------------------------------------------

/// # Safety
/// `state` points to writable storage for one pointer.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetFMUState(
    instance: fmi3Instance,
    state: *mut fmi3FMUState,
) -> fmi3Status {
    guard(instance, "fmi3GetFMUState", |inst| {
        if !inst.allow("fmi3GetFMUState", State::ANY_BUT_FATAL) {
            return ERROR;
        }
        if state.is_null() {
            return inst.error("fmi3GetFMUState: FMUState is a null pointer");
        }
        // SAFETY: checked non-null; the importer owns the pointee.
        inst.get_fmu_state(unsafe { &mut *state })
    })
}

/// # Safety
/// `state` from fmi3GetFMUState of this instance (anything else is refused unread).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetFMUState(
    instance: fmi3Instance,
    state: fmi3FMUState,
) -> fmi3Status {
    guard(instance, "fmi3SetFMUState", |inst| {
        if !inst.allow("fmi3SetFMUState", State::ANY_BUT_FATAL) {
            return ERROR;
        }
        inst.set_fmu_state(state)
    })
}

/// # Safety
/// `state` points to a pointer that is null or a state of this instance.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3FreeFMUState(
    instance: fmi3Instance,
    state: *mut fmi3FMUState,
) -> fmi3Status {
    guard(instance, "fmi3FreeFMUState", |inst| {
        if state.is_null() {
            return inst.error("fmi3FreeFMUState: FMUState is a null pointer");
        }
        // SAFETY: checked non-null.
        inst.free_fmu_state(unsafe { &mut *state })
    })
}

/// # Safety
/// `size` points to writable storage.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SerializedFMUStateSize(
    instance: fmi3Instance,
    state: fmi3FMUState,
    size: *mut usize,
) -> fmi3Status {
    guard(instance, "fmi3SerializedFMUStateSize", |inst| {
        if !inst.allow("fmi3SerializedFMUStateSize", State::ANY_BUT_FATAL) {
            return ERROR;
        }
        if size.is_null() {
            return inst.error("fmi3SerializedFMUStateSize: size is a null pointer");
        }
        match inst.serialized_state("fmi3SerializedFMUStateSize", state) {
            // SAFETY: checked non-null.
            Ok(bytes) => {
                unsafe { put(size, bytes.len()) };
                OK
            }
            Err(status) => status,
        }
    })
}

/// # Safety
/// `serialized_state` points to `size` writable bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SerializeFMUState(
    instance: fmi3Instance,
    state: fmi3FMUState,
    serialized_state: *mut fmi3Byte,
    size: usize,
) -> fmi3Status {
    guard(instance, "fmi3SerializeFMUState", |inst| {
        if !inst.allow("fmi3SerializeFMUState", State::ANY_BUT_FATAL) {
            return ERROR;
        }
        let bytes = match inst.serialized_state("fmi3SerializeFMUState", state) {
            Ok(bytes) => bytes,
            Err(status) => return status,
        };
        if size < bytes.len() {
            return inst.error(&format!(
                "fmi3SerializeFMUState: the buffer holds {size} bytes but the state needs {} (fmi3SerializedFMUStateSize)",
                bytes.len()
            ));
        }
        // SAFETY: FMI 3.0 contract on the buffer.
        let Some(buffer) = (unsafe { slice_mut(serialized_state, size) }) else {
            return inst.error("fmi3SerializeFMUState: serializedState is a null pointer");
        };
        if let Some(target) = buffer.get_mut(..bytes.len()) {
            target.copy_from_slice(&bytes);
        }
        OK
    })
}

/// # Safety
/// `serialized_state` points to `size` bytes, `state` to writable storage.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3DeserializeFMUState(
    instance: fmi3Instance,
    serialized_state: *const fmi3Byte,
    size: usize,
    state: *mut fmi3FMUState,
) -> fmi3Status {
    guard(instance, "fmi3DeserializeFMUState", |inst| {
        if !inst.allow("fmi3DeserializeFMUState", State::ANY_BUT_FATAL) {
            return ERROR;
        }
        if state.is_null() {
            return inst.error("fmi3DeserializeFMUState: FMUState is a null pointer");
        }
        // SAFETY: FMI 3.0 contract on the buffer.
        let Some(bytes) = (unsafe { slice(serialized_state, size) }) else {
            return inst.error("fmi3DeserializeFMUState: serializedState is a null pointer");
        };
        // SAFETY: checked non-null.
        inst.deserialize_state(bytes, unsafe { &mut *state })
    })
}

// ---------------------------------------------------------------------------------------------
// Partial derivatives
// ---------------------------------------------------------------------------------------------

macro_rules! partial_derivative {
    ($name:ident, $method:ident, $n_seed:ident, $n_sens:ident) => {
        /// # Safety
        /// FMI 3.0 arguments: arrays of the given lengths.
        #[unsafe(no_mangle)]
        #[allow(clippy::too_many_arguments)]
        pub unsafe extern "C" fn $name(
            instance: fmi3Instance,
            unknowns: *const fmi3ValueReference,
            n_unknowns: usize,
            knowns: *const fmi3ValueReference,
            n_knowns: usize,
            seed: *const fmi3Float64,
            n_seed: usize,
            sensitivity: *mut fmi3Float64,
            n_sensitivity: usize,
        ) -> fmi3Status {
            guard(instance, stringify!($name), |inst| {
                if !inst.allow(stringify!($name), State::GET_VALUES) {
                    return ERROR;
                }
                let (expected_seed, expected_sensitivity) = ($n_seed(n_unknowns, n_knowns), $n_sens(n_unknowns, n_knowns));
                if n_seed != expected_seed || n_sensitivity != expected_sensitivity {
                    return inst.error(&format!(
                        "{}: nSeed = {n_seed} and nSensitivity = {n_sensitivity} must be {expected_seed} and {expected_sensitivity} \
                         for {n_unknowns} unknowns and {n_knowns} knowns (all variables are scalars)",
                        stringify!($name)
                    ));
                }
                // SAFETY: FMI 3.0 contract.
                let arrays = unsafe {
                    (
                        slice(unknowns, n_unknowns),
                        slice(knowns, n_knowns),
                        slice(seed, n_seed),
                        slice_mut(sensitivity, n_sensitivity),
                    )
                };
                let (Some(u), Some(k), Some(s), Some(out)) = arrays else {
                    return inst.error(&format!("{}: a reference or value array is a null pointer", stringify!($name)));
                };
                inst.$method(u, k, s, out)
            })
        }
    };
}

fn knowns_count(_: usize, k: usize) -> usize {
    k
}
fn unknowns_count(u: usize, _: usize) -> usize {
    u
}

partial_derivative!(
    fmi3GetDirectionalDerivative,
    directional_derivative,
    knowns_count,
    unknowns_count
);
partial_derivative!(
    fmi3GetAdjointDerivative,
    adjoint_derivative,
    unknowns_count,
    knowns_count
);

// ---------------------------------------------------------------------------------------------
// Event Mode (Model Exchange, and Co-Simulation with eventModeUsed)
// ---------------------------------------------------------------------------------------------

/// # Safety
/// The output pointers must point to writable storage.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3UpdateDiscreteStates(
    instance: fmi3Instance,
    discrete_states_need_update: *mut Bool,
    terminate_simulation: *mut Bool,
    nominals_changed: *mut Bool,
    values_changed: *mut Bool,
    next_event_time_defined: *mut Bool,
    next_event_time: *mut fmi3Float64,
) -> fmi3Status {
    guard(instance, "fmi3UpdateDiscreteStates", |inst| {
        if !inst.allow("fmi3UpdateDiscreteStates", &[State::EventMode]) {
            return ERROR;
        }
        let outputs = [
            discrete_states_need_update,
            terminate_simulation,
            nominals_changed,
            values_changed,
            next_event_time_defined,
        ];
        if outputs.iter().any(|p| p.is_null()) || next_event_time.is_null() {
            return inst.error("fmi3UpdateDiscreteStates: an output argument is a null pointer");
        }
        let next = match inst.update_discrete_states() {
            Ok(next) => next,
            Err(status) => return status,
        };
        // SAFETY: all checked non-null; FMI 3.0 contract.
        unsafe {
            put(discrete_states_need_update, 0);
            put(terminate_simulation, 0);
            put(nominals_changed, 0);
            put(values_changed, 0);
            put(next_event_time_defined, u8::from(next.is_some()));
            put(next_event_time, next.unwrap_or(0.0));
        }
        OK
    })
}

// ---------------------------------------------------------------------------------------------
// Model Exchange
// ---------------------------------------------------------------------------------------------

/// # Safety
/// `instance` as returned by an fmi3Instantiate function.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3EnterContinuousTimeMode(instance: fmi3Instance) -> fmi3Status {
    guard(instance, "fmi3EnterContinuousTimeMode", |inst| {
        if !inst.only(Kind::ModelExchange, "fmi3EnterContinuousTimeMode")
            || !inst.allow("fmi3EnterContinuousTimeMode", &[State::EventMode])
        {
            return ERROR;
        }
        inst.state = State::ContinuousTimeMode;
        OK
    })
}

/// # Safety
/// The output pointers must point to writable storage.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3CompletedIntegratorStep(
    instance: fmi3Instance,
    no_set_fmu_state_prior: Bool,
    enter_event_mode: *mut Bool,
    terminate_simulation: *mut Bool,
) -> fmi3Status {
    let _ = no_set_fmu_state_prior;
    guard(instance, "fmi3CompletedIntegratorStep", |inst| {
        if !inst.only(Kind::ModelExchange, "fmi3CompletedIntegratorStep")
            || !inst.allow("fmi3CompletedIntegratorStep", &[State::ContinuousTimeMode])
        {
            return ERROR;
        }
        if enter_event_mode.is_null() || terminate_simulation.is_null() {
            return inst.error("fmi3CompletedIntegratorStep: enterEventMode or terminateSimulation is a null pointer");
        }
        if let Err(e) = inst.model.record_peak() {
            return inst.error(&format!("fmi3CompletedIntegratorStep: {e}"));
        }
        // SAFETY: checked non-null.
        unsafe {
            put(enter_event_mode, 0);
            put(terminate_simulation, 0);
        }
        OK
    })
}

/// # Safety
/// `instance` as returned by an fmi3Instantiate function.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetTime(instance: fmi3Instance, time: fmi3Float64) -> fmi3Status {
    guard(instance, "fmi3SetTime", |inst| {
        if !inst.only(Kind::ModelExchange, "fmi3SetTime")
            || !inst.allow(
                "fmi3SetTime",
                &[State::EventMode, State::ContinuousTimeMode],
            )
        {
            return ERROR;
        }
        match inst.model.set_time(time) {
            Ok(()) => OK,
            Err(e) => inst.error(&format!("fmi3SetTime: {e}")),
        }
    })
}

/// # Safety
/// `x` points to `nx` values.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetContinuousStates(
    instance: fmi3Instance,
    x: *const fmi3Float64,
    nx: usize,
) -> fmi3Status {
    guard(instance, "fmi3SetContinuousStates", |inst| {
        if !inst.only(Kind::ModelExchange, "fmi3SetContinuousStates")
            || !inst.allow("fmi3SetContinuousStates", &[State::ContinuousTimeMode])
        {
            return ERROR;
        }
        // SAFETY: FMI 3.0 contract.
        let Some(values) = (unsafe { slice(x, nx) }) else {
            return inst.error("fmi3SetContinuousStates: continuousStates is a null pointer");
        };
        match inst.model.set_continuous_states(values) {
            Ok(()) => OK,
            Err(e) => inst.error(&format!("fmi3SetContinuousStates: {e}")),
        }
    })
}

/// Copies `values` into the importer's array after checking its length.
fn copy_out(
    inst: &Instance,
    function: &str,
    values: &[f64],
    out: Option<&mut [f64]>,
) -> fmi3Status {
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

/// Model Exchange evaluations may be asked for in InitializationMode: initialize first.
fn me_evaluation(inst: &mut Instance, function: &str) -> bool {
    inst.only(Kind::ModelExchange, function)
        && inst.allow(function, State::ME_EVALUATED)
        && (inst.state != State::InitializationMode || inst.ensure_initialized(function))
}

/// # Safety
/// `derivatives` points to `nx` writable values.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetContinuousStateDerivatives(
    instance: fmi3Instance,
    derivatives: *mut fmi3Float64,
    nx: usize,
) -> fmi3Status {
    let function = "fmi3GetContinuousStateDerivatives";
    guard(instance, function, |inst| {
        if !me_evaluation(inst, function) {
            return ERROR;
        }
        match inst.model.derivatives() {
            // SAFETY: FMI 3.0 contract.
            Ok(dx) => copy_out(inst, function, dx.as_slice(), unsafe {
                slice_mut(derivatives, nx)
            }),
            Err(e) => inst.discard(&format!("{function}: {e}; reduce the step")),
        }
    })
}

/// # Safety
/// `indicators` points to `ni` writable values.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetEventIndicators(
    instance: fmi3Instance,
    indicators: *mut fmi3Float64,
    ni: usize,
) -> fmi3Status {
    let function = "fmi3GetEventIndicators";
    guard(instance, function, |inst| {
        if !me_evaluation(inst, function) {
            return ERROR;
        }
        match inst.model.event_indicators() {
            // SAFETY: FMI 3.0 contract.
            Ok(z) => copy_out(inst, function, &z, unsafe { slice_mut(indicators, ni) }),
            Err(e) => inst.error(&format!("{function}: {e}")),
        }
    })
}

/// # Safety
/// `x` points to `nx` writable values.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetContinuousStates(
    instance: fmi3Instance,
    x: *mut fmi3Float64,
    nx: usize,
) -> fmi3Status {
    let function = "fmi3GetContinuousStates";
    guard(instance, function, |inst| {
        if !me_evaluation(inst, function) {
            return ERROR;
        }
        let states = inst.model.continuous_states().to_vec();
        // SAFETY: FMI 3.0 contract.
        copy_out(inst, function, &states, unsafe { slice_mut(x, nx) })
    })
}

/// # Safety
/// `nominals` points to `nx` writable values.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetNominalsOfContinuousStates(
    instance: fmi3Instance,
    nominals: *mut fmi3Float64,
    nx: usize,
) -> fmi3Status {
    let function = "fmi3GetNominalsOfContinuousStates";
    guard(instance, function, |inst| {
        if !inst.only(Kind::ModelExchange, function) || !inst.allow(function, State::ANY_BUT_FATAL)
        {
            return ERROR;
        }
        let values = inst.model.nominals();
        // SAFETY: FMI 3.0 contract.
        copy_out(inst, function, &values, unsafe { slice_mut(nominals, nx) })
    })
}

/// # Safety
/// `n` points to writable storage.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetNumberOfEventIndicators(
    instance: fmi3Instance,
    n: *mut usize,
) -> fmi3Status {
    guard(instance, "fmi3GetNumberOfEventIndicators", |inst| {
        if !inst.allow("fmi3GetNumberOfEventIndicators", State::ANY_BUT_FATAL) {
            return ERROR;
        }
        // SAFETY: FMI 3.0 contract.
        if unsafe { put(n, EVENT_INDICATORS.len()) } {
            OK
        } else {
            inst.error("fmi3GetNumberOfEventIndicators: nEventIndicators is a null pointer")
        }
    })
}

/// # Safety
/// `n` points to writable storage.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetNumberOfContinuousStates(
    instance: fmi3Instance,
    n: *mut usize,
) -> fmi3Status {
    guard(instance, "fmi3GetNumberOfContinuousStates", |inst| {
        if !inst.allow("fmi3GetNumberOfContinuousStates", State::ANY_BUT_FATAL) {
            return ERROR;
        }
        // SAFETY: FMI 3.0 contract.
        if unsafe { put(n, crate::model::STATES) } {
            OK
        } else {
            inst.error("fmi3GetNumberOfContinuousStates: nContinuousStates is a null pointer")
        }
    })
}

// ---------------------------------------------------------------------------------------------
// Co-Simulation
// ---------------------------------------------------------------------------------------------

/// # Safety
/// `instance` as returned by an fmi3Instantiate function.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3EnterStepMode(instance: fmi3Instance) -> fmi3Status {
    guard(instance, "fmi3EnterStepMode", |inst| {
        if !inst.only(Kind::CoSimulation, "fmi3EnterStepMode")
            || !inst.allow("fmi3EnterStepMode", &[State::EventMode])
        {
            return ERROR;
        }
        inst.state = State::StepMode;
        OK
    })
}

/// # Safety
/// The four output pointers must point to writable storage.
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn fmi3DoStep(
    instance: fmi3Instance,
    current_communication_point: fmi3Float64,
    communication_step_size: fmi3Float64,
    no_set_fmu_state_prior: Bool,
    event_handling_needed: *mut Bool,
    terminate_simulation: *mut Bool,
    early_return: *mut Bool,
    last_successful_time: *mut fmi3Float64,
) -> fmi3Status {
    let _ = no_set_fmu_state_prior;
    guard(instance, "fmi3DoStep", |inst| {
        if event_handling_needed.is_null()
            || terminate_simulation.is_null()
            || early_return.is_null()
            || last_successful_time.is_null()
        {
            return inst.error(
                "fmi3DoStep: eventHandlingNeeded, terminateSimulation, earlyReturn or lastSuccessfulTime is a null pointer",
            );
        }
        let (status, [event, terminate, early], last) =
            inst.do_step(current_communication_point, communication_step_size);
        // SAFETY: all checked non-null; FMI 3.0 contract.
        unsafe {
            put(event_handling_needed, u8::from(event));
            put(terminate_simulation, u8::from(terminate));
            put(early_return, u8::from(early));
            put(last_successful_time, last);
        }
        status
    })
}
