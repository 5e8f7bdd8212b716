//! The loops as they run (issue 14): the discrete controller at the loop
//! rate, the plant seen through a zero-order hold, the computation delay,
//! the gyro average of the tick and the torque FIR when enabled, and the
//! estimator the controllers read (the thesis's complementary filter, the
//! odometry's differenced velocity, the integrated yaw rate).
//!
//! One loop is one plane of the plant, `(p, ψ, ṗ, ψ̇)` or the yaw rate,
//! driven by a scalar torque, and a discrete controller block that reads
//! the raw measurements of a tick and gives two signals: the torque it
//! commands and the signal at which the loop is broken (the torque itself,
//! or for the position loop the tilt reference). The whole is assembled
//! into one discrete state space `z' = A z + B v`, `out = C z` whose input
//! `v` is the broken signal as used and whose output is the same signal as
//! computed; the return ratio is `L(z) = −C (zI − A)⁻¹ B` and the running
//! loop closes `v = out`.
//!
//! The state holds, per tick k: the plant's state at the tick before,
//! `x(k−1)`, and the torque held over the last interval, `u(k−1)` (from
//! them the plant's state at any instant of the last interval follows
//! exactly: `x(kT − τ) = Φ(T − τ) x(k−1) + Γ(T − τ) u(k−1)`, which is how
//! the averaged gyro samples enter); the torques commanded in the last
//! `delay + taps − 1` ticks (the delay and the FIR's memory); and the
//! controller block's own state.
//!
//! Margins come from the frequency response on `(0, Nyquist]` and the
//! closed loop's stability from the eigenvalues of `A + g B C`. What is not
//! modelled: the Kalman filter's dynamics (the loops are those of the
//! complementary estimator), the accelerometer's own acceleration (taken
//! as compensated, unless the plant and the block are given an
//! [`AccelerometerModel`]: `bbr analyze delay-margin` does, the
//! requirement check does not), the motor driver's current-loop lag
//! (0.5 ms in the simulator's `thesis` profile: 2° at 11 Hz), noise and
//! saturation. A transport delay beyond the computation delay
//! (`Implementation::extra_delay_s`) is in the loop exactly: its whole
//! ticks in the register, its fraction of a tick delaying each torque's
//! start within its interval.

use bbr_core::lti::discretize::zoh;
use bbr_core::lti::ss::DiscreteStateSpace;
use nalgebra::{Complex, DMatrix, DVector};
use std::f64::consts::PI;

/// How the loop runs on the robot: what the implemented loop adds to the
/// designed one.
#[derive(Debug, Clone, PartialEq)]
pub struct Implementation {
    /// The loop's period \[s\].
    pub dt_s: f64,
    /// Ticks from the sample to the torque reaching the wheels
    /// (`[controller] computation_delay_ticks`).
    pub delay_ticks: usize,
    /// The gyro's samples averaged over a tick, if the loop averages them.
    pub gyro_average: Option<GyroAverage>,
    /// The torque FIR's taps, if enabled (newest sample first).
    pub torque_fir: Option<Vec<f64>>,
    /// The complementary filter's γ (Eq. 5.1).
    pub gamma: f64,
    /// A transport delay of the torque beyond `delay_ticks` \[s\] (any
    /// length: its whole ticks join the delay's register, its fraction of a
    /// tick delays each torque's start within the interval), to find the
    /// delay at which the closed loop turns unstable from the loop itself.
    pub extra_delay_s: f64,
}

/// The gyro's own samples within a tick, averaged (Sec. 5.1.2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GyroAverage {
    /// The gyro's sample rate \[Hz\].
    pub raw_rate_hz: f64,
    /// How many of its samples a tick averages (the newest at the tick).
    pub samples: usize,
}

impl Implementation {
    /// A short description for reports: `200 Hz, 1 tick delay, gyro mean
    /// of 4 at 760 Hz, γ 0.99, no FIR`.
    pub fn describe(&self) -> String {
        let gyro = self
            .gyro_average
            .map_or("gyro sampled at the tick".to_string(), |g| {
                format!("gyro mean of {} at {:.0} Hz", g.samples, g.raw_rate_hz)
            });
        let fir = match &self.torque_fir {
            Some(t) => format!("{}-tap torque FIR", t.len()),
            None => "no FIR".to_string(),
        };
        format!(
            "{:.0} Hz, {} tick{} delay, {gyro}, γ {}, {fir}",
            1.0 / self.dt_s,
            self.delay_ticks,
            if self.delay_ticks == 1 { "" } else { "s" },
            self.gamma
        )
    }
}

/// Why an implemented loop could not be formed.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum ImplementedError {
    /// A setting is out of range.
    #[error("{field} = {value}: {reason}")]
    Setting {
        /// Which setting.
        field: &'static str,
        /// Its value.
        value: f64,
        /// Why it is refused.
        reason: &'static str,
    },
    /// The plant could not be discretized.
    #[error("the zero-order hold failed: {0}")]
    Discretize(String),
    /// The controller block refers to signals that do not match the plant.
    #[error("the controller block has {got} inputs, the plant gives {want} measurements and v")]
    Shape {
        /// The block's inputs.
        got: usize,
        /// The measurements and v.
        want: usize,
    },
}

