//! The simulated robot: the nonlinear 3D model integrated with RK4 at 1 kHz,
//! behind the sensor and actuator models, driven tick by tick.

use bbr_plant::effects::{EffectPlant, PlantEffects, SensorErrors};
use bbr_plant::model3d::{ExternalForce, State};
use bbr_plant::pose_model::{PoseBallBot, PoseState};
use bbr_plant::sensors::SensorError;
use bbr_plant::sensors::encoder::Encoders;
use bbr_plant::sensors::imu::{Imu, ImuSample};
use bbr_plant::sensors::motor::{MotorOutput, Motors};
use bbr_plant::sensors::profile::SensorProfile;
use bbr_plant::sensors::truth::{SensorTruth, TruthModel, WheelOdometry};
use bbr_plant::{BallBot, ConfigError, Dynamics, Kinematics, ModelParams, rk4_step};
use bbr_robot::frame::{MAX_GYRO_SAMPLES, SensorFrame, SimTruth};
use nalgebra::Vector3;

/// The plant integration step \[s\] (1 kHz).
pub const PLANT_DT_S: f64 = 1e-3;

enum Body {
    /// The physical model in its singularity-free pose form.
    Pose(PoseBallBot, PoseState),
    /// The thesis's kinematics (Euler form only).
    Euler(BallBot, State),
    /// The physical model with the effects the thesis leaves out
    /// (`[plant]`): wheel slip, losses, the drive, sensor errors, the
    /// ball's deformation. The encoders read the plant's own wheel angles
    /// (plus `wheel_offset_rad`, kept across a re-placed body).
    Effects {
        plant: Box<EffectPlant>,
        errors: SensorErrors,
        wheel_offset_rad: Vector3<f64>,
    },
}

/// The simulated robot.
pub struct SimRobot {
    body: Body,
    /// The Euler-form model, to place the body (see [`SimRobot::right_by`]).
    euler_model: BallBot,
    truth_model: TruthModel,
    imu: Imu,
    encoders: Encoders,
    motors: Motors,
    wheels: WheelOdometry,
    substeps: usize,
    euler: State,
    last_truth: SensorTruth,
    last_imu: ImuSample,
    last_motor: MotorOutput,
    t_ns: u64,
    tick_ns: u64,
    /// Torque reaching each wheel per torque the motors give
    /// (`[plant.motor] torque_scale`; ones: as believed).
    torque_scale: Vector3<f64>,
}

impl SimRobot {
    /// A robot at the Euler-form state `x0`, with the sensors of `profile`
    /// seeded by `seed`, for a loop at `loop_rate_hz`.
    pub fn new(
        params: ModelParams,
        kinematics: Kinematics,
        profile: &SensorProfile,
        seed: u64,
        x0: State,
        loop_rate_hz: f64,
    ) -> Result<Self, SensorError> {
        let truth_model = TruthModel::new(&params, profile.imu.position_body_m)?;
        let euler_model = BallBot::new(params, kinematics);
        let body = match kinematics {
            Kinematics::Physical => Body::Pose(
                PoseBallBot::new(params),
                PoseBallBot::from_euler(&euler_model, &x0),
            ),
            Kinematics::Thesis => Body::Euler(euler_model, x0),
        };
        let mut imu = Imu::new(&profile.imu, seed)?;
        let encoders = Encoders::new(&profile.encoder)?;
        let motors = Motors::new(&profile.motor, seed.wrapping_add(1))?;
        let tick_s = 1.0 / loop_rate_hz;
        let substeps = (tick_s / PLANT_DT_S).round().max(1.0) as usize;
        let mut robot = Self {
            body,
            euler_model,
            truth_model,
            last_imu: imu.sample(&SensorTruth::at_rest(params.g)),
            imu,
            encoders,
            motors,
            wheels: WheelOdometry::new(),
            substeps,
            euler: x0,
            last_truth: SensorTruth::at_rest(params.g),
            last_motor: MotorOutput {
                torque_nm: Vector3::zeros(),
                torque_end_nm: Vector3::zeros(),
                current_a: Vector3::zeros(),
                current_measured_a: Vector3::zeros(),
            },
            t_ns: 0,
            tick_ns: (tick_s * 1e9).round() as u64,
            torque_scale: Vector3::repeat(1.0),
        };
        robot.last_truth = robot.truth(&Vector3::zeros(), &ExternalForce::default());
        robot.last_imu = robot.imu.sample(&robot.last_truth);
        Ok(robot)
    }

    /// What the sensors see now, with `tau_nm` applied.
    fn truth(&self, tau_nm: &Vector3<f64>, push: &ExternalForce) -> SensorTruth {
        match &self.body {
            Body::Pose(m, x) => {
                let m = m.with_external_force(*push);
                self.truth_model.from_pose(x, &m.derivative(x, tau_nm))
            }
            Body::Euler(m, x) => {
                let m = m.with_external_force(*push);
                self.truth_model.from_euler(x, &m.derivative(x, tau_nm))
            }
            Body::Effects { plant, errors, .. } => {
                let tau = plant.applied_torque_nm();
                let pose = plant.pose();
                errors.apply(
                    &self
                        .truth_model
                        .from_pose(&pose, &plant.pose_derivative(&tau, push)),
                )
            }
        }
    }

