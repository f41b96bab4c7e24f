//! In-process tests of the C ABI: they call the exported `extern "C"` functions directly, as an
//! importer would after dlopen, with a logger that records what the FMU says.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use std::collections::BTreeMap;
use std::ffi::{CStr, c_void};
use std::ptr::{null, null_mut};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};

use fmi::fmi2::binding::{
    fmi2CallbackFunctions, fmi2Component, fmi2EventInfo, fmi2FMUstate, fmi2Status,
    fmi2Status_fmi2Error as ERROR, fmi2Status_fmi2OK as OK, fmi2StatusKind_fmi2LastSuccessfulTime,
    fmi2StatusKind_fmi2Terminated, fmi2String, fmi2Type_fmi2CoSimulation,
    fmi2Type_fmi2ModelExchange,
};

use super::calls::{Call, Cell, Kind, State};
use super::exports::*;
use super::registry;
use crate::model_description::{GUID, STATES, vr};
use crate::state_format::{self, Value};

// ---------------------------------------------------------------------------------------------
// A small importer
// ---------------------------------------------------------------------------------------------

/// What the FMU logged: (status, message), and a way to hold a call inside the FMU.
#[derive(Default)]
struct Log {
    messages: Mutex<Vec<(fmi2Status, String)>>,
    /// When set, the logger blocks in the first logCalls message until `release` is set,
    /// after setting `inside`: the call that logs it is then in progress for as long as a test
    /// wants.
    hold: AtomicBool,
    inside: AtomicBool,
    release: AtomicBool,
}

/// The logger with the fixed arguments FMI 2.0's `fmi2CallbackLogger` starts with; the FMU
/// passes "%s" as the format and the message as the one variadic argument. On the SysV x86-64
/// and AAPCS64 (Linux) calling conventions the first six integer arguments of a variadic call
/// are passed exactly as for a fixed-argument call, so reading the message as a sixth fixed
/// argument is what fixed-argument loggers such as ctypes callbacks do too.
unsafe extern "C" fn record(
    env: *mut c_void,
    _name: fmi2String,
    status: fmi2Status,
    _category: fmi2String,
    format: fmi2String,
    message: fmi2String,
) {
    // SAFETY: env is the Log of the Fmu below, alive for the instance's lifetime; the strings
    // are the FMU's NUL-terminated arguments.
    let log = unsafe { &*env.cast::<Log>() };
    let format = unsafe { CStr::from_ptr(format) }.to_string_lossy();
    assert_eq!(
        format, "%s",
        "the FMU passes its message as an argument, never as the format"
    );
    let text = unsafe { CStr::from_ptr(message) }
        .to_string_lossy()
        .into_owned();
    let held = text.contains(" (state ") && log.hold.swap(false, Ordering::SeqCst);
    log.messages.lock().unwrap().push((status, text));
    if held {
        log.inside.store(true, Ordering::SeqCst);
        while !log.release.load(Ordering::SeqCst) {
            std::hint::spin_loop();
        }
    }
}

type VariadicLogger =
    unsafe extern "C" fn(*mut c_void, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
type FixedLogger =
    unsafe extern "C" fn(*mut c_void, fmi2String, fmi2Status, fmi2String, fmi2String, fmi2String);

fn callbacks(log: &Log) -> fmi2CallbackFunctions {
    fmi2CallbackFunctions {
        // SAFETY: see `record`: same first six arguments, read as fixed arguments.
        logger: Some(unsafe {
            std::mem::transmute::<FixedLogger, VariadicLogger>(record as FixedLogger)
        }),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: std::ptr::from_ref(log).cast_mut().cast(),
    }
}

/// One instance of the FMU with its own log.
struct Fmu {
    c: fmi2Component,
    log: Box<Log>,
}

impl Fmu {
    fn new(kind: Kind) -> Fmu {
        let log = Box::new(Log::default());
        let cb = callbacks(&log);
        let fmu_type = match kind {
            Kind::ModelExchange => fmi2Type_fmi2ModelExchange,
            Kind::CoSimulation => fmi2Type_fmi2CoSimulation,
        };
        let guid = std::ffi::CString::new(GUID).unwrap();
        // SAFETY: valid strings and callbacks.
        let c = unsafe {
            fmi2Instantiate(
                c"test".as_ptr(),
                fmu_type,
                guid.as_ptr(),
                c"".as_ptr(),
                &cb,
                0,
                0,
            )
        };
        assert!(
            !c.is_null(),
            "fmi2Instantiate failed: {:?}",
            log.messages.lock().unwrap()
        );
        Fmu { c, log }
    }

    /// An instance on the external road (no road to generate: initialization is cheap).
    fn external(kind: Kind) -> Fmu {
        let f = Fmu::new(kind);
        assert_eq!(f.set_integer(vr::roadSource, 2), OK);
        f
    }

    fn text(&self) -> String {
        let log = self.log.messages.lock().unwrap();
        log.iter()
            .map(|(_, m)| m.as_str())
            .collect::<Vec<_>>()
            .join("\n")
    }

    fn clear(&self) {
        self.log.messages.lock().unwrap().clear();
    }

    fn set_real(&self, r: u32, v: f64) -> fmi2Status {
        unsafe { fmi2SetReal(self.c, &r, 1, &v) }
    }

    fn set_integer(&self, r: u32, v: i32) -> fmi2Status {
        unsafe { fmi2SetInteger(self.c, &r, 1, &v) }
    }

    fn set_boolean(&self, r: u32, v: i32) -> fmi2Status {
        unsafe { fmi2SetBoolean(self.c, &r, 1, &v) }
    }

    fn get_real(&self, r: u32) -> (fmi2Status, f64) {
        let mut v = f64::NAN;
        let status = unsafe { fmi2GetReal(self.c, &r, 1, &mut v) };
        (status, v)
    }

    fn setup(&self) -> &Self {
        assert_eq!(
            unsafe { fmi2SetupExperiment(self.c, 0, 0.0, 0.0, 1, 10.0) },
            OK
        );
        self
    }

    fn enter(&self) -> &Self {
        self.setup();
        assert_eq!(
            unsafe { fmi2EnterInitializationMode(self.c) },
            OK,
            "{}",
            self.text()
        );
        self
    }

    fn exit(&self) -> &Self {
        self.enter();
        assert_eq!(
            unsafe { fmi2ExitInitializationMode(self.c) },
            OK,
            "{}",
            self.text()
        );
        self
    }

    fn states(&self) -> (fmi2Status, Vec<f64>) {
        let mut x = vec![f64::NAN; STATES.len()];
        let status = unsafe { fmi2GetContinuousStates(self.c, x.as_mut_ptr(), x.len()) };
        (status, x)
    }

    fn directional(&self, unknown: u32, known: u32) -> (fmi2Status, f64) {
        let mut out = f64::NAN;
        let status =
            unsafe { fmi2GetDirectionalDerivative(self.c, &unknown, 1, &known, 1, &1.0, &mut out) };
        (status, out)
    }

    fn serialize(&self) -> Vec<u8> {
        let mut s: fmi2FMUstate = null_mut();
        assert_eq!(unsafe { fmi2GetFMUstate(self.c, &mut s) }, OK);
        let mut size = 0;
        assert_eq!(
            unsafe { fmi2SerializedFMUstateSize(self.c, s, &mut size) },
            OK
        );
        let mut bytes = vec![0u8; size];
        assert_eq!(
            unsafe { fmi2SerializeFMUstate(self.c, s, bytes.as_mut_ptr().cast(), size) },
            OK
        );
        assert_eq!(unsafe { fmi2FreeFMUstate(self.c, &mut s) }, OK);
        bytes
    }

    /// Deserializes and sets `bytes`; the status of the first failing call.
    fn restore(&self, bytes: &[u8]) -> fmi2Status {
        let mut s: fmi2FMUstate = null_mut();
        let status =
            unsafe { fmi2DeSerializeFMUstate(self.c, bytes.as_ptr().cast(), bytes.len(), &mut s) };
        if status != OK {
            return status;
        }
        let status = unsafe { fmi2SetFMUstate(self.c, s) };
        unsafe { fmi2FreeFMUstate(self.c, &mut s) };
        status
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        unsafe { fmi2FreeInstance(self.c) };
    }
}

/// `bytes` with the fields changed by `edit`, re-encoded with a valid checksum.
fn edited(bytes: &[u8], edit: impl FnOnce(&mut BTreeMap<String, Value>)) -> Vec<u8> {
    let mut fields = state_format::decode(bytes, GUID).unwrap();
    edit(&mut fields);
    let fields: Vec<(String, Value)> = fields.into_iter().collect();
    state_format::encode(GUID, &fields)
}

/// An instance of `kind` in `state` (StepFailed and Error come from an edited FMU state).
fn in_state(kind: Kind, state: State) -> Fmu {
    let f = Fmu::external(kind);
    match state {
        State::Instantiated => {}
        State::InitializationMode => {
            f.enter();
        }
        State::EventMode | State::StepComplete => {
            f.exit();
        }
        State::ContinuousTimeMode => {
            f.exit();
            assert_eq!(unsafe { fmi2EnterContinuousTimeMode(f.c) }, OK);
        }
        State::Terminated => {
            f.exit();
            assert_eq!(unsafe { fmi2Terminate(f.c) }, OK);
        }
        State::StepFailed | State::Error | State::Fatal => {
            f.exit();
            let bytes = edited(&f.serialize(), |fields| {
                fields.insert("fmi.state".into(), Value::Integers(vec![state.code()]));
            });
            assert_eq!(f.restore(&bytes), OK, "{}", f.text());
        }
    }
    f.clear();
    f
}

/// Calls `call` with harmless arguments (empty arrays, the FMU's own time); the point is
/// whether the state table lets it through, not what it computes.
unsafe fn invoke(c: fmi2Component, call: Call) -> fmi2Status {
    let mut real = [0.0; 32];
    let mut int = [0; 4];
    let mut size = 0usize;
    let mut state: fmi2FMUstate = null_mut();
    let mut info = fmi2EventInfo::default();
    let mut status = OK;
    unsafe {
        match call {
            Call::SetDebugLogging => fmi2SetDebugLogging(c, 0, 0, null()),
            Call::SetupExperiment => fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0),
            Call::EnterInitializationMode => fmi2EnterInitializationMode(c),
            Call::ExitInitializationMode => fmi2ExitInitializationMode(c),
            Call::Terminate => fmi2Terminate(c),
            Call::Reset => fmi2Reset(c),
            Call::GetReal => fmi2GetReal(c, null(), 0, null_mut()),
            Call::GetInteger => fmi2GetInteger(c, null(), 0, null_mut()),
            Call::GetBoolean => fmi2GetBoolean(c, null(), 0, null_mut()),
            Call::GetString => fmi2GetString(c, null(), 0, null_mut()),
            Call::SetReal => fmi2SetReal(c, null(), 0, null()),
            Call::SetInteger => fmi2SetInteger(c, null(), 0, null()),
            Call::SetBoolean => fmi2SetBoolean(c, null(), 0, null()),
            Call::SetString => fmi2SetString(c, null(), 0, null()),
            Call::GetFMUstate => fmi2GetFMUstate(c, &mut state),
            Call::SetFMUstate => fmi2SetFMUstate(c, null_mut()),
            Call::FreeFMUstate => fmi2FreeFMUstate(c, &mut state),
            Call::SerializedFMUstateSize => fmi2SerializedFMUstateSize(c, null_mut(), &mut size),
            Call::SerializeFMUstate => fmi2SerializeFMUstate(c, null_mut(), null_mut(), 0),
            Call::DeSerializeFMUstate => fmi2DeSerializeFMUstate(c, null(), 0, &mut state),
            Call::GetDirectionalDerivative => {
                fmi2GetDirectionalDerivative(c, null(), 0, null(), 0, null(), null_mut())
            }
            Call::EnterEventMode => fmi2EnterEventMode(c),
            Call::NewDiscreteStates => fmi2NewDiscreteStates(c, &mut info),
            Call::EnterContinuousTimeMode => fmi2EnterContinuousTimeMode(c),
            Call::CompletedIntegratorStep => {
                let (mut a, mut b) = (0, 0);
                fmi2CompletedIntegratorStep(c, 1, &mut a, &mut b)
            }
            Call::SetTime => fmi2SetTime(c, 0.0),
            Call::SetContinuousStates => {
                let (_, x) = (0, [0.0; 17]);
                fmi2SetContinuousStates(c, x.as_ptr(), x.len())
            }
            Call::GetEventIndicators => fmi2GetEventIndicators(c, real.as_mut_ptr(), 2),
            Call::GetContinuousStates => fmi2GetContinuousStates(c, real.as_mut_ptr(), 17),
            Call::GetDerivatives => fmi2GetDerivatives(c, real.as_mut_ptr(), 17),
            Call::GetNominalsOfContinuousStates => {
                fmi2GetNominalsOfContinuousStates(c, real.as_mut_ptr(), 17)
            }
            Call::SetRealInputDerivatives => {
                fmi2SetRealInputDerivatives(c, null(), 0, null(), null())
            }
            Call::GetRealOutputDerivatives => {
                fmi2GetRealOutputDerivatives(c, null(), 0, null(), null_mut())
            }
            Call::DoStep => fmi2DoStep(c, 0.0, 0.001, 1),
            Call::CancelStep => fmi2CancelStep(c),
            Call::GetStatus => fmi2GetStatus(c, 0, &mut status),
            Call::GetRealStatus => {
                fmi2GetRealStatus(c, fmi2StatusKind_fmi2LastSuccessfulTime, real.as_mut_ptr())
            }
            Call::GetIntegerStatus => fmi2GetIntegerStatus(c, 0, int.as_mut_ptr()),
            Call::GetBooleanStatus => fmi2GetBooleanStatus(c, 3, int.as_mut_ptr()),
            Call::GetStringStatus => {
                let mut s: fmi2String = null();
                fmi2GetStringStatus(c, 0, &mut s)
            }
        }
    }
}

