//! The delay margin of the controllers (issue 15): the largest extra
//! transport delay of the wheel torques before the loop turns unstable,
//! computed two ways that must agree:
//!
//! - from the implemented discrete loops ([`loop_delay_margin`]): each
//!   loop broken at the torque input (the LQR's pitch and yaw inputs, the
//!   SISO cascade's pitch and yaw loops), the smallest phase margin over
//!   angular frequency among their gain crossovers;
//! - from the nonlinear simulation ([`simulated_delay_margin`]): the plant's
//!   drive (`[plant.motor]`) delays the torques by whole milliseconds (its
//!   1 kHz steps); from a 1° tilt and small body rates the envelope of the
//!   body's rates shrinks or grows, and
//!   the first delay at which the rates, 9 s on, are still above those it
//!   started with (a growing oscillation, or one the torque limit holds),
//!   less half a millisecond, is the margin (±0.5 ms).
//!
//! Both on the same loop: 200 Hz, the complementary filter, no gyro
//! oversampling or FIR, no computation delay of its own (the simulation's
//! command acts over the next tick, as `delay_ticks = 0` models it). The
//! robot's own computation delay (`[controller] computation_delay_ticks`)
//! comes off the margin: [`loop_delay_margin`] takes the implementation.

use crate::design::check::CheckError;
use crate::design::implemented::{AccelerometerModel, Implementation};
use crate::design::implemented_check::{
    lqr_loops_with, siso_cascade_at_torque_with, siso_loops_with,
};
use bbr_core::siso::design::SisoSpec;
use bbr_plant::BallBot;
use bbr_plant::effects::PlantEffects;
use bbr_robot::control_loop::ControllerKind;
use bbr_robot::lqr_design::LqrConfig;
use bbr_sim::run::{SimSetup, run};
use bbr_sim::scenario::{Scenario, ScenarioKind};

/// A controller's delay margin from its implemented loops.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopDelayMargin {
    /// The smallest over the loops \[s\] (`INFINITY`: no crossover).
    pub margin_s: f64,
    /// The loop that sets it.
    pub loop_name: String,
}

/// The loops of `controller` broken at the torque input, the
/// accelerometer's reading modelled with the estimator's model compensation
/// (`accel`) or taken as compensated (`None`); none for `none`.
fn torque_loops(
    model: &BallBot,
    lqr: &LqrConfig,
    siso: &SisoSpec,
    controller: ControllerKind,
    imp: &Implementation,
    accel: Option<&AccelerometerModel>,
) -> Result<Vec<(String, crate::design::implemented::DiscreteLoop)>, CheckError> {
    Ok(match controller {
        ControllerKind::Lqr | ControllerKind::Mpc => lqr_loops_with(model, lqr, imp, accel)?,
        ControllerKind::Siso => {
            let mut loops: Vec<_> = siso_loops_with(model, siso, imp, accel)?
                .into_iter()
                .filter(|(name, _, _)| !name.contains("position"))
                .map(|(n, l, _)| (n, l))
                .collect();
            loops.push((
                "SISO cascade at the torque, implemented".into(),
                siso_cascade_at_torque_with(model, siso, imp, accel)?,
            ));
            loops
        }
        ControllerKind::None => Vec::new(),
    })
}

/// The delay margin of `controller` (LQR or SISO) from its implemented
/// loops broken at the torque input: the smallest phase margin over the
/// angular frequency of its crossover, accelerometer as in
/// [`torque_loops`]. `None` for a controller without such loops (none), or
/// when a loop is unstable already.
pub fn loop_delay_margin(
    model: &BallBot,
    lqr: &LqrConfig,
    siso: &SisoSpec,
    controller: ControllerKind,
    imp: &Implementation,
    accel: Option<&AccelerometerModel>,
) -> Result<Option<LoopDelayMargin>, CheckError> {
    let loops = torque_loops(model, lqr, siso, controller, imp, accel)?;
    if loops.is_empty() {
        return Ok(None);
    }
    let mut best: Option<LoopDelayMargin> = None;
    for (name, l) in loops {
        let Some(dm) = l.delay_margin_s() else {
            return Ok(None);
        };
        if best.as_ref().is_none_or(|b| dm < b.margin_s) {
            best = Some(LoopDelayMargin {
                margin_s: dm,
                loop_name: name,
            });
        }
    }
    Ok(best)
}

/// The delay margin of `controller` from its implemented loops with the
/// delay itself in them (`Implementation::extra_delay_s`: whole ticks in
/// the register, a tick's fraction within the interval): the smallest extra
/// delay at which a loop's closed loop has an eigenvalue on or outside the
/// unit circle, scanned in 0.25 ms steps up to `max_s` and bisected to
/// 0.01 ms. Where the phase margin takes a delay as a phase lag at every
/// frequency, this sees what a sampled loop does with a delay shorter than
/// a tick: an accelerometer sampled at the tick reads the torque acting
/// then, which such a delay does not move. `None` for a controller without
/// loops, when a loop is unstable without extra delay, or when none is
/// unstable up to `max_s`.
pub fn exact_loop_delay_margin(
    model: &BallBot,
    lqr: &LqrConfig,
    siso: &SisoSpec,
    controller: ControllerKind,
    imp: &Implementation,
    accel: Option<&AccelerometerModel>,
    max_s: f64,
) -> Result<Option<LoopDelayMargin>, CheckError> {
    // The first loop unstable with `extra_s` of delay, if any.
    let unstable_at = |extra_s: f64| -> Result<Option<String>, CheckError> {
        let at = Implementation {
            extra_delay_s: extra_s,
            ..imp.clone()
        };
        let loops = torque_loops(model, lqr, siso, controller, &at, accel)?;
        Ok(loops
            .into_iter()
            .find(|(_, l)| l.spectral_radius(1.0) >= 1.0)
            .map(|(n, _)| n))
    };
    if controller == ControllerKind::None || unstable_at(0.0)?.is_some() {
        return Ok(None);
    }
    let step = 0.25e-3;
    let mut lo = 0.0;
    let mut hit = None;
    let mut d = step;
    while d <= max_s + 1e-12 {
        if let Some(name) = unstable_at(d)? {
            hit = Some((d, name));
            break;
        }
        lo = d;
        d += step;
    }
    let Some((mut hi, mut name)) = hit else {
        return Ok(None);
    };
    while hi - lo > 1e-5 {
        let mid = 0.5 * (lo + hi);
        match unstable_at(mid)? {
            Some(n) => {
                hi = mid;
                name = n;
            }
            None => lo = mid,
        }
    }
    Ok(Some(LoopDelayMargin {
        margin_s: 0.5 * (lo + hi),
        loop_name: name,
    }))
}

