//! Estimators and filters on synthetic data, and the allocation test of
//! every step function (a counting global allocator: its own test binary).
//!
//! The noise comes from a small seeded PRNG written here (splitmix64 and
//! Box-Muller), so the figures are reproducible.

use bbr_core::estimate::attitude_ekf::AccelUpdate;
use bbr_core::estimate::{
    AttitudeEkf, AttitudeEkfSettings, BallAxisModel, BallKf, BallKfSettings, ComplementaryFilter,
    Odometry, OdometryGeometry, body_rates_from_euler_rates, world_from_body,
};
use bbr_core::filter::biquad::{Biquad, BiquadCoefficients};
use bbr_core::filter::fir::Fir;
use bbr_core::filter::fir_design::thesis_torque_fir;
use bbr_core::filter::oversample::GyroOversampler;
use nalgebra::{Vector2, Vector3};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::f64::consts::PI;

// ---------------------------------------------------------------------------
// A counting allocator: per thread, so that the other tests running in
// parallel do not count.

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> usize {
    ALLOCATIONS.with(|c| c.get())
}

// ---------------------------------------------------------------------------
// A seeded PRNG: splitmix64 + Box-Muller.

struct Rng {
    state: u64,
    spare: Option<f64>,
}

impl Rng {
    fn new(seed: u64) -> Self {
        Self {
            state: seed,
            spare: None,
        }
    }
    fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        if let Some(s) = self.spare.take() {
            return s;
        }
        let (u1, u2) = (self.uniform(), self.uniform());
        let r = (-2.0 * u1.ln()).sqrt();
        let t = 2.0 * PI * u2;
        self.spare = Some(r * t.sin());
        r * t.cos()
    }
    fn normal3(&mut self, sigma: f64) -> Vector3<f64> {
        Vector3::new(self.normal(), self.normal(), self.normal()) * sigma
    }
}

const G: f64 = 9.80665;
const FS: f64 = 200.0;
const DT: f64 = 1.0 / FS;

fn thesis_m() -> nalgebra::Matrix3<f64> {
    let (a, b) = (2.0_f64.sqrt() / 3.0, 6.0_f64.sqrt() / 3.0);
    nalgebra::Matrix3::new(2.0 * a, 0.0, -a, -a, b, -a, -a, -b, -a)
}

// ---------------------------------------------------------------------------

#[test]
fn step_functions_do_not_allocate() {
    let mut cf = ComplementaryFilter::thesis();
    let mut ekf = AttitudeEkf::new(AttitudeEkfSettings::builder().build().unwrap()).unwrap();
    let bx = BallAxisModel {
        accel_per_tilt_m_s2_rad: -6.31,
        accel_per_torque_m_s2_nm: -2.39,
    };
    let mut kf = BallKf::new(BallKfSettings::builder(bx, bx).build().unwrap()).unwrap();
    let geom = OdometryGeometry::new(0.115, 0.05, thesis_m()).unwrap();
    let mut odo = Odometry::new(geom, DT).unwrap();
    let mut fir1: Fir<f64, 5> = Fir::new(thesis_torque_fir().unwrap());
    let mut fir3: Fir<Vector3<f64>, 5> = Fir::new(thesis_torque_fir().unwrap());
    let mut fir_long: Fir<f64, 33> = Fir::new([1.0 / 33.0; 33]);
    let mut bq: Biquad<Vector3<f64>> =
        Biquad::new(BiquadCoefficients::notch(FS, 37.0, 2.0).unwrap());
    let mut over = GyroOversampler::new();
    let mut rng = Rng::new(3);
    let mut acc = 0.0;

    let before = allocations();
    for k in 0..2000 {
        let t = k as f64 * DT;
        let gyro = rng.normal3(0.01);
        let accel = Vector3::new(0.1 * t.sin(), -0.2, G) + rng.normal3(0.05);
        for _ in 0..4 {
            over.push(gyro);
        }
        let g = over.take_or_hold();
        let a = cf.step(&g, &accel);
        let e = ekf.step(&g, &accel);
        let phi = Vector3::new(t, -0.5 * t, 0.2 * t.sin());
        let o = odo.step(&phi, &e.psi_rad);
        let tau = Vector3::new(0.1 * t.cos(), 0.0, 0.01);
        let b = kf.step(&e.psi_rad, &tau, Some(&o.position_m));
        let y1 = fir1.step(tau[0]);
        let y3 = fir3.step(tau);
        let yl = fir_long.step(tau[1]);
        let yb = bq.step(tau);
        acc += a.psi_rad[0] + e.psi_rad[1] + b.velocity_m_s[0] + y1 + y3[2] + yl + yb[0];
    }
    let after = allocations();
    assert!(acc.is_finite());
    assert_eq!(
        after - before,
        0,
        "allocations in 2000 ticks of the estimators"
    );
}