fn refused_by_the_table(text: &str) -> bool {
    text.contains("must not be called in state")
        || text.contains("function; this instance was instantiated for")
}

// ---------------------------------------------------------------------------------------------
// The state table against the standard
// ---------------------------------------------------------------------------------------------

/// FMI 2.0.5, section 3.2.3 "State Machine of Calling Sequence" (Model Exchange), the table
/// after "The allowed function calls in the respective states are summarized in the following
/// table", rows verbatim (modelica/fmi-standard, tag v2.0.5, docs/3_2_model_exchange_api.adoc).
/// Columns: start/end, instantiated, Initialization Mode, Event Mode, Continuous-Time Mode,
/// terminated, error, fatal.
const STANDARD_ME: &str = r"
|fmi2GetTypesPlatform              |x |x |x |x |x |x |x |
|fmi2GetVersion                    |x |x |x |x |x |x |x |
|fmi2SetDebugLogging               |  |x |x |x |x |x |x |
|fmi2Instantiate                   |x |  |  |  |  |  |  |
|fmi2FreeInstance                  |  |x |x |x |x |x |x |
|fmi2SetupExperiment               |  |x |  |  |  |  |  |
|fmi2EnterInitializationMode       |  |x |  |  |  |  |  |
|fmi2ExitInitializationMode        |  |  |x |  |  |  |  |
|fmi2Terminate                     |  |  |  |x |x |  |  |
|fmi2Reset                         |  |x |x |x |x |x |x |
|fmi2GetReal                       |  |  |2 |x |x |x |7 |
|fmi2GetInteger                    |  |  |2 |x |x |x |7 |
|fmi2GetBoolean                    |  |  |2 |x |x |x |7 |
|fmi2GetString                     |  |  |2 |x |x |x |7 |
|fmi2SetReal                       |  |1 |3 |4 |5 |  |  |
|fmi2SetInteger                    |  |1 |3 |4 |  |  |  |
|fmi2SetBoolean                    |  |1 |3 |4 |  |  |  |
|fmi2SetString                     |  |1 |3 |4 |  |  |  |
|fmi2GetFMUstate                   |  |x |x |x |x |x |7 |
|fmi2SetFMUstate                   |  |x |x |x |x |x |x |
|fmi2FreeFMUstate                  |  |x |x |x |x |x |x |
|fmi2SerializedFMUstateSize        |  |x |x |x |x |x |x |
|fmi2SerializeFMUstate             |  |x |x |x |x |x |x |
|fmi2DeSerializeFMUstate           |  |x |x |x |x |x |x |
|fmi2GetDirectionalDerivative      |  |  |x |x |x |x |7 |
| fmi2EnterEventMode               {set:cellbgcolor:yellow} |  {set:cellbgcolor!} |  |  |x |x |  |  |
|fmi2NewDiscreteStates             {set:cellbgcolor:yellow} |  {set:cellbgcolor!} |  |  |x |  |  |  |
|fmi2EnterContinuousTimeMode       {set:cellbgcolor:yellow} |  {set:cellbgcolor!} |  |  |x |  |  |  |
|fmi2CompletedIntegratorStep       {set:cellbgcolor:yellow} |  {set:cellbgcolor!} |  |  |  |x |  |  |
|fmi2SetTime                       {set:cellbgcolor:yellow} |  {set:cellbgcolor!} |  |  |8 |x |  |  |
|fmi2SetContinuousStates           {set:cellbgcolor:yellow} |  {set:cellbgcolor!} |  |  |  |x |  |  |
|fmi2GetEventIndicators            {set:cellbgcolor:yellow} |  {set:cellbgcolor!} |  |x |x |x |x |7 |
|fmi2GetContinuousStates           {set:cellbgcolor:yellow} |  {set:cellbgcolor!} |  |x |x |x |x |7 |
|fmi2GetDerivatives                {set:cellbgcolor:yellow} |  {set:cellbgcolor!} |  |x |x |x |x |7 |
|fmi2GetNominalsOfContinuousStates {set:cellbgcolor:yellow} |  {set:cellbgcolor!} |x |x |x |x |x |7 |
";

