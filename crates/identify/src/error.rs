//! Why an identification cannot give a number.

use std::path::PathBuf;

/// An identification that cannot be made; each says why and what to do.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IdentifyError {
    /// The log cannot be read.
    #[error("{path}: {message}")]
    Log {
        /// The log.
        path: PathBuf,
        /// What the reader said.
        message: String,
    },
    /// Too little balancing data.
    #[error(
        "the logs hold {seconds:.1} s of balancing (fully ramped in, no fault); identification needs at least {needed:.0} s: record a longer run (`bbr run --excite 60`)"
    )]
    TooShort {
        /// What there is \[s\].
        seconds: f64,
        /// What is needed \[s\].
        needed: f64,
    },
    /// A log that ends in a fault before enough balancing.
    #[error(
        "{path}: the robot faulted at {t_s:.2} s ({reason}); the {seconds:.1} s of balancing before the fault are too few to identify from (at least {needed:.0} s): the parameters are not identifiable from this log; record a run that balances (`bbr run --excite 60`)"
    )]
    EndedInFault {
        /// The log.
        path: PathBuf,
        /// When \[s\].
        t_s: f64,
        /// The fault.
        reason: String,
        /// Balancing before it \[s\].
        seconds: f64,
        /// What is needed \[s\].
        needed: f64,
    },
    /// No test signal in the data.
    #[error(
        "the logs have no excitation (their /torques excitation_x..z are zero throughout): in closed loop without a test signal the torques follow the robot's own noise, so l, i_b_x, i_b_y, i_b_z, i_s and the torque scales are not identifiable; record a run with `bbr run --excite 60` (or `bbr sim --excite 60`)"
    )]
    NoExcitation,
    /// I_S and the common torque scale together.
    #[error(
        "i_s and all three torque scales cannot be estimated together: the ball's inertia and the torque scales' common factor move the predictions alike; leave out i_s (it is computed from the ball's mass and radius) or one torque scale (it anchors the scale), e.g. --params l,i_b_x,i_b_y,i_b_z,i_s,torque_scale_1,torque_scale_3,imu_offset,command_delay"
    )]
    ScaleAndBallInertia,
    /// No parameter left to estimate.
    #[error(
        "no parameter can be estimated from these logs (every one asked for lacks its excitation)"
    )]
    NothingToFit,
    /// The information matrix is singular.
    #[error(
        "the parameters asked for cannot be told apart in these logs (the fit's information matrix is singular): estimate fewer (--params) or excite more axes"
    )]
    Singular,
    /// The model cannot be built or run.
    #[error("the model: {0}")]
    Model(String),
    /// The logs are not of the robot the config describes.
    #[error(
        "{path} was recorded with another robot's config than {config}: {differences}; identify it with its own config (leave out --config) or record it again"
    )]
    OtherRobot {
        /// The log.
        path: PathBuf,
        /// The config given.
        config: String,
        /// The keys that differ, with both values.
        differences: String,
    },
}
