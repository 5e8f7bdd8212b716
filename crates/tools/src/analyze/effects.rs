//! What the thesis's model leaves out, one effect at a time (issue 15,
//! must-show 3): for each effect of `[plant]` a list of values from benign
//! to severe, and for each controller the first value at which it stops
//! meeting requirement 4 or falls, on the physical model in the nonlinear
//! simulation (the whole supervised tick against the simulated robot, as
//! `bbr sim` runs it).
//!
//! At each value two runs: the 10° inverse step (requirement 4 of
//! Sec. 4.2.1: settled into ±0.5° within 4 s; its lower bound, not before
//! 2 s, is a design choice an effect can only relax, so it is not judged
//! here) and the move to (3, 1). The controller **stops meeting its
//! requirement** at the first value whose inverse step does not settle in
//! 4 s; it **falls** at the first value at which either run does. The
//! wheels' **slip** (the plant's truth) is noted as well: the smallest μ at
//! which both runs roll without slip is the friction a builder needs.
//! Each sweep is one effect alone, the others off; a later value may pass
//! again (the effects are not all monotonic), which the row says.
//!
//! A new effect is one entry of [`EFFECTS`].

use bbr_plant::effects::PlantEffects;
use bbr_robot::control_loop::ControllerKind;
use bbr_sim::run::{SimSetup, run_records};
use bbr_sim::scenario::{Scenario, ScenarioKind};
use rayon::prelude::*;
use serde::Serialize;

/// Requirement 4's bound on the inverse step's settling \[s\].
pub const REQUIREMENT_4_SETTLING_S: f64 = 4.0;

/// One effect and the values it is swept over.
#[derive(Debug, Clone, Copy)]
pub struct Effect {
    /// Its key (`bbr analyze effects --effect KEY`).
    pub key: &'static str,
    /// What it is, with its unit.
    pub name: &'static str,
    /// The values, from benign (the first: the ideal plant's, or nearly)
    /// to severe.
    pub values: &'static [f64],
    /// The value of `--plant-effects realistic`.
    pub realistic: f64,
    apply: fn(&mut PlantEffects, f64),
}

impl Effect {
    /// The plant's effects with this one at `value` and the others off.
    pub fn effects_at(&self, value: f64) -> PlantEffects {
        let mut e = PlantEffects::off();
        (self.apply)(&mut e, value);
        e
    }
}

/// A drive with nothing but what `f` sets: no lag to speak of, no delay,
/// ripple or cogging.
fn drive(e: &mut PlantEffects, f: impl FnOnce(&mut bbr_plant::effects::DriveSettings)) {
    e.motor.enabled = true;
    e.motor.bandwidth_hz = super::delay_margin::MAX_BANDWIDTH_HZ;
    e.motor.delay_ms = 0.0;
    e.motor.ripple_fraction = 0.0;
    e.motor.cogging_nm = 0.0;
    f(&mut e.motor);
}

/// Sensors with nothing but what `f` sets.
fn sensors(e: &mut PlantEffects, f: impl FnOnce(&mut bbr_plant::effects::SensorErrorSettings)) {
    e.sensors.enabled = true;
    e.sensors.imu_roll_offset_rad = 0.0;
    e.sensors.imu_pitch_offset_rad = 0.0;
    e.sensors.gyro_scale_error = [0.0; 3];
    e.sensors.encoder_counts_per_rev = 0.0;
    f(&mut e.sensors);
}

/// Losses with nothing but what `f` sets.
fn losses(e: &mut PlantEffects, f: impl FnOnce(&mut bbr_plant::effects::LossSettings)) {
    e.losses.enabled = true;
    e.losses.rolling_resistance = 0.0;
    e.losses.rolling_viscous_n_s_m = 0.0;
    e.losses.yaw_viscous_nm_s_rad = 0.0;
    f(&mut e.losses);
}