/// FMI 2.0.5, section 4.2.4 "State Machine of Calling Sequence from Master to Slave"
/// (Co-Simulation), rows verbatim (docs/4_2_co-simulation_api.adoc at v2.0.5). Columns:
/// start/end, instantiated, Initialization Mode, stepComplete, stepInProgress, stepFailed,
/// stepCanceled, terminated, error, fatal.
const STANDARD_CS: &str = r"
|fmi2GetTypesPlatform         |x |x |x |x |x |x |x |x |x |
|fmi2GetVersion               |x |x |x |x |x |x |x |x |x |
|fmi2SetDebugLogging          |  |x |x |x |x |x |x |x |x |
|fmi2Instantiate              |x |  |  |  |  |  |  |  |  |
|fmi2FreeInstance             |  |x |x |x |  |x |x |x |x |
|fmi2SetupExperiment          |  |x |  |  |  |  |  |  |  |
|fmi2EnterInitializationMode  |  |x |  |  |  |  |  |  |  |
|fmi2ExitInitializationMode   |  |  |x |  |  |  |  |  |  |
|fmi2Terminate                |  |  |  |x |  |x |  |  |  |
|fmi2Reset                    |  |x |x |x |  |x |x |x |x |
|fmi2GetReal                  |  |  |2 |x |  |8 |7 |x |7 |
|fmi2GetInteger               |  |  |2 |x |  |8 |7 |x |7 |
|fmi2GetBoolean               |  |  |2 |x |  |8 |7 |x |7 |
|fmi2GetString                |  |  |2 |x |  |8 |7 |x |7 |
|fmi2SetReal                  |  |1 |3 |6 |  |  |  |  |  |
|fmi2SetInteger               |  |1 |3 |6 |  |  |  |  |  |
|fmi2SetBoolean               |  |1 |3 |6 |  |  |  |  |  |
|fmi2SetString                |  |1 |3 |6 |  |  |  |  |  |
|fmi2GetFMUstate              |  |x |x |x |  |8 |7 |x |7 |
|fmi2SetFMUstate              |  |x |x |x |  |x |x |x |x |
|fmi2FreeFMUstate             |  |x |x |x |  |x |x |x |x |
|fmi2SerializedFMUstateSize   |  |x |x |x |  |x |x |x |x |
|fmi2SerializeFMUstate        |  |x |x |x |  |x |x |x |x |
|fmi2DeSerializeFMUstate      |  |x |x |x |  |x |x |x |x |
|fmi2GetDirectionalDerivative |  |  |x |x |  |8 |7 |x |7 |
|fmi2SetRealInputDerivatives  {set:cellbgcolor:yellow} |  {set:cellbgcolor!} |x |x |x |  |  |  |  |  |
|fmi2GetRealOutputDerivatives {set:cellbgcolor:yellow} |  {set:cellbgcolor!} |  |  |x |  |8 |x |x |7 |
|fmi2DoStep                   {set:cellbgcolor:yellow} |  {set:cellbgcolor!} |  |  |x |  |  |  |  |  |
|fmi2CancelStep               {set:cellbgcolor:yellow} |  {set:cellbgcolor!} |  |  |  |x |  |  |  |  |
|fmi2GetStatus                {set:cellbgcolor:yellow} |  {set:cellbgcolor!} |  |  |x |x |x |  |x |  |
|fmi2GetRealStatus            {set:cellbgcolor:yellow} |  {set:cellbgcolor!} |  |  |x |x |x |  |x |  |
|fmi2GetIntegerStatus         {set:cellbgcolor:yellow} |  {set:cellbgcolor!} |  |  |x |x |x |  |x |  |
|fmi2GetBooleanStatus         {set:cellbgcolor:yellow} |  {set:cellbgcolor!} |  |  |x |x |x |  |x |  |
|fmi2GetStringStatus          {set:cellbgcolor:yellow} |  {set:cellbgcolor!} |  |  |x |x |x |  |x |  |
";

/// The standard's table as function name -> marks ("" for an empty cell).
fn parse(table: &str, columns: usize) -> BTreeMap<String, Vec<String>> {
    let mut rows = BTreeMap::new();
    for line in table.lines().filter(|l| l.starts_with('|')) {
        let cells: Vec<String> = line
            .split('|')
            .skip(1)
            .map(|cell| match cell.find('{') {
                Some(i) => cell[..i].trim().to_string(),
                None => cell.trim().to_string(),
            })
            .collect();
        assert_eq!(cells.len(), columns + 1, "{line}");
        rows.insert(cells[0].clone(), cells[1..].to_vec());
    }
    rows
}

/// Our cell as the standard writes it.
fn mark(cell: Cell, kind: Kind) -> String {
    match cell {
        Cell::No => String::new(),
        Cell::Yes => "x".into(),
        Cell::If(condition) => condition.footnote(kind).to_string(),
    }
}

#[test]
fn every_cell_of_the_state_table_is_the_standards() {
    // Our columns in the standard's tables (the other columns are states that never occur:
    // "start, end" has no instance, stepInProgress and stepCanceled need asynchronous steps).
    for (kind, table, columns, ours) in [
        (Kind::ModelExchange, STANDARD_ME, 8, [1, 2, 3, 4, 5, 6, 7]),
        (Kind::CoSimulation, STANDARD_CS, 10, [1, 2, 3, 5, 7, 8, 9]),
    ] {
        let standard = parse(table, columns);
        let without_instance = [
            "fmi2GetTypesPlatform",
            "fmi2GetVersion",
            "fmi2Instantiate",
            "fmi2FreeInstance",
        ];
        for name in standard.keys() {
            assert!(
                without_instance.contains(&name.as_str())
                    || Call::ALL.iter().any(|c| c.name() == name),
                "{name} of the standard is not in the table"
            );
        }
        let mut checked = 0;
        for &call in Call::ALL {
            let row = standard.get(call.name());
            for (state, &column) in kind.states().iter().zip(&ours) {
                let expected = row.map_or(String::new(), |r| r[column].clone());
                let got = mark(call.cell(kind, *state), kind);
                assert_eq!(
                    got,
                    expected,
                    "{} in {} ({})",
                    call.name(),
                    state.name(),
                    kind.name()
                );
                checked += 1;
            }
            // A function of the other kind has no row here and no cell.
            assert_eq!(
                row.is_some(),
                call.belongs_to(kind),
                "{} ({})",
                call.name(),
                kind.name()
            );
        }
        assert_eq!(checked, Call::ALL.len() * 7);
    }
}

#[test]
fn the_guard_enforces_every_cell() {
    for kind in [Kind::ModelExchange, Kind::CoSimulation] {
        for state in kind.states() {
            if state == State::Fatal {
                continue; // only a panic leads there; nothing is allowed (see the table test)
            }
            for &call in Call::ALL {
                let f = in_state(kind, state);
                let status = unsafe { invoke(f.c, call) };
                let admitted = call.cell(kind, state).admits_call(true);
                let text = f.text();
                assert_eq!(
                    !refused_by_the_table(&text),
                    admitted,
                    "{} in {} ({}): {text}",
                    call.name(),
                    state.name(),
                    kind.name()
                );
                if !admitted {
                    assert_eq!(status, ERROR, "{}", call.name());
                }
            }
        }
    }
}

