//! One allocation with the QP allocator (saturation-aware, Sec. issue 9) on
//! the robot's decoupling matrix: inside the feasible set (the unconstrained
//! optimum is taken) and outside it (the active-set enumeration runs), beside
//! plain clipping.

use bbr_core::control::qp_allocate::{DEFAULT_YAW_WEIGHT, QpAllocator};
use bbr_core::control::{Allocation, AllocationMethod};
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Matrix3, Vector3};
use std::hint::black_box;

/// The decoupling matrix of Eq. 4.8 at α = 45°, β = 0 (wheels at 0°, 120°,
/// −120°), τ_z counter-clockwise.
fn robot_m() -> Matrix3<f64> {
    let alpha = 45f64.to_radians();
    let (sa, ca) = alpha.sin_cos();
    let b = [0.0, 120f64.to_radians(), -120f64.to_radians()];
    Matrix3::from_fn(|i, j| match j {
        0 => 2.0 * b[i].cos() / (3.0 * ca),
        1 => 2.0 * b[i].sin() / (3.0 * ca),
        _ => -1.0 / (3.0 * sa),
    })
}

fn bench(c: &mut Criterion) {
    let m = robot_m();
    let qp = match QpAllocator::new(m, 3.75, DEFAULT_YAW_WEIGHT) {
        Ok(q) => q,
        Err(e) => panic!("allocator: {e}"),
    };
    let inside = Vector3::new(1.0, -0.5, 0.2);
    let outside = Vector3::new(6.0, -2.0, 3.0);
    c.bench_function("qp_allocate_inside", |b| {
        b.iter(|| qp.allocate(black_box(&inside)))
    });
    c.bench_function("qp_allocate_saturated", |b| {
        b.iter(|| qp.allocate(black_box(&outside)))
    });
    let clip = Allocation::new(m, 3.75, AllocationMethod::Clip);
    if let Some(clip) = clip {
        c.bench_function("clip_allocate_saturated", |b| {
            b.iter(|| clip.allocate(black_box(&outside)))
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