/// One measured channel of the plant: a state read at the tick, or the
/// average of the gyro's samples over the tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Measured {
    /// The state `index` at the tick (odometry's position, the
    /// accelerometer's tilt).
    AtTick(usize),
    /// The rate state `index` as the gyro gives it (averaged if the
    /// implementation averages).
    Gyro(usize),
    /// The accelerometer's tilt of the tilt state `tilt`, with the IMU's
    /// own acceleration in it: `(1 − per_tilt) ψ − per_torque w`, `w` the
    /// torque acting at the tick (the specific force's tilt is
    /// ψ − a_imu/g, a_imu = p̈ + h ψ̈ = (c + h a) ψ + (d + h b) w on a plane;
    /// see [`AccelerometerModel`]).
    Accelerometer {
        /// The tilt state.
        tilt: usize,
        /// (c + h a)/g.
        per_tilt: f64,
        /// (d + h b)/g \[rad/(N m)\].
        per_torque: f64,
    },
}

/// The accelerometer as the robot has it, for a loop that models its
/// reading instead of taking it as compensated: the IMU `imu_height_m`
/// above the ball's centre on the body's axis, and the estimator's `model`
/// compensation (`[controller] accel_compensation = "model"`: it subtracts
/// the acceleration the linear model predicts from the last estimate and
/// the torque it commanded, so a torque that reaches the wheels later than
/// commanded is subtracted before it acts).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AccelerometerModel {
    /// The IMU's height above the ball's centre \[m\].
    pub imu_height_m: f64,
    /// Gravity \[m/s²\].
    pub g_m_s2: f64,
    /// Whether the estimator compensates the reading with the model
    /// (`model`, and `blend`, whose correction is a 0.5 Hz low-pass of it)
    /// or not at all (`none`).
    pub model_compensated: bool,
    /// The ticks by which the estimator believes a command reaches the
    /// wheels late (its torque history: the sensor profile's
    /// `motor.delay_samples`).
    pub compensation_delay_ticks: usize,
}

impl AccelerometerModel {
    /// `(per_tilt, per_torque)` on `plane`: (c + h a)/g and (d + h b)/g.
    pub fn coefficients(&self, plane: &super::plane::Plane) -> (f64, f64) {
        let h = self.imu_height_m;
        (
            (plane.c + h * plane.a) / self.g_m_s2,
            (plane.d + h * plane.b) / self.g_m_s2,
        )
    }
}

/// A continuous plant driven by one torque.
#[derive(Debug, Clone, PartialEq)]
pub struct Plant {
    /// ẋ = a x + b u.
    pub a: DMatrix<f64>,
    /// The torque's column.
    pub b: DVector<f64>,
    /// What a tick measures, in the controller block's input order.
    pub measured: Vec<Measured>,
}

impl Plant {
    /// One vertical plane `(p, ψ, ṗ, ψ̇)`: ψ̈ = a ψ + b τ, p̈ = c ψ + d τ;
    /// measured: p (odometry), ψ (accelerometer tilt), ψ̇ (gyro).
    pub fn plane(p: super::plane::Plane) -> Self {
        let mut a = DMatrix::zeros(4, 4);
        a[(0, 2)] = 1.0;
        a[(1, 3)] = 1.0;
        a[(2, 1)] = p.c;
        a[(3, 1)] = p.a;
        Self {
            a,
            b: DVector::from_vec(vec![0.0, 0.0, p.d, p.b]),
            measured: vec![Measured::AtTick(0), Measured::AtTick(1), Measured::Gyro(3)],
        }
    }

    /// The tilt of one plane alone `(ψ, ψ̇)`, ψ̈ = a ψ + b τ, for a loop
    /// that does not read the position (the SISO attitude loops: the
    /// ball's position would be a double integrator nothing measures);
    /// measured: ψ (accelerometer tilt), ψ̇ (gyro).
    pub fn tilt(p: super::plane::Plane) -> Self {
        let mut a = DMatrix::zeros(2, 2);
        a[(0, 1)] = 1.0;
        a[(1, 0)] = p.a;
        Self {
            a,
            b: DVector::from_vec(vec![0.0, p.b]),
            measured: vec![Measured::AtTick(0), Measured::Gyro(1)],
        }
    }

    /// The plant with its accelerometer's tilt (the measured channel that
    /// reads the tilt state `tilt` at the tick) carrying the IMU's own
    /// acceleration (see [`AccelerometerModel`]).
    pub fn with_accelerometer(
        mut self,
        tilt: usize,
        plane: &super::plane::Plane,
        model: &AccelerometerModel,
    ) -> Self {
        let (per_tilt, per_torque) = model.coefficients(plane);
        for m in &mut self.measured {
            if *m == Measured::AtTick(tilt) {
                *m = Measured::Accelerometer {
                    tilt,
                    per_tilt,
                    per_torque,
                };
            }
        }
        self
    }

    /// Yaw: ψ̈z = g τz, the rate ψ̇z the state (the gyro measures it; the
    /// yaw angle is the estimator's integral of it, a state of the
    /// controller block: the plant's own angle would be an integrator that
    /// nothing measures, an eigenvalue at z = 1 outside the loop).
    pub fn yaw(g: f64) -> Self {
        Self {
            a: DMatrix::zeros(1, 1),
            b: DVector::from_vec(vec![g]),
            measured: vec![Measured::Gyro(0)],
        }
    }
}