// ---------------------------------------------------------------------------
// Attitude: the EKF against the complementary filter.

/// The true motion: tilts as sinusoids around an offset, yaw turning.
fn truth(t: f64) -> (Vector3<f64>, Vector3<f64>) {
    let (ax, ay) = (5.0_f64.to_radians(), 3.0_f64.to_radians());
    let (wx, wy) = (2.0 * PI * 0.5, 2.0 * PI * 0.3);
    let psi = Vector3::new(
        ax * (wx * t).sin() + 1.0_f64.to_radians(),
        ay * (wy * t + 1.0).sin(),
        0.1 * t,
    );
    let dpsi = Vector3::new(
        ax * wx * (wx * t).cos(),
        ay * wy * (wy * t + 1.0).cos(),
        0.1,
    );
    (psi, dpsi)
}

struct AttitudeRun {
    cf_rms_deg: f64,
    ekf_rms_deg: f64,
    cf_rate_rms_deg_s: f64,
    ekf_rate_rms_deg_s: f64,
    bias_err_deg_s: Vector3<f64>,
}

/// Runs both filters for `seconds` on the synthetic IMU; RMS of the tilt
/// error (ψx and ψy together) over the last `seconds − settle_s`.
fn attitude_run(
    seed: u64,
    seconds: f64,
    settle_s: f64,
    bursts: bool,
    ekf_settings: AttitudeEkfSettings,
) -> AttitudeRun {
    let bias = Vector3::new(1.0, -0.7, 0.4).map(f64::to_radians);
    let sigma_g = ekf_settings.gyro_noise_density_rad_s_sqrt_hz * FS.sqrt();
    let sigma_a = 0.1;
    let mut rng = Rng::new(seed);
    let mut cf = ComplementaryFilter::thesis();
    let mut ekf = AttitudeEkf::new(ekf_settings).unwrap();
    let (psi0, _) = truth(0.0);
    cf.reset(&psi0);
    ekf.reset(&psi0, &Vector3::zeros());
    let n = (seconds * FS) as usize;
    let (mut se_cf, mut se_ekf, mut sr_cf, mut sr_ekf, mut count) = (0.0, 0.0, 0.0, 0.0, 0);
    for k in 1..=n {
        let t = k as f64 * DT;
        let (psi, dpsi) = truth(t);
        // The gyro's sample of the mean rate over the tick ≈ the rate at its middle.
        let (psi_m, dpsi_m) = truth(t - DT / 2.0);
        let gyro = body_rates_from_euler_rates(&psi_m, &dpsi_m) + bias + rng.normal3(sigma_g);
        let mut a_world = Vector3::zeros();
        if bursts && (t % 2.0) < 0.25 {
            // A bump: 4 m/s² up and 2 m/s² sideways for 0.25 s every 2 s.
            a_world = Vector3::new(2.0, 0.0, 4.0);
        }
        let accel = world_from_body(&psi).transpose() * (a_world + Vector3::new(0.0, 0.0, G))
            + rng.normal3(sigma_a);
        let c = cf.step(&gyro, &accel);
        let e = ekf.step(&gyro, &accel);
        if t >= settle_s {
            let ec = (c.psi_rad - psi).fixed_rows::<2>(0).norm_squared();
            let ee = (e.psi_rad - psi).fixed_rows::<2>(0).norm_squared();
            se_cf += ec;
            se_ekf += ee;
            sr_cf += (c.psi_dot_rad_s - dpsi).fixed_rows::<2>(0).norm_squared();
            sr_ekf += (e.psi_dot_rad_s - dpsi).fixed_rows::<2>(0).norm_squared();
            count += 1;
        }
    }
    let rms = |s: f64| (s / count as f64).sqrt().to_degrees();
    AttitudeRun {
        cf_rms_deg: rms(se_cf),
        ekf_rms_deg: rms(se_ekf),
        cf_rate_rms_deg_s: rms(sr_cf),
        ekf_rate_rms_deg_s: rms(sr_ekf),
        bias_err_deg_s: (ekf.bias_rad_s() - bias).map(f64::to_degrees),
    }
}

fn ekf_settings() -> AttitudeEkfSettings {
    AttitudeEkfSettings::builder()
        .gyro_noise_density_rad_s_sqrt_hz(0.01_f64.to_radians())
        .gyro_bias_walk_rad_s2_sqrt_hz(1e-4)
        .accel_noise_m_s2(0.1)
        .build()
        .unwrap()
}

