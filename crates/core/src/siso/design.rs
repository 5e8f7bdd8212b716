//! The whole SISO loop-shaping design of Sec. 4.4, from the plants handed in
//! (bbr-core knows no robot): the pitch, roll and yaw lead compensators,
//! the inner roll loop closed, the position plant, the position controller
//! and its feedforward; and the requirements of Sec. 4.2.1 checked on each
//! loop.

use super::lead::{GainSign, LeadCompensator, LeadError, design_lead};
use super::position::{
    Feedforward, PositionController, PositionError, PositionIntegral, inner_closed_loop,
    position_plant, smallest_rhp_zero_hz,
};
use crate::lti::freq::{
    FreqError, FrequencyGrid, Margins, Peak, margins, max_complementary_above,
    max_sensitivity_up_to,
};
use crate::lti::tf::{TfError, TransferFunction};
use std::f64::consts::PI;

/// Why the SISO design failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DesignError {
    /// An attitude lead compensator failed.
    #[error("{loop_name} lead compensator: {source}")]
    Lead {
        /// `"pitch"` or `"yaw"`.
        loop_name: &'static str,
        /// What went wrong.
        source: LeadError,
    },
    /// The position loop failed.
    #[error("position loop: {0}")]
    Position(#[from] PositionError),
    /// The low-pass is to sit at the position plant's RHP zero, but the
    /// plant has none.
    #[error("the position plant has no right-half-plane zero to place the low-pass at")]
    NoRhpZero,
    /// The loop algebra failed.
    #[error(transparent)]
    Tf(#[from] TfError),
    /// A frequency-domain analysis failed.
    #[error(transparent)]
    Freq(#[from] FreqError),
}

/// The decoupled plants (Eq. 4.16, 4.26), built by `bbr-plant`.
#[derive(Debug, Clone, PartialEq)]
pub struct SisoPlants {
    /// τx → ψx, rad/(N m) (thesis: −3.544/(s² − 11.49)).
    pub pitch: TransferFunction,
    /// τy → ψy, rad/(N m) (thesis: 3.544/(s² − 11.49)).
    pub roll: TransferFunction,
    /// τz → ψz, rad/(N m) (thesis: 26.5/s²).
    pub yaw: TransferFunction,
    /// ψy → x_S, m/rad (thesis: (−0.8485 s² + 4.029)/s², Eq. 4.26-4.27).
    pub angle_to_position: TransferFunction,
}

/// How an attitude controller's gain is set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GainRule {
    /// The gain whose magnitude gives `|L(j2π ω_B)| = 1` exactly, with the
    /// sign of the plant's high-frequency gain (so that `L ≈ +k/s²` at high
    /// frequency).
    UnityCrossover,
    /// A given gain (the thesis's hand-tuned −226 and 30.15).
    Fixed(f64),
}

/// Where the position controller's low-pass sits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LowpassPlacement {
    /// At the frequency of the position plant's smallest RHP zero (the
    /// thesis's rule; 0.3468 Hz for its plant). This is what reproduces the
    /// closed-loop poles of Eq. 4.36.
    AtRhpZero,
    /// At a given frequency, Hz (Eq. 4.32 and 4.34 use 0.35 Hz).
    AtHz(f64),
}

/// The position controller's parameters (Eq. 4.32, with the lead's pole at
/// 2 Hz as the text says; the printed Eq. 4.32 repeats the zero's frequency
/// in the pole).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionSpec {
    /// The gain `k`, rad/m.
    pub gain: f64,
    /// The low-pass corner.
    pub lowpass: LowpassPlacement,
    /// The lead's zero, Hz.
    pub lead_zero_hz: f64,
    /// The lead's pole, Hz.
    pub lead_pole_hz: f64,
}

impl PositionSpec {
    /// The thesis's K1: gain 0.032, zero at 0.03 Hz, pole at 2 Hz.
    pub fn thesis_k1() -> Self {
        Self::thesis(0.032, 0.03)
    }

    /// The thesis's K2 (the one chosen, Eq. 4.34): gain 0.062, zero at
    /// 0.05 Hz, pole at 2 Hz.
    pub fn thesis_k2() -> Self {
        Self::thesis(0.062, 0.05)
    }

    /// The thesis's K3: gain 0.1, zero at 0.07 Hz, pole at 2 Hz.
    pub fn thesis_k3() -> Self {
        Self::thesis(0.1, 0.07)
    }

    fn thesis(gain: f64, lead_zero_hz: f64) -> Self {
        Self {
            gain,
            lowpass: LowpassPlacement::AtRhpZero,
            lead_zero_hz,
            lead_pole_hz: 2.0,
        }
    }
}