/// A discrete block with inputs `[measurements…, v]` and outputs
/// `[torque commanded, signal at the break]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Block {
    /// State matrix.
    pub a: DMatrix<f64>,
    /// Input matrix (states × inputs).
    pub b: DMatrix<f64>,
    /// Output matrix (2 × states).
    pub c: DMatrix<f64>,
    /// Feedthrough (2 × inputs); the break's row must not read `v`.
    pub d: DMatrix<f64>,
}

impl Block {
    fn zeros(states: usize, inputs: usize) -> Self {
        Self {
            a: DMatrix::zeros(states, states),
            b: DMatrix::zeros(states, inputs),
            c: DMatrix::zeros(2, states),
            d: DMatrix::zeros(2, inputs),
        }
    }

    /// The complementary filter in state 0: ψ̂ = γ ψ̂₋ + (1 − γ) ψ_acc + γ T ω
    /// (inputs `acc` and `rate`), its state ψ̂₋' = ψ̂. Returns ψ̂'s
    /// coefficients (of ψ̂₋, of ψ_acc, of ω).
    fn complementary_tilt(
        &mut self,
        imp: &Implementation,
        acc: usize,
        rate: usize,
    ) -> (f64, f64, f64) {
        let k = (imp.gamma, 1.0 - imp.gamma, imp.gamma * imp.dt_s);
        self.a[(0, 0)] = k.0;
        self.b[(0, acc)] = k.1;
        self.b[(0, rate)] = k.2;
        k
    }

    /// A state feedback on one plane, broken at the torque: the torque
    /// `−(k_p p + k_ψ ψ̂ + k_v v̂ + k_ω ω)` with ψ̂ from the complementary
    /// filter and v̂ = (p − p₋)/T (the odometry's differenced velocity).
    /// `k` = (k_p, k_ψ, k_v, k_ω). States: ψ̂₋, p₋. Inputs: p, ψ_acc, ω, v.
    pub fn plane_state_feedback(k: [f64; 4], imp: &Implementation) -> Self {
        let t = imp.dt_s;
        let [kp, kpsi, kv, kw] = k;
        let mut m = Self::zeros(2, 4);
        // ψ̂₋' = ψ̂, p₋' = p.
        let (g_prev, g_acc, g_rate) = m.complementary_tilt(imp, 1, 2);
        m.b[(1, 0)] = 1.0;
        // The torque as used is v.
        m.d[(0, 3)] = 1.0;
        // The torque as computed.
        m.c[(1, 0)] = -kpsi * g_prev;
        m.c[(1, 1)] = kv / t;
        m.d[(1, 0)] = -(kp + kv / t);
        m.d[(1, 1)] = -kpsi * g_acc;
        m.d[(1, 2)] = -(kpsi * g_rate + kw);
        m
    }

    /// A state feedback on yaw, broken at the torque: `−(k_ψ ψ̂z + k_ω ω)`
    /// with ψ̂z = ψ̂z₋ + T ω (the integrated rate). States: ψ̂z₋. Inputs: ω, v.
    pub fn yaw_state_feedback(k_psi: f64, k_rate: f64, imp: &Implementation) -> Self {
        let t = imp.dt_s;
        let mut m = Self::zeros(1, 2);
        m.a[(0, 0)] = 1.0;
        m.b[(0, 0)] = t;
        m.d[(0, 1)] = 1.0;
        m.c[(1, 0)] = -k_psi;
        m.d[(1, 0)] = -(k_psi * t + k_rate);
        m
    }

    /// A discrete compensator on the tilt error −ψ̂ (reference 0), broken at
    /// the torque, on [`Plant::tilt`]. States: ψ̂₋, then the compensator's.
    /// Inputs: ψ_acc, ω, v.
    pub fn plane_tilt_compensator<const N: usize>(
        lead: &DiscreteStateSpace<N>,
        imp: &Implementation,
    ) -> Self {
        let mut m = Self::zeros(1 + N, 3);
        let (g_prev, g_acc, g_rate) = m.complementary_tilt(imp, 0, 1);
        // e = −ψ̂ = −(g_prev ψ̂₋ + g_acc ψ_acc + g_rate ω).
        for i in 0..N {
            for j in 0..N {
                m.a[(1 + i, 1 + j)] = lead.a()[(i, j)];
            }
            m.a[(1 + i, 0)] = -lead.b()[i] * g_prev;
            m.b[(1 + i, 0)] = -lead.b()[i] * g_acc;
            m.b[(1 + i, 1)] = -lead.b()[i] * g_rate;
        }
        m.d[(0, 2)] = 1.0;
        for j in 0..N {
            m.c[(1, 1 + j)] = lead.c()[j];
        }
        m.c[(1, 0)] = -lead.d() * g_prev;
        m.d[(1, 0)] = -lead.d() * g_acc;
        m.d[(1, 1)] = -lead.d() * g_rate;
        m
    }

    /// A discrete compensator on the yaw error −ψ̂z, broken at the torque.
    /// States: ψ̂z₋, then the compensator's. Inputs: ω, v.
    pub fn yaw_compensator<const N: usize>(
        lead: &DiscreteStateSpace<N>,
        imp: &Implementation,
    ) -> Self {
        let t = imp.dt_s;
        let mut m = Self::zeros(1 + N, 2);
        // ψ̂z = ψ̂z₋ + T ω, e = −ψ̂z.
        m.a[(0, 0)] = 1.0;
        m.b[(0, 0)] = t;
        for i in 0..N {
            for j in 0..N {
                m.a[(1 + i, 1 + j)] = lead.a()[(i, j)];
            }
            m.a[(1 + i, 0)] = -lead.b()[i];
            m.b[(1 + i, 0)] = -lead.b()[i] * t;
        }
        m.d[(0, 1)] = 1.0;
        for j in 0..N {
            m.c[(1, 1 + j)] = lead.c()[j];
        }
        m.c[(1, 0)] = -lead.d();
        m.d[(1, 0)] = -lead.d() * t;
        m
    }

