//! The grey-box model: the 3D model linearized upright (chapter 3, the
//! physical kinematics), sampled at the loop's rate, with the sensors as
//! the log records them.
//!
//! # State
//! The seven states the dynamics act on, z = (ψx, ψy, ẋS, ẏS, ψ̇x, ψ̇y,
//! ψ̇z) (the positions and the heading do not enter the linearized
//! dynamics, and no sensor measures them absolutely), and the gyro's three
//! biases as random walks: n = 10.
//!
//! # Input
//! τ_k = diag(s) c_{k−d}: the commanded wheel torques c (after the safety
//! state machine), delayed by d loop samples, scaled per wheel by s (the
//! torque scales), held over the sample (zero-order hold).
//!
//! # Outputs (8), as a tick's frame holds them
//! * gyro (3): the tick's reading (the mean of its raw samples, or the
//!   newest), ≈ the body rate at the fraction f of the tick where the
//!   samples sit on average, (1 − f) ω_k + f ω_{k+1}
//!   ([`gyro_sample_fraction`]), turned into the board's axes by the IMU's
//!   offset, plus the bias;
//! * (the viscous losses, when asked for, as generalized forces on the
//!   ball's velocity and the body's yaw rate;)
//! * wheel rates (3): the encoders' angle change over the tick / dt, ≈
//!   ½(φ̇_k + φ̇_{k+1});
//! * accelerometer x, y (2): the specific force at the end of the tick in
//!   board axes (gravity turned by the offset, ẍ_S, the body's angular
//!   acceleration at the IMU's lever arm).
//!
//! The sensor maps are the linearization, by central differences at the
//! upright rest, of [`bbr_plant::sensors::truth::TruthModel`], the same
//! physics the simulator's sensors use; the board's rotation is that of
//! [`bbr_plant::effects::SensorErrors`] (body_from_board = R_y(θ) R_x(φ)).

use crate::error::IdentifyError;
use crate::params::{Param, ParamValues, model_with};
use bbr_core::lti::discretize::zoh;
use bbr_plant::model3d::State;
use bbr_plant::sensors::truth::TruthModel;
use bbr_plant::{BallBot, Kinematics, LinearModel, ModelParams};
use nalgebra::{DMatrix, Matrix3, SMatrix, SVector};

/// States of the predictor.
pub const NX: usize = 10;
/// Outputs.
pub const NY: usize = 8;
/// The dynamic states' indices in the model's 10-state vector.
pub const DYNAMIC_STATES: [usize; 7] = [2, 3, 5, 6, 7, 8, 9];
/// The output names, in order.
pub const OUTPUT_NAMES: [&str; NY] = [
    "gyro_x",
    "gyro_y",
    "gyro_z",
    "wheel_rate_1",
    "wheel_rate_2",
    "wheel_rate_3",
    "accel_x",
    "accel_y",
];

/// What the identification believes and does not estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Belief {
    /// The model's parameters as the config gives them.
    pub params: ModelParams,
    /// The kinematics (the physical one; the thesis's is refused).
    pub kinematics: Kinematics,
    /// The IMU's position on the body from the ball's centre \[m\].
    pub imu_position_body_m: [f64; 3],
    /// The loop's rate \[Hz\].
    pub rate_hz: f64,
    /// Where in the tick the gyro's reading is, on average, as a fraction
    /// of the tick (1: at its end; see [`gyro_sample_fraction`]).
    pub gyro_fraction: f64,
}

/// Where in a tick the frame's gyro reading sits, on average over the
/// ticks, as a fraction of the tick: raw samples at the raw rate, the
/// frame holding the tick's raw samples (their mean, `oversampling`) or its
/// newest. Raw sample m belongs to tick n while m·r ≤ n·r_raw (the rule of
/// [`bbr_plant::sensors::imu::Imu`]); with r_raw = r the reading is at the
/// tick's end (1).
pub fn gyro_sample_fraction(rate_hz: f64, raw_rate_hz: f64, oversampling: bool) -> f64 {
    if !(rate_hz > 0.0 && raw_rate_hz >= rate_hz) {
        return 1.0;
    }
    let ticks = 2000u64;
    let mut next_raw = 1u64;
    let mut sum = 0.0;
    let mut counted = 0u64;
    for n in 1..=ticks {
        let (mut tick_sum, mut count, mut last) = (0.0, 0u64, f64::NAN);
        while (next_raw as f64) * rate_hz <= n as f64 * raw_rate_hz {
            let frac =
                ((next_raw as f64) * rate_hz / raw_rate_hz - (n as f64 - 1.0)).clamp(0.0, 1.0);
            tick_sum += frac;
            count += 1;
            last = frac;
            next_raw += 1;
        }
        if count > 0 {
            sum += if oversampling {
                tick_sum / count as f64
            } else {
                last
            };
            counted += 1;
        }
    }
    if counted == 0 {
        1.0
    } else {
        sum / counted as f64
    }
}

