//! What dol writes and reads: result and data folders under a manifest, finished cells, `.npy`
//! arrays checked before allocation, and files written atomically.

pub mod cells;
pub mod data;
pub mod folder;
pub mod npy;
pub mod output;

use crate::{ExperimentError, Result};

/// Returns a [`ExperimentError::Store`] error of the formatted message.
macro_rules! bail {
    ($($message:tt)*) => {
        return Err($crate::ExperimentError::Store(format!($($message)*)))
    };
}
pub(crate) use bail;

/// Says what was being done when a file operation, a decoder or a nested step failed; the
/// message comes first and the cause follows it as the error's source.
pub(crate) trait ErrorContext<T> {
    /// The error with `what` (e.g. `reading data/counts.npy`).
    fn context(self, what: impl Into<String>) -> Result<T>;

    /// As [`ErrorContext::context`], with the message built only on failure.
    fn with_context<S: Into<String>>(self, what: impl FnOnce() -> S) -> Result<T>
    where
        Self: Sized;
}

impl<T> ErrorContext<T> for std::io::Result<T> {
    fn context(self, what: impl Into<String>) -> Result<T> {
        self.map_err(|source| ExperimentError::File {
            what: what.into(),
            source,
        })
    }

    fn with_context<S: Into<String>>(self, what: impl FnOnce() -> S) -> Result<T> {
        self.map_err(|source| ExperimentError::File {
            what: what().into(),
            source,
        })
    }
}

impl<T> ErrorContext<T> for Result<T> {
    fn context(self, what: impl Into<String>) -> Result<T> {
        self.map_err(|e| ExperimentError::Within {
            context: what.into(),
            source: Box::new(e),
        })
    }

    fn with_context<S: Into<String>>(self, what: impl FnOnce() -> S) -> Result<T> {
        self.map_err(|e| ExperimentError::Within {
            context: what().into(),
            source: Box::new(e),
        })
    }
}

/// The decoders' errors, each kept as the source of an [`ExperimentError::Decode`].
macro_rules! decode_context {
    ($($error:ty),*) => {$(
        impl<T> ErrorContext<T> for std::result::Result<T, $error> {
            fn context(self, what: impl Into<String>) -> Result<T> {
                self.map_err(|e| ExperimentError::Decode {
                    what: what.into(),
                    source: Box::new(e),
                })
            }

            fn with_context<S: Into<String>>(self, what: impl FnOnce() -> S) -> Result<T> {
                self.map_err(|e| ExperimentError::Decode {
                    what: what().into(),
                    source: Box::new(e),
                })
            }
        }
    )*};
}
decode_context!(
    serde_json::Error,
    toml::de::Error,
    toml::ser::Error,
    csv::Error,
    ndarray_npy::ReadNpyError,
    ndarray_npy::WriteNpyError
);

/// The whole chain of `error`'s messages, as the command line prints it (`a: b: c`).
#[must_use]
pub fn chain(error: &(dyn std::error::Error + 'static)) -> String {
    let mut out = error.to_string();
    let mut at = error.source();
    while let Some(e) = at {
        out.push_str(": ");
        out.push_str(&e.to_string());
        at = e.source();
    }
    out
}