    /// The SISO cascade on one plane broken at the tilt reference: the
    /// position controller on −p gives the tilt reference (out), the tilt
    /// compensator acts on v − ψ̂ and gives the torque. States: ψ̂₋, the
    /// compensator's, the position controller's. Inputs: p, ψ_acc, ω, v.
    pub fn plane_cascade<const N: usize, const P: usize>(
        lead: &DiscreteStateSpace<N>,
        position: &DiscreteStateSpace<P>,
        imp: &Implementation,
    ) -> Self {
        let (il, ip) = (1, 1 + N);
        let mut m = Self::zeros(1 + N + P, 4);
        let (g_prev, g_acc, g_rate) = m.complementary_tilt(imp, 1, 2);
        // The compensator on e = v − ψ̂.
        for i in 0..N {
            for j in 0..N {
                m.a[(il + i, il + j)] = lead.a()[(i, j)];
            }
            let bi = lead.b()[i];
            m.a[(il + i, 0)] = -bi * g_prev;
            m.b[(il + i, 1)] = -bi * g_acc;
            m.b[(il + i, 2)] = -bi * g_rate;
            m.b[(il + i, 3)] = bi;
        }
        for j in 0..N {
            m.c[(0, il + j)] = lead.c()[j];
        }
        m.c[(0, 0)] = -lead.d() * g_prev;
        m.d[(0, 1)] = -lead.d() * g_acc;
        m.d[(0, 2)] = -lead.d() * g_rate;
        m.d[(0, 3)] = lead.d();
        // The position controller on −p.
        for i in 0..P {
            for j in 0..P {
                m.a[(ip + i, ip + j)] = position.a()[(i, j)];
            }
            m.b[(ip + i, 0)] = -position.b()[i];
        }
        for j in 0..P {
            m.c[(1, ip + j)] = position.c()[j];
        }
        m.d[(1, 0)] = -position.d();
        m
    }
}

impl Block {
    /// The block with the estimator's `model` compensation of the
    /// accelerometer on its input `acc`: the tilt it reads is
    /// `ψ_acc + per_tilt ψ̂₋ + per_torque τ_e`, ψ̂₋ the last estimate (state
    /// 0) and τ_e the torque it computed `1 + delay_ticks` ticks before
    /// (states of its own, added last: the estimator's torque history,
    /// `[sensors] motor.delay_samples` long): the compensation knows the
    /// torque as commanded, not as it reaches the wheels.
    pub fn with_model_compensation(
        &self,
        acc: usize,
        per_tilt: f64,
        per_torque: f64,
        delay_ticks: usize,
    ) -> Self {
        let (ns, ni) = (self.a.nrows(), self.b.ncols());
        let chain = delay_ticks + 1;
        let (q0, qe) = (ns, ns + delay_ticks);
        let mut out = Self::zeros(ns + chain, ni);
        out.a.view_mut((0, 0), (ns, ns)).copy_from(&self.a);
        out.b.view_mut((0, 0), (ns, ni)).copy_from(&self.b);
        out.c.view_mut((0, 0), (2, ns)).copy_from(&self.c);
        out.d.copy_from(&self.d);
        for r in 0..ns {
            out.a[(r, 0)] += self.b[(r, acc)] * per_tilt;
            out.a[(r, qe)] += self.b[(r, acc)] * per_torque;
        }
        for o in 0..2 {
            out.c[(o, 0)] += self.d[(o, acc)] * per_tilt;
            out.c[(o, qe)] += self.d[(o, acc)] * per_torque;
        }
        // τ₀' = the torque as computed (the break's row 1), τᵢ' = τᵢ₋₁.
        for j in 0..ns + chain {
            out.a[(q0, j)] = out.c[(1, j)];
        }
        for j in 0..ni {
            out.b[(q0, j)] = out.d[(1, j)];
        }
        for i in 1..chain {
            out.a[(q0 + i, q0 + i - 1)] = 1.0;
        }
        out
    }

    /// The SISO cascade on one plane broken at the torque: the position
    /// controller's tilt reference fed to the tilt compensator inside the
    /// block ([`Block::plane_cascade`] with its break closed), the torque
    /// as used is `v`, the torque as computed is the break's signal. What a
    /// delay of the torques meets: both loops at once. Inputs: p, ψ_acc, ω,
    /// v.
    pub fn plane_cascade_at_torque<const N: usize, const P: usize>(
        lead: &DiscreteStateSpace<N>,
        position: &DiscreteStateSpace<P>,
        imp: &Implementation,
    ) -> Self {
        let m = Self::plane_cascade(lead, position, imp);
        let (ns, ni) = (m.a.nrows(), m.b.ncols());
        let v = ni - 1;
        let b_v = m.b.column(v).into_owned();
        let c_r = m.c.row(1).into_owned();
        let d_r = m.d.row(1).into_owned();
        let mut out = Self::zeros(ns, ni);
        // v := r = C_r x + D_r u (r does not read v).
        out.a = &m.a + &b_v * &c_r;
        for j in 0..v {
            for i in 0..ns {
                out.b[(i, j)] = m.b[(i, j)] + b_v[i] * d_r[j];
            }
        }
        // The torque as used.
        out.d[(0, v)] = 1.0;
        // The torque as computed, with the reference inside.
        let dv = m.d[(0, v)];
        for i in 0..ns {
            out.c[(1, i)] = m.c[(0, i)] + dv * c_r[i];
        }
        for j in 0..v {
            out.d[(1, j)] = m.d[(0, j)] + dv * d_r[j];
        }
        out
    }
}

