//! The saturation-aware allocator against clarabel (an interior-point
//! solver, the reference) on the same QP, and its allocation-freedom.
//!
//! The QP (see `bbr_core::control::qp_allocate`): minimize
//! ((Vw)_x − τx)² + ((Vw)_y − τy)² + ρ_z ((Vw)_z − τz)² over |w_i| ≤ τ_max.
//! It is strictly convex, so the wheel torques are compared directly.

#![allow(non_snake_case)]

use bbr_core::control::qp_allocate::{DEFAULT_YAW_WEIGHT, QpAllocator};
use bbr_core::control::{Allocation, AllocationMethod};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus,
};
use nalgebra::{Matrix3, Vector3};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

// A counting allocator, per thread (the other tests run in parallel).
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

/// splitmix64.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [a, b).
    fn uniform(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// The decoupling matrix of Eq. 4.8 (w = M τ̃) for wheels at azimuths β,
/// β ± 120° and contact angle α, τ_z counter-clockwise.
fn decoupling(alpha_rad: f64, beta_rad: f64) -> Matrix3<f64> {
    let (sa, ca) = alpha_rad.sin_cos();
    let b = [
        beta_rad,
        beta_rad + 120f64.to_radians(),
        beta_rad - 120f64.to_radians(),
    ];
    Matrix3::from_fn(|i, j| match j {
        0 => 2.0 * b[i].cos() / (3.0 * ca),
        1 => 2.0 * b[i].sin() / (3.0 * ca),
        _ => -1.0 / (3.0 * sa),
    })
}

/// clarabel's solution of the same QP: ½ wᵀ P w + qᵀ w with P = 2H,
/// q = −2 Vᵀ D τ̃, and [I; −I] w + s = τ_max, s ≥ 0.
fn clarabel_solve(
    m: &Matrix3<f64>,
    tau_max: f64,
    yaw_weight: f64,
    tau: &Vector3<f64>,
) -> Vector3<f64> {
    let v = m.try_inverse().expect("invertible");
    let d = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, yaw_weight));
    let h = v.transpose() * d * v;
    let h = (h + h.transpose()) * 0.5;
    let q = -2.0 * v.transpose() * d * tau;
    let mut upper = [[0.0; 3]; 3];
    for (i, row) in upper.iter_mut().enumerate() {
        for (j, e) in row.iter_mut().enumerate() {
            if j >= i {
                *e = 2.0 * h[(i, j)];
            }
        }
    }
    let P = CscMatrix::from(&upper);
    let A = CscMatrix::from(&[
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [-1.0, 0.0, 0.0],
        [0.0, -1.0, 0.0],
        [0.0, 0.0, -1.0],
    ]);
    let b = vec![tau_max; 6];
    let cones = [NonnegativeConeT(6)];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-13)
        .tol_gap_rel(1e-13)
        .tol_feas(1e-13)
        .tol_ktratio(1e-10)
        .max_iter(200)
        .build()
        .expect("settings");
    let mut solver =
        DefaultSolver::new(&P, q.as_slice(), &A, &b, &cones, settings).expect("clarabel setup");
    solver.solve();
    assert!(
        matches!(
            solver.solution.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        ),
        "clarabel: {:?} for τ̃ = {tau}",
        solver.solution.status
    );
    Vector3::new(
        solver.solution.x[0],
        solver.solution.x[1],
        solver.solution.x[2],
    )
}

#[test]
fn agrees_with_clarabel_on_random_inputs() {
    let mut rng = Rng(0x5eed);
    let tau_max = 3.75;
    let mut worst_w = 0.0f64;
    let mut worst_obj = 0.0f64;
    let (mut inside, mut outside) = (0usize, 0usize);
    let robot = decoupling(45f64.to_radians(), 0.0);
    for n in 0..2000 {
        // Half on the robot, half on other geometries and yaw weights.
        let (m, rho) = if n % 2 == 0 {
            (robot, DEFAULT_YAW_WEIGHT)
        } else {
            (
                decoupling(
                    rng.uniform(20.0, 70.0).to_radians(),
                    rng.uniform(-180.0, 180.0).to_radians(),
                ),
                10f64.powf(rng.uniform(-4.0, 2.0)),
            )
        };
        // Magnitudes from well inside to far outside the feasible set.
        let scale = [1.0, 3.0, 6.0, 15.0][(n / 2) % 4];
        let tau = Vector3::from_fn(|_, _| rng.uniform(-scale, scale));
        let q = QpAllocator::new(m, tau_max, rho).expect("allocator");
        let got = q.allocate(&tau);
        if got.saturated {
            outside += 1;
        } else {
            inside += 1;
        }
        let reference = clarabel_solve(&m, tau_max, rho, &tau);
        assert!(got.wheel_nm.iter().all(|w| w.abs() <= tau_max));
        let dw = (got.wheel_nm - reference).amax();
        let (jo, jr) = (
            q.objective(&tau, &got.wheel_nm),
            q.objective(&tau, &reference),
        );
        worst_w = worst_w.max(dw);
        // Ours is never worse than clarabel's (which may sit a hair inside).
        worst_obj = worst_obj.max(jo - jr);
        assert!(
            dw < 1e-6,
            "case {n}: τ̃ = {tau}, ours {}, clarabel {reference}, |Δw| {dw:e}",
            got.wheel_nm
        );
    }
    println!(
        "QP allocator vs clarabel over {} cases ({inside} inside, {outside} outside the box): \
         worst |Δw| {worst_w:.2e} N m, worst J(ours) − J(clarabel) {worst_obj:.2e} N² m²",
        inside + outside
    );
    assert!(inside > 300 && outside > 300, "{inside} / {outside}");
    assert!(worst_obj < 1e-9);
    // README, "Torque allocation under saturation": to 1e-8 N m (4.8e-9
    // measured; clarabel at its default tolerance is the reference).
    assert!(worst_w < 1e-8, "{worst_w:e}");
}

#[test]
fn allocate_allocates_nothing() {
    let m = decoupling(45f64.to_radians(), 0.0);
    let q = QpAllocator::new(m, 3.75, DEFAULT_YAW_WEIGHT).expect("allocator");
    let a = Allocation::new(m, 3.75, AllocationMethod::qp()).expect("allocation");
    let mut rng = Rng(7);
    let inputs: Vec<Vector3<f64>> = (0..1000)
        .map(|_| Vector3::from_fn(|_, _| rng.uniform(-12.0, 12.0)))
        .collect();
    let mut sum = 0.0;
    let before = allocations();
    for t in &inputs {
        sum += q.allocate(t).wheel_nm.sum();
        sum += a.allocate(t).wheel_nm.sum();
    }
    let after = allocations();
    assert_eq!(after - before, 0, "allocate() allocated");
    assert!(sum.is_finite());
}

#[test]
fn qp_dispatch_matches_the_allocator_and_clip_is_unchanged() {
    let m = decoupling(45f64.to_radians(), 0.0);
    let q = QpAllocator::new(m, 3.75, DEFAULT_YAW_WEIGHT).expect("allocator");
    let a = Allocation::new(m, 3.75, AllocationMethod::qp()).expect("allocation");
    let c = Allocation::new(m, 3.75, AllocationMethod::default()).expect("allocation");
    assert_eq!(AllocationMethod::default(), AllocationMethod::Clip);
    let t = Vector3::new(7.0, -1.0, 2.0);
    assert_eq!(a.allocate(&t), q.allocate(&t));
    let raw = m * t;
    assert_eq!(c.allocate(&t).wheel_nm, raw.map(|w| w.clamp(-3.75, 3.75)));
}