/// The parameters of the SISO design.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SisoSpec {
    /// The attitude loops' bandwidth `ω_B` (crossover and maximum phase
    /// lead), Hz. Thesis: 9 Hz.
    pub attitude_bandwidth_hz: f64,
    /// The lead's zero/pole spread `n`. Thesis: 4.
    pub lead_ratio: f64,
    /// The pitch gain (the roll controller is the pitch controller × −1).
    pub pitch_gain: GainRule,
    /// The yaw gain.
    pub yaw_gain: GainRule,
    /// The position controller.
    pub position: PositionSpec,
    /// The integral action on the position controller (bbr's addition;
    /// `None` in the thesis's design).
    pub position_integral: Option<PositionIntegral>,
    /// The position feedforward (Eq. 4.35).
    pub feedforward: Feedforward,
}

impl SisoSpec {
    /// The thesis's design as printed: 9 Hz, n = 4, gains −226 and 30.15,
    /// K2 with the low-pass at the RHP zero, feedforward 0.25 with a
    /// 0.15 Hz, ζ = √2/2 filter.
    pub fn thesis() -> Self {
        Self {
            attitude_bandwidth_hz: 9.0,
            lead_ratio: 4.0,
            pitch_gain: GainRule::Fixed(-226.0),
            yaw_gain: GainRule::Fixed(30.15),
            position: PositionSpec::thesis_k2(),
            position_integral: None,
            feedforward: Feedforward {
                gain: 0.25,
                natural_hz: 0.15,
                damping: 0.5f64.sqrt(),
            },
        }
    }

    /// The cascade that bbr runs by default (issue 14): the thesis's design
    /// and an integral on the position controller
    /// ([`PositionIntegral::implementable`]), which the noisy robot needs:
    /// with the accelerometer's bias in the complementary filter's tilt the
    /// thesis's cascade holds the ball 9 cm off its reference.
    ///
    /// The attitude leads are the thesis's. The loop that runs leaves them
    /// no phase to give: on the physical plant the implemented pitch loop
    /// (one tick of delay, the gyro average) has 32.5° of phase margin at
    /// 11.4 Hz, and requirement 2 (−14 dB up to 2 Hz) holds the crossover
    /// there; a first-order roll-off at 60 Hz costs 10° and the loop fails
    /// requirement 1 (`crates/daemon/tests/implemented_loops.rs`). The
    /// torque noise is judged by its budget instead (`bbr design check`:
    /// the RMS torque per unit of gyro noise).
    pub fn implementable() -> Self {
        Self {
            position_integral: Some(PositionIntegral::implementable()),
            ..Self::thesis()
        }
    }

    /// The thesis's design with the attitude gains set for an exact unity
    /// crossover at 9 Hz (−226.39 and 30.167 for the thesis's plants).
    pub fn exact_crossover() -> Self {
        Self {
            pitch_gain: GainRule::UnityCrossover,
            yaw_gain: GainRule::UnityCrossover,
            ..Self::thesis()
        }
    }
}

/// The designed controllers and the loops they close.
#[derive(Debug, Clone, PartialEq)]
pub struct SisoDesign {
    /// K_ψx (Eq. 4.19).
    pub pitch: LeadCompensator,
    /// K_ψy = −K_ψx.
    pub roll: LeadCompensator,
    /// K_ψz (Eq. 4.24).
    pub yaw: LeadCompensator,
    /// The pitch loop gain `P_ψx K_ψx`.
    pub pitch_loop: TransferFunction,
    /// The roll loop gain `P_ψy K_ψy`.
    pub roll_loop: TransferFunction,
    /// The yaw loop gain `P_ψz K_ψz`.
    pub yaw_loop: TransferFunction,
    /// T_ψy: the closed roll loop (Eq. 4.26).
    pub roll_closed_loop: TransferFunction,
    /// P_xS = T_ψy P_ψy→xS (Eq. 4.26).
    pub position_plant: TransferFunction,
    /// The position controller's parameters, with the low-pass resolved to Hz.
    pub position: PositionController,
    /// K_xS (Eq. 4.34), times the integral's `(s + 2π f_i)/s` when the
    /// design has one.
    pub position_controller: TransferFunction,
    /// The integral action, if any.
    pub position_integral: Option<PositionIntegral>,
    /// The position loop gain `P_xS K_xS`.
    pub position_loop: TransferFunction,
    /// The feedforward (Eq. 4.35).
    pub feedforward: Feedforward,
}

/// The sign of `g`'s high-frequency gain (leading coefficients).
fn high_frequency_sign(g: &TransferFunction) -> GainSign {
    if g.num().leading() / g.den().leading() < 0.0 {
        GainSign::Negative
    } else {
        GainSign::Positive
    }
}