/// An implemented loop: `z' = A z + B v`, `out = C z`, return ratio
/// `L = −C (zI − A)⁻¹ B`.
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteLoop {
    /// State matrix.
    pub a: DMatrix<f64>,
    /// The broken signal's column.
    pub b: DVector<f64>,
    /// The broken signal as computed, a row over the state.
    pub c: DMatrix<f64>,
    /// How noise on each measured channel (in the plant's `measured`
    /// order) enters the state: `z' = A z + B v + B_n n`.
    pub b_noise: DMatrix<f64>,
    /// How it enters the broken signal as computed: `out = C z + D_n n`.
    pub d_noise: DMatrix<f64>,
    /// The state that holds the torque acting on the plant over the last
    /// interval (after the delay and the FIR).
    pub applied_torque_state: usize,
    /// The measured channel that is the gyro, if the plant has one.
    pub gyro_channel: Option<usize>,
    /// The period \[s\].
    pub dt_s: f64,
}

/// The plant's state at an instant of a tick's interval: (Φ, the share of
/// the torque of the interval before, the share of the interval's own).
type IntervalShares = (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>);

/// Assembles the implemented loop of `plant` and `block` (see the module's
/// documentation).
pub fn assemble(
    plant: &Plant,
    block: &Block,
    imp: &Implementation,
) -> Result<DiscreteLoop, ImplementedError> {
    let t = imp.dt_s;
    if !(t.is_finite() && t > 0.0) {
        return Err(ImplementedError::Setting {
            field: "dt_s",
            value: t,
            reason: "must be finite and positive",
        });
    }
    if !(imp.gamma > 0.0 && imp.gamma < 1.0) {
        return Err(ImplementedError::Setting {
            field: "gamma",
            value: imp.gamma,
            reason: "must lie in (0, 1)",
        });
    }
    let n = plant.a.nrows();
    let m = plant.measured.len();
    if block.b.ncols() != m + 1 || block.d.ncols() != m + 1 {
        return Err(ImplementedError::Shape {
            got: block.b.ncols(),
            want: m + 1,
        });
    }
    let extra = imp.extra_delay_s;
    if !(extra.is_finite() && (0.0..=10.0).contains(&extra)) {
        return Err(ImplementedError::Setting {
            field: "extra_delay_s",
            value: extra,
            reason: "must be finite and in [0, 10] s",
        });
    }
    // The extra delay's whole ticks join the register; its fraction f of
    // a tick delays each torque's start within its interval: over
    // [(k−1)T, kT) the plant sees w₋ (the torque before) for f, then w.
    let whole_ticks = (extra / t).floor();
    let mut frac = extra - whole_ticks * t;
    if frac < 1e-9 * t {
        frac = 0.0;
    }
    let whole_ticks = whole_ticks as usize;
    let bmat = DMatrix::from_column_slice(n, 1, plant.b.as_slice());
    let hold = |tau: f64| {
        if tau <= 0.0 {
            return Ok((DMatrix::identity(n, n), DMatrix::zeros(n, 1)));
        }
        zoh(&plant.a, &bmat, tau).map_err(|e| ImplementedError::Discretize(e.to_string()))
    };
    // x at time te into the interval: Φ(te) s + (w₋'s share) w₋ + (w's) w.
    let at = |te: f64| -> Result<IntervalShares, ImplementedError> {
        let (p, _) = hold(te)?;
        if te <= frac {
            let (_, gm) = hold(te)?;
            return Ok((p, gm, DMatrix::zeros(n, 1)));
        }
        let (pf, _) = hold(te - frac)?;
        let (_, gf) = hold(frac)?;
        let (_, g) = hold(te - frac)?;
        Ok((p, &pf * gf, g))
    };
    let (phi, gam_prev, gam) = at(t)?;
    // The raw measurements y = Ys s + Yw w + Ywm w₋.
    let mut ys = DMatrix::<f64>::zeros(m, n);
    let mut yw = DVector::<f64>::zeros(m);
    let mut ywm = DVector::<f64>::zeros(m);
    for (row, what) in plant.measured.iter().enumerate() {
        // The accelerometer: (1 − per_tilt) ψ(k) − per_torque w.
        let (scale, per_w) = match *what {
            Measured::Accelerometer {
                per_tilt,
                per_torque,
                ..
            } => (1.0 - per_tilt, -per_torque),
            _ => (1.0, 0.0),
        };
        let (index, offsets): (usize, Vec<f64>) = match (*what, imp.gyro_average) {
            (Measured::AtTick(i), _)
            | (Measured::Gyro(i), None)
            | (Measured::Accelerometer { tilt: i, .. }, _) => (i, vec![0.0]),
            (Measured::Gyro(i), Some(g)) => {
                if !(g.raw_rate_hz.is_finite() && g.raw_rate_hz > 0.0)
                    || g.samples == 0
                    || (g.samples - 1) as f64 / g.raw_rate_hz >= t
                {
                    return Err(ImplementedError::Setting {
                        field: "gyro_average",
                        value: g.samples as f64,
                        reason: "its samples must be at least one and span less than a tick",
                    });
                }
                (
                    i,
                    (0..g.samples).map(|k| k as f64 / g.raw_rate_hz).collect(),
                )
            }
        };
        let share = 1.0 / offsets.len() as f64;
        for tau in offsets {
            let (p, qm, q) = at(t - tau)?;
            for j in 0..n {
                ys[(row, j)] += scale * share * p[(index, j)];
            }
            yw[row] += scale * share * q[(index, 0)];
            ywm[row] += scale * share * qm[(index, 0)];
        }
        // The torque acting at the tick: w (f is under a tick).
        yw[row] += per_w;
    }
    let taps = imp.torque_fir.clone().unwrap_or_else(|| vec![1.0]);
    if taps.is_empty() || taps.iter().any(|h| !h.is_finite()) {
        return Err(ImplementedError::Setting {
            field: "torque_fir",
            value: taps.len() as f64,
            reason: "needs at least one finite tap",
        });
    }
    let d = imp.delay_ticks + whole_ticks;
    let r = d + taps.len() - 1;
    let nc = block.a.nrows();
    // w₋, the torque of the interval before, is a state only with a
    // fraction of a tick of delay.
    let nwm = usize::from(frac > 0.0);
    let (is, iw, iwm, ir) = (0, n, n + 1, n + 1 + nwm);
    let ie = ir + r;
    let size = ie + nc;
    // The torque commanded: τ = Tz z + Tv v.
    let dy_tau = block.d.view((0, 0), (1, m));
    let mut tz = DMatrix::<f64>::zeros(1, size);
    tz.view_mut((0, is), (1, n)).copy_from(&(dy_tau * &ys));
    tz[(0, iw)] = (dy_tau * &yw)[(0, 0)];
    if nwm == 1 {
        tz[(0, iwm)] = (dy_tau * &ywm)[(0, 0)];
    }
    tz.view_mut((0, ie), (1, nc))
        .copy_from(&block.c.view((0, 0), (1, nc)));
    let tv = block.d[(0, m)];
    let mut a = DMatrix::<f64>::zeros(size, size);
    let mut b = DVector::<f64>::zeros(size);
    // Measurement noise n enters where the measurements do.
    let mut b_noise = DMatrix::<f64>::zeros(size, m);
    // s' = Φ s + Γ w (+ Γ₋ w₋ with a fraction of a tick of delay), w₋' = w.
    a.view_mut((is, is), (n, n)).copy_from(&phi);
    for i in 0..n {
        a[(is + i, iw)] = gam[(i, 0)];
        if nwm == 1 {
            a[(is + i, iwm)] = gam_prev[(i, 0)];
        }
    }
    if nwm == 1 {
        a[(iwm, iw)] = 1.0;
    }
    // w' = Σ h_i τ(k − d − i): τ(k − j) is τ itself for j = 0, else reg[j − 1].
    for (i, h) in taps.iter().enumerate() {
        let j = d + i;
        if j == 0 {
            for col in 0..size {
                a[(iw, col)] += h * tz[(0, col)];
            }
            b[iw] += h * tv;
            for ch in 0..m {
                b_noise[(iw, ch)] += h * dy_tau[(0, ch)];
            }
        } else {
            a[(iw, ir + j - 1)] += h;
        }
    }
    // reg' = [τ, reg₀, …].
    if r > 0 {
        for col in 0..size {
            a[(ir, col)] += tz[(0, col)];
        }
        b[ir] += tv;
        for ch in 0..m {
            b_noise[(ir, ch)] += dy_tau[(0, ch)];
        }
        for i in 1..r {
            a[(ir + i, ir + i - 1)] = 1.0;
        }
    }
    // e' = Ae e + Be_y y + Be_v v.
    let be_y = block.b.view((0, 0), (nc, m));
    a.view_mut((ie, is), (nc, n)).copy_from(&(be_y * &ys));
    b_noise.view_mut((ie, 0), (nc, m)).copy_from(&be_y);
    let bw = be_y * &yw;
    let bwm = be_y * &ywm;
    for i in 0..nc {
        a[(ie + i, iw)] = bw[i];
        if nwm == 1 {
            a[(ie + i, iwm)] = bwm[i];
        }
        b[ie + i] = block.b[(i, m)];
    }
    a.view_mut((ie, ie), (nc, nc)).copy_from(&block.a);
    // out = Co e + Do_y y.
    let do_y = block.d.view((1, 0), (1, m));
    let mut c = DMatrix::<f64>::zeros(1, size);
    c.view_mut((0, is), (1, n)).copy_from(&(do_y * &ys));
    c[(0, iw)] = (do_y * &yw)[(0, 0)];
    if nwm == 1 {
        c[(0, iwm)] = (do_y * &ywm)[(0, 0)];
    }
    c.view_mut((0, ie), (1, nc))
        .copy_from(&block.c.view((1, 0), (1, nc)));
    debug_assert!(block.d[(1, m)] == 0.0, "the break's output reads v");
    let d_noise = DMatrix::from_fn(1, m, |_, ch| do_y[(0, ch)]);
    Ok(DiscreteLoop {
        a,
        b,
        c,
        b_noise,
        d_noise,
        applied_torque_state: iw,
        gyro_channel: plant
            .measured
            .iter()
            .position(|w| matches!(w, Measured::Gyro(_))),
        dt_s: t,
    })
}

