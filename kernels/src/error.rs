//! The crate's one error type.

/// Everything a kernel call can fail with. Input errors name the parameter.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum KernelError {
    /// A slice has the wrong length for the dimensions given beside it.
    #[error("`{name}` has length {actual}, expected {expected}")]
    Length {
        /// Parameter name.
        name: &'static str,
        /// Length required by the other parameters.
        expected: usize,
        /// Length passed.
        actual: usize,
    },
    /// A parameter is outside its valid range.
    #[error("`{name}` is invalid: {reason}")]
    Invalid {
        /// Parameter name.
        name: &'static str,
        /// Why.
        reason: String,
    },
    /// The GPU failed (device lost, validation, mapping); the front door falls
    /// back to the CPU twin on this.
    #[error("GPU error: {0}")]
    Gpu(String),
}

impl KernelError {
    pub(crate) fn invalid(name: &'static str, reason: impl Into<String>) -> Self {
        Self::Invalid {
            name,
            reason: reason.into(),
        }
    }

    pub(crate) fn check_len(
        name: &'static str,
        actual: usize,
        expected: usize,
    ) -> Result<(), Self> {
        if actual == expected {
            Ok(())
        } else {
            Err(Self::Length {
                name,
                expected,
                actual,
            })
        }
    }
}
