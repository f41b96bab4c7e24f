//! The one error type of the FMI layer. A call body returns `Result<(), Error>`; the guard
//! turns an `Err` into its status and one log line prefixed with the function's name, so no
//! body writes a status or its own name. Model errors convert with `?` (`From`).

use fmi::fmi2::binding::{
    fmi2Status, fmi2Status_fmi2Discard as DISCARD, fmi2Status_fmi2Error as ERROR,
};

use super::logging::Category;

/// Why a call did not return fmi2OK.
#[derive(Clone, Debug, PartialEq)]
pub enum Error {
    /// fmi2Error: the call was refused (wrong state, bad argument, invalid value) and had no
    /// effect; the instance keeps its state, so the importer may correct the call.
    Refused(String),
    /// fmi2Discard: the result is not available (e.g. a step that left the model's domain);
    /// the importer may retry differently.
    Discard(String),
    /// fmi2Error and the instance enters state Error: the simulation cannot continue (FMI 2.0
    /// 2.1.3); only fmi2GetXXX for debugging, fmi2SetFMUstate, fmi2Reset and fmi2FreeInstance
    /// remain.
    Failed(String),
}

impl Error {
    pub fn status(&self) -> fmi2Status {
        match self {
            Error::Refused(_) | Error::Failed(_) => ERROR,
            Error::Discard(_) => DISCARD,
        }
    }

    pub fn category(&self) -> Category {
        match self {
            Error::Refused(_) | Error::Failed(_) => Category::StatusError,
            Error::Discard(_) => Category::StatusDiscard,
        }
    }

    pub fn message(&self) -> &str {
        match self {
            Error::Refused(m) | Error::Discard(m) | Error::Failed(m) => m,
        }
    }

    /// The same error with `context: ` in front of its message.
    pub fn context(self, context: &str) -> Error {
        match self {
            Error::Refused(m) => Error::Refused(format!("{context}: {m}")),
            Error::Discard(m) => Error::Discard(format!("{context}: {m}")),
            Error::Failed(m) => Error::Failed(format!("{context}: {m}")),
        }
    }
}

/// `Err(Error::Refused(...))` from a format string.
macro_rules! refuse {
    ($($arg:tt)*) => {
        return Err($crate::fmi2::error::Error::Refused(format!($($arg)*)))
    };
}
pub(crate) use refuse;

impl From<crate::state_format::FormatError> for Error {
    fn from(e: crate::state_format::FormatError) -> Self {
        Error::Refused(e.to_string())
    }
}