fn attitude_lead(
    loop_name: &'static str,
    plant: &TransferFunction,
    spec: &SisoSpec,
    rule: GainRule,
) -> Result<LeadCompensator, DesignError> {
    let wrap = |source| DesignError::Lead { loop_name, source };
    match rule {
        GainRule::UnityCrossover => design_lead(
            plant,
            spec.attitude_bandwidth_hz,
            spec.lead_ratio,
            high_frequency_sign(plant),
        )
        .map_err(wrap),
        GainRule::Fixed(k) => {
            LeadCompensator::new(k, spec.attitude_bandwidth_hz, spec.lead_ratio).map_err(wrap)
        }
    }
}

/// Designs every SISO controller of Sec. 4.4 for `plants` as `spec` says.
pub fn design_siso(plants: &SisoPlants, spec: &SisoSpec) -> Result<SisoDesign, DesignError> {
    let pitch = attitude_lead("pitch", &plants.pitch, spec, spec.pitch_gain)?;
    let roll = pitch.negated();
    let yaw = attitude_lead("yaw", &plants.yaw, spec, spec.yaw_gain)?;
    let pitch_loop = plants.pitch.series(&pitch.transfer_function());
    let roll_loop = plants.roll.series(&roll.transfer_function());
    let yaw_loop = plants.yaw.series(&yaw.transfer_function());
    let roll_closed_loop = inner_closed_loop(&plants.roll, &roll.transfer_function())?;
    let position_plant = position_plant(&roll_closed_loop, &plants.angle_to_position);
    let lowpass_hz = match spec.position.lowpass {
        LowpassPlacement::AtRhpZero => {
            smallest_rhp_zero_hz(&position_plant).ok_or(DesignError::NoRhpZero)?
        }
        LowpassPlacement::AtHz(f) => f,
    };
    let position = PositionController {
        gain: spec.position.gain,
        lowpass_hz,
        lead_zero_hz: spec.position.lead_zero_hz,
        lead_pole_hz: spec.position.lead_pole_hz,
    };
    let position_controller = match &spec.position_integral {
        Some(i) => position
            .transfer_function()?
            .series(&i.transfer_function()?),
        None => position.transfer_function()?,
    };
    let position_loop = position_plant.series(&position_controller);
    // Refuse a bad feedforward now rather than in the loop.
    spec.feedforward.from_position()?;
    Ok(SisoDesign {
        pitch,
        roll,
        yaw,
        pitch_loop,
        roll_loop,
        yaw_loop,
        roll_closed_loop,
        position_plant,
        position,
        position_controller,
        position_integral: spec.position_integral,
        position_loop,
        feedforward: spec.feedforward,
    })
}

/// Requirements 1-3 of Sec. 4.2.1 (and the position loop's modulus margin
/// of Sec. 4.4.4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Requirements {
    /// Requirement 1: the least gain margin, dB (6).
    pub min_gain_margin_db: f64,
    /// Requirement 1: the least phase margin, degrees (30).
    pub min_phase_margin_deg: f64,
    /// Requirement 2: disturbances are attenuated up to this frequency, Hz (2).
    pub disturbance_band_hz: f64,
    /// Requirement 2: the most `|S|` there, dB (−14).
    pub max_sensitivity_db: f64,
    /// Requirement 3: the closed loop attenuates above this frequency, Hz (100).
    pub noise_band_hz: f64,
    /// Requirement 3: the most `|T|` there, dB (−14).
    pub max_complementary_db: f64,
    /// The least modulus margin `1/max|S|` (0.5 for the position loop).
    pub min_modulus_margin: f64,
}

impl Requirements {
    /// The attitude loops' requirements (Sec. 4.2.1; no modulus margin).
    pub fn attitude() -> Self {
        Self {
            min_gain_margin_db: 6.0,
            min_phase_margin_deg: 30.0,
            disturbance_band_hz: 2.0,
            max_sensitivity_db: -14.0,
            noise_band_hz: 100.0,
            max_complementary_db: -14.0,
            min_modulus_margin: 0.0,
        }
    }

    /// The position loop's requirements: requirement 1 and the modulus
    /// margin of 0.5 (Sec. 4.4.4); requirements 2 and 3 are not asked of it
    /// (its bandwidth, 0.15 Hz, is limited by the RHP zero), so their
    /// bounds are set to +∞ dB.
    pub fn position() -> Self {
        Self {
            max_sensitivity_db: f64::INFINITY,
            max_complementary_db: f64::INFINITY,
            min_modulus_margin: 0.5,
            ..Self::attitude()
        }
    }
}

/// A loop's figures against [`Requirements`].
#[derive(Debug, Clone, PartialEq)]
pub struct LoopReport {
    /// The stability margins.
    pub margins: Margins,
    /// `max |S|` for `0 ≤ f ≤ disturbance_band_hz`.
    pub sensitivity_in_band: Peak,
    /// `max |T|` for `f ≥ noise_band_hz`.
    pub complementary_above_band: Peak,
    /// Whether every requirement is met (the closed loop stable, both gain
    /// margins, the phase margin, both bands and the modulus margin).
    pub meets_requirements: bool,
}

