//! Grey-box system identification of the ball-balancing robot from its own
//! logs (`bbr identify`): the physical parameters the thesis could only
//! estimate (Sec. 7.2 recommends identifying them): the centre of mass l,
//! the body's inertias, the ball's, a torque scale per wheel and the IMU
//! board's level offset, from the logged sensors and commands of an
//! excited balancing run (`--excite`).
//!
//! * [`data`]: the balancing runs of a log;
//! * [`params`]: the parameters and their nominal values;
//! * [`model`]: the linearized 3D model sampled at the loop's rate, with
//!   the sensors as logged;
//! * [`predictor`]: its steady-state Kalman predictor;
//! * [`fit`]: the prediction-error fit, its intervals and residual checks;
//! * [`logs`]: from logs (and the config believed) to a fit.
//!
//! The method is the prediction-error method ("direct" closed-loop
//! identification; see [`fit`] for why it is unbiased in closed loop and
//! how the intervals are made).

pub mod data;
pub mod error;
pub mod fit;
pub mod logs;
pub mod model;
pub mod params;
pub mod predictor;

pub use error::IdentifyError;
pub use fit::{FitSettings, Identification, fit};
pub use logs::{BeliefConfig, Outcome, identify};
pub use model::Belief;
pub use params::{Param, ParamValues};