/// The margins of an implemented loop.
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteMargins {
    /// Every closed-loop eigenvalue inside the unit circle.
    pub closed_loop_stable: bool,
    /// The largest closed-loop eigenvalue's modulus.
    pub spectral_radius: f64,
    /// The smallest phase margin over the gain crossovers \[deg\]
    /// (`INFINITY` without a crossover).
    pub phase_margin_deg: f64,
    /// The crossover of that phase margin \[Hz\].
    pub crossover_hz: Option<f64>,
    /// The factor by which the loop gain may grow before the closed loop
    /// turns unstable (`INFINITY` if it never does; `None` if unstable).
    pub gain_increase: Option<f64>,
    /// The factor by which it may shrink, as a number above 1 (`INFINITY`
    /// if it never turns unstable; `None` if unstable).
    pub gain_decrease: Option<f64>,
    /// The phase crossover of the upward gain margin \[Hz\].
    pub gain_increase_hz: Option<f64>,
    /// The phase crossover of the downward gain margin \[Hz\].
    pub gain_decrease_hz: Option<f64>,
    /// `1 / max |1 + L|` over the frequencies up to Nyquist.
    pub modulus_margin: f64,
}

impl DiscreteMargins {
    /// The upward gain margin in dB.
    pub fn gain_increase_db(&self) -> Option<f64> {
        self.gain_increase.map(|g| 20.0 * g.log10())
    }

