//! Typed errors of the plant crate.

use thiserror::Error;

/// A robot configuration that cannot be used, with the field and the rule it
/// breaks. `field` is the dotted path inside the configuration file
/// (`robot.m_s_kg`); the caller that read the file adds the file's name.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ConfigError {
    /// A value breaks a rule (a mass that is not positive, an angle out of range).
    #[error("{field} = {value}: {rule}")]
    Invalid {
        /// Dotted path of the field, e.g. `robot.alpha_deg`.
        field: String,
        /// The value as it was given.
        value: String,
        /// The rule it breaks, in words.
        rule: String,
    },
}

/// Errors of the model computations.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ModelError {
    /// The linearized plant does not decouple into the x plane, the y plane
    /// and yaw with the decoupling matrix, so its SISO transfer functions are
    /// not defined.
    #[error(
        "the linearized plant does not decouple: entry ({row}, {col}) of {matrix} is {value:e}, expected 0"
    )]
    NotDecoupled {
        /// Which matrix (`A` or `B·M`).
        matrix: &'static str,
        /// Row index (state order of the 3D model).
        row: usize,
        /// Column index.
        col: usize,
        /// The offending value.
        value: f64,
    },
    /// The mass matrix is not positive definite at this configuration, which
    /// means the parameters are not physical.
    #[error("the mass matrix is not positive definite: the parameters are not physical")]
    MassMatrixNotPositiveDefinite,
}
