//! The crate's one error type, [`Error`]: what goes wrong while exporting an FMU or
//! instantiating one. Errors of a running instance are reported through the master's logger
//! with an `fmi2Error` status instead ([`crate::instance`]).

/// An error of the FMI export or of `fmi2Instantiate`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The scenario, or the part built from it, is invalid (the core's message).
    #[error(transparent)]
    Core(#[from] amfc_core::Error),
    /// A part or controller that an FMU cannot be.
    #[error("{0}")]
    Part(String),
    /// A resource file that cannot be read or parsed.
    #[error("{path}: {message}")]
    Resource {
        /// The file.
        path: String,
        /// What is wrong with it.
        message: String,
    },
    /// A scenario resource that does not validate: the message names the file, as the CLI's
    /// does ([`amfc_core::scenario::describe_error`]).
    #[error("{0}")]
    Scenario(String),
    /// A resource location URI that is not a local directory.
    #[error("resource location {uri:?}: {message}")]
    ResourceLocation {
        /// The URI as given.
        uri: String,
        /// What is wrong with it.
        message: String,
    },
}

/// `Result` with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
