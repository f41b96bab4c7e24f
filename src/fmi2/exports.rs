//! The exported `fmi2*` functions, shared by every model this binary serves (the quarter car
//! and the vehicle body: one cdylib, shipped in each model's FMU under that model's
//! modelIdentifier). `fmi2Instantiate` picks the model by the GUID the importer passes; every
//! other call takes its component pointer's busy flag in the registry, which also yields the
//! model (`dispatch!`: an unknown pointer is refused without being read, a concurrent call is
//! refused), and runs the generic code for that model. Each one names its [`Call`] once and
//! hands a closure to [`guard`], which
//! 1. logs the call if logCalls is on,
//! 2. checks the state table (and initializes the model in Initialization Mode for calls that
//!    evaluate it),
//! 3. runs the body, catching a panic (a bug, never an expected path) as fmi2Fatal,
//! 4. turns the body's [`Error`] into its status and one log line.

use std::ffi::c_char;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::ptr;

use fmi::fmi2::binding::{
    fmi2Boolean, fmi2Byte, fmi2CallbackFunctions, fmi2Component, fmi2EventInfo, fmi2FMUstate,
    fmi2False, fmi2Integer, fmi2Real, fmi2Status, fmi2Status_fmi2Error as ERROR,
    fmi2Status_fmi2Fatal as FATAL, fmi2Status_fmi2OK as OK, fmi2StatusKind,
    fmi2StatusKind_fmi2DoStepStatus, fmi2StatusKind_fmi2LastSuccessfulTime,
    fmi2StatusKind_fmi2PendingStatus, fmi2StatusKind_fmi2Terminated, fmi2String, fmi2True,
    fmi2Type, fmi2Type_fmi2CoSimulation, fmi2Type_fmi2ModelExchange, fmi2ValueReference,
};

use super::calls::{Call, Kind, State};
use super::error::{Error, refuse};
use super::instance::{Header, Instance};
use super::logging::{self, Category};
use super::model_api::{FmuModel, Scalar};
use super::registry::{self, Lease, Refusal, Tagged};
use crate::c_args::{slice, slice_mut, string};
use crate::model_description::BaseType;

/// The quarter car (`modelDescription/quarter_car.xml`).
type QuarterCar = crate::model::Model;
/// The vehicle body (`modelDescription/vehicle_body.xml`).
type VehicleBody = crate::body::BodyModel;

impl Tagged for QuarterCar {
    const TAG: u8 = 1;
}
impl Tagged for VehicleBody {
    const TAG: u8 = 2;
}
// A tag names one model: the registry hands out an entry as `Instance<M>` by it.
const _: () = assert!(QuarterCar::TAG != VehicleBody::TAG);

/// Runs `guard::<M>(lease, call, body)` with `M` the model `c` was instantiated as: the body
/// is written once, generically, and compiled for each model. One compare-and-swap takes the
/// busy flag and yields the model. A pointer that is no live instance is refused unread
/// (fmi2Error; there is no logger to reach); a busy one is refused with a log line.
macro_rules! dispatch {
    ($c:expr, $call:expr, $m:ident, |$inst:pat_param| $body:expr) => {{
        let call: Call = $call;
        match registry::acquire($c) {
            Ok(held) => match held.lease::<QuarterCar>() {
                Ok(lease) => {
                    type $m = QuarterCar;
                    guard::<$m>(lease, call, |$inst| $body)
                }
                Err(held) => match held.lease::<VehicleBody>() {
                    Ok(lease) => {
                        type $m = VehicleBody;
                        guard::<$m>(lease, call, |$inst| $body)
                    }
                    Err(_) => ERROR,
                },
            },
            Err(refusal) => refused(call, refusal),
        }
    }};
}

/// A call on a pointer the registry refused.
#[cold]
#[inline(never)]
fn refused(call: Call, refusal: Refusal) -> fmi2Status {
    if let Refusal::Busy(header) = refusal {
        header.log_refusal(&format!(
            "{}: another call on this instance is running in another thread; FMI 2.0 forbids \
             concurrent calls on one instance, so this one was refused and changed nothing",
            call.name()
        ));
    }
    ERROR
}

/// What `fmi2Instantiate` makes for one model: its boxed, registered instance.
type Make = fn(Header, bool) -> fmi2Component;

fn make<M: Tagged>(header: Header, logging_on: bool) -> fmi2Component {
    registry::register(Instance::<M>::new(header, logging_on))
}