#[test]
fn a_refusal_names_the_state_and_the_allowed_ones() {
    let f = Fmu::external(Kind::CoSimulation);
    assert_eq!(unsafe { fmi2DoStep(f.c, 0.0, 0.1, 1) }, ERROR);
    assert!(f.text().contains(
        "fmi2DoStep must not be called in state Instantiated; it is allowed in: StepComplete"
    ));
    let me = Fmu::external(Kind::ModelExchange);
    assert_eq!(unsafe { fmi2DoStep(me.c, 0.0, 0.1, 1) }, ERROR);
    assert!(me.text().contains(
        "fmi2DoStep is a Co-Simulation function; this instance was instantiated for Model Exchange"
    ));
    f.exit();
    assert_eq!(unsafe { fmi2CancelStep(f.c) }, ERROR);
    assert!(f.text().contains("synchronously"), "{}", f.text());
}

// ---------------------------------------------------------------------------------------------
// The cells issue 13 found wrong
// ---------------------------------------------------------------------------------------------

#[test]
fn directional_derivative_in_initialization_mode_initializes_first() {
    for kind in [Kind::ModelExchange, Kind::CoSimulation] {
        let f = Fmu::external(kind);
        f.enter();
        // No fmi2GetReal before: the lazy initialization runs for this call too.
        let (status, d) = f.directional(vr::F_t, vr::q_in);
        assert_eq!(status, OK, "{}", f.text());
        assert_eq!(d, 1.7933e6, "dF_t/dq_in = k_t");
    }
}

#[test]
fn model_exchange_refuses_co_simulation_functions() {
    let f = in_state(Kind::ModelExchange, State::Terminated);
    let mut t = 0.0;
    assert_eq!(
        unsafe { fmi2GetRealStatus(f.c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut t) },
        ERROR
    );
    let (r, order, v) = (vr::q_in, 1, 0.5);
    let f = in_state(Kind::ModelExchange, State::EventMode);
    assert_eq!(
        unsafe { fmi2SetRealInputDerivatives(f.c, &r, 1, &order, &v) },
        ERROR
    );
    assert!(
        f.text()
            .contains("fmi2SetRealInputDerivatives is a Co-Simulation function"),
        "{}",
        f.text()
    );
}

#[test]
fn co_simulation_directional_derivatives_are_with_respect_to_inputs() {
    let f = in_state(Kind::CoSimulation, State::StepComplete);
    assert_eq!(f.directional(vr::F_t, vr::q_in).0, OK);
    let (status, _) = f.directional(vr::F_t, vr::z_s);
    assert_eq!(status, ERROR);
    assert!(
        f.text().contains("in Co-Simulation the knowns are inputs"),
        "{}",
        f.text()
    );
    // In Model Exchange z_s is a state, so a known.
    let me = in_state(Kind::ModelExchange, State::ContinuousTimeMode);
    assert_eq!(me.directional(vr::F_t, vr::z_u), (OK, -1.7933e6));
    assert_eq!(me.directional(vr::F_t, vr::z_s), (OK, 0.0));
    assert_eq!(me.directional(vr::m_s, vr::q_in).0, ERROR);
    assert!(
        me.text()
            .contains("m_s (value reference 0) cannot be an unknown"),
        "{}",
        me.text()
    );
}

#[test]
fn model_exchange_results_are_available_in_initialization_mode() {
    let f = Fmu::external(Kind::ModelExchange);
    assert_eq!(f.set_real(vr::q_in, 0.01), OK);
    f.enter();
    let (status, x) = f.states();
    assert_eq!(status, OK, "{}", f.text());
    assert_eq!(
        (x[0], x[2]),
        (0.01, 0.01),
        "the car rests on the road's elevation"
    );
    let mut z = [f64::NAN; 2];
    assert_eq!(
        unsafe { fmi2GetEventIndicators(f.c, z.as_mut_ptr(), 2) },
        OK
    );
    assert!(z.iter().all(|v| v.is_finite() && *v > 0.0), "{z:?}");
    let mut dx = [f64::NAN; 17];
    assert_eq!(unsafe { fmi2GetDerivatives(f.c, dx.as_mut_ptr(), 17) }, OK);
    assert!(dx.iter().all(|v| *v == 0.0), "at rest: {dx:?}");
}

#[test]
fn state_start_values_can_be_set_before_initialization() {
    for kind in [Kind::ModelExchange, Kind::CoSimulation] {
        let f = Fmu::external(kind);
        assert_eq!(f.set_real(vr::wk_x1, 0.25), OK, "{}", f.text());
        f.enter();
        assert_eq!(f.set_real(vr::int_aw2, 3.0), OK, "{}", f.text());
        assert_eq!(
            unsafe { fmi2ExitInitializationMode(f.c) },
            OK,
            "{}",
            f.text()
        );
        assert_eq!(f.get_real(vr::wk_x1), (OK, 0.25));
        assert_eq!(f.get_real(vr::int_aw2), (OK, 3.0));
        if kind == Kind::ModelExchange {
            let (_, x) = f.states();
            assert_eq!((x[4], x[12]), (0.25, 3.0));
        }
        // After initialization a state is no start value any more (Event Mode, StepComplete).
        assert_eq!(f.set_real(vr::wk_x1, 0.5), ERROR);
        assert!(
            f.text().contains("wk_x1 is a continuous state"),
            "{}",
            f.text()
        );
        if kind == Kind::ModelExchange {
            // In Continuous-Time Mode states can be set one by one (ME table, condition 5).
            assert_eq!(unsafe { fmi2EnterContinuousTimeMode(f.c) }, OK);
            assert_eq!(f.set_real(vr::wk_x1, 0.5), OK, "{}", f.text());
            assert_eq!(f.set_real(vr::z_u, 0.001), OK, "{}", f.text());
            let (_, x) = f.states();
            assert_eq!((x[2], x[4]), (0.001, 0.5));
            assert_eq!(f.get_real(vr::z_u), (OK, 0.001));
            assert_eq!(f.set_real(vr::z_u, f64::NAN), ERROR);
            assert_eq!(
                f.set_real(vr::a_wb, 1.0),
                ERROR,
                "an output that is no state"
            );
        }
        // Outputs that are states (initial = calculated) never were settable.
        let g = Fmu::external(kind);
        assert_eq!(g.set_real(vr::z_s, 0.1), ERROR);
        assert!(g.text().contains("z_s is an output"), "{}", g.text());
    }
}

#[test]
fn the_wk_filter_states_are_read_from_the_state_vector() {
    let f = Fmu::new(Kind::CoSimulation);
    f.exit();
    for i in 0..200 {
        assert_eq!(
            unsafe { fmi2DoStep(f.c, f64::from(i) * 0.005, 0.005, 1) },
            OK,
            "{}",
            f.text()
        );
    }
    let (status, x1) = f.get_real(vr::wk_x1);
    assert_eq!(status, OK);
    assert!(
        x1 != 0.0 && x1.is_finite(),
        "wk_x1 = {x1} after 1 s on a class B road"
    );
}

#[test]
fn booleans_other_than_true_and_false_are_refused() {
    let f = Fmu::external(Kind::CoSimulation);
    for good in [0, 1] {
        assert_eq!(f.set_boolean(vr::levelling, good), OK);
    }
    for bad in [2, -1, 255] {
        f.clear();
        assert_eq!(f.set_boolean(vr::levelling, bad), ERROR);
        assert!(
            f.text().contains(&format!(
                "levelling = {bad} is not an fmi2Boolean: only fmi2True (1) and fmi2False (0)"
            )),
            "{}",
            f.text()
        );
    }
    let mut b = -7;
    let r = vr::levelling;
    assert_eq!(f.set_boolean(r, 1), OK);
    f.enter();
    assert_eq!(unsafe { fmi2GetBoolean(f.c, &r, 1, &mut b) }, OK);
    assert_eq!(b, 1);
    assert_eq!(unsafe { fmi2DoStep(f.c, 0.0, 0.1, 2) }, ERROR);
}

#[test]
fn non_finite_continuous_states_are_named() {
    let f = in_state(Kind::ModelExchange, State::ContinuousTimeMode);
    let mut x = f.states().1;
    x[1] = f64::NAN;
    x[5] = f64::INFINITY;
    assert_eq!(
        unsafe { fmi2SetContinuousStates(f.c, x.as_ptr(), x.len()) },
        ERROR
    );
    let text = f.text();
    assert!(
        text.contains("x[1] (vz_s) = NaN, x[5] (wk_x2) = inf are not finite"),
        "{text}"
    );
    assert_eq!(
        unsafe { fmi2SetContinuousStates(f.c, x.as_ptr(), 3) },
        ERROR
    );
    assert!(
        f.text()
            .contains("nx = 3 but this FMU has 17 continuous states"),
        "{}",
        f.text()
    );
}

