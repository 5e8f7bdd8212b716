//! Wheel slip from the encoders, the ball odometry and the model's limits
//! (issue 15; the thesis's Sec. 7.2 names slip and leaves it to future work).
//!
//! A wheel that rolls on the ball turns with the ball and the body: its
//! angular acceleration is the body's and the ball's, both limited by the
//! robot's inertia. A wheel that has lost its grip has only its own inertia
//! against the motor's torque and spins up an order of magnitude faster.
//! The ball cannot spin about the vertical while every wheel rolls (rolling
//! without slip, the model's constraint), so the odometry's spin
//! ([`super::OdometryEstimate::ball_spin_rad`]) is a second witness: it
//! catches a wheel that slides at a steady speed, which does not accelerate.
//!
//! Two criteria, each for `hold_s` in a row (a slip, not one noisy tick):
//!
//! - **spin-up** (Kugle's detector: a wheel's acceleration beyond
//!   500 rad/s² for 15 ms): |φ̈_i| > `accel_limit_rad_s2`, φ̈_i the second
//!   difference of wheel i's encoder angle. It names the wheel.
//! - **slide**: the ball's spin rate about the vertical that the wheels
//!   imply, |Δθ_z|/T > `spin_limit_rad_s`. One spin is one equation: it
//!   cannot tell which wheel slides (the three wheels enter it alike), so
//!   it names none.
//!
//! Measured on bbr's ideal plant (every scenario, every controller, with and
//! without the thesis's noise; `crates/daemon/tests/slip_detector.rs`): a
//! rolling wheel's acceleration stays below 300 rad/s² and the spin below
//! 0.02 rad/s (the encoders' quantisation), against 1400 rad/s² of a wheel
//! that slips under the motor's limit.
//!
//! The spin is only as good as the attitude it is computed with (the
//! wheels' rates are in body axes): an attitude error δ shows as a spin of
//! about δ times the ball's rolling rate, and an estimator's error is
//! largest while the body turns fast (a fall with a broken controller
//! showed 1.4 rad/s of spin on the ideal contact). So the slide is judged
//! only while the attitude is trusted: the estimated tilt within
//! [`SLIDE_MAX_TILT_RAD`] and its rate within [`SLIDE_MAX_TILT_RATE_RAD_S`].
//! A spin-up needs no attitude.
//!
//! A non-finite angle or spin is not taken (it would otherwise poison the
//! differences and switch the check off for good): the next finite reading
//! starts the differences afresh. Increments are wrapped into (−π, π], as
//! the odometry's, so an encoder's wrap is not a spin-up.

use super::odometry::wrap;
use super::{EstimatorError, positive};
use nalgebra::Vector3;

/// The slide is judged only with the estimated tilt within this \[rad\]
/// (10°) ...
pub const SLIDE_MAX_TILT_RAD: f64 = 10.0 * std::f64::consts::PI / 180.0;
/// ... and its rate within this \[rad/s\] (about 29°/s).
pub const SLIDE_MAX_TILT_RATE_RAD_S: f64 = 0.5;

/// Whether the attitude estimate is trusted for the slide: `tilt_rad` and
/// `tilt_rate_rad_s` within their bounds (a NaN is not).
pub fn attitude_trusted(tilt_rad: f64, tilt_rate_rad_s: f64) -> bool {
    tilt_rad.abs() <= SLIDE_MAX_TILT_RAD && tilt_rate_rad_s.abs() <= SLIDE_MAX_TILT_RATE_RAD_S
}

/// The thresholds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlipSettings {
    /// A wheel accelerating faster than this slips \[rad/s²\] (Kugle: 500).
    pub accel_limit_rad_s2: f64,
    /// The wheels imply a ball spin about the vertical faster than this:
    /// one slides \[rad/s\].
    pub spin_limit_rad_s: f64,
    /// For this long in a row \[s\] (Kugle: 15 ms; at least one tick).
    pub hold_s: f64,
}

impl Default for SlipSettings {
    fn default() -> Self {
        Self {
            accel_limit_rad_s2: 500.0,
            spin_limit_rad_s: 1.0,
            hold_s: 0.015,
        }
    }
}

/// What gave a slip away.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SlipCause {
    /// A wheel spun up beyond the acceleration limit.
    SpinUp,
    /// The wheels imply the ball spins about the vertical.
    Slide,
}