/// The models of this binary: (modelIdentifier, GUID, constructor). fmi2Instantiate picks the
/// one whose GUID the importer passes (each FMU's modelDescription.xml carries its own).
const MODELS: &[(&str, &str, Make)] = &[
    (
        QuarterCar::MODEL_IDENTIFIER,
        QuarterCar::GUID,
        make::<QuarterCar>,
    ),
    (
        VehicleBody::MODEL_IDENTIFIER,
        VehicleBody::GUID,
        make::<VehicleBody>,
    ),
];

static TYPES_PLATFORM: &[u8] = b"default\0";
static VERSION: &[u8] = b"2.0\0";

/// Runs `body` for `call` on the leased instance (see the module documentation). Inlined into
/// every exported function: the path of a call that succeeds is straight-line; logging, the
/// refusals and errors are out of line.
#[inline(always)]
fn guard<M: FmuModel>(
    lease: Lease<M>,
    call: Call,
    body: impl FnOnce(&mut Instance<M>) -> Result<(), Error>,
) -> fmi2Status {
    // The status is made inside: catch_unwind then passes a small value, not the Result.
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        let inst = lease.instance();
        // A call may change what a read gives: readers without the busy bit fall back to this
        // guarded path until a read or a step publishes again. Calls that only read leave the
        // published values (`Call::reads_only`; `failed` withdraws them if such a call fails).
        if !call.reads_only() {
            inst.publisher.withdraw();
        }
        inst.log_call(call);
        let result = inst.check_state(call).and_then(|()| {
            if call.evaluates_model() && inst.state == State::InitializationMode {
                inst.ensure_initialized()?;
            }
            body(inst)
        });
        match result {
            Ok(()) => OK,
            Err(error) => failed(inst, call, error),
        }
    }));
    match outcome {
        Ok(status) => status,
        Err(_) => panicked(lease.instance(), call),
    }
}

/// A body's error: its status and one log line; a failure leaves the instance in Error.
#[cold]
#[inline(never)]
fn failed<M: FmuModel>(inst: &mut Instance<M>, call: Call, error: Error) -> fmi2Status {
    inst.publisher.withdraw();
    if matches!(error, Error::Failed(_)) {
        inst.state = State::Error;
    }
    inst.log(
        error.status(),
        error.category(),
        &format!("{}: {}", call.name(), error.message()),
    );
    error.status()
}

/// A panic (a bug, never an expected path): fmi2Fatal, and the instance is unusable.
#[cold]
#[inline(never)]
fn panicked<M: FmuModel>(inst: &mut Instance<M>, call: Call) -> fmi2Status {
    inst.publisher.withdraw();
    inst.state = State::Fatal;
    inst.log(
        FATAL,
        Category::StatusFatal,
        &format!(
            "{}: internal error (panic); the instance is unusable",
            call.name()
        ),
    );
    FATAL
}

/// An fmi2Boolean argument: only fmi2True (1) and fmi2False (0) are booleans; anything else is
/// refused rather than read as true (README, "Booleans").
#[inline(always)]
fn boolean(what: &'static str, value: fmi2Boolean) -> Result<bool, Error> {
    match value {
        v if v == fmi2True as fmi2Boolean => Ok(true),
        v if v == fmi2False as fmi2Boolean => Ok(false),
        v => Err(not_a_boolean(what, v)),
    }
}

