//! The SISO cascade of Sec. 4.4 as a discrete control law for the loop:
//! lead compensators on pitch, roll and yaw inside, the position
//! controllers outside (they set the tilt references), the feedforward of
//! the reference acceleration, and the same low-pass on the position
//! reference (Fig. 4.26). Each block is discretized by Tustin, prewarped at
//! its loop's crossover. The position controllers' integral, when the
//! design has one, runs beside them by backward Euler on their output,
//! `I(k) = clamp(I(k−1) + 2π f_i T u(k), ±max)`, the tilt reference
//! `u(k) + I(k)`: the clamp is its anti-windup.

use super::{ControlLaw, Reference, StateVector};
use crate::lti::ss::DiscreteStateSpace;
use crate::lti::tustin::{DiscretizationError, Prewarp, tustin_state_space};
use crate::siso::design::SisoDesign;
use nalgebra::{Matrix3, RowVector3, Vector3};
use std::f64::consts::PI;

/// Why the SISO law could not be built.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum SisoLawError {
    /// A block could not be discretized.
    #[error("{block}: {source}")]
    Discretize {
        /// Which block.
        block: &'static str,
        /// Why.
        source: DiscretizationError,
    },
    /// A block's transfer function could not be formed.
    #[error("{block}: {message}")]
    Block {
        /// Which block.
        block: &'static str,
        /// Why.
        message: String,
    },
}

/// The discrete SISO cascade.
#[derive(Debug, Clone, PartialEq)]
pub struct SisoLaw {
    pitch: DiscreteStateSpace<1>,
    roll: DiscreteStateSpace<1>,
    yaw: DiscreteStateSpace<1>,
    position_x: DiscreteStateSpace<2>,
    position_y: DiscreteStateSpace<2>,
    integral: Option<Integral>,
    feedforward_x: DiscreteStateSpace<2>,
    feedforward_y: DiscreteStateSpace<2>,
    reference_filter_x: DiscreteStateSpace<2>,
    reference_filter_y: DiscreteStateSpace<2>,
}

/// The position controllers' integral: its gain per tick `2π f_i T`, its
/// bound and the two planes' states.
#[derive(Debug, Clone, PartialEq)]
struct Integral {
    gain_per_tick: f64,
    max_tilt_rad: f64,
    x: f64,
    y: f64,
}

impl Integral {
    /// One tick of the integral of `u` in `state`: the new `I(k)`.
    fn step(gain_per_tick: f64, max_tilt_rad: f64, state: &mut f64, u: f64) -> f64 {
        let next = *state + gain_per_tick * u;
        // A NaN input leaves the integral where it was.
        if next.is_finite() {
            *state = next.clamp(-max_tilt_rad, max_tilt_rad);
        }
        *state
    }
}

impl SisoLaw {
    /// The law of `design` at the sample time `dt_s`.
    pub fn new(design: &SisoDesign, dt_s: f64) -> Result<Self, SisoLawError> {
        let d = |block: &'static str| move |source| SisoLawError::Discretize { block, source };
        let at = |f: Option<f64>| f.map_or(Prewarp::None, Prewarp::AtHz);
        let attitude_hz = Some(design.pitch.bandwidth_hz());
        let position_hz = crate::lti::freq::margins(
            &design.position_loop,
            &crate::lti::freq::FrequencyGrid::covering(&design.position_loop),
        )
        .ok()
        .and_then(|m| m.crossover_hz());
        let ff = design
            .feedforward
            .from_acceleration()
            .map_err(|e| SisoLawError::Block {
                block: "feedforward",
                message: e.to_string(),
            })?;
        let filter = design
            .feedforward
            .filter()
            .map_err(|e| SisoLawError::Block {
                block: "reference filter",
                message: e.to_string(),
            })?;
        let ff_hz = Some(design.feedforward.natural_hz);
        let position_controller =
            design
                .position
                .transfer_function()
                .map_err(|e| SisoLawError::Block {
                    block: "position controller",
                    message: e.to_string(),
                })?;
        let integral = design.position_integral.map(|i| Integral {
            gain_per_tick: 2.0 * PI * i.corner_hz * dt_s,
            max_tilt_rad: i.max_tilt_rad,
            x: 0.0,
            y: 0.0,
        });
        Ok(Self {
            pitch: tustin_state_space(&design.pitch.transfer_function(), dt_s, at(attitude_hz))
                .map_err(d("pitch lead"))?,
            roll: tustin_state_space(&design.roll.transfer_function(), dt_s, at(attitude_hz))
                .map_err(d("roll lead"))?,
            yaw: tustin_state_space(
                &design.yaw.transfer_function(),
                dt_s,
                at(Some(design.yaw.bandwidth_hz())),
            )
            .map_err(d("yaw lead"))?,
            position_x: tustin_state_space(&position_controller, dt_s, at(position_hz))
                .map_err(d("position controller"))?,
            position_y: tustin_state_space(&position_controller, dt_s, at(position_hz))
                .map_err(d("position controller"))?,
            integral,
            feedforward_x: tustin_state_space(&ff, dt_s, at(ff_hz)).map_err(d("feedforward"))?,
            feedforward_y: tustin_state_space(&ff, dt_s, at(ff_hz)).map_err(d("feedforward"))?,
            reference_filter_x: tustin_state_space(&filter, dt_s, at(ff_hz))
                .map_err(d("reference filter"))?,
            reference_filter_y: tustin_state_space(&filter, dt_s, at(ff_hz))
                .map_err(d("reference filter"))?,
        })
    }
}

