//! A step of the plant with every effect on allocates nothing (the drive's
//! delay line is allocated at construction).

use bbr_plant::effects::{EffectPlant, PlantEffects};
use bbr_plant::model3d::{ExternalForce, State, Torques};
use bbr_plant::pose_model::PoseBallBot;
use bbr_plant::sensors::truth::SensorTruth;
use bbr_plant::{BallBot, Kinematics, RobotConfig, RobotParams};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// Only the measuring thread counts (the test harness's own threads may
    /// allocate meanwhile).
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.with(Cell::get) {
            ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn steps_with_every_effect_on_do_not_allocate() {
    let p = RobotParams::from_config(&RobotConfig::thesis())
        .expect("valid")
        .model;
    let euler = BallBot::new(p, Kinematics::Physical);
    let x0 = State::from_row_slice(&[0.0, 0.0, 0.1, -0.05, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
    let effects = PlantEffects::realistic();
    let mut plant =
        EffectPlant::new(p, &effects, &PoseBallBot::from_euler(&euler, &x0), 1e-3).expect("valid");
    let errors = bbr_plant::effects::SensorErrors::new(&effects.sensors).expect("valid");
    let truth = SensorTruth::at_rest(p.g);
    let push = ExternalForce::default();
    let mut slipped = false;
    COUNTING.with(|c| c.set(true));
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    for k in 0..1000 {
        // Large torques now and then, so that wheels slip.
        let big = if (k / 100) % 2 == 1 { 3.0 } else { 0.2 };
        plant.step(&Torques::new(big, -0.5 * big, 0.1), &push);
        slipped |= plant.slipping().iter().any(|s| *s);
        let _ = errors.apply(&truth);
        let _ = errors.encoder_angles_rad(&plant.wheel_angles_rad());
        let _ = plant.contact_forces(&Torques::zeros(), &push);
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    COUNTING.with(|c| c.set(false));
    assert!(plant.state().iter().all(|v| v.is_finite()));
    assert!(slipped, "no wheel slipped: the slip path was not exercised");
    assert_eq!(after - before, 0, "allocations in 1000 steps");
}