    /// The downward gain margin in dB.
    pub fn gain_decrease_db(&self) -> Option<f64> {
        self.gain_decrease.map(|g| 20.0 * g.log10())
    }
}

impl DiscreteLoop {
    /// The Nyquist frequency \[Hz\].
    pub fn nyquist_hz(&self) -> f64 {
        0.5 / self.dt_s
    }

    /// `L(e^{jωT})` at `f_hz`.
    pub fn response(&self, f_hz: f64) -> Complex<f64> {
        let n = self.a.nrows();
        let z = Complex::from_polar(1.0, 2.0 * PI * f_hz * self.dt_s);
        let m = DMatrix::<Complex<f64>>::from_fn(n, n, |i, j| {
            let d = if i == j { z } else { Complex::new(0.0, 0.0) };
            d - Complex::new(self.a[(i, j)], 0.0)
        });
        let rhs = DVector::<Complex<f64>>::from_fn(n, |i, _| Complex::new(self.b[i], 0.0));
        match m.lu().solve(&rhs) {
            Some(x) => {
                let mut s = Complex::new(0.0, 0.0);
                for i in 0..n {
                    s += x[i] * self.c[(0, i)];
                }
                -s
            }
            None => Complex::new(f64::INFINITY, 0.0),
        }
    }

    /// The largest eigenvalue modulus of the loop closed with the gain
    /// `gain` (`v = gain · out`).
    pub fn spectral_radius(&self, gain: f64) -> f64 {
        let acl = &self.a + &self.b * &self.c * gain;
        acl.complex_eigenvalues()
            .iter()
            .map(|l| l.norm())
            .fold(0.0, f64::max)
    }

    /// The RMS of the torque acting on the plant in the running loop
    /// (closed, `v = out`) when the measured channel `channel` carries white
    /// noise of unit RMS per tick: the torque-noise budget, N m per unit of
    /// that channel's noise (for the gyro, N m per rad/s). From the
    /// discrete Lyapunov equation `P = A_cl P A_clᵀ + b bᵀ`, solved by
    /// doubling. `None` if the closed loop is unstable or the channel does
    /// not exist.
    pub fn torque_noise_rms(&self, channel: usize) -> Option<f64> {
        if channel >= self.b_noise.ncols() || self.spectral_radius(1.0) >= 1.0 {
            return None;
        }
        let mut acl = &self.a + &self.b * &self.c;
        let bn = self.b_noise.column(channel) + &self.b * self.d_noise[(0, channel)];
        let mut p = &bn * bn.transpose();
        // P = Σ A^k b bᵀ A^kᵀ: after j doublings the first 2^j terms.
        for _ in 0..40 {
            let next = &p + &acl * &p * acl.transpose();
            acl = &acl * &acl;
            let done = (&next - &p).amax() <= 1e-15 * next.amax();
            p = next;
            if done {
                break;
            }
        }
        let i = self.applied_torque_state;
        let v = p[(i, i)];
        v.is_finite().then(|| v.max(0.0).sqrt())
    }

    /// [`Self::torque_noise_rms`] of the gyro's channel: N m of RMS torque
    /// per rad/s of white gyro noise on the tick.
    pub fn torque_noise_per_gyro(&self) -> Option<f64> {
        self.gyro_channel.and_then(|ch| self.torque_noise_rms(ch))
    }

    /// `max |S|` up to `f_hz` (S = 1/(1 + L)).
    pub fn max_sensitivity_up_to(&self, f_hz: f64) -> f64 {
        self.grid(f_hz.min(self.nyquist_hz()))
            .into_iter()
            .map(|f| 1.0 / (1.0 + self.response(f)).norm())
            .fold(0.0, f64::max)
    }

