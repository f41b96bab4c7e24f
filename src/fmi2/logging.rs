//! Log categories of the model description and the call into the importer's logger.

use std::ffi::CString;

use fmi::fmi2::binding::{
    fmi2CallbackFunctions, fmi2Status, fmi2Status_fmi2Discard, fmi2Status_fmi2Error,
    fmi2Status_fmi2Fatal, fmi2Status_fmi2Warning,
};

/// The `<LogCategories>` of the model description, generated from the model's source with
/// their names (`name`, `from_name`, `ALL`).
pub use crate::model_description::LogCategory as Category;

impl Category {
    pub fn all_names() -> String {
        Category::ALL.map(Category::name).join(", ")
    }

    pub fn index(self) -> usize {
        self as usize
    }

    /// The category a message of this status belongs to.
    pub fn for_status(status: fmi2Status) -> Category {
        #[allow(non_upper_case_globals)]
        match status {
            fmi2Status_fmi2Warning => Category::StatusWarning,
            fmi2Status_fmi2Discard => Category::StatusDiscard,
            fmi2Status_fmi2Error => Category::StatusError,
            fmi2Status_fmi2Fatal => Category::StatusFatal,
            _ => Category::Solver,
        }
    }
}

fn c_string(s: &str) -> CString {
    CString::new(s.replace('\0', " ")).unwrap_or_default()
}

/// Calls the importer's logger with the message passed through "%s", so a '%' in it is text.
pub fn call_logger(
    callbacks: &fmi2CallbackFunctions,
    instance_name: &str,
    status: fmi2Status,
    category: &str,
    message: &str,
) {
    let Some(logger) = callbacks.logger else {
        return;
    };
    let name = c_string(instance_name);
    let category = c_string(category);
    let message = c_string(message);
    // SAFETY: the logger is the importer's variadic callback (FMI 2.0 fmi2CallbackLogger); all
    // strings are NUL-terminated and outlive the call.
    unsafe {
        logger(
            callbacks.componentEnvironment,
            name.as_ptr(),
            status,
            category.as_ptr(),
            c"%s".as_ptr(),
            message.as_ptr(),
        );
    }
}

/// Logging before an instance exists (fmi2Instantiate failures): always reported.
pub fn log_without_instance(
    callbacks: &fmi2CallbackFunctions,
    instance_name: &str,
    status: fmi2Status,
    message: &str,
) {
    call_logger(
        callbacks,
        instance_name,
        status,
        Category::for_status(status).name(),
        message,
    );
}

/// Whether messages of `status` go out even with debug logging off: a Discard, Error or Fatal
/// return must come with the reason, or the importer cannot tell the user what went wrong.
pub fn always_reported(status: fmi2Status) -> bool {
    status == fmi2Status_fmi2Discard
        || status == fmi2Status_fmi2Error
        || status == fmi2Status_fmi2Fatal
}
