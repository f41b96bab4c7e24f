//! The FMI 2.0 calls and the one table of where each may be called.
//!
//! Every exported function is a [`Call`]; its C name and its allowed states per instance kind
//! are written here once. The guard in [`super::exports`] looks the cell up before the body
//! runs, so no function checks its own state. The cells are the FMI 2.0.x standard's tables
//! (section 3.2.3 for Model Exchange, 4.2.4 for Co-Simulation); a test compares every cell
//! with the standard's text.

/// The states an instance can be in (FMI 2.0 sections 3.2.3 and 4.2.4). stepInProgress and
/// stepCanceled never occur (fmi2DoStep runs synchronously), nor does "start, end" for a live
/// instance.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
///
/// The discriminants are the codes of `fmi.state` in a serialized FMU state
/// (docs/fmu-state-format.md); they never change.
pub enum State {
    Instantiated = 0,
    InitializationMode = 1,
    /// Model Exchange.
    EventMode = 7,
    /// Model Exchange.
    ContinuousTimeMode = 8,
    /// Co-Simulation.
    StepComplete = 2,
    /// Co-Simulation.
    StepFailed = 3,
    Terminated = 4,
    Error = 5,
    Fatal = 6,
}

impl State {
    pub fn name(self) -> &'static str {
        match self {
            State::Instantiated => "Instantiated",
            State::InitializationMode => "InitializationMode",
            State::EventMode => "EventMode",
            State::ContinuousTimeMode => "ContinuousTimeMode",
            State::StepComplete => "StepComplete",
            State::StepFailed => "StepFailed",
            State::Terminated => "Terminated",
            State::Error => "Error",
            State::Fatal => "Fatal",
        }
    }

    /// The code of the state in a serialized FMU state.
    pub fn code(self) -> i64 {
        self as i64
    }

    /// A saved state is any but Fatal (FMU states cannot be taken in Fatal).
    pub fn from_code(code: i64) -> Option<State> {
        ALL_STATES
            .iter()
            .copied()
            .find(|s| *s != State::Fatal && s.code() == code)
    }
}

const ALL_STATES: [State; 9] = [
    State::Instantiated,
    State::InitializationMode,
    State::EventMode,
    State::ContinuousTimeMode,
    State::StepComplete,
    State::StepFailed,
    State::Terminated,
    State::Error,
    State::Fatal,
];

/// The interface an instance was created for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    ModelExchange,
    CoSimulation,
}

impl Kind {
    pub fn name(self) -> &'static str {
        match self {
            Kind::ModelExchange => "Model Exchange",
            Kind::CoSimulation => "Co-Simulation",
        }
    }

    /// The columns of this kind's table, in the standard's order (Fatal last; no call is
    /// allowed there).
    pub const fn states(self) -> [State; 7] {
        match self {
            Kind::ModelExchange => [
                State::Instantiated,
                State::InitializationMode,
                State::EventMode,
                State::ContinuousTimeMode,
                State::Terminated,
                State::Error,
                State::Fatal,
            ],
            Kind::CoSimulation => [
                State::Instantiated,
                State::InitializationMode,
                State::StepComplete,
                State::StepFailed,
                State::Terminated,
                State::Error,
                State::Fatal,
            ],
        }
    }

    /// The position of `state` in [`Self::states`] (one match, on every call's path).
    #[inline]
    pub const fn column(self, state: State) -> Option<usize> {
        match (self, state) {
            (_, State::Instantiated) => Some(0),
            (_, State::InitializationMode) => Some(1),
            (Kind::ModelExchange, State::EventMode) | (Kind::CoSimulation, State::StepComplete) => {
                Some(2)
            }
            (Kind::ModelExchange, State::ContinuousTimeMode)
            | (Kind::CoSimulation, State::StepFailed) => Some(3),
            (_, State::Terminated) => Some(4),
            (_, State::Error) => Some(5),
            (_, State::Fatal) => Some(6),
            _ => None,
        }
    }

    /// A kind's code in a serialized FMU state.
    pub fn code(self) -> i64 {
        match self {
            Kind::ModelExchange => 0,
            Kind::CoSimulation => 1,
        }
    }

    pub fn from_code(code: i64) -> Option<Kind> {
        [Kind::ModelExchange, Kind::CoSimulation]
            .into_iter()
            .find(|k| k.code() == code)
    }
}