impl SlipCause {
    /// Its name in the log and the telemetry.
    pub fn name(self) -> &'static str {
        match self {
            SlipCause::SpinUp => "spin_up",
            SlipCause::Slide => "slide",
        }
    }
}

/// A slip found this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelSlip {
    /// The slipping wheel (0-2), when the cause tells it.
    pub wheel: Option<usize>,
    /// What gave it away.
    pub cause: SlipCause,
    /// The named wheel's acceleration (the largest of the three's for a
    /// slide) this tick \[rad/s²\].
    pub accel_rad_s2: f64,
    /// The ball's spin rate about the vertical this tick \[rad/s\].
    pub spin_rad_s: f64,
}

impl std::fmt::Display for WheelSlip {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.wheel {
            Some(w) => write!(
                f,
                "wheel {} spins up at {:.0} rad/s^2",
                w + 1,
                self.accel_rad_s2
            ),
            None => write!(
                f,
                "a wheel slides: the wheels imply a ball spin of {:.2} rad/s about the vertical",
                self.spin_rad_s
            ),
        }
    }
}

/// The detector: O(1), allocation-free, `Copy`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlipDetector {
    settings: SlipSettings,
    dt_s: f64,
    hold_ticks: u32,
    last_angle_rad: Option<Vector3<f64>>,
    last_rate_rad_s: Option<Vector3<f64>>,
    last_spin_rad: Option<f64>,
    accel_ticks: [u32; 3],
    spin_ticks: u32,
}

impl SlipDetector {
    /// A detector for a loop of tick `dt_s` \[s\]; every threshold finite
    /// and positive.
    pub fn new(settings: SlipSettings, dt_s: f64) -> Result<Self, EstimatorError> {
        positive("dt_s", dt_s)?;
        positive("accel_limit_rad_s2", settings.accel_limit_rad_s2)?;
        positive("spin_limit_rad_s", settings.spin_limit_rad_s)?;
        positive("hold_s", settings.hold_s)?;
        Ok(Self::new_or_default(settings, dt_s))
    }

    /// As [`new`](Self::new), with each value it would refuse replaced by
    /// its default (Kugle's thresholds; 200 Hz for the tick): a detector
    /// that always checks, for a caller that cannot fail (the safety state
    /// machine; the config refuses bad values first, naming the field).
    pub fn new_or_default(settings: SlipSettings, dt_s: f64) -> Self {
        let d = SlipSettings::default();
        let pick = |v: f64, default: f64| if v.is_finite() && v > 0.0 { v } else { default };
        let settings = SlipSettings {
            accel_limit_rad_s2: pick(settings.accel_limit_rad_s2, d.accel_limit_rad_s2),
            spin_limit_rad_s: pick(settings.spin_limit_rad_s, d.spin_limit_rad_s),
            hold_s: pick(settings.hold_s, d.hold_s),
        };
        let dt_s = pick(dt_s, 0.005);
        Self {
            settings,
            dt_s,
            hold_ticks: Self::ticks_for(settings.hold_s, dt_s),
            last_angle_rad: None,
            last_rate_rad_s: None,
            last_spin_rad: None,
            accel_ticks: [0; 3],
            spin_ticks: 0,
        }
    }

    /// `hold_s` in ticks, at least one.
    fn ticks_for(hold_s: f64, dt_s: f64) -> u32 {
        (hold_s / dt_s).round().clamp(1.0, f64::from(u32::MAX)) as u32
    }

    /// The thresholds.
    pub fn settings(&self) -> &SlipSettings {
        &self.settings
    }

    /// Ticks in a row a criterion must hold.
    pub fn hold_ticks(&self) -> u32 {
        self.hold_ticks
    }

    /// Forgets the history (a reset of the loop).
    pub fn reset(&mut self) {
        *self = Self::new_or_default(self.settings, self.dt_s);
    }