/// The growth of a run under one extra delay.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DelayRun {
    /// The drive's delay \[ms\].
    pub delay_ms: f64,
    /// The envelope's growth rate \[1/s\] (`INFINITY`: it fell).
    pub growth_per_s: f64,
    /// The body rates' peak in the late window \[rad/s\].
    pub late_peak_rad_s: f64,
    /// Whether it kept its balance: not fallen, and its rates in the late
    /// window below those it started with (a delay past the margin leaves
    /// a growing oscillation, or one the torque limit holds).
    pub balanced: bool,
}

/// The nonlinear simulation's delay margin.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulatedDelayMargin {
    /// Half a millisecond below the first delay it does not balance with
    /// \[ms\].
    pub margin_ms: f64,
    /// The runs, by delay.
    pub runs: Vec<DelayRun>,
}

/// The simulated span and the two windows whose tilt peaks are compared
/// \[s\].
const SPAN_S: f64 = 12.0;
const EARLY_S: (f64, f64) = (3.0, 6.0);
const LATE_S: (f64, f64) = (9.0, 12.0);

/// One run of `base` (its effects replaced by a drive of `delay_ms` and
/// nothing else) from a 1° tilt and small body rates; the growth
/// rate of the envelope of the body's rates.
pub fn delay_run(base: &SimSetup, delay_ms: f64) -> anyhow::Result<DelayRun> {
    let mut setup = base.clone();
    let mut effects = PlantEffects::off();
    effects.motor.enabled = true;
    effects.motor.bandwidth_hz = MAX_BANDWIDTH_HZ;
    effects.motor.ripple_fraction = 0.0;
    effects.motor.cogging_nm = 0.0;
    effects.motor.delay_ms = delay_ms;
    setup.effects = effects;
    let limits = setup.reference;
    let mut scenario = Scenario::new(ScenarioKind::InverseStep, None, None, None, &limits)?;
    scenario.duration_s = SPAN_S;
    // A small start, linear territory: 1° of pitch, and every rate of the
    // body, so that each loop's modes are excited.
    scenario.initial_tilt_rad = 1f64.to_radians();
    scenario.initial_rates_rad_s = [0.02, 0.02, 0.05];
    let (mut early, mut late) = (0.0f64, 0.0f64);
    let summary = run(&setup, &scenario, |tick| {
        // Every mode shows in the body's rates, which settle at zero.
        let x = &tick.truth;
        let tilt = (x[7] * x[7] + x[8] * x[8] + x[9] * x[9]).sqrt();
        let t_s = tick.t_ns as f64 * 1e-9;
        if (EARLY_S.0..EARLY_S.1).contains(&t_s) {
            early = early.max(tilt);
        } else if (LATE_S.0..LATE_S.1).contains(&t_s) {
            late = late.max(tilt);
        }
    })?;
    let growth_per_s = if summary.fell || !late.is_finite() {
        f64::INFINITY
    } else {
        (late.max(1e-300) / early.max(1e-300)).ln() / (LATE_S.0 - EARLY_S.0)
    };
    let start_rad_s = scenario
        .initial_rates_rad_s
        .iter()
        .map(|w| w * w)
        .sum::<f64>()
        .sqrt();
    Ok(DelayRun {
        delay_ms,
        growth_per_s,
        late_peak_rad_s: late,
        balanced: !summary.fell && late < start_rad_s,
    })
}

/// The drive's bandwidth for a pure delay \[Hz\]: the lag of its current
/// loop then under a microsecond.
pub const MAX_BANDWIDTH_HZ: f64 = 1.0e5;

/// The nonlinear simulation's delay margin of `base`'s controller: whole
/// milliseconds up from 0 until it no longer keeps its balance (at most
/// `max_ms`); the margin is half a millisecond below that.
pub fn simulated_delay_margin(
    base: &SimSetup,
    max_ms: u32,
) -> anyhow::Result<SimulatedDelayMargin> {
    let mut runs = Vec::new();
    for d in 0..=max_ms {
        let r = delay_run(base, f64::from(d))?;
        runs.push(r);
        if !r.balanced {
            // Between the last balanced millisecond and this one.
            let margin_ms = (f64::from(d) - 0.5).max(0.0);
            return Ok(SimulatedDelayMargin { margin_ms, runs });
        }
    }
    anyhow::bail!("still stable with {max_ms} ms of extra delay")
}