#[cold]
#[inline(never)]
fn not_a_boolean(what: &str, v: fmi2Boolean) -> Error {
    Error::Refused(format!(
        "{what} = {v} is not an fmi2Boolean: only fmi2True (1) and fmi2False (0) are accepted"
    ))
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
                logging::log_without_instance(
                    &callbacks,
                    "?",
                    ERROR,
                    "fmi2Instantiate: instanceName must be a non-empty UTF-8 string",
                );
                return ptr::null_mut();
            }
        };
        let fail = |message: String| {
            logging::log_without_instance(
                &callbacks,
                &name,
                ERROR,
                &format!("fmi2Instantiate: {message}"),
            );
            ptr::null_mut()
        };
        let kind = match fmu_type {
            t if t == fmi2Type_fmi2CoSimulation => Kind::CoSimulation,
            t if t == fmi2Type_fmi2ModelExchange => Kind::ModelExchange,
            _ => {
                return fail(format!(
                    "fmuType = {fmu_type} is not supported: it must be fmi2ModelExchange \
                     ({fmi2Type_fmi2ModelExchange}) or fmi2CoSimulation ({fmi2Type_fmi2CoSimulation})"
                ));
            }
        };
        let guids = || {
            MODELS
                .iter()
                .map(|(identifier, guid, _)| format!("{guid} ({identifier})"))
                .collect::<Vec<_>>()
                .join(" or ")
        };
        // SAFETY: as above.
        let make = match unsafe { string(fmu_guid) } {
            Some(Ok(g)) => match MODELS.iter().find(|(_, guid, _)| *guid == g) {
                Some(&(_, _, make)) => make,
                None => {
                    return fail(format!(
                        "GUID {g} does not match this FMU's GUID: the binary serves {}",
                        guids()
                    ));
                }
            },
            _ => return fail(format!("fmuGUID must be the string {}", guids())),
        };
        // SAFETY: as above.
        let resource_location = match unsafe { string(fmu_resource_location) } {
            Some(Ok(r)) => r,
            None => String::new(),
            Some(Err(_)) => return fail("fmuResourceLocation is not valid UTF-8".into()),
        };
        let (visible, logging_on) =
            match (boolean("visible", visible), boolean("loggingOn", logging_on)) {
                (Ok(v), Ok(l)) => (v, l),
                (Err(e), _) | (_, Err(e)) => return fail(e.message().to_string()),
            };
        let header = Header {
            kind,
            name,
            resource_location,
            callbacks,
            visible,
        };
        make(header, logging_on)
    })
    .unwrap_or(ptr::null_mut())
}

/// # Safety
/// `c` should be an instance from fmi2Instantiate; any other pointer is ignored unread.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
    // A busy instance is not freed (the call in progress still uses it); the refusal is
    // logged. Freeing needs the model's type to drop the instance.
    let _ = catch_unwind(|| match registry::acquire(c) {
        Ok(held) => match held.lease::<QuarterCar>() {
            Ok(lease) => lease.free(),
            Err(held) => {
                if let Ok(lease) = held.lease::<VehicleBody>() {
                    lease.free();
                }
            }
        },
        Err(Refusal::Busy(header)) => registry::refused_free(&*header),
        Err(Refusal::Unknown) => {}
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
    dispatch!(c, Call::SetDebugLogging, M, |inst| {
        let on = boolean("loggingOn", logging_on)?;
        // SAFETY: FMI 2.0 contract.
        let Some(names) = (unsafe { slice(categories, n_categories) }) else {
            refuse!("categories is null but nCategories > 0");
        };
        let mut parsed = Vec::with_capacity(names.len());
        for &name in names {
            // SAFETY: FMI 2.0 contract.
            match unsafe { string(name) } {
                Some(Ok(n)) => match Category::from_name(&n) {
                    Some(cat) => parsed.push(cat),
                    None => refuse!(
                        "unknown log category {n:?}; known categories: {}",
                        Category::all_names()
                    ),
                },
                _ => refuse!("a category name is null or not UTF-8"),
            }
        }
        inst.set_debug_logging(on, &parsed);
        Ok(())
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
    dispatch!(c, Call::SetupExperiment, M, |inst| {
        // Fixed-step solver: the tolerance is not used.
        let _ = (boolean("toleranceDefined", tolerance_defined)?, tolerance);
        let stop = boolean("stopTimeDefined", stop_time_defined)?.then_some(stop_time);
        inst.setup_experiment(start_time, stop)
    })
}

/// # Safety
/// `c` as returned by fmi2Instantiate.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
    dispatch!(c, Call::EnterInitializationMode, M, |inst| {
        FmuModel::invalidate(&mut inst.model);
        inst.state = State::InitializationMode;
        Ok(())
    })
}

/// # Safety
/// `c` as returned by fmi2Instantiate.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
    dispatch!(c, Call::ExitInitializationMode, M, |inst| inst
        .exit_initialization_mode())
}

/// # Safety
/// `c` as returned by fmi2Instantiate.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
    dispatch!(c, Call::Terminate, M, |inst| {
        inst.state = State::Terminated;
        Ok(())
    })
}

/// # Safety
/// `c` as returned by fmi2Instantiate.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
    dispatch!(c, Call::Reset, M, |inst| {
        inst.reset();
        Ok(())
    })
}

// ---------------------------------------------------------------------------------------------
// Getting and setting variables
// ---------------------------------------------------------------------------------------------

macro_rules! getter {
    ($name:ident, $call:expr, $c_type:ty, $base:expr, $convert:expr) => {
        /// # Safety
        /// FMI 2.0 arguments: `vr` and `value` point to `nvr` elements.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            nvr: usize,
            value: *mut $c_type,
        ) -> fmi2Status {
            dispatch!(c, $call, M, |inst| {
                // SAFETY: FMI 2.0 contract on vr / value.
                let (vrs, values) = unsafe { (slice(vr, nvr), slice_mut(value, nvr)) };
                inst.get_values($base, vrs, values, $convert)
            })
        }
    };
}