// ---------------------------------------------------------------------------------------------
// FMU states
// ---------------------------------------------------------------------------------------------

#[test]
fn a_state_is_refused_by_the_other_kind_of_instance() {
    let me = in_state(Kind::ModelExchange, State::EventMode);
    let cs = in_state(Kind::CoSimulation, State::StepComplete);
    let (from_me, from_cs) = (me.serialize(), cs.serialize());
    assert_eq!(cs.restore(&from_me), ERROR);
    assert!(
        cs.text()
            .contains("taken from a Model Exchange instance; this instance is Co-Simulation"),
        "{}",
        cs.text()
    );
    assert_eq!(me.restore(&from_cs), ERROR);
    assert!(
        me.text().contains("taken from a Co-Simulation instance"),
        "{}",
        me.text()
    );
    assert_eq!((me.restore(&from_me), cs.restore(&from_cs)), (OK, OK));
    // Relabelled kind, state of the other kind: still refused.
    let forged = edited(&from_me, |f| {
        f.insert(
            "fmi.kind".into(),
            Value::Integers(vec![Kind::CoSimulation.code()]),
        );
    });
    assert_eq!(cs.restore(&forged), ERROR);
    assert!(
        cs.text()
            .contains("is no state of a Co-Simulation instance"),
        "{}",
        cs.text()
    );
}

#[test]
fn a_decoded_state_with_non_finite_numbers_is_refused() {
    let f = in_state(Kind::CoSimulation, State::StepComplete);
    let good = f.serialize();
    let nan_state = edited(&good, |fields| {
        if let Some(Value::Reals(y)) = fields.get_mut("sim.y") {
            y[3] = f64::NAN;
        }
    });
    assert_eq!(f.restore(&nan_state), ERROR);
    assert!(
        f.text().contains("vz_u = NaN is not finite"),
        "{}",
        f.text()
    );
    let inf_time = edited(&good, |fields| {
        fields.insert("sim.time".into(), Value::Reals(vec![f64::INFINITY]));
    });
    assert_eq!(f.restore(&inf_time), ERROR);
    assert_eq!(f.restore(&good), OK);
    assert_eq!(f.get_real(vr::vz_u), (OK, 0.0));
}

// ---------------------------------------------------------------------------------------------
// Pointers and threads
// ---------------------------------------------------------------------------------------------

#[test]
fn freed_and_foreign_pointers_are_refused_unread() {
    let f = Fmu::external(Kind::CoSimulation);
    let freed = f.c;
    drop(f);
    assert!(!registry::is_live(freed));
    let r = vr::m_s;
    let mut v = 0.0;
    assert_eq!(unsafe { fmi2GetReal(freed, &r, 1, &mut v) }, ERROR);
    assert_eq!(unsafe { fmi2DoStep(freed, 0.0, 0.1, 1) }, ERROR);
    unsafe { fmi2FreeInstance(freed) }; // a second free does nothing
    let mut garbage = [0xA5u8; 256];
    let foreign: fmi2Component = garbage.as_mut_ptr().cast();
    assert_eq!(unsafe { fmi2GetReal(foreign, &r, 1, &mut v) }, ERROR);
    assert_eq!(unsafe { fmi2Terminate(null_mut()) }, ERROR);
    unsafe { fmi2FreeInstance(foreign) };
    assert!(
        garbage.iter().all(|&b| b == 0xA5),
        "nothing was written through a foreign pointer"
    );
}

/// The address of an instance, sendable to another thread (the test owns the instance).
#[derive(Clone, Copy)]
struct Shared(usize);

#[test]
fn a_concurrent_call_on_one_instance_is_refused() {
    let f = Fmu::external(Kind::CoSimulation);
    f.exit();
    let c = Shared(f.c as usize);
    let done = AtomicBool::new(false);
    let (refused, stepped) = std::thread::scope(|scope| {
        let stepper = scope.spawn(|| {
            // One long step (100 s in 1 ms substeps) keeps the instance busy; it is retried if
            // the reader happened to hold the instance when it began (a refusal changes nothing).
            let mut status = ERROR;
            for _ in 0..1000 {
                status = unsafe { fmi2DoStep(c.0 as fmi2Component, 0.0, 100.0, 1) };
                if status == OK {
                    break;
                }
            }
            done.store(true, Ordering::SeqCst);
            status
        });
        let mut refused = 0;
        let r = vr::a_wb;
        while !done.load(Ordering::SeqCst) {
            let mut v = 0.0;
            if unsafe { fmi2GetReal(c.0 as fmi2Component, &r, 1, &mut v) } == ERROR {
                refused += 1;
            }
            // Leave the instance free most of the time, so the long step gets in.
            std::thread::sleep(std::time::Duration::from_micros(200));
        }
        (refused, stepper.join().unwrap())
    });
    assert_eq!(stepped, OK, "{}", f.text());
    assert!(refused > 0, "the reader never met the busy instance");
    assert!(
        f.text()
            .contains("another call on this instance is running"),
        "{}",
        f.text()
    );
    // The instance is intact and at t = 100 s.
    assert!(registry::is_live(f.c));
    assert_eq!(
        unsafe { fmi2DoStep(f.c, 100.0, 0.005, 1) },
        OK,
        "{}",
        f.text()
    );
    let mut t = 0.0;
    assert_eq!(
        unsafe { fmi2GetRealStatus(f.c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut t) },
        OK
    );
    assert!((t - 100.005).abs() < 1e-9, "{t}");
}

#[test]
fn a_step_that_leaves_the_domain_is_a_discard_with_the_time_reached() {
    let f = Fmu::external(Kind::CoSimulation);
    assert_eq!(f.set_integer(vr::airSpring, 2), OK);
    assert_eq!(f.set_boolean(vr::tyreLiftOff, 0), OK);
    f.exit();
    assert_eq!(f.set_real(vr::q_in, 1.0), OK);
    let status = unsafe { fmi2DoStep(f.c, 0.0, 1.0, 1) };
    assert_eq!(
        status,
        fmi::fmi2::binding::fmi2Status_fmi2Discard,
        "{}",
        f.text()
    );
    assert!(f.text().contains("the FMU cannot continue"), "{}", f.text());
    assert_eq!(unsafe { fmi2DoStep(f.c, 1.0, 1.0, 1) }, ERROR);
    assert!(f.text().contains("state StepFailed"), "{}", f.text());
    let mut b = 0;
    assert_eq!(unsafe { fmi2GetBooleanStatus(f.c, 3, &mut b) }, OK);
    assert_eq!(b, 1, "fmi2Terminated");
}

#[test]
fn a_model_exchange_collapse_puts_the_instance_into_error() {
    let f = Fmu::external(Kind::ModelExchange);
    assert_eq!(f.set_integer(vr::airSpring, 2), OK);
    assert_eq!(f.set_boolean(vr::tyreLiftOff, 0), OK);
    f.exit();
    assert_eq!(unsafe { fmi2EnterContinuousTimeMode(f.c) }, OK);
    let (_, mut x) = f.states();
    x[2] = 1.0; // axle 1 m up, body at rest: the bag volume V_0 - alpha m < 0
    assert_eq!(
        unsafe { fmi2SetContinuousStates(f.c, x.as_ptr(), x.len()) },
        OK
    );
    assert_eq!(unsafe { fmi2EnterEventMode(f.c) }, OK);
    let mut info = fmi2EventInfo::default();
    assert_eq!(unsafe { fmi2NewDiscreteStates(f.c, &mut info) }, ERROR);
    assert!(f.text().contains("the bag collapsed"), "{}", f.text());
    f.clear();
    assert_eq!(unsafe { fmi2EnterContinuousTimeMode(f.c) }, ERROR);
    assert!(f.text().contains("in state Error"), "{}", f.text());
    assert_eq!(unsafe { fmi2Reset(f.c) }, OK);
}

