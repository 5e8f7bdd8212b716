//! Benchmarks of the 3D model: f(x, u) and one RK4 step (target: under 2 µs).

use bbr::plant::model3d::{State, Torques};
use bbr::plant::pose_model::PoseBallBot;
use bbr::plant::{BallBot, Dynamics, Kinematics, RobotConfig, RobotParams, rk4_step};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let p = RobotParams::from_config(&RobotConfig::thesis())
        .expect("valid")
        .model;
    let x = State::from_row_slice(&[0.1, -0.2, 0.15, -0.1, 0.3, 0.2, 0.1, 0.5, -0.4, 1.0]);
    let u = Torques::new(0.5, -0.3, 0.2);
    for kin in [Kinematics::Physical, Kinematics::Thesis] {
        let model = BallBot::new(p, kin);
        c.bench_function(&format!("f(x,u) 3D {}", kin.name()), |b| {
            b.iter(|| model.derivative(black_box(&x), black_box(&u)))
        });
        c.bench_function(&format!("rk4 step 3D {}", kin.name()), |b| {
            b.iter(|| rk4_step(&model, black_box(&x), black_box(&u), 1e-3))
        });
    }
    let pose = PoseBallBot::new(p);
    let xp = PoseBallBot::from_euler(&BallBot::new(p, Kinematics::Physical), &x);
    c.bench_function("rk4 step 3D pose form", |b| {
        b.iter(|| rk4_step(&pose, black_box(&xp), black_box(&u), 1e-3))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
