//! Messages to the master's logger ([`Logger`]) and the log categories the model description
//! declares ([`CATEGORIES`]).
//!
//! Errors (category `logStatusError`) always reach the logger unless the master switched that
//! category off with `fmi2SetDebugLogging`; the trace of calls (`logCalls`) only with logging on.

use std::ffi::{c_char, CString};

use crate::ffi::{Fmi2CallbackLogger, Fmi2ComponentEnvironment, Fmi2Status};

/// A log category of the model description.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Category {
    /// Name, as `fmi2SetDebugLogging` takes it.
    pub name: &'static str,
    /// Description.
    pub description: &'static str,
}

/// Errors: a call in the wrong state, a bad argument, a parameter that does not validate, a
/// step that fails. Logged with `fmi2Error` (or `fmi2Fatal`).
pub const LOG_STATUS_ERROR: Category = Category {
    name: "logStatusError",
    description: "errors: a call in the wrong state or with a bad argument, a parameter that does not validate, a step that fails",
};

/// The trace of FMI calls, with their arguments (verbose; only with logging on).
pub const LOG_CALLS: Category = Category {
    name: "logCalls",
    description: "every FMI call with its arguments (verbose)",
};

/// Every category, in the model description's order.
pub const CATEGORIES: [Category; 2] = [LOG_STATUS_ERROR, LOG_CALLS];

/// The master's logger, its environment pointer, and which categories are on.
#[derive(Debug, Clone)]
pub struct Logger {
    callback: Option<Fmi2CallbackLogger>,
    environment: Fmi2ComponentEnvironment,
    instance_name: CString,
    /// `fmi2SetDebugLogging`'s loggingOn (and `fmi2Instantiate`'s).
    logging_on: bool,
    /// Per category of [`CATEGORIES`]: on or off.
    enabled: [bool; CATEGORIES.len()],
}

impl Logger {
    /// A logger that calls `callback` (none: messages are dropped) with `environment` and
    /// `instance_name`.
    pub fn new(
        callback: Option<Fmi2CallbackLogger>,
        environment: Fmi2ComponentEnvironment,
        instance_name: &str,
        logging_on: bool,
    ) -> Self {
        Logger {
            callback,
            environment,
            instance_name: c_string(instance_name),
            logging_on,
            enabled: [true; CATEGORIES.len()],
        }
    }

    /// Logging on or off, for `categories` (all of them when empty). An unknown category is
    /// returned as the error.
    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> Result<(), String> {
        if let Some(unknown) = categories
            .iter()
            .find(|c| !CATEGORIES.iter().any(|k| k.name == **c))
        {
            return Err(format!(
                "unknown log category {unknown:?}; the categories are {}",
                CATEGORIES.map(|c| c.name).join(", ")
            ));
        }
        self.logging_on = on;
        for (i, c) in CATEGORIES.iter().enumerate() {
            if categories.is_empty() || categories.contains(&c.name) {
                self.enabled[i] = on;
            }
        }
        Ok(())
    }

    fn is_on(&self, category: Category) -> bool {
        let i = CATEGORIES.iter().position(|c| *c == category).unwrap_or(0);
        if category == LOG_STATUS_ERROR {
            self.enabled[i]
        } else {
            self.logging_on && self.enabled[i]
        }
    }

    /// An error message (`fmi2Error`).
    pub fn error(&self, message: &str) {
        self.log(Fmi2Status::Error, LOG_STATUS_ERROR, message);
    }

    /// A fatal message (`fmi2Fatal`).
    pub fn fatal(&self, message: &str) {
        self.log(Fmi2Status::Fatal, LOG_STATUS_ERROR, message);
    }

    /// A call of the trace, built only when the trace is on.
    pub fn call(&self, message: impl FnOnce() -> String) {
        if self.is_on(LOG_CALLS) {
            self.log(Fmi2Status::Ok, LOG_CALLS, &message());
        }
    }

    /// Sends `message` with `status` in `category`, if that category is on.
    pub fn log(&self, status: Fmi2Status, category: Category, message: &str) {
        if !self.is_on(category) {
            return;
        }
        let Some(callback) = self.callback else {
            return;
        };
        let category = c_string(category.name);
        let message = c_string(message);
        let format: *const c_char = c"%s".as_ptr();
        // SAFETY: the master gave `callback` as its fmi2CallbackLogger, which takes these
        // five arguments and then the format's: "%s" with one NUL-terminated string. Every
        // string outlives the call, and `environment` is the master's own pointer, passed back.
        unsafe {
            callback(
                self.environment,
                self.instance_name.as_ptr(),
                status,
                category.as_ptr(),
                format,
                message.as_ptr(),
            );
        }
    }
}

/// `s` as a C string, with any NUL replaced by a space.
fn c_string(s: &str) -> CString {
    CString::new(s.replace('\0', " ")).unwrap_or_default()
}