macro_rules! setter {
    ($name:ident, $call:expr, $c_type:ty, $base:expr, $convert:expr) => {
        /// # Safety
        /// FMI 2.0 arguments: `vr` and `value` point to `nvr` elements.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            nvr: usize,
            value: *const $c_type,
        ) -> fmi2Status {
            dispatch!(c, $call, M, |inst| {
                // SAFETY: FMI 2.0 contract on vr / value.
                let (vrs, values) = unsafe { (slice(vr, nvr), slice(value, nvr)) };
                inst.set_values($call, $base, vrs, values, $convert)
            })
        }
    };
}

/// # Safety
/// FMI 2.0 arguments: `vr` and `value` point to `nvr` elements.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    // The values the instance published after its last step or read ([`published`]), if no
    // call changed anything since; else the guarded call, which publishes them.
    let fmi2_model = |tag| tag == QuarterCar::TAG || tag == VehicleBody::TAG;
    // SAFETY: FMI 2.0 contract on vr / value (nvr elements each).
    if unsafe { registry::get_published(c, fmi2_model, vr, nvr, value) } {
        return OK;
    }
    // SAFETY: as the caller's.
    unsafe { get_reals_guarded(c, vr, nvr, value) }
}

/// fmi2GetReal through the guard (which publishes the values for the next reads).
///
/// # Safety
/// As fmi2GetReal.
#[inline(never)]
unsafe fn get_reals_guarded(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    dispatch!(c, Call::GetReal, M, |inst| {
        // SAFETY: FMI 2.0 contract on vr / value.
        let (vrs, values) = unsafe { (slice(vr, nvr), slice_mut(value, nvr)) };
        inst.get_reals(vrs, values)
    })
}

getter!(
    fmi2GetInteger,
    Call::GetInteger,
    fmi2Integer,
    BaseType::Integer,
    |v| match v {
        Scalar::Integer(i) => Some(i),
        _ => None,
    }
);
getter!(
    fmi2GetBoolean,
    Call::GetBoolean,
    fmi2Boolean,
    BaseType::Boolean,
    |v| match v {
        Scalar::Boolean(b) => Some(fmi2Boolean::from(b)),
        _ => None,
    }
);
getter!(
    fmi2GetString,
    Call::GetString,
    fmi2String,
    BaseType::String,
    |_| None
);
setter!(
    fmi2SetReal,
    Call::SetReal,
    fmi2Real,
    BaseType::Real,
    |_, v| Ok(Scalar::Real(v))
);
setter!(
    fmi2SetInteger,
    Call::SetInteger,
    fmi2Integer,
    BaseType::Integer,
    |_, v| Ok(Scalar::Integer(v))
);
setter!(
    fmi2SetBoolean,
    Call::SetBoolean,
    fmi2Boolean,
    BaseType::Boolean,
    |info, v| boolean(info.name, v).map(Scalar::Boolean)
);
setter!(
    fmi2SetString,
    Call::SetString,
    fmi2String,
    BaseType::String,
    |_, _| Err(Error::Refused("this FMU has no String variables".into()))
);

// ---------------------------------------------------------------------------------------------
// FMU state
// ---------------------------------------------------------------------------------------------

/// # Safety
/// `state` must point to writable storage for one pointer.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetFMUstate(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    dispatch!(c, Call::GetFMUstate, M, |inst| {
        if state.is_null() {
            refuse!("FMUstate is a null pointer");
        }
        // SAFETY: checked non-null; the importer owns the pointee.
        inst.get_fmu_state(unsafe { &mut *state })
    })
}

/// # Safety
/// `state` should be a snapshot from fmi2GetFMUstate of this instance; others are refused unread.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    dispatch!(c, Call::SetFMUstate, M, |inst| inst.set_fmu_state(state))
}

