//! The one-step predictor of the sampled model: a steady-state Kalman
//! predictor (its gain from bbr's own DARE solver on the dual problem), run
//! over a log's samples with the logged commands as the input. Its
//! innovations are the prediction errors the fit minimizes.

use crate::data::Sample;
use crate::error::IdentifyError;
use crate::model::{NX, NY, Sampled};
use bbr_core::riccati::solve_dare;
use nalgebra::{DMatrix, SMatrix, SVector, Vector3};

/// Diagonal noise intensities of the predictor's model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Noise {
    /// Process noise per sample on each state.
    pub q: SVector<f64, NX>,
    /// Measurement noise on each output.
    pub r: SVector<f64, NY>,
}

impl Noise {
    /// A start: process noise that lets the velocities and biases move a
    /// little (model error, the gyro's bias walk), measurement noise of an
    /// MPU-6050-class IMU with vibration and of a motor encoder's rate.
    pub fn start() -> Self {
        let mut q = SVector::<f64, NX>::zeros();
        for i in 0..2 {
            q[i] = 1e-10;
        }
        for i in 2..7 {
            q[i] = 1e-7;
        }
        for i in 7..10 {
            q[i] = 1e-11;
        }
        let mut r = SVector::<f64, NY>::zeros();
        for i in 0..3 {
            r[i] = 0.02f64.powi(2);
        }
        for i in 3..6 {
            r[i] = 0.05f64.powi(2);
        }
        for i in 6..8 {
            r[i] = 0.1f64.powi(2);
        }
        Self { q, r }
    }
}

/// The model with its predictor gain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Predictor {
    /// The sampled model.
    pub model: Sampled,
    /// ẑ_{k+1} = Φ ẑ_k + Γ τ_k + K ε_k.
    pub gain: SMatrix<f64, NX, NY>,
}

impl Predictor {
    /// The predictor of `model` under `noise`.
    pub fn new(model: Sampled, noise: &Noise) -> Result<Self, IdentifyError> {
        let phi_t = DMatrix::from_iterator(NX, NX, model.phi.transpose().iter().copied());
        let c_t = DMatrix::from_iterator(NX, NY, model.c.transpose().iter().copied());
        let q = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
            NX,
            noise.q.iter().copied(),
        ));
        let r = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
            NY,
            noise.r.iter().copied(),
        ));
        let sol = solve_dare(&phi_t, &c_t, &q, &r)
            .map_err(|e| IdentifyError::Model(format!("the predictor's Riccati equation: {e}")))?;
        let p = SMatrix::<f64, NX, NX>::from_iterator(sol.p.iter().copied());
        let s = model.c * p * model.c.transpose() + SMatrix::<f64, NY, NY>::from_diagonal(&noise.r);
        let s_inv = s
            .try_inverse()
            .ok_or_else(|| IdentifyError::Model("the innovation covariance is singular".into()))?;
        let gain = model.phi * p * model.c.transpose() * s_inv;
        Ok(Self { model, gain })
    }
}

/// The measured outputs y_{k+1} of the samples k, k+1 (see [`crate::model`]).
pub fn measured(prev: &Sample, next: &Sample, rate_hz: f64) -> SVector<f64, NY> {
    let mut y = SVector::<f64, NY>::zeros();
    y.fixed_rows_mut::<3>(0).copy_from(&next.gyro_rad_s);
    let w: Vector3<f64> = (next.wheel_angle_rad - prev.wheel_angle_rad) * rate_hz;
    y.fixed_rows_mut::<3>(3).copy_from(&w);
    y[6] = next.accel_m_s2[0];
    y[7] = next.accel_m_s2[1];
    y
}

/// The command delay: τ_k = (1 − a) c_{k−d} + a c_{k−d−1} for a delay of
/// d + a samples (linear interpolation between the samples).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Delay {
    /// Whole samples d.
    pub whole: usize,
    /// The fraction a in \[0, 1).
    pub frac: f64,
}

