//! The testbed's error type.

/// Errors returned by `testbed`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TestbedError {
    /// A configuration or scenario value is out of range (the message names it).
    #[error("invalid configuration: {0}")]
    InvalidConfig(String),
    /// A scenario name, controller name or file could not be resolved.
    #[error("unknown {what}: {name:?} (known: {known})")]
    Unknown {
        /// What kind of thing was looked up ("scenario", "controller", ...).
        what: &'static str,
        /// The name given.
        name: String,
        /// Comma-separated list of valid names.
        known: String,
    },
    /// A scenario file could not be parsed.
    #[error("cannot parse scenario file {path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// What the parser said.
        message: String,
    },
    /// Reading or writing a file failed.
    #[error("i/o error on {path}: {source}")]
    Io {
        /// The file or folder.
        path: String,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// Plotting failed.
    #[error("plot {path}: {message}")]
    Plot {
        /// The PNG file.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// An error from `vehicle-models` (paths, parameters, actuators).
    #[error(transparent)]
    Vehicle(#[from] vehicle_models::VehicleError),
    /// An error from `mpc-core` (controller construction or a step).
    #[error(transparent)]
    Mpc(#[from] mpc_core::MpcError),
    /// An error from `lanekit` (camera, pipeline, synthetic renderer).
    #[error(transparent)]
    Lane(#[from] lanekit::LaneError),
    /// A run recorded fewer control periods than a result needs
    /// (`sim::MIN_RUN_SAMPLES`); `reason` says why it stopped.
    #[error("the run recorded {samples} control period(s), fewer than the {min} a result needs: {reason}")]
    TooFewSamples {
        /// Control periods recorded.
        samples: usize,
        /// The minimum (`sim::MIN_RUN_SAMPLES`).
        min: usize,
        /// Why the run stopped (the abort reason, or the end of the road).
        reason: String,
    },
    /// The simulated plant state became non-finite.
    #[error("plant state became non-finite at t = {t_s} s")]
    NonFinite {
        /// Simulated time, s.
        t_s: f64,
    },
}

impl TestbedError {
    /// Shorthand for [`TestbedError::InvalidConfig`].
    pub fn config(msg: impl Into<String>) -> Self {
        Self::InvalidConfig(msg.into())
    }
}
