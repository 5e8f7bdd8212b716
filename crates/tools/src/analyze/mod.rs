//! `bbr analyze`: chapter 6's question for any robot config — which changes
//! of the parameters do the designed controllers survive, and where does
//! torque saturation end balancing.
//!
//! The controllers are designed once, at the nominal parameters
//! ([`point::Nominal`]); at each point of a sweep the plant is linearized
//! again with the changed parameters and closed with the nominal
//! controllers ([`point::evaluate`]), and for the worst cases the nonlinear
//! model is simulated with torque saturation ([`worst_case`]).
//!
//! - [`params`]: parameter names, how a changed value reaches the model,
//!   the sweeps' axes;
//! - [`point`]: one point: the closed loop's poles and the balancing
//!   loop's margins;
//! - [`worst_case`]: the nonlinear inverse step with saturated torques;
//! - [`delay_margin`]: the largest extra torque delay, from the implemented
//!   loops and from the nonlinear simulation;
//! - [`sweep`]: a sweep's points in parallel, with a progress bar;
//! - [`plot`]: stability maps and margin curves (SVG, PNG);
//! - [`thesis`]: every sweep of chapter 6 with the thesis's statements;
//! - [`report`]: the markdown report of those.

pub mod delay_margin;
pub mod effects;
pub mod params;
pub mod plot;
pub mod point;
pub mod report;
pub mod sweep;
pub mod thesis;
pub mod worst_case;

pub use params::{Axis, BodyRule, Parameter, Rules, SweepSpec};
pub use point::{Controller, LoopFigures, Nominal, PointResult};
pub use sweep::{Row, Sweep, run_sweep};
pub use worst_case::{StepOptions, StepOutcome};

/// Why an analysis could not be made. Points that describe no robot are not
/// errors: they are rows marked infeasible.
#[derive(Debug, thiserror::Error)]
pub enum AnalyzeError {
    /// The name is no parameter.
    #[error("unknown parameter '{name}'; the parameters that can be swept are: {known}")]
    UnknownParameter {
        /// The name given.
        name: String,
        /// The names that can be swept.
        known: String,
    },
    /// The name is a derived quantity that is no input of the model.
    #[error("parameter '{name}' is derived and no input of the 3D model; sweep {instead} instead")]
    DerivedParameter {
        /// The name given.
        name: String,
        /// What to sweep instead.
        instead: &'static str,
    },
    /// An axis is unusable.
    #[error("sweep of '{name}': {rule}")]
    InvalidAxis {
        /// The parameter.
        name: String,
        /// What is wrong.
        rule: String,
    },
    /// The nominal LQR could not be designed.
    #[error("the nominal LQR: {0}")]
    Lqr(#[from] bbr_robot::lqr_design::LqrDesignError),
    /// The nominal SISO design failed.
    #[error("the nominal SISO design: {0}")]
    Siso(#[from] bbr_core::siso::design::DesignError),
    /// The nominal model could not be decoupled.
    #[error("the nominal model: {0}")]
    Check(#[from] crate::design::check::CheckError),
    /// The nominal model could not be linearized.
    #[error("the nominal model: {0}")]
    Model(#[from] bbr_plant::ModelError),
    /// The nominal parameters describe no robot.
    #[error("the nominal parameters: {0}")]
    Nominal(String),
    /// The SISO control law could not be discretized.
    #[error("the SISO control law: {0}")]
    Law(#[from] bbr_core::control::SisoLawError),
    /// A loop computation failed numerically.
    #[error("loop algebra: {0}")]
    Numerics(String),
    /// A picture could not be drawn or written.
    #[error(transparent)]
    Plot(#[from] crate::plot::PlotError),
    /// A file could not be written.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file.
        path: std::path::PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}