/// The effects swept, in the order of the table.
pub const EFFECTS: [Effect; 10] = [
    Effect {
        key: "mu",
        name: "wheel-ball friction μ_s (μ_k = 5/7 μ_s)",
        values: &[
            100.0, 50.0, 30.0, 20.0, 15.0, 10.0, 5.0, 3.0, 2.0, 1.5, 1.0, 0.7, 0.5,
        ],
        realistic: 0.7,
        apply: |e, v| {
            e.contact.enabled = true;
            e.contact.mu_static = v;
            e.contact.mu_kinetic = v * 5.0 / 7.0;
        },
    },
    Effect {
        key: "rolling-resistance",
        name: "ball-floor rolling resistance coefficient",
        values: &[0.0, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5],
        realistic: 0.01,
        apply: |e, v| losses(e, |l| l.rolling_resistance = v),
    },
    Effect {
        key: "rolling-viscous",
        name: "viscous rolling damping [N s/m]",
        values: &[0.0, 0.05, 0.5, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0],
        realistic: 0.05,
        apply: |e, v| losses(e, |l| l.rolling_viscous_n_s_m = v),
    },
    Effect {
        key: "bandwidth",
        name: "current-loop bandwidth [Hz]",
        values: &[1000.0, 300.0, 100.0, 50.0, 30.0, 20.0, 10.0, 5.0, 2.0],
        realistic: 300.0,
        apply: |e, v| drive(e, |m| m.bandwidth_hz = v),
    },
    Effect {
        key: "delay",
        name: "torque command delay [ms]",
        values: &[0.0, 1.0, 2.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 40.0],
        realistic: 1.0,
        apply: |e, v| drive(e, |m| m.delay_ms = v),
    },
    Effect {
        key: "ripple",
        name: "torque ripple (fraction of the torque)",
        values: &[0.0, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5],
        realistic: 0.02,
        apply: |e, v| drive(e, |m| m.ripple_fraction = v),
    },
    Effect {
        key: "misalignment",
        name: "IMU pitch misalignment [°]",
        values: &[0.0, 0.5, 1.0, 2.0, 3.0, 5.0, 8.0, 11.0],
        realistic: 0.5,
        apply: |e, v| sensors(e, |s| s.imu_pitch_offset_rad = v.to_radians()),
    },
    Effect {
        key: "gyro-scale",
        name: "gyro scale error (every axis)",
        values: &[0.0, 0.01, 0.02, 0.05, 0.1, 0.15, 0.2],
        realistic: 0.01,
        apply: |e, v| sensors(e, |s| s.gyro_scale_error = [v; 3]),
    },
    Effect {
        key: "encoder",
        name: "encoder counts per wheel turn",
        values: &[56463.0, 4096.0, 1024.0, 256.0, 64.0, 16.0],
        realistic: 56463.0,
        apply: |e, v| sensors(e, |s| s.encoder_counts_per_rev = v),
    },
    Effect {
        key: "deformation",
        name: "ball stiffness at the floor (deformation) [N/m]",
        values: &[1.0e6, 1.0e5, 5.0e4, 2.0e4, 1.0e4, 8.0e3, 6.0e3],
        realistic: 2.0e4,
        apply: |e, v| {
            e.deformation.enabled = true;
            e.deformation.ball_stiffness_n_m = v;
        },
    },
];

/// The effect of `key`.
pub fn effect(key: &str) -> Option<&'static Effect> {
    EFFECTS.iter().find(|e| e.key == key)
}

/// The two runs at one value.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Outcome {
    /// The effect's value.
    pub value: f64,
    /// The inverse step's settling into ±0.5° \[s\] (none: never).
    pub settling_s: Option<f64>,
    /// Requirement 4: the inverse step settled within 4 s and did not fall.
    pub meets_requirement: bool,
    /// The inverse step or the move fell.
    pub fell: bool,
    /// A wheel slipped in either run.
    pub slipped: bool,
}

/// One controller over one effect's values.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ControllerSweep {
    /// The controller.
    pub controller: &'static str,
    /// Per value.
    pub outcomes: Vec<Outcome>,
    /// The first value at which requirement 4 is not met (none: met at
    /// every value).
    pub requirement_lost_at: Option<f64>,
    /// The first value at which it falls.
    pub falls_at: Option<f64>,
    /// The first value at which a wheel slips.
    pub slips_at: Option<f64>,
    /// Whether a value after the first failing one meets the requirement
    /// again (a non-monotonic effect).
    pub passes_again: bool,
}

/// Runs `kind` for `base` with `effects`: (fell, settling, slipped).
fn one_run(
    base: &SimSetup,
    effects: PlantEffects,
    kind: ScenarioKind,
) -> anyhow::Result<(bool, Option<f64>, bool)> {
    let setup = SimSetup {
        effects,
        ..base.clone()
    };
    let scenario = Scenario::new(kind, None, None, None, &setup.reference)?;
    let mut slipped = false;
    let summary = run_records(&setup, &scenario, |rec, _| {
        if let Some(t) = &rec.frame.truth {
            slipped |= t.wheel_slipping.iter().any(|&s| s);
        }
    })?;
    Ok((summary.fell, summary.tilt_settling_time_s, slipped))
}

