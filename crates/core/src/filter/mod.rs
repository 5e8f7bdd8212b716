//! Discrete-time filters for the 200 Hz loop, and their offline design.
//!
//! - [`fir`]: a finite impulse response filter with a const number of taps
//!   over scalars or fixed-size vectors (e.g. the three wheel torques), and the
//!   frequency response (magnitude, phase, group delay) of any tap set.
//! - [`fir_design`]: linear-phase low-pass FIR design on a dense frequency
//!   grid, by Parks-McClellan (Remez exchange, minimax) or weighted least
//!   squares, and the torque filter of the thesis's Sec. 5.1.2
//!   ([`fir_design::thesis_torque_fir`]: 5 taps, pass band to 17 Hz, stop band
//!   from 28 Hz at 200 Hz) with its measured figures.
//! - [`biquad`]: a second-order section (RBJ cookbook low-pass, high-pass,
//!   band-pass, notch) in direct form II transposed.
//! - [`oversample`]: the average of the gyro samples that arrived during one
//!   control tick (Sec. 5.1.2: the gyro read at 760 Hz, the loop at 200 Hz).
//!
//! Every `step`/`push` is allocation-free and constant-time; the designs
//! (run once, offline or at start-up) may allocate.

pub mod biquad;
pub mod fir;
pub mod fir_design;
pub mod oversample;

pub use biquad::{Biquad, BiquadCoefficients};
pub use fir::{Fir, FrequencyPoint};
pub use fir_design::{FirMethod, LowPassSpec};
pub use oversample::GyroOversampler;

use nalgebra::SVector;

/// What a filter can run on: a scalar or a fixed-size vector of channels
/// filtered independently with the same coefficients.
pub trait Sample: Copy {
    /// The zero sample (the filters' initial state).
    fn zero() -> Self;
    /// `self · k`.
    fn scale(self, k: f64) -> Self;
    /// `self + other`.
    fn add(self, other: Self) -> Self;
}

impl Sample for f64 {
    #[inline]
    fn zero() -> Self {
        0.0
    }
    #[inline]
    fn scale(self, k: f64) -> Self {
        self * k
    }
    #[inline]
    fn add(self, other: Self) -> Self {
        self + other
    }
}

impl<const D: usize> Sample for SVector<f64, D> {
    #[inline]
    fn zero() -> Self {
        SVector::zeros()
    }
    #[inline]
    fn scale(self, k: f64) -> Self {
        self * k
    }
    #[inline]
    fn add(self, other: Self) -> Self {
        self + other
    }
}

/// Why a filter could not be built or designed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FilterError {
    /// A parameter that must be finite and positive is not.
    #[error("{name} must be finite and > 0, got {value}")]
    NotPositive {
        /// The parameter's name (with its unit).
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// A frequency is not strictly between 0 and the Nyquist frequency.
    #[error("{name} = {value_hz} Hz is not inside (0, {nyquist_hz}) Hz")]
    FrequencyOutOfRange {
        /// The parameter's name.
        name: &'static str,
        /// The value given \[Hz\].
        value_hz: f64,
        /// Half the sample rate \[Hz\].
        nyquist_hz: f64,
    },
    /// The stop band does not start above the pass band's end.
    #[error("the stop band edge {stop_hz} Hz must be above the pass band edge {pass_hz} Hz")]
    BandEdges {
        /// Pass band edge \[Hz\].
        pass_hz: f64,
        /// Stop band edge \[Hz\].
        stop_hz: f64,
    },
    /// A linear-phase (type I) design needs an odd number of taps ≥ 3.
    #[error("a type I linear-phase FIR needs an odd number of taps >= 3, got {taps}")]
    TapCount {
        /// The number of taps asked for.
        taps: usize,
    },
    /// The design's linear system was singular (degenerate spec or grid).
    #[error("the {method} design's linear system is singular")]
    Singular {
        /// The design method.
        method: &'static str,
    },
    /// The Remez exchange did not converge.
    #[error("the Remez exchange did not converge in {iterations} iterations")]
    NotConverged {
        /// Iterations run.
        iterations: usize,
    },
    /// A design has zero gain at DC and cannot be normalised to unit DC gain.
    #[error("the designed filter has zero DC gain and cannot be normalised")]
    ZeroDcGain,
}

/// Checks that `value` is finite and positive.
pub(crate) fn check_positive(name: &'static str, value: f64) -> Result<f64, FilterError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(FilterError::NotPositive { name, value })
    }
}
