//! The sensor and actuator models (issue 4): the truth the sensors see, the
//! IMU with its coloured gyro noise (spectrum shaped like Fig. 5.6 and 5.9 of
//! the thesis), the encoders, the motors, the profiles.

use bbr_plant::error::ConfigError;
use bbr_plant::kinematics::Frames;
use bbr_plant::model3d::{State, Torques};
use bbr_plant::params::ModelParams;
use bbr_plant::pose_model::{PoseBallBot, PoseState};
use bbr_plant::rk4::{Dynamics, rk4_step};
use bbr_plant::sensors::{
    EncoderConfig, Encoders, Imu, ImuConfig, MAX_DELAY_SAMPLES, MotorConfig, Motors, ProfileName,
    SensorError, SensorProfile, SensorTruth, TruthModel, WheelOdometry,
};
use bbr_plant::{BallBot, Kinematics, RobotConfig, RobotParams};
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use std::f64::consts::{PI, TAU};

/// Counts the heap allocations of the current thread, so that a test can
/// check that the per-sample methods allocate nothing.
mod counting_alloc {
    use std::alloc::{GlobalAlloc, Layout, System};
    use std::cell::Cell;

    thread_local! {
        static COUNT: Cell<u64> = const { Cell::new(0) };
    }

    pub struct Counting;

    // SAFETY: every call is forwarded to the system allocator unchanged; the
    // counter is a const-initialized thread-local `Cell`, which never
    // allocates.
    unsafe impl GlobalAlloc for Counting {
        unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
            let _ = COUNT.try_with(|c| c.set(c.get() + 1));
            // SAFETY: forwarded with the caller's layout.
            unsafe { System.alloc(layout) }
        }
        unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
            // SAFETY: `ptr` came from `System.alloc` with this layout.
            unsafe { System.dealloc(ptr, layout) }
        }
        unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
            let _ = COUNT.try_with(|c| c.set(c.get() + 1));
            // SAFETY: forwarded unchanged.
            unsafe { System.realloc(ptr, layout, new_size) }
        }
    }

    /// Allocations of this thread so far.
    pub fn count() -> u64 {
        COUNT.try_with(|c| c.get()).unwrap_or(0)
    }
}

#[global_allocator]
static ALLOC: counting_alloc::Counting = counting_alloc::Counting;

fn params() -> ModelParams {
    RobotParams::from_config(&RobotConfig::thesis())
        .expect("the thesis robot is valid")
        .model
}

fn truth_model(pos: [f64; 3]) -> TruthModel {
    TruthModel::new(&params(), pos).expect("valid IMU position")
}

fn assert_vec_close(a: &Vector3<f64>, b: &Vector3<f64>, tol: f64, what: &str) {
    assert!(
        (a - b).norm() <= tol,
        "{what}: {a:?} vs {b:?} (|diff| = {:e})",
        (a - b).norm()
    );
}

fn euler_state(v: [f64; 10]) -> State {
    State::from_row_slice(&v)
}

fn rotation_of_pose(x: &PoseState) -> Matrix3<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(x[2], x[3], x[4], x[5]))
        .to_rotation_matrix()
        .into_inner()
}

// ---------------------------------------------------------------- truth

#[test]
fn at_rest_upright_the_accelerometer_reads_plus_g() {
    let p = params();
    let tm = truth_model([0.0, 0.0, 0.4]);
    let x = State::zeros();
    let t = tm.from_euler(&x, &State::zeros());
    assert_vec_close(&t.gyro_rad_s, &Vector3::zeros(), 0.0, "gyro");
    assert_vec_close(
        &t.specific_force_m_s2,
        &Vector3::new(0.0, 0.0, p.g),
        1e-15,
        "specific force",
    );
    assert_vec_close(&t.wheel_rates_rad_s, &Vector3::zeros(), 0.0, "wheels");
    let mut xp = PoseState::zeros();
    xp[2] = 1.0;
    let tp = tm.from_pose(&xp, &PoseState::zeros());
    assert_eq!(tp, t);
    assert_eq!(t, SensorTruth::at_rest(p.g));
    // The model's own derivative at the upright equilibrium is zero too.
    let model = BallBot::new(p, Kinematics::Physical);
    let xd = model.derivative(&x, &Torques::zeros());
    assert_eq!(tm.from_euler(&x, &xd), t);
}