impl SisoLaw {
    /// The pitch compensator as it runs (τx from ψx_ref − ψx).
    pub fn pitch_block(&self) -> &DiscreteStateSpace<1> {
        &self.pitch
    }

    /// The yaw compensator as it runs.
    pub fn yaw_block(&self) -> &DiscreteStateSpace<1> {
        &self.yaw
    }

    /// The y position controller as it runs (ψx_ref from y_ref − y_S),
    /// with its integral unclamped: states `(K_xS's two, I(k−1))`; without
    /// an integral the third state is a pole at z = 0 that nothing reads.
    pub fn position_y_block(&self) -> DiscreteStateSpace<3> {
        let k = &self.position_y;
        let g = self.integral.as_ref().map_or(0.0, |i| i.gain_per_tick);
        let on = if self.integral.is_some() { 1.0 } else { 0.0 };
        let mut a = Matrix3::zeros();
        a.fixed_view_mut::<2, 2>(0, 0).copy_from(k.a());
        // I(k−1)' = I(k−1) + g (C x + D e).
        a[(2, 0)] = g * k.c()[0];
        a[(2, 1)] = g * k.c()[1];
        a[(2, 2)] = on;
        let b = Vector3::new(k.b()[0], k.b()[1], g * k.d());
        // out = (1 + g)(C x + D e) + I(k−1).
        let c = RowVector3::new((1.0 + g) * k.c()[0], (1.0 + g) * k.c()[1], on);
        DiscreteStateSpace::new(a, b, c, (1.0 + g) * k.d())
    }

    /// The position controllers' integral states `(x, y)` \[rad of tilt
    /// reference\] (zero without an integral).
    pub fn integral_tilt_rad(&self) -> [f64; 2] {
        self.integral.as_ref().map_or([0.0; 2], |i| [i.x, i.y])
    }
}

impl ControlLaw for SisoLaw {
    /// Positions (x_S → ψy, y_S → ψx) outside, angles inside. The y plane
    /// mirrors the x plane: +ψx moves the ball towards +y as +ψy towards +x
    /// (so the same K_xS serves both), while the pitch plant's sign is the
    /// roll plant's negated (K_ψx = −K_ψy).
    fn update(&mut self, x: &StateVector, r: &Reference) -> Vector3<f64> {
        let x_ref = self.reference_filter_x.step(r.state[0]);
        let y_ref = self.reference_filter_y.step(r.state[1]);
        let mut u_x = self.position_x.step(x_ref - x[0]);
        let mut u_y = self.position_y.step(y_ref - x[1]);
        if let Some(i) = &mut self.integral {
            u_x += Integral::step(i.gain_per_tick, i.max_tilt_rad, &mut i.x, u_x);
            u_y += Integral::step(i.gain_per_tick, i.max_tilt_rad, &mut i.y, u_y);
        }
        let psi_y_ref = u_x + self.feedforward_x.step(r.accel_m_s2[0]) + r.state[3];
        let psi_x_ref = u_y + self.feedforward_y.step(r.accel_m_s2[1]) + r.state[2];
        Vector3::new(
            self.pitch.step(psi_x_ref - x[2]),
            self.roll.step(psi_y_ref - x[3]),
            self.yaw.step(r.state[4] - x[4]),
        )
    }

    fn reset(&mut self) {
        for s in [&mut self.pitch, &mut self.roll, &mut self.yaw] {
            s.reset();
        }
        if let Some(i) = &mut self.integral {
            i.x = 0.0;
            i.y = 0.0;
        }
        for s in [
            &mut self.position_x,
            &mut self.position_y,
            &mut self.feedforward_x,
            &mut self.feedforward_y,
            &mut self.reference_filter_x,
            &mut self.reference_filter_y,
        ] {
            s.reset();
        }
    }
}