    /// The wheel rates relative to the body now \[rad/s\] (they depend on the
    /// state only).
    fn wheel_rates(&self) -> Vector3<f64> {
        match &self.body {
            Body::Pose(_, x) => {
                self.truth_model
                    .from_pose(x, &PoseState::zeros())
                    .wheel_rates_rad_s
            }
            Body::Euler(_, x) => {
                self.truth_model
                    .from_euler(x, &State::zeros())
                    .wheel_rates_rad_s
            }
            Body::Effects { plant, .. } => plant.wheel_rates_rad_s(),
        }
    }

    /// Advances one loop tick: the motors take `command_nm` (plus a constant
    /// `torque_offset_nm` on the applied torque), the plant integrates at
    /// 1 kHz under `push`, the IMU samples over the tick.
    pub fn step(
        &mut self,
        command_nm: &Vector3<f64>,
        torque_offset_nm: &Vector3<f64>,
        push: &ExternalForce,
    ) {
        let mut motor = self.motors.step(command_nm);
        motor.torque_nm.component_mul_assign(&self.torque_scale);
        motor.torque_end_nm.component_mul_assign(&self.torque_scale);
        let applied = motor.torque_nm + torque_offset_nm;
        let start_truth = self.last_truth;
        let mut rates = start_truth.wheel_rates_rad_s;
        for _ in 0..self.substeps {
            match &mut self.body {
                Body::Pose(m, x) => {
                    *x = rk4_step(&m.with_external_force(*push), x, &applied, PLANT_DT_S)
                }
                Body::Euler(m, x) => {
                    *x = rk4_step(&m.with_external_force(*push), x, &applied, PLANT_DT_S)
                }
                Body::Effects { plant, .. } => plant.step(&applied, push),
            }
            let end = self.wheel_rates();
            self.wheels.advance(&rates, &end, PLANT_DT_S);
            rates = end;
        }
        let truth = self.truth(&applied, push);
        self.euler = match &self.body {
            Body::Pose(_, x) => PoseBallBot::to_euler(x, &self.euler),
            Body::Euler(_, x) => *x,
            Body::Effects { plant, .. } => PoseBallBot::to_euler(&plant.pose(), &self.euler),
        };
        self.last_imu = self.imu.sample_between(&start_truth, &truth);
        self.last_truth = truth;
        self.last_motor = motor;
        self.t_ns += self.tick_ns;
    }

    /// Moves the body at rest toward upright by at most `max_rad` of tilt,
    /// as a hand or a harness standing it up: the position and heading
    /// stay, every rate is zero, and the IMU samples the new pose (a
    /// fresh, noisy sample). The clock does not advance: the body is held.
    pub fn right_by(&mut self, max_rad: f64) {
        let mut x = self.euler;
        let tilt = (x[2].cos() * x[3].cos()).clamp(-1.0, 1.0).acos();
        let keep = if tilt > max_rad.max(0.0) {
            (tilt - max_rad.max(0.0)) / tilt
        } else {
            0.0
        };
        x[2] *= keep;
        x[3] *= keep;
        x.fixed_rows_mut::<5>(5).fill(0.0);
        match &mut self.body {
            Body::Pose(_, p) => *p = PoseBallBot::from_euler(&self.euler_model, &x),
            Body::Euler(_, e) => *e = x,
            Body::Effects { .. } => self.place_effects(&x),
        }
        self.euler = x;
        self.last_truth = self.truth(&Vector3::zeros(), &ExternalForce::default());
        self.last_imu = self.imu.sample(&self.last_truth);
    }

    /// Holds the body at the Euler-form state `x` (pose and rates), as a
    /// hand moving a held robot: the IMU samples that motion (a fresh
    /// sample), the wheels' angles and the clock stay.
    pub fn hold(&mut self, x: &State) {
        match &mut self.body {
            Body::Pose(_, p) => *p = PoseBallBot::from_euler(&self.euler_model, x),
            Body::Euler(_, e) => *e = *x,
            Body::Effects { .. } => self.place_effects(x),
        }
        self.euler = *x;
        self.last_truth = self.truth(&Vector3::zeros(), &ExternalForce::default());
        self.last_imu = self.imu.sample(&self.last_truth);
    }

