//! The sampled grey-box model against the simulator it will identify: from
//! the simulated robot's true state, one step of the model predicts the
//! next state and the sensors' readings (gyro, wheel rates, accelerometer)
//! as the simulator's own (nonlinear, RK4 at 1 kHz) sensors give them, for
//! torques held over the tick. An independent check of the linearization,
//! the sampling and the sensor maps (the simulator shares only the
//! physics with the model).

use bbr_identify::data::Sample;
use bbr_identify::model::{Belief, SensorMaps, gyro_sample_fraction, sample};
use bbr_identify::params::nominal_values;
use bbr_identify::predictor::measured;
use bbr_plant::model3d::{ExternalForce, State};
use bbr_plant::sensors::profile::SensorProfile;
use bbr_plant::{Kinematics, RobotConfig, RobotParams};
use bbr_sim::robot::SimRobot;
use nalgebra::{SVector, Vector3};

fn sample_of(robot: &SimRobot, command_nm: Vector3<f64>) -> Sample {
    let f = robot.sense();
    let n = f.gyro_count.max(1);
    Sample {
        t_ns: f.t_ns,
        gyro_rad_s: f.gyro_rad_s[..n].iter().sum::<Vector3<f64>>() / n as f64,
        accel_m_s2: f.accel_m_s2,
        // The wheels' own angles (the encoders quantize them).
        wheel_angle_rad: robot.wheel_angles_rad(),
        command_nm,
        excitation_nm: Vector3::zeros(),
        estimate: [0.0; 10],
    }
}

fn reduced(x: &State) -> SVector<f64, 10> {
    let mut z = SVector::<f64, 10>::zeros();
    for (i, &j) in bbr_identify::model::DYNAMIC_STATES.iter().enumerate() {
        z[i] = x[j];
    }
    z
}

#[test]
fn one_step_of_the_model_is_one_tick_of_the_simulator() {
    let params = RobotParams::from_config(&RobotConfig::thesis())
        .unwrap()
        .model;
    let profile = SensorProfile::off();
    let belief = Belief {
        params,
        kinematics: Kinematics::Physical,
        imu_position_body_m: profile.imu.position_body_m,
        rate_hz: 200.0,
        gyro_fraction: gyro_sample_fraction(
            200.0,
            profile.imu.raw_rate_hz,
            profile.imu.oversampling,
        ),
    };
    let values = nominal_values(&params, [1.0; 3], [0.0; 2], 0.0);
    let maps = SensorMaps::new(&belief).unwrap();
    let model = sample(&belief, &maps, &values).unwrap();
    let mut x0 = State::zeros();
    // Tilted a little, at rest: gravity's stiffness acts from the start.
    x0[2] = 0.3f64.to_radians();
    x0[3] = -0.2f64.to_radians();
    let mut robot = SimRobot::new(params, Kinematics::Physical, &profile, 1, x0, 200.0).unwrap();
    let no_push = ExternalForce::default();
    let mut worst = [0.0f64; 8];
    let mut scale = [0.0f64; 8];
    let mut worst_state: f64 = 0.0;
    for k in 0..25 {
        // Wheel torques that change from tick to tick, as a PRBS does, of
        // zero mean, summing to a small yaw torque (the yaw inertia is
        // small: a large yaw torque would spin the body fast enough that the
        // product of yaw rate and tilt, which the linear model leaves out,
        // reaches the gyro); the robot stays near upright.
        let (a, b) = (
            if k % 4 < 2 { 0.8 } else { -0.8 },
            if k % 6 < 3 { -0.6 } else { 0.6 },
        );
        let yaw = if k % 2 == 0 { 0.02 } else { -0.02 };
        let c = Vector3::new(a, b, yaw - a - b);
        let z = reduced(robot.state());
        let before = sample_of(&robot, c);
        robot.step(&c, &Vector3::zeros(), &no_push);
        let after = sample_of(&robot, c);
        let y = measured(&before, &after, 200.0);
        let yhat = model.c * z + model.d * c + model.y0;
        let z1 = model.phi * z + model.gamma * c;
        let z_true = reduced(robot.state());
        // The step's change of each state, the model's against the truth's.
        let (dm, dt) = (z1 - z, z_true - z);
        for i in 0..7 {
            let e = (dm[i] - dt[i]).abs() / dt.fixed_rows::<7>(0).amax();
            worst_state = worst_state.max(e);
        }
        for i in 0..8 {
            worst[i] = worst[i].max((y[i] - yhat[i]).abs());
            scale[i] = scale[i].max((y[i] - model.y0[i]).abs());
        }
    }
    // The open-loop robot stays in the linear regime over these 0.125 s.
    assert!(robot.tilt_rad() < 1f64.to_radians(), "{}", robot.tilt_rad());
    assert!(worst_state < 0.01, "state one step ahead: {worst_state}");
    // Each sensor against its own range (its three axes together: a small
    // axis sees the products of the others' motion the linear model leaves
    // out).
    let group = |i: usize| match i {
        0..=2 => 0..3,
        3..=5 => 3..6,
        _ => 6..8,
    };
    for (i, (name, err)) in bbr_identify::model::OUTPUT_NAMES
        .iter()
        .zip(worst)
        .enumerate()
    {
        let range = group(i).map(|j| scale[j]).fold(0.0, f64::max);
        assert!(err <= 0.01 * range, "{name}: error {err} of {range}");
    }
}