#[test]
fn tilted_at_rest_the_accelerometer_reads_gravity_in_the_body_frame() {
    let p = params();
    let tm = truth_model([0.03, -0.02, 0.4]);
    let (px, py, pz) = (0.2, -0.1, 0.7);
    let x = euler_state([0.5, -0.3, px, py, pz, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let t = tm.from_euler(&x, &State::zeros());
    let r = Frames::new(px, py, pz).world_from_body;
    let expected = r.transpose() * Vector3::new(0.0, 0.0, p.g);
    assert_vec_close(&t.specific_force_m_s2, &expected, 1e-14, "specific force");
    assert!(t.gyro_rad_s.norm() == 0.0 && t.wheel_rates_rad_s.norm() == 0.0);
    // +ψy tilts the body towards +x: gravity then has a −x body component.
    let x = euler_state([0.0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let f = tm.from_euler(&x, &State::zeros()).specific_force_m_s2;
    assert!((f[0] + p.g * 0.1f64.sin()).abs() < 1e-14, "{f:?}");
}

#[test]
fn a_pure_spin_gives_the_centripetal_term() {
    let p = params();
    let r_imu = [0.05, 0.02, 0.4];
    let tm = truth_model(r_imu);
    let w = 3.0;
    let x = euler_state([0.0, 0.0, 0.0, 0.0, 0.3, 0.0, 0.0, 0.0, 0.0, w]);
    // Upright spin about the symmetry axis is a steady motion of the model.
    let model = BallBot::new(p, Kinematics::Physical);
    let xd = model.derivative(&x, &Torques::zeros());
    assert!(xd.fixed_rows::<5>(5).norm() < 1e-12, "{xd:?}");
    let t = tm.from_euler(&x, &xd);
    assert_vec_close(&t.gyro_rad_s, &Vector3::new(0.0, 0.0, w), 1e-15, "gyro");
    let expected = Vector3::new(-w * w * r_imu[0], -w * w * r_imu[1], p.g);
    assert_vec_close(&t.specific_force_m_s2, &expected, 1e-13, "specific force");
    // The wheels turn against the body's spin: all three alike.
    let rates = t.wheel_rates_rad_s;
    assert!(rates[0].abs() > 1.0);
    assert!((rates[0] - rates[1]).abs() < 1e-12 && (rates[0] - rates[2]).abs() < 1e-12);
    assert_vec_close(&rates, &model.wheel_rates(&x), 1e-12, "wheel rates");
}

fn some_states() -> Vec<(State, Torques)> {
    vec![
        (
            euler_state([0.3, -0.2, 0.15, -0.25, 1.1, 0.7, -0.4, 1.3, -0.9, 2.0]),
            Torques::new(0.5, -1.2, 2.0),
        ),
        (
            euler_state([-1.0, 2.0, -0.4, 0.35, -2.5, -0.2, 0.9, -0.6, 1.7, -0.8]),
            Torques::new(-2.0, 0.3, 1.0),
        ),
        (
            euler_state([0.0, 0.0, 0.05, 0.02, 0.0, 0.1, 0.0, 0.0, 0.3, 0.0]),
            Torques::zeros(),
        ),
    ]
}

#[test]
fn the_two_model_forms_give_the_same_truth() {
    let p = params();
    let tm = truth_model([0.04, -0.03, 0.4]);
    let euler = BallBot::new(p, Kinematics::Physical);
    let pose = PoseBallBot::new(p);
    for (x, u) in some_states() {
        let xd = euler.derivative(&x, &u);
        let te = tm.from_euler(&x, &xd);
        let xp = PoseBallBot::from_euler(&euler, &x);
        let xpd = pose.derivative(&xp, &u);
        let tp = tm.from_pose(&xp, &xpd);
        assert_vec_close(&te.gyro_rad_s, &tp.gyro_rad_s, 1e-12, "gyro");
        assert_vec_close(
            &te.specific_force_m_s2,
            &tp.specific_force_m_s2,
            1e-9,
            "specific force",
        );
        assert_vec_close(
            &te.wheel_rates_rad_s,
            &tp.wheel_rates_rad_s,
            1e-12,
            "wheel rates",
        );
    }
}

#[test]
fn wheel_rates_equal_the_models_wheel_rates() {
    let p = params();
    let tm = truth_model([0.0, 0.0, 0.4]);
    let pose = PoseBallBot::new(p);
    for kin in [Kinematics::Physical, Kinematics::Thesis] {
        let model = BallBot::new(p, kin);
        for (x, u) in some_states() {
            let expected = model.wheel_rates(&x);
            let xd = model.derivative(&x, &u);
            let te = tm.from_euler(&x, &xd);
            assert_vec_close(&te.wheel_rates_rad_s, &expected, 1e-12, "Euler form");
            let xp = PoseBallBot::from_euler(&model, &x);
            let tp = tm.from_pose(&xp, &pose.derivative(&xp, &u));
            assert_vec_close(&tp.wheel_rates_rad_s, &expected, 1e-12, "pose form");
        }
    }
}

/// The specific force is the second derivative of the IMU's position (minus
/// gravity) and the gyro the body-frame rotation rate, both checked by
/// central differences along a simulated motion of the pose form.
#[test]
fn truth_matches_finite_differences_of_the_motion() {
    let p = params();
    let r_imu = Vector3::new(0.04, -0.03, 0.4);
    let tm = truth_model([r_imu[0], r_imu[1], r_imu[2]]);
    let euler = BallBot::new(p, Kinematics::Physical);
    let pose = PoseBallBot::new(p);
    let u = Torques::new(0.8, -0.5, 1.5);
    let (x0, _) = some_states()[0];
    let x = PoseBallBot::from_euler(&euler, &x0);
    let h = 2e-4;
    let fwd = rk4_step(&pose, &x, &u, h);
    let bwd = rk4_step(&pose, &x, &u, -h);
    let position = |s: &PoseState| Vector3::new(s[0], s[1], 0.0) + rotation_of_pose(s) * r_imu;
    let acc_fd = (position(&fwd) - 2.0 * position(&x) + position(&bwd)) / (h * h);
    let t = tm.from_pose(&x, &pose.derivative(&x, &u));
    let r = rotation_of_pose(&x);
    let acc = r * t.specific_force_m_s2 + Vector3::new(0.0, 0.0, -p.g);
    assert_vec_close(&acc, &acc_fd, 1e-5, "IMU acceleration");
    let rdot = (rotation_of_pose(&fwd) - rotation_of_pose(&bwd)) / (2.0 * h);
    let skew = r.transpose() * rdot;
    let w_fd = Vector3::new(skew[(2, 1)], skew[(0, 2)], skew[(1, 0)]);
    assert_vec_close(&t.gyro_rad_s, &w_fd, 1e-6, "body rate");
}

#[test]
fn wheel_odometry_integrates_the_rates() {
    let mut odo = WheelOdometry::new();
    let dt = 0.005;
    // Rates linear in time (t, −t, 2t): the trapezoidal rule is exact.
    for k in 0..200 {
        let t0 = k as f64 * dt;
        let a = Vector3::new(t0, -t0, 2.0 * t0);
        let b = Vector3::new(t0 + dt, -(t0 + dt), 2.0 * (t0 + dt));
        odo.advance(&a, &b, dt);
    }
    let t = 200.0 * dt;
    assert_vec_close(
        &odo.angles_rad(),
        &Vector3::new(t * t / 2.0, -t * t / 2.0, t * t),
        1e-12,
        "angles",
    );
}

// ---------------------------------------------------------------- IMU

fn quiet_imu_config() -> ImuConfig {
    ImuConfig {
        gyro_white_rad_s_sqrt_hz: 0.0,
        gyro_bias_rad_s: [0.0; 3],
        gyro_bias_walk_rad_s2_sqrt_hz: 0.0,
        gyro_lsb_rad_s: 0.0,
        accel_white_std_m_s2: 0.0,
        accel_bias_m_s2: [0.0; 3],
        accel_lsb_m_s2: 0.0,
        gyro_vibration: Vec::new(),
        ..SensorProfile::thesis().imu
    }
}

fn bits(v: &Vector3<f64>) -> [u64; 3] {
    [v[0].to_bits(), v[1].to_bits(), v[2].to_bits()]
}

#[test]
fn the_same_seed_gives_the_same_run_bit_for_bit() {
    let cfg = SensorProfile::thesis().imu;
    let truth = SensorTruth::at_rest(9.81);
    let run = |seed: u64| {
        let mut imu = Imu::new(&cfg, seed).expect("valid");
        let mut out = Vec::new();
        for _ in 0..2000 {
            let s = imu.sample(&truth);
            for g in s.gyro_raw() {
                out.push(bits(g));
            }
            out.push(bits(&s.accel_m_s2));
        }
        out
    };
    let a = run(42);
    assert_eq!(a, run(42));
    let b = run(43);
    assert_eq!(a.len(), b.len());
    assert_ne!(a, b);
    // Not just a shift: almost every sample differs.
    let same = a.iter().zip(&b).filter(|(x, y)| x == y).count();
    assert!(same * 100 < a.len(), "{same} of {} equal", a.len());
    // The motors' noise too.
    let mcfg = SensorProfile::thesis().motor;
    let motor_run = |seed: u64| {
        let mut m = Motors::new(&mcfg, seed).expect("valid");
        (0..500)
            .map(|k| {
                bits(
                    &m.step(&Vector3::new(1.0, -0.5, (k as f64).sin()))
                        .current_measured_a,
                )
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(motor_run(7), motor_run(7));
    assert_ne!(motor_run(7), motor_run(8));
}

#[test]
fn oversampling_hands_over_three_or_four_raw_samples_per_tick() {
    let cfg = quiet_imu_config();
    let mut imu = Imu::new(&cfg, 1).expect("valid");
    let truth = SensorTruth::at_rest(9.81);
    let counts: Vec<usize> = (0..400).map(|_| imu.sample(&truth).raw_count).collect();
    assert_eq!(&counts[..10], &[3, 4, 4, 4, 4, 3, 4, 4, 4, 4]);
    assert!(counts.iter().all(|&c| c == 3 || c == 4));
    // 760 raw samples per second of 200 ticks.
    assert_eq!(counts[..200].iter().sum::<usize>(), 760);
    assert_eq!(counts.iter().sum::<usize>(), 1520);
    // Without oversampling: one per tick, the latest.
    let mut imu = Imu::new(
        &ImuConfig {
            oversampling: false,
            ..cfg
        },
        1,
    )
    .expect("valid");
    assert_eq!(imu.sample(&truth).raw_count, 1);
}

#[test]
fn raw_samples_see_the_truth_at_their_own_times() {
    let mut imu = Imu::new(&quiet_imu_config(), 1).expect("valid");
    let start = SensorTruth::at_rest(9.81);
    let mut end = start;
    end.gyro_rad_s = Vector3::new(1.0, -2.0, 4.0);
    end.specific_force_m_s2 = Vector3::new(0.5, 0.0, 9.0);
    let s = imu.sample_between(&start, &end);
    // Tick 1 spans (0, 5 ms]; the raw samples are at k/760 s, k = 1, 2, 3.
    assert_eq!(s.raw_count, 3);
    for (k, g) in s.gyro_raw().iter().enumerate() {
        let frac = (k + 1) as f64 * 200.0 / 760.0;
        assert_vec_close(g, &(end.gyro_rad_s * frac), 1e-15, "raw sample");
    }
    assert_eq!(s.gyro_rad_s, s.gyro_raw()[2]);
    assert_eq!(s.accel_m_s2, end.specific_force_m_s2);
    // Tick 2 spans (5, 10 ms]: k = 4..7.
    let s = imu.sample_between(&start, &end);
    assert_eq!(s.raw_count, 4);
    let frac = 4.0 * 200.0 / 760.0 - 1.0;
    assert_vec_close(&s.gyro_raw()[0], &(end.gyro_rad_s * frac), 1e-15, "k = 4");
    let frac = 7.0 * 200.0 / 760.0 - 1.0;
    assert_vec_close(&s.gyro_raw()[3], &(end.gyro_rad_s * frac), 1e-15, "k = 7");
}

#[test]
fn the_off_profile_reads_the_truth_at_the_ticks() {
    let cfg = SensorProfile::off().imu;
    let mut imu = Imu::new(&cfg, 9).expect("valid");
    let mut prev = SensorTruth::at_rest(9.81);
    for k in 0..50 {
        let t = k as f64 * 0.005;
        let truth = SensorTruth {
            gyro_rad_s: Vector3::new(t.sin(), 0.3 * t, -t.cos()),
            specific_force_m_s2: Vector3::new(0.1 * t, -0.2, 9.81 - t),
            wheel_rates_rad_s: Vector3::zeros(),
        };
        let s = imu.sample_between(&prev, &truth);
        assert_eq!(s.raw_count, 1);
        assert_eq!(s.gyro_rad_s, truth.gyro_rad_s);
        assert_eq!(s.gyro_mean(), truth.gyro_rad_s);
        assert_eq!(s.accel_m_s2, truth.specific_force_m_s2);
        prev = truth;
    }
}

fn std_dev(v: &[f64]) -> f64 {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt()
}

#[test]
fn white_noise_has_its_density_and_averaging_reduces_it() {
    let density = 1.0e-3;
    let cfg = ImuConfig {
        gyro_white_rad_s_sqrt_hz: density,
        gyro_bias_rad_s: [0.01, -0.02, 0.03],
        accel_white_std_m_s2: 0.05,
        ..quiet_imu_config()
    };
    let mut imu = Imu::new(&cfg, 5).expect("valid");
    let sigma = density * (760.0f64 / 2.0).sqrt();
    assert!((imu.gyro_white_std_rad_s() - sigma).abs() < 1e-15);
    let truth = SensorTruth::at_rest(9.81);
    let (mut raw, mut mean, mut acc) = (Vec::new(), Vec::new(), Vec::new());
    let mut sum_z = 0.0;
    let mut n_raw = 0usize;
    for _ in 0..20_000 {
        let s = imu.sample(&truth);
        for g in s.gyro_raw() {
            raw.push(g[0]);
            sum_z += g[2];
            n_raw += 1;
        }
        mean.push(s.gyro_mean()[1]);
        acc.push(s.accel_m_s2[2]);
    }
    let s_raw = std_dev(&raw);
    assert!((s_raw / sigma - 1.0).abs() < 0.02, "{s_raw} vs {sigma}");
    // The constant bias shows in the long mean.
    assert!((sum_z / n_raw as f64 - 0.03).abs() < 1e-4);
    // The mean of 3 (20% of ticks) or 4 (80%) samples: variance σ²(0.2/3 + 0.8/4).
    let expected = sigma * (0.2f64 / 3.0 + 0.8 / 4.0).sqrt();
    let s_mean = std_dev(&mean);
    assert!(
        (s_mean / expected - 1.0).abs() < 0.03,
        "{s_mean} vs {expected}"
    );
    assert!((std_dev(&acc) / 0.05 - 1.0).abs() < 0.03);
}

#[test]
fn the_bias_walks_with_its_density() {
    let walk = 2.0e-3;
    let cfg = ImuConfig {
        gyro_bias_walk_rad_s2_sqrt_hz: walk,
        ..quiet_imu_config()
    };
    let truth = SensorTruth::at_rest(9.81);
    let ticks = 1000; // 5 s
    let mut finals = Vec::new();
    for seed in 0..60 {
        let mut imu = Imu::new(&cfg, seed).expect("valid");
        let mut last = Vector3::zeros();
        for _ in 0..ticks {
            last = imu.sample(&truth).gyro_rad_s;
        }
        assert_eq!(last, imu.gyro_bias_rad_s());
        finals.extend_from_slice(last.as_slice());
    }
    // The walk's standard deviation after t is density × √t.
    let t = 3800.0 / 760.0;
    let rms = (finals.iter().map(|x| x * x).sum::<f64>() / finals.len() as f64).sqrt();
    let expected = walk * f64::sqrt(t);
    assert!((rms / expected - 1.0).abs() < 0.2, "{rms} vs {expected}");
}

/// An in-place radix-2 FFT of `re`, `im` (length a power of two).
fn fft(re: &mut [f64], im: &mut [f64]) {
    let n = re.len();
    let mut j = 0;
    for i in 1..n {
        let mut bit = n >> 1;
        while j & bit != 0 {
            j ^= bit;
            bit >>= 1;
        }
        j |= bit;
        if i < j {
            re.swap(i, j);
            im.swap(i, j);
        }
    }
    let mut len = 2;
    while len <= n {
        let ang = -TAU / len as f64;
        for start in (0..n).step_by(len) {
            for k in 0..len / 2 {
                let (s, c) = (ang * k as f64).sin_cos();
                let (a, b) = (start + k, start + k + len / 2);
                let tr = re[b] * c - im[b] * s;
                let ti = re[b] * s + im[b] * c;
                re[b] = re[a] - tr;
                im[b] = im[a] - ti;
                re[a] += tr;
                im[a] += ti;
            }
        }
        len <<= 1;
    }
}

/// Welch's one-sided PSD of `x` sampled at `fs` \[unit²/Hz\]: Hann-windowed
/// segments of `seg` samples overlapping by half, each with its mean removed.
fn welch(x: &[f64], fs: f64, seg: usize) -> Vec<f64> {
    let w: Vec<f64> = (0..seg)
        .map(|i| 0.5 - 0.5 * (TAU * i as f64 / seg as f64).cos())
        .collect();
    let u: f64 = w.iter().map(|v| v * v).sum();
    let mut psd = vec![0.0; seg / 2 + 1];
    let mut count = 0;
    let mut start = 0;
    while start + seg <= x.len() {
        let chunk = &x[start..start + seg];
        let mean = chunk.iter().sum::<f64>() / seg as f64;
        let mut re: Vec<f64> = chunk
            .iter()
            .zip(&w)
            .map(|(v, wi)| (v - mean) * wi)
            .collect();
        let mut im = vec![0.0; seg];
        fft(&mut re, &mut im);
        for (k, p) in psd.iter_mut().enumerate() {
            let one_sided = if k == 0 || k == seg / 2 { 1.0 } else { 2.0 };
            *p += one_sided * (re[k] * re[k] + im[k] * im[k]) / (fs * u);
        }
        count += 1;
        start += seg / 2;
    }
    psd.iter().map(|p| p / count as f64).collect()
}

#[test]
fn fft_and_welch_are_right_on_a_known_signal() {
    // A sine of amplitude A has power A²/2, all in its bin's neighbourhood.
    let fs = 760.0;
    let n = 1 << 14;
    let f0 = 37.0;
    let x: Vec<f64> = (0..n)
        .map(|i| 2.0 * (TAU * f0 * i as f64 / fs).sin())
        .collect();
    let psd = welch(&x, fs, 1024);
    let df = fs / 1024.0;
    let power: f64 = psd.iter().sum::<f64>() * df;
    assert!((power - 2.0).abs() < 0.02, "power {power}");
    let peak = psd
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map(|(k, _)| k as f64 * df)
        .unwrap_or(0.0);
    assert!((peak - f0).abs() <= df, "peak at {peak}");
}

/// The `thesis` profile's gyro spectrum (at rest, so all of it is noise) has
/// the shape of Fig. 5.6 and 5.9: a narrow peak at 10 Hz and a band of
/// vibration between 20 and 50 Hz peaking near 37 Hz, both far above the
/// white floor, which sits at the configured density.
///
/// Figures (Welch, 2^18 raw samples at 760 Hz on each of the three axes,
/// 2048-sample Hann segments, 0.37 Hz bins, seed 2014; measured values in
/// brackets), asserted with margin:
/// * the highest bin between 5 and 15 Hz is within 0.5 Hz of 10 Hz (10.02);
/// * the highest bin between 20 and 50 Hz is within 2 Hz of 37 Hz (37.11);
/// * the 10 Hz peak is at least 30× the mean PSD between 60 and 90 Hz (110×)
///   and 300× the white floor (640×);
/// * the power between 20 and 50 Hz is at least 100× the power between 60
///   and 90 Hz (290×; the brief asked for 10×), and at least 1000× the white
///   floor's power over those 30 Hz (1650×);
/// * between 250 and 370 Hz, where the resonators' skirts have died out, the
///   PSD is the white floor (density², 7.6e-9 rad²/s²/Hz) within 5% (0.2%);
/// * the total variance is the sum of the components' variances within 3%
///   (0.6%).
#[test]
fn thesis_gyro_spectrum_has_the_shape_of_fig_5_6_and_5_9() {
    let profile = SensorProfile::thesis();
    let cfg = ImuConfig {
        // Resolution and bias do not change the shape; the bias walk adds
        // power only below 1 Hz. Quantization is kept off so that the floor
        // check is exact.
        gyro_lsb_rad_s: 0.0,
        ..profile.imu.clone()
    };
    assert!(cfg.oversampling && cfg.raw_rate_hz == 760.0);
    let fs = cfg.raw_rate_hz;
    let mut imu = Imu::new(&cfg, 2014).expect("valid");
    let truth = SensorTruth::at_rest(9.81);
    let n = 1usize << 18;
    let mut axes = [
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    ];
    while axes[0].len() < n {
        let s = imu.sample(&truth);
        for g in s.gyro_raw() {
            for (a, v) in axes.iter_mut().zip(g.iter()) {
                a.push(*v);
            }
        }
    }
    let seg = 2048;
    let df = fs / seg as f64;
    let mut psd = vec![0.0; seg / 2 + 1];
    for a in &axes {
        for (p, q) in psd.iter_mut().zip(welch(&a[..n], fs, seg)) {
            *p += q / 3.0;
        }
    }
    let bin = |f: f64| (f / df).round() as usize;
    let peak_in = |lo: f64, hi: f64| {
        (bin(lo)..=bin(hi))
            .max_by(|&a, &b| psd[a].total_cmp(&psd[b]))
            .map(|k| (k as f64 * df, psd[k]))
            .unwrap_or((0.0, 0.0))
    };
    let band_power = |lo: f64, hi: f64| (bin(lo)..bin(hi)).map(|k| psd[k]).sum::<f64>() * df;
    let band_mean = |lo: f64, hi: f64| band_power(lo, hi) / (hi - lo);

    let white = cfg.gyro_white_rad_s_sqrt_hz.powi(2);
    let (f10, p10) = peak_in(5.0, 15.0);
    let (f37, p37) = peak_in(20.0, 50.0);
    let p_band = band_power(20.0, 50.0);
    let p_high = band_power(60.0, 90.0);
    let floor = band_mean(250.0, 370.0);
    let var_expected = (cfg.gyro_white_rad_s_sqrt_hz.powi(2) * fs / 2.0)
        + cfg
            .gyro_vibration
            .iter()
            .map(|v| v.std_rad_s.powi(2))
            .sum::<f64>();
    let var = axes.iter().map(|a| std_dev(&a[..n]).powi(2)).sum::<f64>() / 3.0;
    println!(
        "peak {f10:.2} Hz: {p10:.3e}; peak {f37:.2} Hz: {p37:.3e}; \
         mean PSD 60-90 Hz {:.3e}; P(20-50) {p_band:.3e}, P(60-90) {p_high:.3e}, \
         ratio {:.1}; white floor {white:.3e}, measured 250-370 Hz {floor:.3e}; \
         P(20-50) / white power over 30 Hz {:.0}; variance {var:.3e} vs {var_expected:.3e}",
        band_mean(60.0, 90.0),
        p_band / p_high,
        p_band / (white * 30.0),
    );
    let coarse: Vec<String> = (0..20)
        .map(|i| {
            let lo = 5.0 * i as f64;
            format!(
                "{lo:.0}-{:.0} Hz {:.1e}",
                lo + 5.0,
                band_mean(lo.max(0.5), lo + 5.0)
            )
        })
        .collect();
    println!("mean PSD in 5 Hz bands [rad²/s²/Hz]: {}", coarse.join(", "));
    assert!((f10 - 10.0).abs() <= 0.5, "10 Hz peak at {f10}");
    assert!((f37 - 37.0).abs() <= 2.0, "vibration peak at {f37}");
    assert!(p10 >= 30.0 * band_mean(60.0, 90.0));
    assert!(p10 >= 300.0 * white);
    assert!(p_band >= 100.0 * p_high, "band ratio {}", p_band / p_high);
    assert!(p_band >= 1000.0 * white * 30.0);
    assert!(
        (floor / white - 1.0).abs() < 0.05,
        "floor {floor} vs {white}"
    );
    assert!((var / var_expected - 1.0).abs() < 0.03);
}

// ---------------------------------------------------------------- encoders

#[test]
fn encoders_count_whole_counts_down() {
    let enc = Encoders::new(&EncoderConfig {
        counts_per_wheel_rev: 1000.0,
        quantized: true,
    })
    .expect("valid");
    let c = TAU / 1000.0;
    assert_eq!(enc.count(5.5 * c), 5);
    assert_eq!(enc.count(0.2 * c), 0);
    assert_eq!(enc.count(-0.2 * c), -1);
    assert_eq!(enc.count(-5.5 * c), -6);
    assert_eq!(enc.count(TAU * 3.0 + 0.5 * c), 3000);
    assert!((enc.angle_from_count(250) - PI / 2.0).abs() < 1e-15);
    for k in 0..1000 {
        let phi = (k as f64 * 0.7345).sin() * 40.0;
        let back = enc.angle_from_count(enc.count(phi));
        let err = phi - back;
        assert!((-1e-12..c + 1e-12).contains(&err), "{phi}: {err}");
    }
    let r = enc.sample(&Vector3::new(5.5 * c, -0.2 * c, 2.0));
    assert_eq!(r.counts[..2], [5, -1]);
    assert!((r.angle_rad[0] - 5.0 * c).abs() < 1e-15);
    assert!((r.angle_rad[1] + c).abs() < 1e-15);
}

#[test]
fn thesis_encoders_resolve_a_wheel_turn_into_motor_counts_times_the_gear() {
    let enc = Encoders::new(&SensorProfile::thesis().encoder).expect("valid");
    assert!((enc.counts_per_rev() - 2048.0 * 27.57).abs() < 1e-9);
    assert_eq!(enc.count(TAU), 56463);
    // Unquantized: the exact angle, still whole counts.
    let exact = Encoders::new(&EncoderConfig {
        quantized: false,
        ..SensorProfile::thesis().encoder
    })
    .expect("valid");
    let r = exact.sample(&Vector3::new(1.2345, -0.5, 0.0));
    assert_eq!(r.angle_rad, Vector3::new(1.2345, -0.5, 0.0));
    assert_eq!(r.counts[0], enc.count(1.2345));
    // The `off` profile keeps them quantized.
    assert!(SensorProfile::off().encoder.quantized);
}

// ---------------------------------------------------------------- motors

fn motor_config(lag_s: f64, delay: usize) -> MotorConfig {
    MotorConfig {
        current_lag_s: lag_s,
        delay_samples: delay,
        current_noise_std_a: 0.0,
        ..SensorProfile::thesis().motor
    }
}

#[test]
fn the_current_limit_gives_3_75_nm_at_the_wheel() {
    let mut m = Motors::new(&motor_config(0.0, 0), 1).expect("valid");
    let out = m.step(&Vector3::new(10.0, -10.0, 1.0));
    assert_eq!(out.torque_nm, Vector3::new(3.75, -3.75, 1.0));
    assert_eq!(out.torque_end_nm, out.torque_nm);
    let limit = 3.75 / (0.0335 * 27.57);
    assert!((m.current_limit_a() - limit).abs() < 1e-12);
    assert!((out.current_a[0] - limit).abs() < 1e-12 && (out.current_a[1] + limit).abs() < 1e-12);
    assert_eq!(out.current_measured_a, out.current_a);
    // Infinite commands are limited; NaN gives nothing.
    let out = m.step(&Vector3::new(f64::INFINITY, f64::NEG_INFINITY, f64::NAN));
    assert_eq!(out.torque_nm, Vector3::new(3.75, -3.75, 0.0));
    // With the lag the limit is approached from below and never passed.
    let mut m = Motors::new(&motor_config(0.02, 1), 1).expect("valid");
    for _ in 0..400 {
        let out = m.step(&Vector3::new(100.0, -100.0, 0.0));
        assert!(out.torque_nm.abs().max() <= 3.75 && out.torque_end_nm.abs().max() <= 3.75);
    }
    assert!((m.current_a()[0] - limit).abs() < 1e-9);
}

#[test]
fn the_current_lag_step_response_is_one_minus_exp() {
    let lag = 0.02;
    let ts = 1.0 / 200.0;
    let mut m = Motors::new(&motor_config(lag, 0), 1).expect("valid");
    let u = 2.0;
    for k in 1..=40 {
        let out = m.step(&Vector3::new(u, -u, 0.5 * u));
        let t = k as f64 * ts;
        let expected = u * (1.0 - (-t / lag).exp());
        assert!(
            (out.torque_end_nm[0] - expected).abs() < 1e-12,
            "k {k}: {} vs {expected}",
            out.torque_end_nm[0]
        );
        assert!((out.torque_end_nm[1] + expected).abs() < 1e-12);
        assert!((out.torque_end_nm[2] - 0.5 * expected).abs() < 1e-12);
        // The sample's mean torque is the exact integral of the response.
        let t0 = t - ts;
        let integral = u * (ts - lag * ((-t0 / lag).exp() - (-t / lag).exp()));
        assert!((out.torque_nm[0] - integral / ts).abs() < 1e-12, "k {k}");
        assert!((out.current_a[0] - out.torque_end_nm[0] / (0.0335 * 27.57)).abs() < 1e-12);
    }
}

#[test]
fn the_transport_delay_is_exactly_n_samples() {
    for n in [0, 1, 3, MAX_DELAY_SAMPLES] {
        let mut m = Motors::new(&motor_config(0.0, n), 1).expect("valid");
        for k in 0..(n + 2 * MAX_DELAY_SAMPLES + 3) {
            // A unit impulse at k = 0 and a second at k = n + 5.
            let cmd = if k == 0 || k == n + 5 { 1.0 } else { 0.0 };
            let out = m.step(&Vector3::new(cmd, 2.0 * cmd, -cmd));
            let expected = if k == n || k == 2 * n + 5 { 1.0 } else { 0.0 };
            assert_eq!(
                out.torque_nm,
                Vector3::new(expected, 2.0 * expected, -expected),
                "delay {n}, sample {k}"
            );
        }
    }
    let err = Motors::new(&motor_config(0.0, MAX_DELAY_SAMPLES + 1), 1)
        .err()
        .map(field_of);
    assert_eq!(err.as_deref(), Some("motor.delay_samples"));
}

#[test]
fn measured_current_has_its_noise() {
    let cfg = SensorProfile::thesis().motor;
    let mut m = Motors::new(&cfg, 3).expect("valid");
    let mut errors = Vec::new();
    for _ in 0..20_000 {
        let out = m.step(&Vector3::new(1.0, 0.0, -1.0));
        errors.push(out.current_measured_a[1] - out.current_a[1]);
    }
    assert!((std_dev(&errors) / cfg.current_noise_std_a - 1.0).abs() < 0.03);
}

// ---------------------------------------------------------------- no allocation

#[test]
fn per_sample_methods_do_not_allocate() {
    let p = params();
    let profile = SensorProfile::thesis();
    let tm = TruthModel::new(&p, profile.imu.position_body_m).expect("valid");
    let mut imu = Imu::new(&profile.imu, 1).expect("valid");
    let enc = Encoders::new(&profile.encoder).expect("valid");
    let mut motors = Motors::new(&profile.motor, 1).expect("valid");
    let euler = BallBot::new(p, Kinematics::Physical);
    let pose = PoseBallBot::new(p);
    let mut odo = WheelOdometry::new();
    let (x, u) = some_states()[0];
    let xp = PoseBallBot::from_euler(&euler, &x);
    let xd = euler.derivative(&x, &u);
    let xpd = pose.derivative(&xp, &u);
    let before = counting_alloc::count();
    let mut acc = 0.0;
    let mut prev = tm.from_euler(&x, &xd);
    for k in 0..2000 {
        let t = tm.from_pose(&xp, &xpd);
        let s = imu.sample_between(&prev, &t);
        acc += s.gyro_mean()[0] + s.accel_m_s2[2];
        let angles = odo.advance(&prev.wheel_rates_rad_s, &t.wheel_rates_rad_s, 0.005);
        acc += enc.sample(&angles).angle_rad[1];
        let out = motors.step(&Vector3::new((k as f64).sin(), 1.0, -5.0));
        acc += out.torque_nm[0] + out.current_measured_a[2];
        prev = t;
    }
    let after = counting_alloc::count();
    assert!(acc.is_finite());
    assert_eq!(after - before, 0, "allocations in the per-sample methods");
    // The counter does count (a growing Vec allocates).
    let v: Vec<u64> = (0..4).map(|i| i + after).collect();
    assert!(counting_alloc::count() > after && v.len() == 4);
}

// ---------------------------------------------------------------- profiles

fn field_of(e: SensorError) -> String {
    match e {
        SensorError::Invalid { field, .. } => field,
        other => format!("not Invalid: {other}"),
    }
}

#[test]
fn named_profiles_are_valid_and_round_trip_through_toml() {
    for name in [ProfileName::Thesis, ProfileName::Off] {
        let p = name.profile();
        p.validate().expect("valid");
        assert_eq!(SensorProfile::named(name.name()), Ok(p.clone()));
        let text = p.to_toml_string().expect("serializes");
        assert_eq!(SensorProfile::from_toml_str(&text), Ok(p));
    }
    assert_eq!(
        SensorProfile::named("loud"),
        Err(SensorError::UnknownProfile {
            name: "loud".to_string()
        })
    );
    // Every device is built from each profile.
    let p = SensorProfile::off();
    assert!(Imu::new(&p.imu, 0).is_ok());
    assert!(Encoders::new(&p.encoder).is_ok());
    assert!(Motors::new(&p.motor, 0).is_ok());
    assert!(TruthModel::new(&params(), p.imu.position_body_m).is_ok());
}

/// The example in `profile.rs`'s documentation.
const DOC_EXAMPLE: &str = r#"
[imu]
rate_hz = 200.0
raw_rate_hz = 760.0
oversampling = true
position_body_m = [0.0, 0.0, 0.40]
gyro_white_rad_s_sqrt_hz = 8.73e-5
gyro_bias_rad_s = [3.49e-3, -2.62e-3, 1.75e-3]
gyro_bias_walk_rad_s2_sqrt_hz = 5.0e-5
gyro_lsb_rad_s = 2.66e-4
accel_white_std_m_s2 = 0.04
accel_bias_m_s2 = [0.03, -0.02, 0.05]
accel_lsb_m_s2 = 1.2e-3

[[imu.gyro_vibration]]
centre_hz = 10.0
width_hz = 2.0
sections = 1
std_rad_s = 0.004

[encoder]
counts_per_wheel_rev = 56463.36
quantized = true

[motor]
loop_rate_hz = 200.0
wheel_torque_constant_nm_a = 0.923595
max_torque_nm = 3.75
current_lag_s = 5.0e-4
delay_samples = 1
current_noise_std_a = 0.02
"#;

#[test]
fn the_documented_toml_shape_parses_and_defaults_apply() {
    let p = SensorProfile::from_toml_str(DOC_EXAMPLE).expect("parses");
    assert_eq!(p.imu.gyro_vibration.len(), 1);
    assert_eq!(p.motor, SensorProfile::thesis().motor);
    // Optional fields may be left out.
    let minimal = DOC_EXAMPLE
        .replace("sections = 1\n", "")
        .replace("quantized = true\n", "")
        .replace("accel_bias_m_s2 = [0.03, -0.02, 0.05]\n", "");
    let q = SensorProfile::from_toml_str(&minimal).expect("parses");
    assert_eq!(q.imu.gyro_vibration[0].sections, 1);
    assert!(q.encoder.quantized);
    assert_eq!(q.imu.accel_bias_m_s2, [0.0; 3]);
}

#[test]
fn unknown_fields_and_bad_values_are_refused_with_the_field() {
    let unknown = DOC_EXAMPLE.replace("[encoder]\n", "[encoder]\ncpr = 4\n");
    match SensorProfile::from_toml_str(&unknown) {
        Err(SensorError::Parse { message }) => assert!(message.contains("cpr"), "{message}"),
        other => panic!("expected a parse error, got {other:?}"),
    }
    let cases: [(&str, &str, &str); 9] = [
        (
            "gyro_white_rad_s_sqrt_hz = 8.73e-5",
            "gyro_white_rad_s_sqrt_hz = -1.0",
            "imu.gyro_white_rad_s_sqrt_hz",
        ),
        ("rate_hz = 200.0\nraw", "rate_hz = 0.0\nraw", "imu.rate_hz"),
        (
            "raw_rate_hz = 760.0",
            "raw_rate_hz = 100.0",
            "imu.raw_rate_hz",
        ),
        (
            "raw_rate_hz = 760.0",
            "raw_rate_hz = 4000.0",
            "imu.raw_rate_hz",
        ),
        (
            "width_hz = 2.0",
            "width_hz = 0.0",
            "imu.gyro_vibration[0].width_hz",
        ),
        (
            "centre_hz = 10.0",
            "centre_hz = 400.0",
            "imu.gyro_vibration[0].centre_hz",
        ),
        (
            "counts_per_wheel_rev = 56463.36",
            "counts_per_wheel_rev = -3.0",
            "encoder.counts_per_wheel_rev",
        ),
        (
            "current_lag_s = 5.0e-4",
            "current_lag_s = -5.0e-4",
            "motor.current_lag_s",
        ),
        (
            "max_torque_nm = 3.75",
            "max_torque_nm = 0.0",
            "motor.max_torque_nm",
        ),
    ];
    for (from, to, field) in cases {
        assert!(DOC_EXAMPLE.contains(from), "{from}");
        let text = DOC_EXAMPLE.replace(from, to);
        let err = SensorProfile::from_toml_str(&text).err().map(field_of);
        assert_eq!(err.as_deref(), Some(field), "{to}");
    }
    // The constructors check too.
    let mut imu = SensorProfile::thesis().imu;
    imu.gyro_vibration[2].sections = 5;
    let err = Imu::new(&imu, 0).err().map(field_of);
    assert_eq!(err.as_deref(), Some("imu.gyro_vibration[2].sections"));
    let mut imu = SensorProfile::thesis().imu;
    imu.accel_white_std_m_s2 = f64::NAN;
    let err = Imu::new(&imu, 0).err().map(field_of);
    assert_eq!(err.as_deref(), Some("imu.accel_white_std_m_s2"));
    let err = TruthModel::new(&params(), [0.0, f64::INFINITY, 0.0])
        .err()
        .map(field_of);
    assert_eq!(err.as_deref(), Some("imu.position_body_m"));
    let err = Encoders::new(&EncoderConfig {
        counts_per_wheel_rev: 0.0,
        quantized: true,
    })
    .err()
    .map(field_of);
    assert_eq!(err.as_deref(), Some("encoder.counts_per_wheel_rev"));
    // As a config error of the crate, under `sensors.`.
    let e = SensorError::Invalid {
        field: "imu.rate_hz".into(),
        value: "0".into(),
        rule: "r".into(),
    };
    match ConfigError::from(e) {
        ConfigError::Invalid { field, .. } => assert_eq!(field, "sensors.imu.rate_hz"),
    }
}