/// The two runs of `base` (its controller) at each of `effect`'s values,
/// in parallel.
pub fn sweep(base: &SimSetup, effect: &Effect) -> anyhow::Result<ControllerSweep> {
    let outcomes = effect
        .values
        .par_iter()
        .map(|&value| {
            let e = effect.effects_at(value);
            let (step_fell, settling_s, step_slipped) =
                one_run(base, e, ScenarioKind::InverseStep)?;
            let (move_fell, _, move_slipped) = one_run(base, e, ScenarioKind::Move)?;
            Ok(Outcome {
                value,
                settling_s,
                meets_requirement: !step_fell
                    && settling_s.is_some_and(|t| t <= REQUIREMENT_4_SETTLING_S),
                fell: step_fell || move_fell,
                slipped: step_slipped || move_slipped,
            })
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let first = |f: fn(&Outcome) -> bool| outcomes.iter().find(|o| f(o)).map(|o| o.value);
    let lost = outcomes.iter().position(|o| !o.meets_requirement);
    Ok(ControllerSweep {
        controller: base.choices.controller.name(),
        requirement_lost_at: lost.map(|i| outcomes[i].value),
        falls_at: first(|o| o.fell),
        slips_at: first(|o| o.slipped),
        passes_again: lost.is_some_and(|i| outcomes[i..].iter().any(|o| o.meets_requirement)),
        outcomes,
    })
}

/// The controllers the table compares.
pub const CONTROLLERS: [ControllerKind; 3] = [
    ControllerKind::Lqr,
    ControllerKind::Siso,
    ControllerKind::Mpc,
];

/// A value as the table prints it (`—`: never within the values swept).
pub fn cell(v: Option<f64>, passes_again: bool) -> String {
    match v {
        None => "—".to_string(),
        Some(v) => {
            let text = if v != 0.0 && v.abs() < 1e-2 {
                format!("{v:e}")
            } else {
                format!("{v}")
            };
            if passes_again {
                format!("{text}*")
            } else {
                text
            }
        }
    }
}

/// The station keeping's drift that is too much \[m\] (issue 15: 5 cm).
pub const MAX_STATION_DRIFT_M: f64 = 0.05;

/// The IMU pitch misalignments the station keeping is judged at \[°\].
pub const MISALIGNMENTS_DEG: [f64; 9] = [0.0, 0.25, 0.5, 1.0, 2.0, 3.0, 5.0, 8.0, 11.0];

/// How far the station keeping drifts with the IMU misaligned.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MisalignmentTolerance {
    /// The controller.
    pub controller: &'static str,
    /// The estimator.
    pub estimator: &'static str,
    /// Per misalignment \[°\]: the largest distance from the station over
    /// the 30 s \[m\] (infinite: it fell).
    pub drift_m: Vec<(f64, f64)>,
    /// The first misalignment whose drift passes 5 cm \[°\] (none: not
    /// within those judged).
    pub drifts_beyond_at_deg: Option<f64>,
}

/// 30 s of station keeping by `base` (its controller and estimator) at
/// each of [`MISALIGNMENTS_DEG`], the IMU pitched by it and nothing else.
pub fn misalignment_tolerance(base: &SimSetup) -> anyhow::Result<MisalignmentTolerance> {
    let misalignment = effect("misalignment")
        .ok_or_else(|| anyhow::anyhow!("the misalignment effect is missing"))?;
    let drift_m = MISALIGNMENTS_DEG
        .par_iter()
        .map(|&deg| {
            let setup = SimSetup {
                effects: misalignment.effects_at(deg),
                ..base.clone()
            };
            let scenario =
                Scenario::new(ScenarioKind::Station, None, None, None, &setup.reference)?;
            let mut far = 0.0f64;
            let summary = run_records(&setup, &scenario, |_, tick| {
                far = far.max(tick.truth[0].hypot(tick.truth[1]));
            })?;
            Ok((deg, if summary.fell { f64::INFINITY } else { far }))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    Ok(MisalignmentTolerance {
        controller: base.choices.controller.name(),
        estimator: base.choices.estimator.name(),
        drifts_beyond_at_deg: drift_m
            .iter()
            .find(|(_, d)| *d > MAX_STATION_DRIFT_M)
            .map(|(deg, _)| *deg),
        drift_m,
    })
}