    /// One tick: the encoders' wheel angles `wheel_angle_rad`, the
    /// odometry's integrated ball spin `ball_spin_rad` \[rad\] and whether
    /// the attitude it was computed with is trusted (see
    /// [`attitude_trusted`]; an untrusted tick breaks a slide's run). A slip
    /// once a criterion has held for `hold_s`, and every tick it goes on
    /// holding.
    pub fn step(
        &mut self,
        wheel_angle_rad: &Vector3<f64>,
        ball_spin_rad: f64,
        spin_trusted: bool,
    ) -> Option<WheelSlip> {
        let angles_ok = wheel_angle_rad.iter().all(|v| v.is_finite());
        let (rate, accel) = match (angles_ok, self.last_angle_rad) {
            (true, Some(last)) => {
                let rate = (wheel_angle_rad - last).map(wrap) / self.dt_s;
                let accel = self.last_rate_rad_s.map(|r| (rate - r) / self.dt_s);
                (Some(rate), accel)
            }
            _ => (None, None),
        };
        self.last_angle_rad = angles_ok.then_some(*wheel_angle_rad);
        self.last_rate_rad_s = rate;
        let spin_rate = match (ball_spin_rad.is_finite(), self.last_spin_rad) {
            (true, Some(last)) => Some((ball_spin_rad - last) / self.dt_s),
            _ => None,
        };
        self.last_spin_rad = ball_spin_rad.is_finite().then_some(ball_spin_rad);
        // A tick without a judgement (a gap, a non-finite reading) breaks
        // the run: the hold counts ticks in a row that were judged.
        let accel_v = accel.filter(|a| a.iter().all(|v| v.is_finite()));
        for i in 0..3 {
            let over = accel_v.is_some_and(|a| a[i].abs() > self.settings.accel_limit_rad_s2);
            self.accel_ticks[i] = if over {
                self.accel_ticks[i].saturating_add(1)
            } else {
                0
            };
        }
        let spin_v = spin_rate.filter(|s| s.is_finite());
        let spin_over =
            spin_trusted && spin_v.is_some_and(|s| s.abs() > self.settings.spin_limit_rad_s);
        self.spin_ticks = if spin_over {
            self.spin_ticks.saturating_add(1)
        } else {
            0
        };
        let a = accel_v.unwrap_or_else(Vector3::zeros);
        let spin = spin_v.unwrap_or(0.0);
        // The wheel that has spun up longest, the fastest among equals.
        let spun = (0..3)
            .filter(|&i| self.accel_ticks[i] >= self.hold_ticks)
            .max_by(|&i, &j| {
                (self.accel_ticks[i], a[i].abs())
                    .partial_cmp(&(self.accel_ticks[j], a[j].abs()))
                    .unwrap_or(std::cmp::Ordering::Equal)
            });
        if let Some(i) = spun {
            return Some(WheelSlip {
                wheel: Some(i),
                cause: SlipCause::SpinUp,
                accel_rad_s2: a[i],
                spin_rad_s: spin,
            });
        }
        if self.spin_ticks >= self.hold_ticks {
            return Some(WheelSlip {
                wheel: None,
                cause: SlipCause::Slide,
                accel_rad_s2: a.amax(),
                spin_rad_s: spin,
            });
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 0.005;

    fn detector() -> SlipDetector {
        SlipDetector::new(SlipSettings::default(), DT).unwrap()
    }

    /// Runs wheel angles φ(t) (and no spin) for `ticks`; the first slip's
    /// tick.
    fn first_slip(
        d: &mut SlipDetector,
        ticks: usize,
        phi: impl Fn(f64) -> Vector3<f64>,
    ) -> Option<(usize, WheelSlip)> {
        (0..ticks).find_map(|k| d.step(&phi(k as f64 * DT), 0.0, true).map(|s| (k, s)))
    }

    #[test]
    fn a_wheel_spinning_up_beyond_the_limit_is_named_after_the_hold() {
        let mut d = detector();
        assert_eq!(d.hold_ticks(), 3);
        // Wheel 2 at 600 rad/s² from t = 0 (the others at 400): the first
        // acceleration exists at the third tick (k = 2), the hold needs three.
        let (k, s) = first_slip(&mut d, 20, |t| {
            Vector3::new(200.0 * t * t, 300.0 * t * t, 0.0)
        })
        .unwrap();
        assert_eq!(k, 4);
        assert_eq!(s.wheel, Some(1));
        assert_eq!(s.cause, SlipCause::SpinUp);
        assert!((s.accel_rad_s2 - 600.0).abs() < 1e-6, "{s:?}");
    }

    #[test]
    fn an_acceleration_below_the_limit_or_too_short_is_no_slip() {
        let mut d = detector();
        assert!(first_slip(&mut d, 400, |t| Vector3::repeat(249.0 * t * t)).is_none());
        // Two ticks of 10 000 rad/s² (a rate step and back), then steady.
        let mut d = detector();
        let phi = |k: usize| -> f64 {
            let r = |k: usize| if (3..5).contains(&k) { 100.0 } else { 0.0 };
            (0..k).map(|j| r(j) * DT).sum()
        };
        let found = (0..20).find_map(|k| d.step(&Vector3::new(phi(k), 0.0, 0.0), 0.0, true));
        // The rate's step up and its step down are each one tick of
        // acceleration: never three in a row.
        assert!(found.is_none(), "{found:?}");
    }

    #[test]
    fn a_steady_slide_is_found_by_the_spin_and_names_no_wheel() {
        let mut d = detector();
        // The wheels roll steadily (no acceleration); the ball spins at
        // 2 rad/s about the vertical.
        let s = (0..20)
            .find_map(|k| {
                let t = k as f64 * DT;
                d.step(&Vector3::new(10.0 * t, -5.0 * t, 3.0 * t), 2.0 * t, true)
            })
            .unwrap();
        assert_eq!(s.cause, SlipCause::Slide);
        assert_eq!(s.wheel, None);
        assert!((s.spin_rad_s - 2.0).abs() < 1e-9);
        // Not while the attitude is not trusted (a fast-turning body), nor
        // at 0.5 rad/s, below the limit.
        let mut d = detector();
        assert!((0..200).all(|k| {
            let t = k as f64 * DT;
            d.step(&Vector3::zeros(), 2.0 * t, attitude_trusted(0.0, 0.6))
                .is_none()
        }));
        assert!(!attitude_trusted(0.2, 0.0) && !attitude_trusted(f64::NAN, 0.0));
        assert!(attitude_trusted(-0.17, 0.49));
        let mut d = detector();
        assert!((0..200).all(|k| {
            d.step(&Vector3::zeros(), 0.5 * k as f64 * DT, true)
                .is_none()
        }));
    }

    #[test]
    fn an_encoder_wrap_is_no_spin_up() {
        let mut d = detector();
        // 50 rad/s, wrapped into (−π, π] as an absolute encoder reports it.
        let found = (0..400).find_map(|k| {
            let a = wrap(50.0 * k as f64 * DT);
            d.step(&Vector3::new(a, -a, 0.0), 0.0, true)
        });
        assert!(found.is_none(), "{found:?}");
    }

    #[test]
    fn a_non_finite_reading_neither_fires_nor_switches_the_check_off() {
        let mut d = detector();
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            for k in 0..10 {
                assert!(
                    d.step(&Vector3::new(bad, 0.0, 0.0), bad, true).is_none(),
                    "{k}"
                );
            }
        }
        // A real spin-up after them is still found, three ticks after its
        // accelerations exist.
        let (k, s) = first_slip(&mut d, 20, |t| Vector3::new(0.0, 0.0, 500.0 * t * t)).unwrap();
        assert_eq!((k, s.wheel), (4, Some(2)));
        // A NaN within a run breaks it: the hold starts again.
        let mut d = detector();
        let mut fired = Vec::new();
        for k in 0..12 {
            let t = k as f64 * DT;
            let phi = if k == 5 { f64::NAN } else { 500.0 * t * t };
            fired.push(d.step(&Vector3::new(phi, 0.0, 0.0), 0.0, true).is_some());
        }
        assert_eq!(fired.iter().position(|&f| f), Some(4));
        // k = 5 is NaN, 6 has no last angle, 7 no last rate: 8, 9, 10 again.
        assert_eq!(fired[5..].iter().position(|&f| f), Some(5));
    }

    #[test]
    fn refused_values_fall_back_to_the_defaults_where_the_caller_cannot_fail() {
        let bad = SlipSettings {
            accel_limit_rad_s2: f64::INFINITY,
            spin_limit_rad_s: -1.0,
            hold_s: f64::NAN,
        };
        let d = SlipDetector::new_or_default(bad, f64::NAN);
        assert_eq!(*d.settings(), SlipSettings::default());
        assert_eq!(d.hold_ticks(), 3);
    }

    #[test]
    fn thresholds_must_be_positive() {
        for s in [
            SlipSettings {
                accel_limit_rad_s2: 0.0,
                ..SlipSettings::default()
            },
            SlipSettings {
                spin_limit_rad_s: f64::NAN,
                ..SlipSettings::default()
            },
            SlipSettings {
                hold_s: -1.0,
                ..SlipSettings::default()
            },
        ] {
            assert!(SlipDetector::new(s, DT).is_err());
        }
    }
}
