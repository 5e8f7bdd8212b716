//! The model's hot path allocates nothing: f(x, u) and RK4 steps of both
//! forms of the 3D model under a counting global allocator.

use bbr::plant::model3d::{State, Torques};
use bbr::plant::pose_model::PoseBallBot;
use bbr::plant::{BallBot, Kinematics, LinearModel, RobotConfig, RobotParams, rk4_step};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn rk4_steps_of_the_3d_model_do_not_allocate() {
    let p = RobotParams::from_config(&RobotConfig::thesis())
        .unwrap()
        .model;
    let thesis = BallBot::new(p, Kinematics::Thesis);
    let physical = BallBot::new(p, Kinematics::Physical);
    let pose = PoseBallBot::new(p);
    let lin = LinearModel::upright(&physical).unwrap();
    let mut x = State::from_row_slice(&[0.0, 0.0, 0.1, -0.05, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
    let mut xp = PoseBallBot::from_euler(&physical, &x);
    let mut xt = x;
    let mut xl = x;
    let u = Torques::new(0.1, -0.2, 0.05);
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    for _ in 0..1000 {
        x = rk4_step(&physical, &x, &u, 1e-3);
        xt = rk4_step(&thesis, &xt, &u, 1e-3);
        xp = rk4_step(&pose, &xp, &u, 1e-3);
        xl = rk4_step(&lin, &xl, &u, 1e-3);
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert!(
        x.iter()
            .chain(xt.iter())
            .chain(xp.iter())
            .chain(xl.iter())
            .all(|v| v.is_finite())
    );
    assert_eq!(after - before, 0, "allocations in 4000 RK4 steps");
}