/// A condition a numbered cell of the standard's table puts on each variable of the call
/// (the footnotes of the tables in 3.2.3 and 4.2.4).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Condition {
    /// 1: variability != constant with initial = exact or approx (start values). Inputs are
    /// accepted too, as they are in FMI 3.0's Instantiated state: masters set every start
    /// value before initialization.
    StartValue,
    /// 2: outputs and `<InitialUnknowns>`, computed on first use. Parameters, inputs and
    /// states can be read as well: their values are known without computing anything.
    InitialUnknown,
    /// 3: variability != constant with initial = exact, or causality = input.
    ExactOrInput,
    /// 4 (Model Exchange) and 6 (Co-Simulation): inputs, or tunable parameters.
    InputOrTunable,
    /// 5: continuous inputs and continuous-time states.
    ContinuousInputOrState,
    /// 7: always, values for debugging only.
    DebugOnly,
    /// 8 of Co-Simulation (stepFailed): always; values for debugging only unless the status
    /// is fmi2Terminated.
    DebugUnlessTerminated,
    /// 8 of Model Exchange (fmi2SetTime in Event Mode): only a pure discrete-time FMU. This
    /// FMU has continuous states, so the cell refuses.
    PureDiscreteTime,
}

impl Condition {
    /// The footnote number of the standard's table for this kind.
    pub fn footnote(self, kind: Kind) -> u8 {
        match (self, kind) {
            (Condition::StartValue, _) => 1,
            (Condition::InitialUnknown, _) => 2,
            (Condition::ExactOrInput, _) => 3,
            (Condition::InputOrTunable, Kind::ModelExchange) => 4,
            (Condition::InputOrTunable, Kind::CoSimulation) => 6,
            (Condition::ContinuousInputOrState, _) => 5,
            (Condition::DebugOnly, _) => 7,
            (Condition::DebugUnlessTerminated, _) | (Condition::PureDiscreteTime, _) => 8,
        }
    }
}

/// One cell of the table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cell {
    No,
    Yes,
    If(Condition),
}

impl Cell {
    /// Whether the call may proceed at all (a condition is then checked per variable).
    #[inline]
    pub const fn admits_call(self, has_continuous_states: bool) -> bool {
        match self {
            Cell::No => false,
            Cell::Yes => true,
            Cell::If(Condition::PureDiscreteTime) => !has_continuous_states,
            Cell::If(_) => true,
        }
    }
}

// Short names for the table below.
const N: Cell = Cell::No;
const Y: Cell = Cell::Yes;
const C1: Cell = Cell::If(Condition::StartValue);
const C2: Cell = Cell::If(Condition::InitialUnknown);
const C3: Cell = Cell::If(Condition::ExactOrInput);
const C4: Cell = Cell::If(Condition::InputOrTunable);
const C5: Cell = Cell::If(Condition::ContinuousInputOrState);
const C7: Cell = Cell::If(Condition::DebugOnly);
const C8: Cell = Cell::If(Condition::PureDiscreteTime);
const D8: Cell = Cell::If(Condition::DebugUnlessTerminated);