    /// The sensors' readings now.
    pub fn sense(&self) -> SensorFrame {
        let mut gyro = [Vector3::zeros(); MAX_GYRO_SAMPLES];
        let raw = self.last_imu.gyro_raw();
        let n = raw.len().clamp(1, MAX_GYRO_SAMPLES);
        if raw.is_empty() {
            gyro[0] = self.last_imu.gyro_rad_s;
        } else {
            gyro[..n].copy_from_slice(&raw[..n]);
        }
        let enc = self.encoders.sample(&self.wheel_angles_rad());
        SensorFrame {
            t_ns: self.t_ns,
            gyro_rad_s: gyro,
            gyro_count: n,
            accel_m_s2: self.last_imu.accel_m_s2,
            wheel_angle_rad: enc.angle_rad,
            encoder_counts: enc.counts,
            truth: Some(SimTruth {
                state: self.euler,
                applied_torque_nm: self.last_motor.torque_nm,
                wheel_slipping: self.wheels_slipping(),
            }),
        }
    }

    /// Which wheels slip on the ball now (always none with the ideal
    /// contact).
    pub fn wheels_slipping(&self) -> [bool; 3] {
        match &self.body {
            Body::Effects { plant, .. } => plant.slipping(),
            _ => [false; 3],
        }
    }

    /// The loop tick the robot is stepped at \[s\].
    pub fn tick_s(&self) -> f64 {
        self.tick_ns as f64 * 1e-9
    }

    /// The true state in the Euler coordinates of chapter 3.
    pub fn state(&self) -> &State {
        &self.euler
    }

    /// The true tilt of the body's axis from the vertical \[rad\].
    pub fn tilt_rad(&self) -> f64 {
        match &self.body {
            Body::Pose(_, x) => PoseBallBot::tilt_rad(x),
            Body::Euler(_, x) => (x[2].cos() * x[3].cos()).clamp(-1.0, 1.0).acos(),
            Body::Effects { plant, .. } => PoseBallBot::tilt_rad(&plant.pose()),
        }
    }

    /// The wheel torques the motors applied over the last tick \[N m\].
    pub fn applied_torque_nm(&self) -> Vector3<f64> {
        self.last_motor.torque_nm
    }

    /// The wheel currents the motor drivers measured over the last tick \[A\].
    pub fn measured_current_a(&self) -> Vector3<f64> {
        self.last_motor.current_measured_a
    }

    /// Simulated time \[ns\].
    pub fn t_ns(&self) -> u64 {
        self.t_ns
    }

    /// The wheel angles the encoders see \[rad\]: the rolling ball's, or
    /// with `[plant]` effects the wheels' own (a slipping wheel turns on
    /// its own), through the board's encoder errors.
    pub fn wheel_angles_rad(&self) -> Vector3<f64> {
        match &self.body {
            Body::Effects {
                plant,
                errors,
                wheel_offset_rad,
            } => errors.encoder_angles_rad(&(plant.wheel_angles_rad() + wheel_offset_rad)),
            _ => self.wheels.angles_rad(),
        }
    }

    /// The robot with the plant effects `effects` (the physical kinematics
    /// only; all off keeps it as it is, bit for bit). With the drive's own
    /// lag and delay on (`[plant.motor]`), the sensor profile's motor lag
    /// and delay are set to zero, so that they are not counted twice.
    pub fn with_effects(
        mut self,
        effects: &PlantEffects,
        profile: &SensorProfile,
        seed: u64,
    ) -> Result<Self, ConfigError> {
        effects.motor.validate()?;
        self.torque_scale = Vector3::from(effects.motor.torque_scale);
        if effects.is_off() {
            return Ok(self);
        }
        let Body::Pose(_, pose) = &self.body else {
            return Err(ConfigError::Invalid {
                field: "plant".into(),
                value: "thesis kinematics".into(),
                rule: "the plant effects are modelled on the physical kinematics only".into(),
            });
        };
        let plant = EffectPlant::new(*self.euler_model.params(), effects, pose, PLANT_DT_S)?;
        let errors = SensorErrors::new(&effects.sensors)?;
        if effects.motor.enabled {
            let mut motor = profile.motor.clone();
            motor.current_lag_s = 0.0;
            motor.delay_samples = 0;
            self.motors =
                Motors::new(&motor, seed.wrapping_add(1)).map_err(|e| ConfigError::Invalid {
                    field: "plant.motor".into(),
                    value: "enabled".into(),
                    rule: e.to_string(),
                })?;
        }
        self.body = Body::Effects {
            plant: Box::new(plant),
            errors,
            wheel_offset_rad: Vector3::zeros(),
        };
        self.last_truth = self.truth(&Vector3::zeros(), &ExternalForce::default());
        self.last_imu = self.imu.sample(&self.last_truth);
        Ok(self)
    }

    /// Places the effects' plant at the Euler-form state `x` (a hand moving
    /// the body), its wheels' angles carried on.
    fn place_effects(&mut self, x: &State) {
        let pose = PoseBallBot::from_euler(&self.euler_model, x);
        if let Body::Effects {
            plant,
            wheel_offset_rad,
            ..
        } = &mut self.body
            && let Ok(p) = EffectPlant::new(
                *self.euler_model.params(),
                plant.effects(),
                &pose,
                PLANT_DT_S,
            )
        {
            *wheel_offset_rad += plant.wheel_angles_rad();
            **plant = p;
        }
    }
}