impl Delay {
    /// The delay of `samples` (≥ 0).
    pub fn of(samples: f64) -> Self {
        let s = samples.max(0.0);
        Self {
            whole: s.floor() as usize,
            frac: s - s.floor(),
        }
    }

    /// In samples.
    pub fn samples(&self) -> f64 {
        self.whole as f64 + self.frac
    }

    /// The first sample whose input is known.
    pub fn first(&self) -> usize {
        self.whole + 1
    }

    /// The torque commanded over sample `k` (k ≥ [`Self::first`]).
    pub fn input(&self, samples: &[Sample], k: usize) -> Vector3<f64> {
        let a = samples[k - self.whole].command_nm;
        let b = samples[k - self.whole - 1].command_nm;
        a * (1.0 - self.frac) + b * self.frac
    }
}

/// The predictor's start: the daemon's estimate in `s`, and the gyro's
/// bias `bias_rad_s`.
fn start_state(s: &Sample, bias_rad_s: &Vector3<f64>) -> SVector<f64, NX> {
    let e = &s.estimate;
    let mut z = SVector::<f64, NX>::zeros();
    for (i, &j) in crate::model::DYNAMIC_STATES.iter().enumerate() {
        z[i] = e[j];
    }
    z.fixed_rows_mut::<3>(7).copy_from(bias_rad_s);
    z
}

/// The gyro's bias over `samples` as the predictor settles on it: the mean
/// of its bias states over the run's second half, started from zero. The
/// bias is slow to observe (the steady-state gain on it is small), so a
/// run started from zero would carry the wrong bias for many seconds; the
/// fit starts each run from this instead.
pub fn settled_bias(
    predictor: &Predictor,
    samples: &[Sample],
    delay: Delay,
    rate_hz: f64,
) -> Vector3<f64> {
    let half = samples.len() / 2;
    let mut sum = Vector3::zeros();
    let mut n = 0usize;
    run(
        predictor,
        samples,
        delay,
        rate_hz,
        &Vector3::zeros(),
        |k, _, z| {
            if k >= half {
                sum += z.fixed_rows::<3>(7).into_owned();
                n += 1;
            }
        },
    );
    if n == 0 {
        Vector3::zeros()
    } else {
        sum / n as f64
    }
}

/// Runs the predictor over `samples` with the commands delayed by `delay`,
/// the gyro's bias started at `bias_rad_s`; calls `on_step(k, ε_k, ẑ_k before the update)` for each sample k from
/// which y_{k+1} is predicted.
pub fn run(
    predictor: &Predictor,
    samples: &[Sample],
    delay: Delay,
    rate_hz: f64,
    bias_rad_s: &Vector3<f64>,
    mut on_step: impl FnMut(usize, &SVector<f64, NY>, &SVector<f64, NX>),
) {
    let first = delay.first();
    if samples.len() < first + 2 {
        return;
    }
    let m = &predictor.model;
    let mut z = start_state(&samples[first], bias_rad_s);
    for k in first..samples.len() - 1 {
        let tau = delay.input(samples, k);
        let y = measured(&samples[k], &samples[k + 1], rate_hz);
        let eps = y - (m.c * z + m.d * tau + m.y0);
        on_step(k, &eps, &z);
        z = m.phi * z + m.gamma * tau + predictor.gain * eps;
    }
}

/// The open-loop prediction `horizon` samples ahead from the predictor's
/// state ẑ_k: ŷ_{k+horizon}, with the logged commands as the input.
pub fn predict_ahead(
    predictor: &Predictor,
    samples: &[Sample],
    delay: Delay,
    k: usize,
    z: &SVector<f64, NX>,
    horizon: usize,
) -> Option<SVector<f64, NY>> {
    let m = &predictor.model;
    if horizon == 0 || k + horizon >= samples.len() || k < delay.first() {
        return None;
    }
    let mut z = *z;
    for j in 0..horizon - 1 {
        let tau = delay.input(samples, k + j);
        z = m.phi * z + m.gamma * tau;
    }
    let tau = delay.input(samples, k + horizon - 1);
    Some(m.c * z + m.d * tau + m.y0)
}