/// Analyses the loop gain `loop_gain` against `req`.
pub fn analyze_loop(
    loop_gain: &TransferFunction,
    req: &Requirements,
) -> Result<LoopReport, DesignError> {
    let m = margins(loop_gain, &FrequencyGrid::covering(loop_gain))?;
    let s = max_sensitivity_up_to(loop_gain, 2.0 * PI * req.disturbance_band_hz)?;
    let t = max_complementary_above(loop_gain, 2.0 * PI * req.noise_band_hz)?;
    let gm_ok =
        |g: Option<crate::lti::freq::GainMargin>| g.is_some_and(|g| g.db >= req.min_gain_margin_db);
    let meets_requirements = m.closed_loop_stable
        && gm_ok(m.upward_gain_margin)
        && gm_ok(m.downward_gain_margin)
        && m.phase_margin_deg >= req.min_phase_margin_deg
        && s.db() <= req.max_sensitivity_db
        && t.db() <= req.max_complementary_db
        && m.modulus_margin >= req.min_modulus_margin;
    Ok(LoopReport {
        margins: m,
        sensitivity_in_band: s,
        complementary_above_band: t,
        meets_requirements,
    })
}

/// The largest gain factor `α ≤ alpha_max` for which the closed loop of
/// `α · loop_gain` is stable with a modulus margin of at least
/// `min_modulus_margin`: the thesis's rule for the position gains ("the
/// gain was increased until the requirement for the modulus margin was
/// violated"). `None` when no gain in `[alpha_max·1e-4, alpha_max]` meets
/// it. Found by a logarithmic scan (200 points) and bisection.
pub fn max_gain_for_modulus_margin(
    loop_gain: &TransferFunction,
    min_modulus_margin: f64,
    alpha_max: f64,
) -> Result<Option<f64>, DesignError> {
    let grid = FrequencyGrid::covering(loop_gain);
    let ok = |a: f64| -> Result<bool, DesignError> {
        let l = loop_gain.scale(a);
        if !l.closed_loop_is_stable()? {
            return Ok(false);
        }
        let s = l.sensitivity()?;
        let peak =
            crate::lti::freq::peak_magnitude(&s, 0.0, f64::INFINITY, grid.points_per_decade)?;
        Ok(1.0 / peak.magnitude >= min_modulus_margin)
    };
    let n = 200;
    let lo = alpha_max * 1e-4;
    let at = |i: usize| lo * (alpha_max / lo).powf(i as f64 / n as f64);
    let mut last_ok = None;
    for i in (0..=n).rev() {
        if ok(at(i))? {
            last_ok = Some(i);
            break;
        }
    }
    let Some(i) = last_ok else { return Ok(None) };
    if i == n {
        return Ok(Some(alpha_max));
    }
    let (mut a, mut b) = (at(i), at(i + 1));
    for _ in 0..60 {
        let m = (a * b).sqrt();
        if ok(m)? {
            a = m;
        } else {
            b = m;
        }
    }
    Ok(Some(a))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plants() -> SisoPlants {
        let tf = |n: &[f64], d: &[f64]| TransferFunction::from_coeffs(n, d).unwrap();
        SisoPlants {
            pitch: tf(&[-3.544], &[1.0, 0.0, -11.49]),
            roll: tf(&[3.544], &[1.0, 0.0, -11.49]),
            yaw: tf(&[26.5], &[1.0, 0.0, 0.0]),
            angle_to_position: tf(&[-0.8485, 0.0, 4.029], &[1.0, 0.0, 0.0]),
        }
    }

    #[test]
    fn exact_crossover_gains_have_the_plant_sign() {
        let d = design_siso(&plants(), &SisoSpec::exact_crossover()).unwrap();
        assert!(d.pitch.gain() < 0.0 && d.roll.gain() > 0.0 && d.yaw.gain() > 0.0);
        assert!((d.pitch_loop.eval_hz(9.0).norm() - 1.0).abs() < 1e-13);
        assert!((d.yaw_loop.eval_hz(9.0).norm() - 1.0).abs() < 1e-13);
        assert!((d.position.lowpass_hz - (4.029f64 / 0.8485).sqrt() / (2.0 * PI)).abs() < 1e-9);
    }

    #[test]
    fn position_plant_without_rhp_zero_is_refused() {
        let mut p = plants();
        p.angle_to_position = TransferFunction::from_coeffs(&[4.029], &[1.0, 0.0, 0.0]).unwrap();
        assert_eq!(
            design_siso(&p, &SisoSpec::thesis()),
            Err(DesignError::NoRhpZero)
        );
    }
}
