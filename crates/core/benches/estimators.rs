//! One step of each estimator and filter of the 200 Hz loop: the
//! complementary filter (Eq. 5.1), the attitude EKF, the ball KF, the
//! odometry, the 5-tap torque FIR (on one channel and on three), a biquad
//! and the gyro oversampler's tick.

use bbr_core::estimate::{
    AttitudeEkf, AttitudeEkfSettings, BallAxisModel, BallKf, BallKfSettings, ComplementaryFilter,
    Odometry, OdometryGeometry,
};
use bbr_core::filter::biquad::{Biquad, BiquadCoefficients};
use bbr_core::filter::fir::Fir;
use bbr_core::filter::fir_design::thesis_torque_fir;
use bbr_core::filter::oversample::GyroOversampler;
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Vector2, Vector3};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let gyro = Vector3::new(0.01, -0.02, 0.005);
    let accel = Vector3::new(0.1, -0.2, 9.8);

    let mut cf = ComplementaryFilter::thesis();
    c.bench_function("complementary_step", |b| {
        b.iter(|| cf.step(black_box(&gyro), black_box(&accel)))
    });

    let mut ekf =
        AttitudeEkf::new(AttitudeEkfSettings::builder().build().expect("settings")).expect("ekf");
    c.bench_function("attitude_ekf_step", |b| {
        b.iter(|| ekf.step(black_box(&gyro), black_box(&accel)))
    });

    let model = BallAxisModel {
        accel_per_tilt_m_s2_rad: -6.31,
        accel_per_torque_m_s2_nm: -2.39,
    };
    let mut kf = BallKf::new(
        BallKfSettings::builder(model, model)
            .build()
            .expect("settings"),
    )
    .expect("kf");
    let psi = Vector3::new(0.01, -0.02, 0.3);
    let tau = Vector3::new(0.1, -0.1, 0.0);
    let pos = Vector2::new(0.1, 0.2);
    c.bench_function("ball_kf_step", |b| {
        b.iter(|| kf.step(black_box(&psi), black_box(&tau), Some(black_box(&pos))))
    });

    let (a, s) = (2.0_f64.sqrt() / 3.0, 6.0_f64.sqrt() / 3.0);
    let m = nalgebra::Matrix3::new(2.0 * a, 0.0, -a, -a, s, -a, -a, -s, -a);
    let mut odo = Odometry::new(
        OdometryGeometry::new(0.115, 0.05, m).expect("geometry"),
        0.005,
    )
    .expect("odometry");
    let mut phi = Vector3::zeros();
    let dphi = Vector3::new(0.01, -0.02, 0.005);
    c.bench_function("odometry_step", |b| {
        b.iter(|| {
            phi += dphi;
            odo.step(black_box(&phi), black_box(&psi))
        })
    });

    let taps = thesis_torque_fir().expect("design");
    let mut fir1: Fir<f64, 5> = Fir::new(taps);
    let mut x = 0.0;
    c.bench_function("fir5_step_scalar", |b| {
        b.iter(|| {
            x += 0.1;
            fir1.step(black_box(x))
        })
    });
    let mut fir3: Fir<Vector3<f64>, 5> = Fir::new(taps);
    c.bench_function("fir5_step_3_torques", |b| {
        b.iter(|| fir3.step(black_box(tau)))
    });

    let mut bq: Biquad<Vector3<f64>> =
        Biquad::new(BiquadCoefficients::notch(200.0, 37.0, 2.0).expect("notch"));
    c.bench_function("biquad_step_3_channels", |b| {
        b.iter(|| bq.step(black_box(tau)))
    });

    let mut over = GyroOversampler::new();
    c.bench_function("oversampler_4_push_take", |b| {
        b.iter(|| {
            for _ in 0..4 {
                over.push(black_box(gyro));
            }
            over.take_or_hold()
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