#[test]
fn ekf_estimates_the_bias_and_beats_the_complementary_filter() {
    let r = attitude_run(11, 60.0, 20.0, false, ekf_settings());
    eprintln!(
        "tilt RMS: complementary {:.4}°, EKF {:.4}°; rate RMS: complementary {:.4}°/s, \
         EKF {:.4}°/s; bias error {:?} °/s",
        r.cf_rms_deg, r.ekf_rms_deg, r.cf_rate_rms_deg_s, r.ekf_rate_rms_deg_s, r.bias_err_deg_s
    );
    // The complementary filter's steady bias error is b·γ/((1−γ) f_s)
    // = 0.495 s × |(1.0, 0.7)°/s| = 0.60°; noise adds a little.
    assert!(r.cf_rms_deg > 0.5 && r.cf_rms_deg < 0.8, "{}", r.cf_rms_deg);
    assert!(
        r.ekf_rms_deg < r.cf_rms_deg / 10.0,
        "EKF {} vs CF {}",
        r.ekf_rms_deg,
        r.cf_rms_deg
    );
    // The bias across the vertical (≈ x, y at small tilt) is found.
    assert!(r.bias_err_deg_s[0].abs() < 0.05 && r.bias_err_deg_s[1].abs() < 0.05);
    // And the bias-corrected rates are better than the raw gyro's.
    assert!(r.ekf_rate_rms_deg_s < r.cf_rate_rms_deg_s / 2.0);
}

#[test]
fn gating_the_accelerometer_helps_during_bumps() {
    let gated = attitude_run(5, 40.0, 10.0, true, ekf_settings());
    let open = AttitudeEkfSettings {
        accel_tolerance_m_s2: 1e9,
        accel_reject_m_s2: 1e9,
        ..ekf_settings()
    };
    let ungated = attitude_run(5, 40.0, 10.0, true, open);
    eprintln!(
        "with bumps: EKF gated {:.4}°, ungated {:.4}°, complementary {:.4}°",
        gated.ekf_rms_deg, ungated.ekf_rms_deg, gated.cf_rms_deg
    );
    assert!(gated.ekf_rms_deg < ungated.ekf_rms_deg / 3.0);
    assert!(gated.ekf_rms_deg < gated.cf_rms_deg / 5.0);
}

#[test]
fn ekf_reports_rejection_of_a_bump() {
    let mut ekf = AttitudeEkf::new(ekf_settings()).unwrap();
    ekf.reset(&Vector3::zeros(), &Vector3::zeros());
    ekf.step(&Vector3::zeros(), &Vector3::new(0.0, 0.0, G + 3.0));
    assert_eq!(ekf.last_accel_update(), AccelUpdate::RejectedMagnitude);
    ekf.step(&Vector3::zeros(), &Vector3::new(0.0, 0.0, G));
    assert!(matches!(ekf.last_accel_update(), AccelUpdate::Used { .. }));
}

// ---------------------------------------------------------------------------
// The ball: the KF on the linear model, against differentiated odometry.

