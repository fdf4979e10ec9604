//! volslice's errors as the Python exceptions of `volslice._errors`: `BudgetError` with the
//! minimum a scene needs, `FormatError` with the file and the header field, `DeviceError`, and
//! `VolsliceError` for the rest, each carrying volslice's own message.

use pyo3::prelude::*;
use volslice::vk::GpuError;
use volslice::Error;

/// An instance of `volslice._errors.<class>` made with `args`, as a `PyErr` to raise.
fn exception<'py>(py: Python<'py>, class: &str, args: impl pyo3::call::PyCallArgs<'py>) -> PyErr {
    let made = py
        .import("volslice._errors")
        .and_then(|module| module.getattr(class))
        .and_then(|class| class.call1(args));
    match made {
        Ok(value) => PyErr::from_value(value),
        Err(e) => e,
    }
}

/// A `VolsliceError` with `message`: for bad arguments found in Rust.
pub fn volslice_error(py: Python<'_>, message: impl Into<String>) -> PyErr {
    exception(py, "VolsliceError", (message.into(),))
}

/// volslice's error as the matching Python exception.
pub fn to_python(py: Python<'_>, error: Error) -> PyErr {
    let message = error.to_string();
    match error {
        Error::BudgetTooSmall { minimum, .. } => exception(py, "BudgetError", (message, minimum)),
        // An allocation the ledger refused: the least that would have allowed it.
        Error::Gpu(GpuError::OverBudget(over)) => {
            exception(py, "BudgetError", (message, over.held + over.requested))
        }
        Error::Gpu(_) => exception(py, "DeviceError", (message,)),
        Error::Volume(e) => {
            let field = header_field(&e.reason);
            exception(py, "FormatError", (message, e.source_name, field))
        }
        _ => volslice_error(py, message),
    }
}

/// The header field a reader's reason names first, where it names one the way the readers
/// write them: `'sizes: 1 2' is malformed`, `'sizes' has 2 numbers`, `dim[0] = 9: …`,
/// `ImageOrientationPatient has 50 values`.
pub fn header_field(reason: &str) -> Option<String> {
    if let Some(quoted) = reason.strip_prefix('\'') {
        let end = quoted.find(['\'', ':'])?;
        let field = quoted[..end].trim();
        return (!field.is_empty()).then(|| field.to_string());
    }
    let word: String = reason
        .chars()
        .take_while(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '[' | ']'))
        .collect();
    let rest = &reason[word.len()..];
    let names_a_field = rest.starts_with(" = ")
        || (rest.starts_with(" has ") && word.chars().any(|c| c.is_ascii_uppercase()));
    (!word.is_empty() && names_a_field).then_some(word)
}