/// # Safety
/// `state` must point to a pointer (null or a snapshot from fmi2GetFMUstate).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeFMUstate(
    c: fmi2Component,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    dispatch!(c, Call::FreeFMUstate, M, |inst| {
        if state.is_null() {
            refuse!("FMUstate is a null pointer");
        }
        // SAFETY: checked non-null.
        inst.free_fmu_state(unsafe { &mut *state })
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
    dispatch!(c, Call::SerializedFMUstateSize, M, |inst| {
        if size.is_null() {
            refuse!("size is a null pointer");
        }
        let bytes = inst.serialized_state(state)?;
        // SAFETY: checked non-null.
        unsafe { *size = bytes.len() };
        Ok(())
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
    dispatch!(c, Call::SerializeFMUstate, M, |inst| {
        let bytes = inst.serialized_state(state)?;
        if size < bytes.len() {
            refuse!(
                "the buffer holds {size} bytes but the state needs {} (fmi2SerializedFMUstateSize)",
                bytes.len()
            );
        }
        // SAFETY: FMI 2.0 contract on the buffer.
        let Some(buffer) = (unsafe { slice_mut(serialized_state.cast::<u8>(), size) }) else {
            refuse!("serializedState is a null pointer");
        };
        if let Some(target) = buffer.get_mut(..bytes.len()) {
            target.copy_from_slice(&bytes);
        }
        Ok(())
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
    dispatch!(c, Call::DeSerializeFMUstate, M, |inst| {
        if state.is_null() {
            refuse!("FMUstate is a null pointer");
        }
        // SAFETY: FMI 2.0 contract on the buffer.
        let Some(bytes) = (unsafe { slice(serialized_state.cast::<u8>(), size) }) else {
            refuse!("serializedState is a null pointer");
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
    dispatch!(c, Call::GetDirectionalDerivative, M, |inst| {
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
            refuse!("a reference or value array is a null pointer");
        };
        inst.directional_derivative(unknowns, knowns, seed, out)
    })
}

// ---------------------------------------------------------------------------------------------
// Model Exchange
// ---------------------------------------------------------------------------------------------

/// # Safety
/// `c` as returned by fmi2Instantiate.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2EnterEventMode(c: fmi2Component) -> fmi2Status {
    dispatch!(c, Call::EnterEventMode, M, |inst| {
        inst.state = State::EventMode;
        Ok(())
    })
}

/// # Safety
/// `event_info` must point to writable storage.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2NewDiscreteStates(
    c: fmi2Component,
    event_info: *mut fmi2EventInfo,
) -> fmi2Status {
    dispatch!(c, Call::NewDiscreteStates, M, |inst| {
        if event_info.is_null() {
            refuse!("fmi2EventInfo is a null pointer");
        }
        let next = inst.new_discrete_states()?;
        // SAFETY: checked non-null; FMI 2.0 contract.
        let info = unsafe { &mut *event_info };
        info.newDiscreteStatesNeeded = 0;
        info.terminateSimulation = 0;
        info.nominalsOfContinuousStatesChanged = 0;
        info.valuesOfContinuousStatesChanged = 0;
        info.nextEventTimeDefined = fmi2Boolean::from(next.is_some());
        info.nextEventTime = next.unwrap_or(0.0);
        Ok(())
    })
}

/// # Safety
/// `c` as returned by fmi2Instantiate.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2EnterContinuousTimeMode(c: fmi2Component) -> fmi2Status {
    dispatch!(c, Call::EnterContinuousTimeMode, M, |inst| {
        inst.state = State::ContinuousTimeMode;
        Ok(())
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
    dispatch!(c, Call::CompletedIntegratorStep, M, |inst| {
        boolean(
            "noSetFMUStatePriorToCurrentPoint",
            no_set_fmu_state_prior_to_current_point,
        )?;
        if enter_event_mode.is_null() || terminate_simulation.is_null() {
            refuse!("enterEventMode or terminateSimulation is a null pointer");
        }
        inst.model.completed_integrator_step()?;
        // SAFETY: checked non-null.
        unsafe {
            *enter_event_mode = 0;
            *terminate_simulation = 0;
        }
        Ok(())
    })
}

/// # Safety
/// `c` as returned by fmi2Instantiate.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetTime(c: fmi2Component, time: fmi2Real) -> fmi2Status {
    dispatch!(c, Call::SetTime, M, |inst| {
        FmuModel::set_time(&mut inst.model, time)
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
    dispatch!(c, Call::SetContinuousStates, M, |inst| {
        // SAFETY: FMI 2.0 contract.
        let Some(values) = (unsafe { slice(x, nx) }) else {
            refuse!("x is a null pointer");
        };
        inst.set_continuous_states(values)
    })
}

/// The importer's array of `n` values after checking the count against `expected`.
fn checked_out(out: Option<&mut [f64]>, expected: usize) -> Result<&mut [f64], Error> {
    match out {
        Some(out) if out.len() == expected => Ok(out),
        Some(out) => refuse!("{} values asked for, this FMU has {expected}", out.len()),
        None => refuse!("the array is a null pointer"),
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
    dispatch!(c, Call::GetDerivatives, M, |inst| {
        // SAFETY: FMI 2.0 contract.
        let out = checked_out(unsafe { slice_mut(derivatives, nx) }, M::STATES.len())?;
        FmuModel::derivatives(&inst.model, out)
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
    dispatch!(c, Call::GetEventIndicators, M, |inst| {
        // SAFETY: FMI 2.0 contract.
        let out = checked_out(unsafe { slice_mut(indicators, ni) }, M::EVENT_INDICATORS)?;
        FmuModel::event_indicators(&inst.model, out)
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
    dispatch!(c, Call::GetContinuousStates, M, |inst| {
        // SAFETY: FMI 2.0 contract.
        let out = checked_out(unsafe { slice_mut(x, nx) }, M::STATES.len())?;
        out.copy_from_slice(FmuModel::continuous_states(&inst.model));
        Ok(())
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
    dispatch!(c, Call::GetNominalsOfContinuousStates, M, |inst| {
        // SAFETY: FMI 2.0 contract.
        let out = checked_out(unsafe { slice_mut(x_nominal, nx) }, M::STATES.len())?;
        FmuModel::nominals(&inst.model, out);
        Ok(())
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
    dispatch!(c, Call::SetRealInputDerivatives, M, |inst| {
        // SAFETY: FMI 2.0 contract.
        let arrays = unsafe { (slice(vr, nvr), slice(order, nvr), slice(value, nvr)) };
        let (Some(vrs), Some(orders), Some(values)) = arrays else {
            refuse!("vr, order or value is a null pointer while nvr > 0");
        };
        inst.set_input_derivatives(vrs, orders, values)
    })
}

/// # Safety
/// FMI 2.0 arguments: `vr`, `order` and `value` point to `nvr` elements.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *mut fmi2Real,
) -> fmi2Status {
    dispatch!(c, Call::GetRealOutputDerivatives, M, |inst| {
        // SAFETY: FMI 2.0 contract.
        let arrays = unsafe { (slice(vr, nvr), slice(order, nvr), slice_mut(value, nvr)) };
        let (Some(vrs), Some(orders), Some(values)) = arrays else {
            refuse!("vr, order or value is a null pointer while nvr > 0");
        };
        inst.output_derivatives(vrs, orders, values)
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
    dispatch!(c, Call::DoStep, M, |inst| {
        boolean(
            "noSetFMUStatePriorToCurrentCommunicationPoint",
            no_set_fmu_state_prior_to_current_point,
        )?;
        inst.do_step(current_communication_point, communication_step_size)
    })
}

/// # Safety
/// `c` as returned by fmi2Instantiate.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
    // The table allows it in no state that occurs; the guard explains.
    dispatch!(c, Call::CancelStep, M, |_| Ok(()))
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
fn unavailable(kind: fmi2StatusKind, why: &str) -> Result<(), Error> {
    Err(Error::Discard(format!(
        "{} is not available: {why}",
        status_kind_name(kind)
    )))
}

/// # Safety
/// `value` must point to writable storage.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetStatus(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Status,
) -> fmi2Status {
    let _ = value;
    dispatch!(c, Call::GetStatus, M, |_| {
        unavailable(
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
    dispatch!(c, Call::GetRealStatus, M, |inst| {
        if kind != fmi2StatusKind_fmi2LastSuccessfulTime {
            return unavailable(kind, "only fmi2LastSuccessfulTime is a Real status");
        }
        if value.is_null() {
            refuse!("value is a null pointer");
        }
        // SAFETY: checked non-null; FMI 2.0 contract.
        unsafe { *value = FmuModel::time(&inst.model) };
        Ok(())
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
    dispatch!(c, Call::GetIntegerStatus, M, |_| {
        unavailable(kind, "FMI 2.0 defines no Integer status")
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
    dispatch!(c, Call::GetBooleanStatus, M, |inst| {
        if kind != fmi2StatusKind_fmi2Terminated {
            return unavailable(kind, "only fmi2Terminated is a Boolean status");
        }
        if value.is_null() {
            refuse!("value is a null pointer");
        }
        // SAFETY: checked non-null.
        unsafe { *value = fmi2Boolean::from(inst.wants_to_terminate()) };
        Ok(())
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
    dispatch!(c, Call::GetStringStatus, M, |_| {
        unavailable(kind, "there is no pending asynchronous step")
    })
}
