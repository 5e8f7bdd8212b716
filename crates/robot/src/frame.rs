//! What the loop reads from the robot at one tick, whatever the robot is
//! (the simulator or the serial I/O).

use bbr_core::control::StateVector;
use nalgebra::Vector3;

/// The most raw gyro samples one tick carries (oversampling).
pub const MAX_GYRO_SAMPLES: usize = 32;

/// The sensors' readings for one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorFrame {
    /// When the readings were taken \[ns since start\].
    pub t_ns: u64,
    /// The raw gyro samples of the tick, oldest first (body frame) \[rad/s\].
    pub gyro_rad_s: [Vector3<f64>; MAX_GYRO_SAMPLES],
    /// How many of `gyro_rad_s` are new this tick. 0: no IMU sample
    /// arrived since the last tick; slot 0 then holds the last one again
    /// (for the log), which the estimator does not integrate a second time.
    pub gyro_count: usize,
    /// The accelerometer's specific force (body frame) \[m/s²\].
    pub accel_m_s2: Vector3<f64>,
    /// The wheel angles relative to the body, from the encoders \[rad\].
    pub wheel_angle_rad: Vector3<f64>,
    /// The encoders' raw counts.
    pub encoder_counts: [i64; 3],
    /// What only a simulated robot knows (for `--estimator truth` and for
    /// judging the estimators and the run); none on the robot.
    pub truth: Option<SimTruth>,
}

/// The simulated robot's truth at the instant of a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimTruth {
    /// The true state in the Euler coordinates of chapter 3.
    pub state: StateVector,
    /// The wheel torques the motors applied over the last tick (after the
    /// drivers' delay, lag and current limit) \[N m\].
    pub applied_torque_nm: Vector3<f64>,
    /// Which wheels slip on the ball now (`[plant.contact]`; never with the
    /// ideal contact): what the slip detector is judged against.
    pub wheel_slipping: [bool; 3],
}

impl SensorFrame {
    /// Whether the tick brought a new IMU sample.
    pub fn imu_is_fresh(&self) -> bool {
        self.gyro_count > 0
    }

    /// The tick's raw gyro samples (with `gyro_count` 0, the last one).
    pub fn gyro_samples(&self) -> &[Vector3<f64>] {
        &self.gyro_rad_s[..self.gyro_count.clamp(1, MAX_GYRO_SAMPLES)]
    }

    /// The newest gyro sample \[rad/s\].
    pub fn gyro_latest(&self) -> Vector3<f64> {
        self.gyro_samples()[self.gyro_samples().len() - 1]
    }

    /// The mean of the tick's gyro samples (oversampling, Sec. 5.1.2) \[rad/s\].
    pub fn gyro_mean(&self) -> Vector3<f64> {
        let s = self.gyro_samples();
        s.iter().sum::<Vector3<f64>>() / s.len() as f64
    }
}

impl Default for SensorFrame {
    fn default() -> Self {
        Self {
            t_ns: 0,
            gyro_rad_s: [Vector3::zeros(); MAX_GYRO_SAMPLES],
            gyro_count: 1,
            accel_m_s2: Vector3::new(0.0, 0.0, 9.81),
            wheel_angle_rad: Vector3::zeros(),
            encoder_counts: [0; 3],
            truth: None,
        }
    }
}