macro_rules! calls {
    ($(
        $(#[$doc:meta])*
        $call:ident $c_name:literal
            me [$($me:expr),*]
            cs [$($cs:expr),*];
    )*) => {
        /// Every FMI 2.0 function this FMU exports that takes an instance.
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        pub enum Call {
            $($(#[$doc])* $call,)*
        }

        impl Call {
            pub const ALL: &'static [Call] = &[$(Call::$call,)*];

            /// The C name, e.g. "fmi2DoStep".
            pub fn name(self) -> &'static str {
                match self {
                    $(Call::$call => $c_name,)*
                }
            }

            /// The cells for `kind`, in the order of [`Kind::states`] without Fatal.
            #[inline]
            pub const fn row(self, kind: Kind) -> [Cell; 6] {
                match (self, kind) {
                    $(
                        (Call::$call, Kind::ModelExchange) => [$($me),*],
                        (Call::$call, Kind::CoSimulation) => [$($cs),*],
                    )*
                }
            }
        }
    };
}

calls! {
    //                                   ME: Inst Init Event CT  Term Err
    //                                   CS: Inst Init Done Failed Term Err
    SetDebugLogging "fmi2SetDebugLogging"
        me [Y, Y, Y, Y, Y, Y] cs [Y, Y, Y, Y, Y, Y];
    SetupExperiment "fmi2SetupExperiment"
        me [Y, N, N, N, N, N] cs [Y, N, N, N, N, N];
    EnterInitializationMode "fmi2EnterInitializationMode"
        me [Y, N, N, N, N, N] cs [Y, N, N, N, N, N];
    ExitInitializationMode "fmi2ExitInitializationMode"
        me [N, Y, N, N, N, N] cs [N, Y, N, N, N, N];
    Terminate "fmi2Terminate"
        me [N, N, Y, Y, N, N] cs [N, N, Y, Y, N, N];
    Reset "fmi2Reset"
        me [Y, Y, Y, Y, Y, Y] cs [Y, Y, Y, Y, Y, Y];
    GetReal "fmi2GetReal"
        me [N, C2, Y, Y, Y, C7] cs [N, C2, Y, D8, Y, C7];
    GetInteger "fmi2GetInteger"
        me [N, C2, Y, Y, Y, C7] cs [N, C2, Y, D8, Y, C7];
    GetBoolean "fmi2GetBoolean"
        me [N, C2, Y, Y, Y, C7] cs [N, C2, Y, D8, Y, C7];
    GetString "fmi2GetString"
        me [N, C2, Y, Y, Y, C7] cs [N, C2, Y, D8, Y, C7];
    SetReal "fmi2SetReal"
        me [C1, C3, C4, C5, N, N] cs [C1, C3, C4, N, N, N];
    SetInteger "fmi2SetInteger"
        me [C1, C3, C4, N, N, N] cs [C1, C3, C4, N, N, N];
    SetBoolean "fmi2SetBoolean"
        me [C1, C3, C4, N, N, N] cs [C1, C3, C4, N, N, N];
    SetString "fmi2SetString"
        me [C1, C3, C4, N, N, N] cs [C1, C3, C4, N, N, N];
    GetFMUstate "fmi2GetFMUstate"
        me [Y, Y, Y, Y, Y, C7] cs [Y, Y, Y, D8, Y, C7];
    SetFMUstate "fmi2SetFMUstate"
        me [Y, Y, Y, Y, Y, Y] cs [Y, Y, Y, Y, Y, Y];
    FreeFMUstate "fmi2FreeFMUstate"
        me [Y, Y, Y, Y, Y, Y] cs [Y, Y, Y, Y, Y, Y];
    SerializedFMUstateSize "fmi2SerializedFMUstateSize"
        me [Y, Y, Y, Y, Y, Y] cs [Y, Y, Y, Y, Y, Y];
    SerializeFMUstate "fmi2SerializeFMUstate"
        me [Y, Y, Y, Y, Y, Y] cs [Y, Y, Y, Y, Y, Y];
    DeSerializeFMUstate "fmi2DeSerializeFMUstate"
        me [Y, Y, Y, Y, Y, Y] cs [Y, Y, Y, Y, Y, Y];
    GetDirectionalDerivative "fmi2GetDirectionalDerivative"
        me [N, Y, Y, Y, Y, C7] cs [N, Y, Y, D8, Y, C7];
    EnterEventMode "fmi2EnterEventMode"
        me [N, N, Y, Y, N, N] cs [N, N, N, N, N, N];
    NewDiscreteStates "fmi2NewDiscreteStates"
        me [N, N, Y, N, N, N] cs [N, N, N, N, N, N];
    EnterContinuousTimeMode "fmi2EnterContinuousTimeMode"
        me [N, N, Y, N, N, N] cs [N, N, N, N, N, N];
    CompletedIntegratorStep "fmi2CompletedIntegratorStep"
        me [N, N, N, Y, N, N] cs [N, N, N, N, N, N];
    SetTime "fmi2SetTime"
        me [N, N, C8, Y, N, N] cs [N, N, N, N, N, N];
    SetContinuousStates "fmi2SetContinuousStates"
        me [N, N, N, Y, N, N] cs [N, N, N, N, N, N];
    GetEventIndicators "fmi2GetEventIndicators"
        me [N, Y, Y, Y, Y, C7] cs [N, N, N, N, N, N];
    GetContinuousStates "fmi2GetContinuousStates"
        me [N, Y, Y, Y, Y, C7] cs [N, N, N, N, N, N];
    GetDerivatives "fmi2GetDerivatives"
        me [N, Y, Y, Y, Y, C7] cs [N, N, N, N, N, N];
    GetNominalsOfContinuousStates "fmi2GetNominalsOfContinuousStates"
        me [Y, Y, Y, Y, Y, C7] cs [N, N, N, N, N, N];
    SetRealInputDerivatives "fmi2SetRealInputDerivatives"
        me [N, N, N, N, N, N] cs [Y, Y, Y, N, N, N];
    GetRealOutputDerivatives "fmi2GetRealOutputDerivatives"
        me [N, N, N, N, N, N] cs [N, N, Y, D8, Y, C7];
    DoStep "fmi2DoStep"
        me [N, N, N, N, N, N] cs [N, N, Y, N, N, N];
    /// Allowed only in stepInProgress, which never occurs here.
    CancelStep "fmi2CancelStep"
        me [N, N, N, N, N, N] cs [N, N, N, N, N, N];
    GetStatus "fmi2GetStatus"
        me [N, N, N, N, N, N] cs [N, N, Y, Y, Y, N];
    GetRealStatus "fmi2GetRealStatus"
        me [N, N, N, N, N, N] cs [N, N, Y, Y, Y, N];
    GetIntegerStatus "fmi2GetIntegerStatus"
        me [N, N, N, N, N, N] cs [N, N, Y, Y, Y, N];
    GetBooleanStatus "fmi2GetBooleanStatus"
        me [N, N, N, N, N, N] cs [N, N, Y, Y, Y, N];
    GetStringStatus "fmi2GetStringStatus"
        me [N, N, N, N, N, N] cs [N, N, Y, Y, Y, N];
}

impl Call {
    /// The cell for `state` of an instance of `kind`; nothing is allowed in Fatal, nor in a
    /// state the kind cannot have.
    #[inline]
    pub fn cell(self, kind: Kind, state: State) -> Cell {
        match kind.column(state) {
            Some(i) => self.row(kind).get(i).copied().unwrap_or(Cell::No),
            None => Cell::No,
        }
    }

    /// Whether the table admits the call in `state` (what [`Self::cell`] and
    /// [`Cell::admits_call`] say), in one load and one bit test: the guard asks this on every
    /// call.
    #[inline(always)]
    pub fn admits(self, kind: Kind, state: State, has_continuous_states: bool) -> bool {
        let mask = ADMITTED
            .get(self as usize)
            .and_then(|by_kind| by_kind.get(kind as usize))
            .and_then(|by_states| by_states.get(usize::from(has_continuous_states)))
            .copied()
            .unwrap_or(0);
        mask >> (state as u16) & 1 != 0
    }

    /// The states (bit `state as u16`) in which the table admits the call for `kind`.
    #[allow(clippy::indexing_slicing)] // const evaluation: out of bounds fails the build
    const fn admitted_states(self, kind: Kind, has_continuous_states: bool) -> u16 {
        let states = kind.states();
        let row = self.row(kind);
        let mut mask = 0;
        let mut i = 0;
        while i < row.len() {
            if row[i].admits_call(has_continuous_states) {
                mask |= 1 << states[i] as u16;
            }
            i += 1;
        }
        mask
    }

    /// Whether the standard defines the function for this kind at all (it has a cell that is
    /// not empty, or it is one of the kind's own functions that never applies here).
    pub fn belongs_to(self, kind: Kind) -> bool {
        match self {
            Call::CancelStep | Call::GetRealOutputDerivatives => kind == Kind::CoSimulation,
            _ => self.row(kind).iter().any(|&c| c != Cell::No),
        }
    }

    /// Calls that evaluate the model: in Initialization Mode they initialize it first (the
    /// parameters are complete when the importer asks for a result).
    pub fn evaluates_model(self) -> bool {
        matches!(
            self,
            Call::GetDirectionalDerivative
                | Call::GetEventIndicators
                | Call::GetContinuousStates
                | Call::GetDerivatives
        )
    }

    /// Calls that only read: they change nothing a read of a published value gives (no input,
    /// parameter, state, time or log category), so they leave the published values in place
    /// (`super::published`); a master that reads an Integer or a status beside its Real outputs
    /// every step keeps the reads without the busy bit. fmi2GetReal is not one of them: it
    /// publishes what it read, after withdrawing what was there. A refused call withdraws them
    /// all the same (it may leave the instance in Error).
    pub fn reads_only(self) -> bool {
        matches!(
            self,
            Call::GetInteger
                | Call::GetBoolean
                | Call::GetString
                | Call::GetStatus
                | Call::GetRealStatus
                | Call::GetIntegerStatus
                | Call::GetBooleanStatus
                | Call::GetStringStatus
        )
    }

    /// The states `kind` allows this call in, for messages.
    pub fn allowed_states(self, kind: Kind, has_continuous_states: bool) -> Vec<State> {
        kind.states()
            .into_iter()
            .filter(|&s| self.cell(kind, s).admits_call(has_continuous_states))
            .collect()
    }
}

/// [`Call::admitted_states`] of every call, by call, kind (`Kind as usize`) and whether the
/// model has continuous states, computed at compile time.
#[allow(clippy::indexing_slicing)] // const evaluation: out of bounds fails the build
static ADMITTED: [[[u16; 2]; 2]; Call::ALL.len()] = {
    let mut table = [[[0; 2]; 2]; Call::ALL.len()];
    let mut i = 0;
    while i < Call::ALL.len() {
        let call = Call::ALL[i];
        let kinds = [Kind::ModelExchange, Kind::CoSimulation];
        let mut k = 0;
        while k < kinds.len() {
            let kind = kinds[k];
            table[call as usize][kind as usize] = [
                call.admitted_states(kind, false),
                call.admitted_states(kind, true),
            ];
            k += 1;
        }
        i += 1;
    }
    table
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_admitted_bits_are_the_cells_of_the_table() {
        for &call in Call::ALL {
            for kind in [Kind::ModelExchange, Kind::CoSimulation] {
                for state in ALL_STATES {
                    for has_states in [false, true] {
                        assert_eq!(
                            call.admits(kind, state, has_states),
                            call.cell(kind, state).admits_call(has_states),
                            "{call:?} {kind:?} {state:?} {has_states}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn the_column_of_a_state_is_its_position_in_the_kinds_states() {
        for kind in [Kind::ModelExchange, Kind::CoSimulation] {
            for state in ALL_STATES {
                let position = kind.states().iter().position(|&s| s == state);
                assert_eq!(kind.column(state), position, "{kind:?} {state:?}");
            }
        }
    }
}