/// The sampled model for one set of parameter values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sampled {
    /// z_{k+1} = Φ z_k + Γ τ'_k, τ' the command (the scales are in Γ).
    pub phi: SMatrix<f64, NX, NX>,
    /// Input matrix for the commanded torques.
    pub gamma: SMatrix<f64, NX, 3>,
    /// y_{k+1} = C z_k + D τ'_k + y0.
    pub c: SMatrix<f64, NY, NX>,
    /// Feedthrough of the commanded torques.
    pub d: SMatrix<f64, NY, 3>,
    /// The outputs at rest upright (gravity through the board's offset).
    pub y0: SVector<f64, NY>,
}

/// The sensor maps at the upright rest, linearized once per belief.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorMaps {
    /// ∂(gyro, specific force, wheel rates)/∂x at ẋ = 0 (9×10).
    jx: SMatrix<f64, 9, 10>,
    /// ∂(…)/∂ẋ (9×10).
    jxd: SMatrix<f64, 9, 10>,
}

impl SensorMaps {
    /// Linearizes the sensors of `belief` (central differences).
    pub fn new(belief: &Belief) -> Result<Self, IdentifyError> {
        let truth = TruthModel::new(&belief.params, belief.imu_position_body_m)
            .map_err(|e| IdentifyError::Model(e.to_string()))?;
        let eval = |x: &State, xd: &State| -> SVector<f64, 9> {
            let t = truth.from_euler(x, xd);
            let mut v = SVector::<f64, 9>::zeros();
            v.fixed_rows_mut::<3>(0).copy_from(&t.gyro_rad_s);
            v.fixed_rows_mut::<3>(3).copy_from(&t.specific_force_m_s2);
            v.fixed_rows_mut::<3>(6).copy_from(&t.wheel_rates_rad_s);
            v
        };
        let h = 1e-6;
        let zero = State::zeros();
        let mut jx = SMatrix::<f64, 9, 10>::zeros();
        let mut jxd = SMatrix::<f64, 9, 10>::zeros();
        for i in 0..10 {
            let mut e = State::zeros();
            e[i] = h;
            let col = (eval(&e, &zero) - eval(&(-e), &zero)) / (2.0 * h);
            jx.set_column(i, &col);
            let col = (eval(&zero, &e) - eval(&zero, &(-e))) / (2.0 * h);
            jxd.set_column(i, &col);
        }
        Ok(Self { jx, jxd })
    }
}