#[test]
fn a_call_in_progress_blocks_other_calls_and_freeing() {
    let f = Fmu::external(Kind::CoSimulation);
    f.exit();
    let on = 1;
    let category = c"logCalls".as_ptr();
    assert_eq!(unsafe { fmi2SetDebugLogging(f.c, on, 1, &category) }, OK);
    f.log.hold.store(true, Ordering::SeqCst);
    let c = Shared(f.c as usize);
    let log = &*f.log;
    std::thread::scope(|scope| {
        // This call stops inside the FMU (in its logCalls message) until released.
        let holder = scope.spawn(|| {
            let r = vr::z_s;
            let mut v = f64::NAN;
            unsafe { fmi2GetReal(c.0 as fmi2Component, &r, 1, &mut v) }
        });
        while !log.inside.load(Ordering::SeqCst) {
            std::hint::spin_loop();
        }
        let c = c.0 as fmi2Component;
        assert_eq!(unsafe { fmi2DoStep(c, 0.0, 0.005, 1) }, ERROR);
        unsafe { fmi2FreeInstance(c) };
        assert!(registry::is_live(c), "freed while a call was in progress");
        log.release.store(true, Ordering::SeqCst);
        assert_eq!(holder.join().unwrap(), OK);
    });
    let text = f.text();
    assert!(
        text.contains("fmi2DoStep: another call on this instance is running"),
        "{text}"
    );
    assert!(
        text.contains("fmi2FreeInstance: another call on this instance is running"),
        "{text}"
    );
    // The refused step changed nothing: the instance is still at t = 0 and steps on.
    assert_eq!(
        unsafe { fmi2DoStep(f.c, 0.0, 0.005, 1) },
        OK,
        "{}",
        f.text()
    );
}

#[test]
fn serialized_state_codes_never_change() {
    // docs/fmu-state-format.md: fmi.state and fmi.kind codes.
    let codes = [
        (State::Instantiated, 0),
        (State::InitializationMode, 1),
        (State::StepComplete, 2),
        (State::StepFailed, 3),
        (State::Terminated, 4),
        (State::Error, 5),
        (State::EventMode, 7),
        (State::ContinuousTimeMode, 8),
    ];
    for (state, code) in codes {
        assert_eq!(state.code(), code, "{}", state.name());
        assert_eq!(State::from_code(code), Some(state));
    }
    assert_eq!(
        State::from_code(State::Fatal.code()),
        None,
        "no state is saved in Fatal"
    );
    assert_eq!(
        (Kind::ModelExchange.code(), Kind::CoSimulation.code()),
        (0, 1)
    );
}

