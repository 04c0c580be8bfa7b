//! Errors of a log: an I/O error on its path, and the text of an error with its sources.

use crate::error::Error;

/// An [`Error::Io`] on `path`.
pub(super) fn io_error(path: &str, what: impl std::fmt::Display) -> Error {
    Error::Io {
        path: path.to_string(),
        message: what.to_string(),
    }
}

/// An error and its sources, e.g. "I/O error from writing…: No space left on device (os error 28)".
pub(crate) fn chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut src = e.source();
    while let Some(x) = src {
        let t = x.to_string();
        if !s.contains(&t) {
            s.push_str(": ");
            s.push_str(&t);
        }
        src = x.source();
    }
    s
}