    /// The frequencies of the search: log-spaced from 1 mHz to Nyquist.
    fn grid(&self, top_hz: f64) -> Vec<f64> {
        const POINTS: usize = 3000;
        let (lo, hi) = (1e-3f64.ln(), top_hz.ln());
        (0..POINTS)
            .map(|i| (lo + (hi - lo) * i as f64 / (POINTS - 1) as f64).exp())
            .collect()
    }

    /// Bisection in ln f between two grid points where `g` changes sign.
    fn refine(&self, mut lo: f64, mut hi: f64, g: impl Fn(Complex<f64>) -> f64) -> f64 {
        let glo = g(self.response(lo)).signum();
        for _ in 0..60 {
            let mid = (lo * hi).sqrt();
            if g(self.response(mid)).signum() == glo {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        (lo * hi).sqrt()
    }

    /// The delay margin \[s\]: the smallest extra transport delay, added
    /// where the loop is broken, that turns the closed loop unstable: over
    /// every gain crossover f_k with phase margin φ_k, min φ_k / (2π f_k)
    /// (an extra delay τ turns the loop's phase by 2π f τ; at the crossovers
    /// the gain stays 1). `INFINITY` without a crossover; `None` when the
    /// loop is unstable already.
    pub fn delay_margin_s(&self) -> Option<f64> {
        if self.spectral_radius(1.0) >= 1.0 {
            return None;
        }
        let nyq = self.nyquist_hz();
        let grid = self.grid(nyq * (1.0 - 1e-9));
        let values: Vec<Complex<f64>> = grid.iter().map(|&f| self.response(f)).collect();
        let mut dm = f64::INFINITY;
        for k in 1..grid.len() {
            let (a, b) = (values[k - 1].norm() - 1.0, values[k].norm() - 1.0);
            if a.is_finite() && b.is_finite() && a.signum() != b.signum() {
                let f = self.refine(grid[k - 1], grid[k], |l| l.norm() - 1.0);
                // The phase margin in [0, 2π): a stable loop's crossovers
                // each lose it to a delay before turning unstable there.
                let margin = (PI + self.response(f).arg()).rem_euclid(2.0 * PI);
                dm = dm.min(margin / (2.0 * PI * f));
            }
        }
        Some(dm)
    }

    /// The margins: crossovers and phase crossovers on the grid, refined;
    /// stability from the eigenvalues.
    pub fn margins(&self) -> DiscreteMargins {
        let nyq = self.nyquist_hz();
        // Just below Nyquist: z = −1 itself is a real point of L.
        let grid = self.grid(nyq * (1.0 - 1e-9));
        let values: Vec<Complex<f64>> = grid.iter().map(|&f| self.response(f)).collect();
        let rho = self.spectral_radius(1.0);
        let stable = rho < 1.0;
        // Gain crossovers.
        let mut pm = f64::INFINITY;
        let mut pm_hz = None;
        for k in 1..grid.len() {
            let (a, b) = (values[k - 1].norm() - 1.0, values[k].norm() - 1.0);
            if a.is_finite() && b.is_finite() && a.signum() != b.signum() {
                let f = self.refine(grid[k - 1], grid[k], |l| l.norm() - 1.0);
                let l = self.response(f);
                let mut margin = 180.0 + l.arg().to_degrees();
                if margin > 180.0 {
                    margin -= 360.0;
                }
                if margin < pm {
                    pm = margin;
                    pm_hz = Some(f);
                }
            }
        }
        // Phase crossovers: L real and negative; the gain factors there
        // are where the closed loop can change stability.
        let mut candidates: Vec<(f64, f64)> = Vec::new();
        for k in 1..grid.len() {
            let (a, b) = (values[k - 1], values[k]);
            if a.im.signum() != b.im.signum() && a.re.is_finite() && b.re.is_finite() {
                let f = self.refine(grid[k - 1], grid[k], |l| l.im);
                let l = self.response(f);
                if l.re < 0.0 {
                    candidates.push((1.0 / l.norm(), f));
                }
            }
        }
        let at_nyquist = self.response(nyq);
        if at_nyquist.re < 0.0 && at_nyquist.re.is_finite() {
            candidates.push((1.0 / at_nyquist.norm(), nyq));
        }
        let (mut up, mut up_hz, mut down, mut down_hz) = (None, None, None, None);
        if stable {
            up = Some(f64::INFINITY);
            down = Some(f64::INFINITY);
            candidates.sort_by(|x, y| x.0.total_cmp(&y.0));
            if let Some(&(g, f)) = candidates
                .iter()
                .find(|(g, _)| *g > 1.0 && self.spectral_radius(g * (1.0 + 1e-6)) >= 1.0)
            {
                up = Some(g);
                up_hz = Some(f);
            }
            if let Some(&(g, f)) = candidates
                .iter()
                .rev()
                .find(|(g, _)| *g < 1.0 && self.spectral_radius(g * (1.0 - 1e-6)) >= 1.0)
            {
                down = Some(1.0 / g);
                down_hz = Some(f);
            }
        }
        let modulus = values
            .iter()
            .chain(std::iter::once(&at_nyquist))
            .map(|l| (1.0 + l).norm())
            .fold(f64::INFINITY, f64::min);
        DiscreteMargins {
            closed_loop_stable: stable,
            spectral_radius: rho,
            phase_margin_deg: pm,
            crossover_hz: pm_hz,
            gain_increase: up,
            gain_decrease: down,
            gain_increase_hz: up_hz,
            gain_decrease_hz: down_hz,
            modulus_margin: modulus,
        }
    }
}