/// The model sampled at the belief's rate with `values`.
pub fn sample(
    belief: &Belief,
    maps: &SensorMaps,
    values: &ParamValues,
) -> Result<Sampled, IdentifyError> {
    if belief.kinematics != Kinematics::Physical {
        return Err(IdentifyError::Model(
            "the thesis's printed kinematics is not a physical model; identify with [model] kinematics = \"physical\"".into(),
        ));
    }
    let params = model_with(&belief.params, values);
    for p in [Param::L, Param::IBx, Param::IBy, Param::IBz, Param::IS] {
        let v = values[p.index()];
        if !(v.is_finite() && v > 0.0) {
            return Err(IdentifyError::Model(format!("{p} = {v} is not positive")));
        }
    }
    let ballbot = BallBot::new(params, belief.kinematics);
    let mut lin =
        LinearModel::upright(&ballbot).map_err(|e| IdentifyError::Model(e.to_string()))?;
    // The viscous losses: generalized forces −c_v ẋS, −c_v ẏS on the ball
    // and −c_yaw ψ̇z on the body's yaw (at upright the yaw angle's rate is
    // the body's rate about the vertical), q̈ += −M⁻¹ D q̇.
    let (c_v, c_yaw) = (
        values[Param::RollingViscous.index()],
        values[Param::YawViscous.index()],
    );
    if c_v != 0.0 || c_yaw != 0.0 {
        let m0 = ballbot.mass_matrix(&bbr_plant::model3d::Coords::zeros());
        let m_inv = m0
            .try_inverse()
            .ok_or_else(|| IdentifyError::Model("the mass matrix is singular".into()))?;
        let damping = SMatrix::<f64, 5, 5>::from_diagonal(&SVector::<f64, 5>::from([
            c_v, c_v, 0.0, 0.0, c_yaw,
        ]));
        let extra = -m_inv * damping;
        let mut block = lin.a.fixed_view_mut::<5, 5>(5, 5);
        block += extra;
    }
    let scale = [
        values[Param::TorqueScale1.index()],
        values[Param::TorqueScale2.index()],
        values[Param::TorqueScale3.index()],
    ];
    let r = &DYNAMIC_STATES;
    let mut a7 = DMatrix::<f64>::zeros(7, 7);
    let mut b7 = DMatrix::<f64>::zeros(7, 3);
    for (i, &ri) in r.iter().enumerate() {
        for (j, &rj) in r.iter().enumerate() {
            a7[(i, j)] = lin.a[(ri, rj)];
        }
        for j in 0..3 {
            b7[(i, j)] = lin.b[(ri, j)] * scale[j];
        }
    }
    let dt = 1.0 / belief.rate_hz;
    let (phi7, gamma7) = zoh(&a7, &b7, dt).map_err(|e| IdentifyError::Model(e.to_string()))?;
    let mut phi = SMatrix::<f64, NX, NX>::identity();
    let mut gamma = SMatrix::<f64, NX, 3>::zeros();
    for i in 0..7 {
        for j in 0..7 {
            phi[(i, j)] = phi7[(i, j)];
        }
        for j in 0..3 {
            gamma[(i, j)] = gamma7[(i, j)];
        }
    }
    // The instantaneous sensors: s = G x + H τ (the scaled τ), G = Jx + Jẋ A.
    let g_full = maps.jx + maps.jxd * lin.a;
    let mut h_full = maps.jxd * lin.b;
    for j in 0..3 {
        for i in 0..9 {
            h_full[(i, j)] *= scale[j];
        }
    }
    let mut g7 = SMatrix::<f64, 9, 7>::zeros();
    for (j, &rj) in r.iter().enumerate() {
        g7.set_column(j, &g_full.column(rj));
    }
    let phi_d: SMatrix<f64, 7, 7> = phi.fixed_view::<7, 7>(0, 0).into_owned();
    let gamma_d: SMatrix<f64, 7, 3> = gamma.fixed_view::<7, 3>(0, 0).into_owned();
    let eye7 = SMatrix::<f64, 7, 7>::identity();
    let board_from_body = bbr_plant::effects::body_from_board(
        values[Param::ImuRoll.index()],
        values[Param::ImuPitch.index()],
    )
    .transpose();
    let mut c = SMatrix::<f64, NY, NX>::zeros();
    let mut d = SMatrix::<f64, NY, 3>::zeros();
    let mut y0 = SVector::<f64, NY>::zeros();
    // Gyro: at the fraction f of the tick, in board axes, plus the bias
    // states.
    let f = belief.gyro_fraction;
    let g_w: SMatrix<f64, 3, 7> = board_from_body * g7.fixed_rows::<3>(0);
    let h_w: SMatrix<f64, 3, 3> = board_from_body * h_full.fixed_rows::<3>(0);
    c.fixed_view_mut::<3, 7>(0, 0)
        .copy_from(&(g_w * (eye7 * (1.0 - f) + phi_d * f)));
    d.fixed_rows_mut::<3>(0)
        .copy_from(&(g_w * gamma_d * f + h_w));
    c.fixed_view_mut::<3, 3>(0, 7)
        .copy_from(&Matrix3::identity());
    // Wheel rates: the mean over the tick.
    let g_e: SMatrix<f64, 3, 7> = g7.fixed_rows::<3>(6).into_owned();
    let h_e: SMatrix<f64, 3, 3> = h_full.fixed_rows::<3>(6).into_owned();
    c.fixed_view_mut::<3, 7>(3, 0)
        .copy_from(&(g_e * (eye7 + phi_d) * 0.5));
    d.fixed_rows_mut::<3>(3)
        .copy_from(&(g_e * gamma_d * 0.5 + h_e));
    // Accelerometer x, y: at the end of the tick, in board axes, with
    // gravity (the specific force at rest is +g along the body's z).
    let g_f: SMatrix<f64, 3, 7> = board_from_body * g7.fixed_rows::<3>(3);
    let h_f: SMatrix<f64, 3, 3> = board_from_body * h_full.fixed_rows::<3>(3);
    let at_rest = board_from_body * nalgebra::Vector3::new(0.0, 0.0, belief.params.g);
    let g_f2: SMatrix<f64, 2, 7> = g_f.fixed_rows::<2>(0).into_owned();
    let h_f2: SMatrix<f64, 2, 3> = h_f.fixed_rows::<2>(0).into_owned();
    c.fixed_view_mut::<2, 7>(6, 0).copy_from(&(g_f2 * phi_d));
    d.fixed_rows_mut::<2>(6).copy_from(&(g_f2 * gamma_d + h_f2));
    y0[6] = at_rest[0];
    y0[7] = at_rest[1];
    Ok(Sampled {
        phi,
        gamma,
        c,
        d,
        y0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::nominal_values;
    use bbr_plant::RobotConfig;
    use bbr_plant::RobotParams;
    use bbr_plant::effects::{SensorErrorSettings, SensorErrors};
    use bbr_plant::sensors::truth::SensorTruth;

    fn belief() -> Belief {
        Belief {
            params: RobotParams::from_config(&RobotConfig::thesis())
                .unwrap()
                .model,
            kinematics: Kinematics::Physical,
            imu_position_body_m: [0.0, 0.0, 0.4],
            rate_hz: 200.0,
            gyro_fraction: 1.0,
        }
    }

    #[test]
    fn the_gyro_reading_sits_where_its_raw_samples_do() {
        // One raw sample per tick, at its end.
        assert_eq!(gyro_sample_fraction(200.0, 200.0, false), 1.0);
        assert_eq!(gyro_sample_fraction(200.0, 200.0, true), 1.0);
        // Four raw samples per tick at 1/4, 1/2, 3/4, 1: their mean at 5/8.
        assert!((gyro_sample_fraction(200.0, 800.0, true) - 0.625).abs() < 1e-12);
        assert_eq!(gyro_sample_fraction(200.0, 800.0, false), 1.0);
        // 760 Hz (Sec. 5.1.2): 3.8 samples a tick, spread evenly but not
        // commensurate with the tick: the first within h = 0.263 of its
        // start, the last within h of its end, so the mean sits near the
        // middle (it is 1/2 + h/2 only when a sample falls on every end).
        let f = gyro_sample_fraction(200.0, 760.0, true);
        assert!(f > 0.5 && f < 0.55, "{f}");
        // The newest of 3.8 sits within h of the end, on average h/2 from it.
        let f = gyro_sample_fraction(200.0, 760.0, false);
        assert!((f - (1.0 - 0.5 * 200.0 / 760.0)).abs() < 0.03, "{f}");
    }

    #[test]
    fn the_board_turns_gravity_as_the_simulators_sensor_errors_do() {
        let b = belief();
        let maps = SensorMaps::new(&b).unwrap();
        let mut v = nominal_values(&b.params, [1.0; 3], [0.0; 2], 0.0);
        v[Param::ImuRoll.index()] = 0.02;
        v[Param::ImuPitch.index()] = -0.03;
        let s = sample(&b, &maps, &v).unwrap();
        let errors = SensorErrors::new(&SensorErrorSettings {
            enabled: true,
            imu_roll_offset_rad: 0.02,
            imu_pitch_offset_rad: -0.03,
            ..SensorErrorSettings::default()
        })
        .unwrap();
        let board = errors.apply(&SensorTruth::at_rest(b.params.g));
        assert!((s.y0[6] - board.specific_force_m_s2[0]).abs() < 1e-12);
        assert!((s.y0[7] - board.specific_force_m_s2[1]).abs() < 1e-12);
    }
}