#[test]
fn every_step_size_returns_with_a_status() {
    // Issue 13: fmi2DoStep(0, 1e300) never returned. Huge steps are refused or cut, tiny ones
    // are answered; none hangs, and none returns fmi2OK with a time that did not advance.
    for start in [0.0, 1.7e9] {
        for h in [1e300, f64::MAX, 1e9, 1e6, 5e-324, 1e-300] {
            let f = Fmu::external(Kind::CoSimulation);
            assert_eq!(
                unsafe { fmi2SetupExperiment(f.c, 0, 0.0, start, 0, 0.0) },
                OK
            );
            assert_eq!(unsafe { fmi2EnterInitializationMode(f.c) }, OK);
            assert_eq!(
                unsafe { fmi2ExitInitializationMode(f.c) },
                OK,
                "{}",
                f.text()
            );
            let status = unsafe { fmi2DoStep(f.c, start, h, 1) };
            let mut t = f64::NAN;
            unsafe { fmi2GetRealStatus(f.c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut t) };
            if status == OK {
                assert!(
                    t > start || start + h == start,
                    "start {start}, h {h}: t = {t}"
                );
            } else {
                assert!(
                    !f.text().is_empty(),
                    "start {start}, h {h}: status {status} without a message"
                );
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Two models in one binary
// ---------------------------------------------------------------------------------------------

/// An instance of the vehicle body (the binary's second model, picked by its GUID).
/// Takes an instance through the experiment's setup and initialization with its defaults.
///
/// # Safety
/// `c` as returned by fmi2Instantiate.
unsafe fn initialize(c: fmi2Component) {
    unsafe {
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi2EnterInitializationMode(c), OK);
        assert_eq!(fmi2ExitInitializationMode(c), OK);
    }
}

fn body_instance(log: &Log) -> fmi2Component {
    let cb = callbacks(log);
    let guid = std::ffi::CString::new(crate::body::description::GUID).unwrap();
    // SAFETY: valid strings and callbacks.
    unsafe {
        fmi2Instantiate(
            c"body".as_ptr(),
            fmi2Type_fmi2CoSimulation,
            guid.as_ptr(),
            c"".as_ptr(),
            &cb,
            0,
            0,
        )
    }
}

#[test]
fn the_guid_picks_the_model_and_each_pointer_runs_its_own_models_code() {
    let car = Fmu::external(Kind::CoSimulation);
    let log = Box::new(Log::default());
    let body = body_instance(&log);
    assert!(!body.is_null(), "{:?}", log.messages.lock().unwrap());
    car.exit();
    unsafe {
        initialize(body);
    }
    // The same value reference means different variables in the two models.
    let (fl, m_body) = (
        crate::body::description::vr::F_fl,
        crate::body::description::vr::m_body,
    );
    assert_eq!(unsafe { fmi2SetReal(body, &fl, 1, &4871.0) }, OK);
    assert_eq!(unsafe { fmi2DoStep(body, 0.0, 0.1, 1) }, OK);
    assert_eq!(unsafe { fmi2DoStep(car.c, 0.0, 0.1, 1) }, OK);
    let mut mass = 0.0;
    assert_eq!(unsafe { fmi2GetReal(body, &m_body, 1, &mut mass) }, OK);
    assert_eq!(mass, 19484.0);
    assert_eq!(car.get_real(vr::m_s), (OK, 4871.0));
    // The registry refuses a pointer as the other model's: it is never reinterpreted.
    assert!(registry::lease::<crate::model::Model>(body).is_err());
    assert!(registry::lease::<crate::body::BodyModel>(car.c).is_err());
    registry::free::<crate::model::Model>(body);
    assert!(registry::is_live(body), "freed as the wrong model");
    // A state of one model is refused by the other (its GUID is in the serialized state).
    let bytes = car.serialize();
    let mut s: fmi2FMUstate = null_mut();
    let status =
        unsafe { fmi2DeSerializeFMUstate(body, bytes.as_ptr().cast(), bytes.len(), &mut s) };
    assert_eq!(status, ERROR);
    assert!(
        log.messages
            .lock()
            .unwrap()
            .iter()
            .any(|(_, m)| m.contains("another model")),
        "{:?}",
        log.messages.lock().unwrap()
    );
    unsafe { fmi2FreeInstance(body) };
    assert!(!registry::is_live(body));
    let unknown = unsafe {
        let cb = callbacks(&log);
        fmi2Instantiate(
            c"x".as_ptr(),
            fmi2Type_fmi2CoSimulation,
            c"{nope}".as_ptr(),
            c"".as_ptr(),
            &cb,
            0,
            0,
        )
    };
    assert!(unknown.is_null());
    let text = log.messages.lock().unwrap().last().unwrap().1.clone();
    assert!(
        text.contains("QuarterCarAirSuspension") && text.contains("VehicleBody"),
        "{text}"
    );
}

#[test]
fn output_derivatives_are_the_bodys_rates() {
    let log = Box::new(Log::default());
    let body = body_instance(&log);
    use crate::body::description::vr as b;
    unsafe {
        initialize(body);
        assert_eq!(fmi2SetReal(body, &b::F_fl, 1, &1000.0), OK);
        assert_eq!(fmi2DoStep(body, 0.0, 0.5, 1), OK);
    }
    let refs = [b::z_fl, b::vz_fl];
    let (mut d, mut v) = ([0.0; 2], [0.0; 2]);
    let orders = [1, 1];
    unsafe {
        assert_eq!(
            fmi2GetRealOutputDerivatives(body, refs.as_ptr(), 2, orders.as_ptr(), d.as_mut_ptr()),
            OK
        );
        assert_eq!(
            fmi2GetReal(body, [b::vz_fl, b::a_fl].as_ptr(), 2, v.as_mut_ptr()),
            OK
        );
    }
    assert_eq!(d, v);
    // 3 / m_body per newton at DI = 1 (heave, pitch and roll each add 1 / m_body).
    assert!((d[1] - 3000.0 / 19484.0).abs() < 1e-8, "{d:?}");
    let bad = [b::a_wb];
    let status = unsafe {
        fmi2GetRealOutputDerivatives(body, bad.as_ptr(), 1, orders.as_ptr(), d.as_mut_ptr())
    };
    assert_eq!(status, ERROR);
    let second = [2];
    let status = unsafe {
        fmi2GetRealOutputDerivatives(body, refs.as_ptr(), 1, second.as_ptr(), d.as_mut_ptr())
    };
    assert_eq!(status, ERROR);
    unsafe { fmi2FreeInstance(body) };
}

/// Every Real of `M` through fmi2GetReal (one at a time, then all in one call) equals the
/// model's general `read`: the table of the fast path agrees with it for every reference.
fn fast_reads_agree_with_read<M: registry::Tagged>(c: fmi2Component) {
    use super::model_api::Scalar;
    use crate::model_description::BaseType;
    let reals: Vec<_> = M::VARIABLES
        .iter()
        .filter(|i| i.base_type == BaseType::Real)
        .collect();
    // A read brings outputs a step left to the first read up to date (`outputs_stale`);
    // `read` below is the model's, underneath that.
    let mut first = f64::NAN;
    assert_eq!(
        unsafe { fmi2GetReal(c, &reals[0].value_reference, 1, &mut first) },
        OK
    );
    let expected: Vec<f64> = {
        let lease = registry::lease::<M>(c).ok().unwrap();
        let model = &lease.instance().model;
        reals
            .iter()
            .map(|info| match model.read(info) {
                Ok(Scalar::Real(v)) => v,
                other => panic!("{}: {other:?}", info.name),
            })
            .collect()
    };
    for (info, &want) in reals.iter().zip(&expected) {
        let mut v = f64::NAN;
        assert_eq!(
            unsafe { fmi2GetReal(c, &info.value_reference, 1, &mut v) },
            OK
        );
        assert_eq!(v.to_bits(), want.to_bits(), "{}", info.name);
    }
    let refs: Vec<u32> = reals.iter().map(|i| i.value_reference).collect();
    let mut all = vec![f64::NAN; refs.len()];
    assert_eq!(
        unsafe { fmi2GetReal(c, refs.as_ptr(), refs.len(), all.as_mut_ptr()) },
        OK
    );
    for ((info, v), want) in reals.iter().zip(&all).zip(&expected) {
        assert_eq!(v.to_bits(), want.to_bits(), "{}", info.name);
    }
}

#[test]
fn fmi2_get_real_reads_every_real_as_the_model_does_in_both_models() {
    let car = Fmu::external(Kind::CoSimulation);
    car.exit();
    assert_eq!(car.set_real(vr::q_in, 0.01), OK);
    assert_eq!(unsafe { fmi2DoStep(car.c, 0.0, 0.01, 1) }, OK);
    fast_reads_agree_with_read::<crate::model::Model>(car.c);
    // A reference of no Real, and one past every variable, are refused by name on that path.
    for r in [vr::roadSource, 100_000] {
        car.clear();
        assert_eq!(car.get_real(r).0, ERROR);
        assert!(
            car.text().contains(&format!(
                "{r} is not the value reference of any Real variable"
            )),
            "{}",
            car.text()
        );
    }
    let log = Box::new(Log::default());
    let body = body_instance(&log);
    unsafe {
        initialize(body);
        assert_eq!(fmi2DoStep(body, 0.0, 0.01, 1), OK);
    }
    fast_reads_agree_with_read::<crate::body::BodyModel>(body);
    unsafe { fmi2FreeInstance(body) };
}

/// Co-Simulation: fmi2SetReal of an input leaves the outputs to be recomputed when they are
/// next read. A read right after the set gives the outputs at the new input (the road and
/// the tyre force of eq. 3 at it, bit for bit); an input that leaves the model no finite
/// outputs is refused at the read, with the model's reason, and at the step.
#[test]
fn outputs_follow_an_input_set_when_they_are_read() {
    let car = Fmu::external(Kind::CoSimulation);
    car.exit();
    assert_eq!(unsafe { fmi2DoStep(car.c, 0.0, 0.01, 1) }, OK);
    let get = |r| {
        let (status, v) = car.get_real(r);
        assert_eq!(status, OK, "{}", car.text());
        v
    };
    let (k_t, c_t, z_u, vz_u) = (get(vr::k_t), get(vr::c_t), get(vr::z_u), get(vr::vz_u));
    let f_t = get(vr::F_t);
    for (q, dq) in [(0.02, 0.0), (-0.01, 0.3)] {
        assert_eq!(car.set_real(vr::q_in, q), OK);
        assert_eq!(car.set_real(vr::dq_in, dq), OK);
        assert_eq!(get(vr::q), q);
        assert_eq!(get(vr::dq), dq);
        let expected = k_t * (q - z_u) + c_t * (dq - vz_u);
        assert_eq!(get(vr::F_t), expected);
        assert_ne!(expected, f_t);
    }
    // Several sets without a read, then the outputs of the last.
    for q in [0.5, -0.5, 0.005] {
        assert_eq!(car.set_real(vr::q_in, q), OK);
    }
    assert_eq!(get(vr::q), 0.005);
    // No finite tyre force at this road: the read says so; the step is discarded.
    assert_eq!(car.set_real(vr::q_in, 1e306), OK);
    car.clear();
    assert_ne!(car.get_real(vr::a_u).0, OK);
    assert!(car.text().contains("not finite"), "{}", car.text());
    assert_ne!(unsafe { fmi2DoStep(car.c, 0.01, 0.01, 1) }, OK);
}

/// fmi2SetReal of inputs between steps writes in place, all or nothing: a refused value puts
/// back the ones of the same call written before it; a parameter among them takes the general
/// path, also all or nothing.
#[test]
fn a_refused_input_leaves_every_input_of_the_call_as_it_was() {
    let car = Fmu::external(Kind::CoSimulation);
    car.exit();
    assert_eq!(unsafe { fmi2DoStep(car.c, 0.0, 0.01, 1) }, OK);
    assert_eq!(car.set_real(vr::q_in, 0.01), OK);
    assert_eq!(car.set_real(vr::dq_in, 0.1), OK);
    let set = |vrs: &[u32], values: &[f64]| unsafe {
        fmi2SetReal(car.c, vrs.as_ptr(), vrs.len(), values.as_ptr())
    };
    for (vrs, values) in [
        (&[vr::q_in, vr::dq_in][..], &[0.05, f64::NAN][..]),
        (
            &[vr::q_in, vr::dq_in, vr::F_act],
            &[0.05, 0.2, f64::INFINITY],
        ),
        (&[vr::q_in, vr::m_s], &[0.05, 1.0]),
        (&[vr::q_in, 100_000], &[0.05, 1.0]),
    ] {
        car.clear();
        assert_eq!(set(vrs, values), ERROR);
        assert!(!car.text().is_empty());
        assert_eq!(car.get_real(vr::q_in), (OK, 0.01));
        assert_eq!(car.get_real(vr::dq_in), (OK, 0.1));
        assert_eq!(car.get_real(vr::F_act), (OK, 0.0));
        assert_eq!(car.get_real(vr::q), (OK, 0.01));
    }
    assert_eq!(set(&[vr::q_in, vr::dq_in], &[0.05, 0.2]), OK);
    assert_eq!(car.get_real(vr::q), (OK, 0.05));
    assert_eq!(car.get_real(vr::dq), (OK, 0.2));
}

/// fmi2DoStep computes the outputs when the last step's were read (a master reading every
/// step), and leaves them to the first read after a step whose outputs nobody read (a sweep):
/// either way a read gives the step's outputs (`test_outputs_read_late_are_those_of_every_step`
/// compares the values through fmpy).
#[test]
fn a_step_leaves_its_outputs_to_the_first_read_only_after_an_unread_step() {
    let f = Fmu::new(Kind::CoSimulation);
    f.exit();
    let pending = || {
        let lease = registry::lease::<crate::model::Model>(f.c).ok().unwrap();
        lease.instance().model.outputs_pending()
    };
    let step = |i: i32| assert_eq!(unsafe { fmi2DoStep(f.c, f64::from(i) * 1e-3, 1e-3, 1) }, OK);
    // The initial outputs were read by nobody, but the first step cannot know: computed.
    step(0);
    assert!(!pending());
    step(1);
    assert!(pending(), "a step after an unread one leaves its outputs");
    step(2);
    assert!(pending());
    let (status, a_s) = f.get_real(vr::a_s);
    assert_eq!(status, OK);
    assert!(a_s.is_finite() && !pending());
    step(3);
    assert!(!pending(), "a step after a read computes its outputs");
    step(4);
    assert!(pending());
}

// ---------------------------------------------------------------------------------------------
// fmi2GetReal without the busy bit (`published`)
// ---------------------------------------------------------------------------------------------

/// Whether the instance holds published values of `vrs` now (a read without the busy bit would
/// answer), and those values.
fn published(c: fmi2Component, vrs: &[u32]) -> Option<Vec<f64>> {
    let mut out = vec![f64::NAN; vrs.len()];
    registry::read_published(c, |_| true, vrs, &mut out).map(|_| out)
}

fn get_reals(c: fmi2Component, vrs: &[u32]) -> Vec<f64> {
    let mut out = vec![f64::NAN; vrs.len()];
    assert_eq!(
        unsafe { fmi2GetReal(c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) },
        OK
    );
    out
}

/// A master that reads the same outputs after every step gets them without the busy bit from
/// the second step on, bit for bit what the guarded read gives (nine values in one call, more
/// than a block holds, always take the guarded path).
#[test]
fn reads_without_the_busy_bit_are_the_guarded_reads() {
    let (fast, guarded) = (Fmu::new(Kind::CoSimulation), Fmu::new(Kind::CoSimulation));
    fast.exit();
    guarded.exit();
    let few = [vr::a_s, vr::F_t, vr::z_susp];
    let nine = [
        vr::a_s,
        vr::F_t,
        vr::z_susp,
        vr::a_u,
        vr::z_s,
        vr::z_u,
        vr::vz_s,
        vr::vz_u,
        vr::a_wb,
    ];
    for i in 0..300 {
        for f in [&fast, &guarded] {
            assert_eq!(unsafe { fmi2DoStep(f.c, f64::from(i) * 1e-3, 1e-3, 1) }, OK);
        }
        if i > 0 {
            assert_eq!(
                published(fast.c, &few).as_deref(),
                Some(&get_reals(guarded.c, &nine)[..3]),
                "step {i}: the step published the values read after the last one"
            );
        }
        assert!(published(guarded.c, &nine[..1]).is_none(), "nine never fit");
        let expected = get_reals(guarded.c, &nine);
        assert_eq!(get_reals(fast.c, &few), expected[..3]);
        // A subset, in another order, and one value alone: from the same block.
        assert_eq!(
            get_reals(fast.c, &[vr::z_susp, vr::a_s]),
            [expected[2], expected[0]]
        );
        assert_eq!(fast.get_real(vr::F_t), (OK, expected[1]));
        // A variable not published is read through the guard, and published from then on.
        assert_eq!(get_reals(fast.c, &[vr::a_wb]), [expected[8]]);
        assert_eq!(published(fast.c, &[vr::a_wb]), Some(vec![expected[8]]));
    }
}

/// Every call that may change a read (all but fmi2GetReal and the calls that only read)
/// withdraws the published values before it runs, so that what it changes (an input, the log
/// categories, the state) is never hidden by them; a call that only reads leaves them, unless
/// it fails; a step after which nothing was read publishes nothing (its outputs wait for the
/// first read).
#[test]
fn every_call_that_may_change_a_read_withdraws_the_published_values() {
    let f = Fmu::external(Kind::CoSimulation);
    f.exit();
    let mut t = 0.0;
    let step = |t: &mut f64| {
        assert_eq!(unsafe { fmi2DoStep(f.c, *t, 1e-3, 1) }, OK);
        *t += 1e-3;
    };
    let read = || get_reals(f.c, &[vr::F_t, vr::q]);
    step(&mut t);
    read();
    assert!(published(f.c, &[vr::F_t]).is_some());
    // A new road input: F_t is that of the new road at the next read.
    assert_eq!(f.set_real(vr::q_in, 0.01), OK);
    assert!(published(f.c, &[vr::F_t]).is_none());
    assert_eq!(read()[1], 0.01);
    for call in [
        &|| f.states().0,
        &|| unsafe { fmi2SetDebugLogging(f.c, 0, 0, null()) },
        &|| unsafe { fmi2SetRealInputDerivatives(f.c, &vr::q_in, 1, &1, &0.0) },
    ] as [&dyn Fn() -> fmi2Status; 3]
    {
        read();
        assert!(published(f.c, &[vr::F_t]).is_some());
        call();
        assert!(published(f.c, &[vr::F_t]).is_none());
    }
    // Calls that only read leave them; the fast read after them is still the guarded one.
    let only_reads = [
        &|| unsafe { fmi2GetInteger(f.c, &vr::roadSource, 1, &mut 0) },
        &|| unsafe { fmi2GetInteger(f.c, &vr::comfortLevel, 1, &mut 0) },
        &|| unsafe { fmi2GetBoolean(f.c, &vr::tyreLiftOff, 1, &mut 0) },
        &|| unsafe { fmi2GetRealStatus(f.c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut 0.0) },
        &|| unsafe { fmi2GetBooleanStatus(f.c, fmi2StatusKind_fmi2Terminated, &mut 0) },
    ] as [&dyn Fn() -> fmi2Status; 5];
    for call in only_reads {
        let before = read();
        assert!(published(f.c, &[vr::F_t]).is_some());
        assert_eq!(call(), OK);
        assert_eq!(published(f.c, &[vr::F_t, vr::q]), Some(before.to_vec()));
        step(&mut t);
        assert!(
            published(f.c, &[vr::F_t]).is_some(),
            "a step after a read publishes"
        );
    }
    // One that fails (an unknown reference) withdraws them.
    read();
    assert_eq!(unsafe { fmi2GetInteger(f.c, &999_999, 1, &mut 0) }, ERROR);
    assert!(published(f.c, &[vr::F_t]).is_none());
    // A step after a read publishes; a step after an unread one does not.
    read();
    step(&mut t);
    assert!(published(f.c, &[vr::F_t]).is_some());
    step(&mut t);
    assert!(published(f.c, &[vr::F_t]).is_none(), "an unread step");
    read();
    // Call logging on: every fmi2GetReal is logged, so none is answered without the guard.
    let category = c"logCalls".as_ptr();
    assert_eq!(unsafe { fmi2SetDebugLogging(f.c, 1, 1, &category) }, OK);
    step(&mut t);
    f.clear();
    read();
    read();
    assert_eq!(
        f.text().matches("fmi2GetReal (state StepComplete)").count(),
        2,
        "{}",
        f.text()
    );
    assert!(published(f.c, &[vr::F_t]).is_none());
    // A freed instance's pointer is refused even right after it published.
    assert_eq!(unsafe { fmi2SetDebugLogging(f.c, 0, 0, null()) }, OK);
    read();
    assert!(published(f.c, &[vr::F_t]).is_some());
    let c = f.c;
    drop(f);
    let mut v = [0.0; 2];
    assert_eq!(
        unsafe { fmi2GetReal(c, [vr::F_t, vr::q].as_ptr(), 2, v.as_mut_ptr()) },
        ERROR
    );
}

/// A reader in another thread (which FMI 2.0 forbids, and which must still never see a wrong
/// number with fmi2OK) gets either a refusal or a value the instance had at a step's end.
#[test]
fn a_concurrent_reader_sees_only_values_of_a_step_s_end() {
    let f = Fmu::new(Kind::CoSimulation);
    f.exit();
    let c = Shared(f.c as usize);
    let done = AtomicBool::new(false);
    let answered = std::sync::atomic::AtomicUsize::new(0);
    let (seen, ends) = std::thread::scope(|scope| {
        let reader = scope.spawn(|| {
            let mut seen = Vec::new();
            while !done.load(Ordering::SeqCst) {
                let mut v = f64::NAN;
                if unsafe { fmi2GetReal(c.0 as fmi2Component, &vr::a_s, 1, &mut v) } == OK {
                    seen.push(v.to_bits());
                    answered.fetch_add(1, Ordering::Relaxed);
                }
            }
            seen
        });
        let mut ends = vec![f.get_real(vr::a_s).1.to_bits()];
        // Until the reader got 2,000 answers (or 10 minutes simulated).
        let mut i = 0;
        while answered.load(Ordering::Relaxed) < 2000 && i < 600_000 {
            // A refusal (the reader held the instance) changes nothing: step again.
            while unsafe { fmi2DoStep(c.0 as fmi2Component, f64::from(i) * 1e-3, 1e-3, 1) } != OK {}
            for _ in 0..2 {
                loop {
                    let mut v = f64::NAN;
                    if unsafe { fmi2GetReal(c.0 as fmi2Component, &vr::a_s, 1, &mut v) } == OK {
                        ends.push(v.to_bits());
                        break;
                    }
                }
            }
            i += 1;
        }
        done.store(true, Ordering::SeqCst);
        (reader.join().unwrap(), ends)
    });
    let ends: std::collections::HashSet<u64> = ends.into_iter().collect();
    assert!(seen.len() >= 2000, "the reader got {} answers", seen.len());
    for v in &seen {
        assert!(
            ends.contains(v),
            "a value no step ended with: {}",
            f64::from_bits(*v)
        );
    }
}