#[test]
fn ball_kf_tracks_a_trajectory() {
    let (c, d) = (-6.31, -2.39);
    let model = BallAxisModel {
        accel_per_tilt_m_s2_rad: c,
        accel_per_torque_m_s2_nm: d,
    };
    let (sigma_psi, sigma_tau, sigma_p, q_true) = (0.2_f64.to_radians(), 0.05, 1e-3, 0.05);
    let settings = BallKfSettings::builder(model, model)
        .tilt_std_rad(sigma_psi)
        .torque_std_nm(sigma_tau)
        .position_std_m(sigma_p)
        .accel_noise_density_m_s2_sqrt_hz(q_true)
        .build()
        .unwrap();
    let mut kf = BallKf::new(settings).unwrap();
    let mut rng = Rng::new(99);
    // Truth on a 10× finer grid, inputs varying continuously.
    let sub = 10;
    let h = DT / sub as f64;
    let mut x = Vector2::new(0.0, 0.0);
    let mut v = Vector2::new(0.3, -0.2);
    kf.reset(&x, &v);
    let tilt = |t: f64| {
        Vector3::new(
            2.0_f64.to_radians() * (2.0 * PI * 0.4 * t).sin(),
            1.5_f64.to_radians() * (2.0 * PI * 0.25 * t + 0.5).sin(),
            0.0,
        )
    };
    let torque = |t: f64| {
        Vector3::new(
            0.3 * (2.0 * PI * 1.1 * t).sin(),
            0.2 * (2.0 * PI * 0.7 * t).cos(),
            0.0,
        )
    };
    let n = 8000;
    let (mut se_p, mut se_v, mut se_fd, mut count) = (0.0, 0.0, 0.0, 0);
    let mut prev_meas = x;
    let mut max_dist: f64 = 0.0;
    for k in 0..n {
        let t0 = k as f64 * DT;
        // The command held over the tick, and the torque actually applied.
        let tau_cmd = torque(t0);
        let tau_err = Vector3::new(rng.normal(), rng.normal(), 0.0) * sigma_tau;
        for j in 0..sub {
            let t = t0 + j as f64 * h;
            let psi = tilt(t);
            let tau = tau_cmd + tau_err;
            let w = Vector2::new(rng.normal(), rng.normal()) * (q_true / h.sqrt());
            let a = Vector2::new(c * psi[1] + d * tau[1], c * psi[0] + d * tau[0]) + w;
            x += v * h + a * (h * h / 2.0);
            v += a * h;
        }
        let meas = x + Vector2::new(rng.normal(), rng.normal()) * sigma_p;
        let psi_meas = tilt(t0) + Vector3::new(rng.normal(), rng.normal(), 0.0) * sigma_psi;
        let e = kf.step(&psi_meas, &tau_cmd, Some(&meas));
        let fd = (meas - prev_meas) / DT;
        prev_meas = meas;
        max_dist = max_dist.max(x.norm());
        if k >= 400 {
            se_p += (e.position_m - x).norm_squared();
            se_v += (e.velocity_m_s - v).norm_squared();
            se_fd += (fd - v).norm_squared();
            count += 1;
        }
    }
    let rms = |s: f64| (s / (2 * count) as f64).sqrt();
    let (rp, rv, rfd) = (rms(se_p), rms(se_v), rms(se_fd));
    eprintln!(
        "ball KF per axis: position RMS {:.3} mm (odometry σ {:.1} mm), velocity RMS {:.4} m/s \
         (differenced odometry {:.4} m/s); ball travelled up to {:.2} m",
        rp * 1e3,
        sigma_p * 1e3,
        rv,
        rfd,
        max_dist
    );
    assert!(max_dist > 0.5, "the ball moves: {max_dist}");
    assert!(rp < 0.8 * sigma_p, "position RMS {rp}");
    assert!(rv < rfd / 10.0, "velocity RMS {rv} vs {rfd}");
    assert!(rv < 0.02, "velocity RMS {rv}");
}

#[test]
fn odometry_then_ball_kf_on_quantised_encoders() {
    // Wheel angles from a straight run at 0.4 m/s along a 30° heading,
    // yaw 0.5 rad, body still; 4096-count encoders behind a 27.57:1 gear
    // give wheel-angle steps of 2π/(4096·27.57).
    let geom = OdometryGeometry::new(0.115, 0.05, thesis_m()).unwrap();
    let mut odo = Odometry::new(geom, DT).unwrap();
    let model = BallAxisModel {
        accel_per_tilt_m_s2_rad: -6.31,
        accel_per_torque_m_s2_nm: -2.39,
    };
    let settings = BallKfSettings::builder(model, model)
        .position_std_m(1e-4)
        .build()
        .unwrap();
    let mut kf = BallKf::new(settings).unwrap();
    let psi: Vector3<f64> = Vector3::new(0.0, 0.0, 0.5);
    let v_world = Vector2::new(0.4 * (PI / 6.0).cos(), 0.4 * (PI / 6.0).sin());
    // Body-axis velocity and the wheel rates of Eq. 4.37 inverted:
    // φ̇ = M⁻ᵀ φ̇_xyz, φ̇_x = ẏ_b/r_W, φ̇_y = −ẋ_b/r_W.
    let (s, c) = psi[2].sin_cos();
    let vb = Vector2::new(
        c * v_world[0] + s * v_world[1],
        -s * v_world[0] + c * v_world[1],
    );
    let virt = Vector3::new(vb[1] / 0.05, -vb[0] / 0.05, 0.0);
    let phid = thesis_m().transpose().try_inverse().unwrap() * virt;
    let q = 2.0 * PI / (4096.0 * 27.57);
    let mut last = None;
    for k in 0..=1000 {
        let t = k as f64 * DT;
        let phi = (phid * t).map(|p| (p / q).round() * q);
        let o = odo.step(&phi, &psi);
        let e = kf.step(&Vector3::zeros(), &Vector3::zeros(), Some(&o.position_m));
        last = Some((o, e, t));
    }
    let (o, e, t) = last.unwrap();
    assert!(
        (o.position_m - v_world * t).norm() < 1e-4,
        "{}",
        o.position_m
    );
    assert!(
        (e.velocity_m_s - v_world).norm() < 5e-3,
        "{}",
        e.velocity_m_s
    );
}
