//! The one error of synthesis: a parameter out of its range.

/// Why a synthetic recording could not be made.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    /// An invalid synthesis parameter.
    #[error("invalid synthesis parameter `{name}`: {reason}")]
    Param {
        /// Parameter.
        name: &'static str,
        /// Why.
        reason: String,
    },
}

impl SynthError {
    /// True when the error is the input's fault (a bad setting), i.e. exit code 2: always.
    pub fn is_bad_input(&self) -> bool {
        matches!(self, SynthError::Param { .. })
    }
}
