//! The 4th-order reference generator of the position loop (Sec. 4.4.4):
//! point-to-point motion profiles with bounded velocity, acceleration, jerk
//! and snap, sampled at the loop rate.
//!
//! # The profile
//!
//! The symmetric 15-segment constant-snap profile of Lambrechts, Boerlage &
//! Steinbuch, "Trajectory planning and feedforward design for
//! electromechanical motion systems", *Control Engineering Practice* 13(2),
//! 2005 (the "4th order trajectory" of TU/e's `make4`, which is what the
//! thesis's "4th order reference signals" are). The snap takes the values
//! `+s, 0, −s, 0, −s, 0, +s` during the acceleration phase (segment
//! durations `t1, t2, t1, t3, t1, t2, t1`), is zero for the constant-velocity
//! segment `t4`, and the deceleration phase mirrors the acceleration phase.
//! The durations are chosen greedily from the highest derivative down:
//!
//! 1. `t1` is the longest snap segment allowed by the jerk, acceleration,
//!    velocity and distance bounds with `t2 = t3 = t4 = 0`;
//! 2. `t2` the longest constant-jerk segment allowed by the acceleration,
//!    velocity and distance bounds with `t3 = t4 = 0`;
//! 3. `t3` the longest constant-acceleration segment allowed by the
//!    velocity and distance bounds with `t4 = 0`;
//! 4. `t4` covers the remaining distance at the peak velocity.
//!
//! Every bound is respected by construction (the continuous profile's peak
//! jerk is `s t1 ≤ j_max`, its peak acceleration `s t1 (t1 + t2) ≤ a_max`,
//! its peak velocity `≤ v_max`). For a long move, where every bound is
//! reached, each derivative sits at its bound whenever it can and the
//! profile is time-optimal; for short moves (a bound not reached) the
//! greedy choice is the planning rule of Lambrechts et al., and is not
//! claimed to be time-optimal (the time-optimal snap-limited profile then
//! has a different segment structure).
//!
//! # Sampling
//!
//! The profile is evaluated analytically at `t = k T` (no integration, so no
//! drift): the first half from precomputed segment boundary states, the
//! second half by the mirror symmetry `x(t) = D − x(T − t)`. So the profile
//! is exactly symmetric, and from `t ≥ T` on the set point is returned
//! exactly. Sampling allocates nothing.

use std::fmt;

/// The default velocity bound, m/s (the thesis, Sec. 4.4.4).
pub const THESIS_VELOCITY_M_S: f64 = 1.0;
/// The default acceleration bound, m/s² (the thesis, Sec. 4.4.4).
pub const THESIS_ACCELERATION_M_S2: f64 = 4.0;
/// The default jerk bound, m/s³: not given by the thesis; bbr's choice, so
/// that a long move saturates every bound (the acceleration bound is reached
/// in 0.13 s, well within the 0.25 s that v_max/a_max leaves).
pub const DEFAULT_JERK_M_S3: f64 = 50.0;
/// The default snap bound, m/s⁴: not given by the thesis; bbr's choice (the
/// jerk bound is reached in 0.05 s).
pub const DEFAULT_SNAP_M_S4: f64 = 1000.0;

/// Why a profile or a generator could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReferenceError {
    /// A bound is not finite and positive.
    #[error("the {name} limit {value} {unit} must be finite and positive")]
    NonPositiveLimit {
        /// Which bound.
        name: &'static str,
        /// The value handed in.
        value: f64,
        /// Its unit.
        unit: &'static str,
    },
    /// The sample time is not finite and positive.
    #[error("sample time {sample_time_s} s must be finite and positive")]
    InvalidSampleTime {
        /// The value handed in, s.
        sample_time_s: f64,
    },
    /// A position (start or set point) is not finite.
    #[error("the {name} position {value} m is not finite")]
    NonFinitePosition {
        /// `"start"` or `"target"`.
        name: &'static str,
        /// The value handed in, m.
        value: f64,
    },
    /// A new set point was given while a move is in progress.
    #[error(
        "a move is in progress ({remaining_s} s left): a new set point is accepted at rest only"
    )]
    Busy {
        /// The time left of the current move, s.
        remaining_s: f64,
    },
}

/// The bounds of a profile.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceLimits {
    velocity_m_s: f64,
    acceleration_m_s2: f64,
    jerk_m_s3: f64,
    snap_m_s4: f64,
}

fn positive(name: &'static str, value: f64, unit: &'static str) -> Result<f64, ReferenceError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(ReferenceError::NonPositiveLimit { name, value, unit })
    }
}

impl ReferenceLimits {
    /// The bounds, each finite and positive.
    pub fn new(
        velocity_m_s: f64,
        acceleration_m_s2: f64,
        jerk_m_s3: f64,
        snap_m_s4: f64,
    ) -> Result<Self, ReferenceError> {
        Ok(Self {
            velocity_m_s: positive("velocity", velocity_m_s, "m/s")?,
            acceleration_m_s2: positive("acceleration", acceleration_m_s2, "m/s^2")?,
            jerk_m_s3: positive("jerk", jerk_m_s3, "m/s^3")?,
            snap_m_s4: positive("snap", snap_m_s4, "m/s^4")?,
        })
    }

    /// A builder starting from the defaults (the thesis's 1 m/s and 4 m/s²,
    /// bbr's 50 m/s³ and 1000 m/s⁴).
    pub fn builder() -> ReferenceLimitsBuilder {
        ReferenceLimitsBuilder::default()
    }

    /// The velocity bound, m/s.
    pub fn velocity_m_s(&self) -> f64 {
        self.velocity_m_s
    }

    /// The acceleration bound, m/s².
    pub fn acceleration_m_s2(&self) -> f64 {
        self.acceleration_m_s2
    }

    /// The jerk bound, m/s³.
    pub fn jerk_m_s3(&self) -> f64 {
        self.jerk_m_s3
    }

    /// The snap bound, m/s⁴.
    pub fn snap_m_s4(&self) -> f64 {
        self.snap_m_s4
    }
}

/// Builds [`ReferenceLimits`]; checked in [`build`](Self::build).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceLimitsBuilder {
    velocity_m_s: f64,
    acceleration_m_s2: f64,
    jerk_m_s3: f64,
    snap_m_s4: f64,
}

impl Default for ReferenceLimitsBuilder {
    fn default() -> Self {
        Self {
            velocity_m_s: THESIS_VELOCITY_M_S,
            acceleration_m_s2: THESIS_ACCELERATION_M_S2,
            jerk_m_s3: DEFAULT_JERK_M_S3,
            snap_m_s4: DEFAULT_SNAP_M_S4,
        }
    }
}

impl ReferenceLimitsBuilder {
    /// The velocity bound, m/s.
    pub fn velocity_m_s(mut self, v: f64) -> Self {
        self.velocity_m_s = v;
        self
    }

    /// The acceleration bound, m/s².
    pub fn acceleration_m_s2(mut self, a: f64) -> Self {
        self.acceleration_m_s2 = a;
        self
    }

    /// The jerk bound, m/s³.
    pub fn jerk_m_s3(mut self, j: f64) -> Self {
        self.jerk_m_s3 = j;
        self
    }

    /// The snap bound, m/s⁴.
    pub fn snap_m_s4(mut self, s: f64) -> Self {
        self.snap_m_s4 = s;
        self
    }

    /// The checked bounds.
    pub fn build(self) -> Result<ReferenceLimits, ReferenceError> {
        ReferenceLimits::new(
            self.velocity_m_s,
            self.acceleration_m_s2,
            self.jerk_m_s3,
            self.snap_m_s4,
        )
    }
}

/// The reference at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ReferenceSample {
    /// Position, m.
    pub position_m: f64,
    /// Velocity, m/s.
    pub velocity_m_s: f64,
    /// Acceleration, m/s² (the feedforward's input).
    pub acceleration_m_s2: f64,
    /// Jerk, m/s³.
    pub jerk_m_s3: f64,
    /// Snap, m/s⁴ (piecewise constant).
    pub snap_m_s4: f64,
}

impl fmt::Display for ReferenceSample {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "x = {} m, v = {} m/s, a = {} m/s^2, j = {} m/s^3, s = {} m/s^4",
            self.position_m,
            self.velocity_m_s,
            self.acceleration_m_s2,
            self.jerk_m_s3,
            self.snap_m_s4
        )
    }
}

/// The state at the start of a segment of the first half.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Boundary {
    t: f64,
    p: f64,
    v: f64,
    a: f64,
    j: f64,
    snap: f64,
}

impl Boundary {
    /// The state `tau` seconds into the segment.
    fn at(&self, tau: f64) -> ReferenceSample {
        let s = self.snap;
        let t2 = tau * tau;
        let t3 = t2 * tau;
        ReferenceSample {
            position_m: self.p
                + self.v * tau
                + self.a * t2 / 2.0
                + self.j * t3 / 6.0
                + s * t3 * tau / 24.0,
            velocity_m_s: self.v + self.a * tau + self.j * t2 / 2.0 + s * t3 / 6.0,
            acceleration_m_s2: self.a + self.j * tau + s * t2 / 2.0,
            jerk_m_s3: self.j + s * tau,
            snap_m_s4: s,
        }
    }
}

/// A planned point-to-point move (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionProfile {
    start_m: f64,
    target_m: f64,
    /// `+1` or `−1`.
    direction: f64,
    distance_m: f64,
    /// `t1..t4`, s.
    durations_s: [f64; 4],
    duration_s: f64,
    /// Segments 0..=7 of the first half (the 8th, `t4`, runs to the middle).
    first_half: [Boundary; 8],
    peak_velocity_m_s: f64,
    peak_acceleration_m_s2: f64,
    peak_jerk_m_s3: f64,
}

/// The largest `x ≥ 0` with `h(x) ≤ 0` for an increasing `h` with
/// `h(0) ≤ 0`, by bisection on a doubling bracket.
fn largest_feasible(h: impl Fn(f64) -> f64, scale: f64) -> f64 {
    if h(0.0) > 0.0 {
        return 0.0;
    }
    let mut hi = scale.max(f64::MIN_POSITIVE);
    let mut n = 0;
    while h(hi) <= 0.0 && n < 200 {
        hi *= 2.0;
        n += 1;
    }
    let mut lo = 0.0;
    for _ in 0..200 {
        let m = 0.5 * (lo + hi);
        if m <= lo || m >= hi {
            break;
        }
        if h(m) <= 0.0 {
            lo = m;
        } else {
            hi = m;
        }
    }
    lo
}

impl MotionProfile {
    /// Plans the move from `start_m` to `target_m` (at rest at both ends)
    /// within `limits`.
    pub fn plan(
        start_m: f64,
        target_m: f64,
        limits: &ReferenceLimits,
    ) -> Result<Self, ReferenceError> {
        if !start_m.is_finite() {
            return Err(ReferenceError::NonFinitePosition {
                name: "start",
                value: start_m,
            });
        }
        if !target_m.is_finite() {
            return Err(ReferenceError::NonFinitePosition {
                name: "target",
                value: target_m,
            });
        }
        let d = (target_m - start_m).abs();
        let direction = if target_m >= start_m { 1.0 } else { -1.0 };
        let (v, a, j, s) = (
            limits.velocity_m_s,
            limits.acceleration_m_s2,
            limits.jerk_m_s3,
            limits.snap_m_s4,
        );
        let mut profile = Self {
            start_m,
            target_m,
            direction,
            distance_m: d,
            durations_s: [0.0; 4],
            duration_s: 0.0,
            first_half: [Boundary::default(); 8],
            peak_velocity_m_s: 0.0,
            peak_acceleration_m_s2: 0.0,
            peak_jerk_m_s3: 0.0,
        };
        if d == 0.0 {
            return Ok(profile);
        }
        // 1. Snap segment.
        let t1 = (j / s)
            .min((a / s).sqrt())
            .min((v / (2.0 * s)).cbrt())
            .min((d / (8.0 * s)).powf(0.25));
        let jp = s * t1;
        // 2. Constant-jerk segment.
        let t2_acc = a / jp - t1;
        let t2_vel = 0.5 * (-3.0 * t1 + (t1 * t1 + 4.0 * v / jp).sqrt());
        let t2_dist = largest_feasible(
            |t2| 2.0 * jp * (t1 + t2) * (2.0 * t1 + t2) * (2.0 * t1 + t2) - d,
            t1.max(1e-3),
        );
        let t2 = t2_acc.min(t2_vel).min(t2_dist).max(0.0);
        let ap = jp * (t1 + t2);
        // 3. Constant-acceleration segment.
        let c1 = 2.0 * t1 + t2;
        let c2 = 4.0 * t1 + 2.0 * t2;
        let t3_vel = v / ap - c1;
        let t3_dist = 0.5 * (-(c1 + c2) + ((c2 - c1) * (c2 - c1) + 4.0 * d / ap).sqrt());
        let t3 = t3_vel.min(t3_dist).max(0.0);
        let vp = ap * (c1 + t3);
        // 4. Constant-velocity segment.
        let t_acc = c2 + t3;
        let t4 = (d / vp - t_acc).max(0.0);
        profile.durations_s = [t1, t2, t3, t4];
        profile.duration_s = 2.0 * t_acc + t4;
        profile.peak_velocity_m_s = vp;
        profile.peak_acceleration_m_s2 = ap;
        profile.peak_jerk_m_s3 = jp;
        let segments = [
            (t1, s),
            (t2, 0.0),
            (t1, -s),
            (t3, 0.0),
            (t1, -s),
            (t2, 0.0),
            (t1, s),
            (t4, 0.0),
        ];
        let mut b = Boundary::default();
        for (i, (dt, snap)) in segments.iter().enumerate() {
            b.snap = *snap;
            profile.first_half[i] = b;
            let end = b.at(*dt);
            b = Boundary {
                t: b.t + dt,
                p: end.position_m,
                v: end.velocity_m_s,
                a: end.acceleration_m_s2,
                j: end.jerk_m_s3,
                snap: 0.0,
            };
        }
        Ok(profile)
    }

    /// The profile (relative to the start, positive direction) at
    /// `0 ≤ t ≤ T/2`.
    fn first_half_at(&self, t: f64) -> ReferenceSample {
        let mut seg = &self.first_half[0];
        for b in &self.first_half[1..] {
            if t >= b.t {
                seg = b;
            } else {
                break;
            }
        }
        seg.at(t - seg.t)
    }

    /// The reference at time `t_s` after the start of the move (the start
    /// before, the set point exactly from the end on). Allocation-free.
    pub fn sample(&self, t_s: f64) -> ReferenceSample {
        if self.duration_s == 0.0 || t_s >= self.duration_s {
            return ReferenceSample {
                position_m: self.target_m,
                ..ReferenceSample::default()
            };
        }
        if t_s.is_nan() || t_s <= 0.0 {
            return ReferenceSample {
                position_m: self.start_m,
                ..ReferenceSample::default()
            };
        }
        let half = 0.5 * self.duration_s;
        let r = if t_s <= half {
            self.first_half_at(t_s)
        } else {
            let m = self.first_half_at(self.duration_s - t_s);
            ReferenceSample {
                position_m: self.distance_m - m.position_m,
                velocity_m_s: m.velocity_m_s,
                acceleration_m_s2: -m.acceleration_m_s2,
                jerk_m_s3: m.jerk_m_s3,
                snap_m_s4: -m.snap_m_s4,
            }
        };
        let k = self.direction;
        ReferenceSample {
            position_m: self.start_m + k * r.position_m,
            velocity_m_s: k * r.velocity_m_s,
            acceleration_m_s2: k * r.acceleration_m_s2,
            jerk_m_s3: k * r.jerk_m_s3,
            snap_m_s4: k * r.snap_m_s4,
        }
    }

    /// The same move braked at `t_s`: the cruise cut short there, so that
    /// the deceleration half starts at `t_s` and the move stops early, at
    /// the new [`target_m`](Self::target_m). Up to `t_s` the two profiles
    /// are the same; position, velocity, acceleration and jerk stay
    /// continuous and every bound holds, since the braked profile is the
    /// same 15 segments with a shorter `t4`. `None` unless `t_s` lies in the
    /// cruise (`t_acc ≤ t_s ≤ t_acc + t4`, `t_acc = 4 t1 + 2 t2 + t3`): a
    /// move still accelerating or already decelerating cannot be braked so.
    pub fn braked_at(&self, t_s: f64) -> Option<Self> {
        let [t1, t2, t3, t4] = self.durations_s;
        let t_acc = 4.0 * t1 + 2.0 * t2 + t3;
        if self.duration_s == 0.0 || !(t_s >= t_acc && t_s <= t_acc + t4) {
            return None;
        }
        let cruise_s = t_s - t_acc;
        let distance_m = self.peak_velocity_m_s * (t_acc + cruise_s);
        Some(Self {
            target_m: self.start_m + self.direction * distance_m,
            distance_m,
            durations_s: [t1, t2, t3, cruise_s],
            duration_s: 2.0 * t_acc + cruise_s,
            ..*self
        })
    }

    /// The move's duration `T = 8 t1 + 4 t2 + 2 t3 + t4`, s.
    pub fn duration_s(&self) -> f64 {
        self.duration_s
    }

    /// The segment durations `[t1, t2, t3, t4]`, s (snap, constant jerk,
    /// constant acceleration, constant velocity).
    pub fn segment_durations_s(&self) -> [f64; 4] {
        self.durations_s
    }

    /// The start, m.
    pub fn start_m(&self) -> f64 {
        self.start_m
    }

    /// The set point, m.
    pub fn target_m(&self) -> f64 {
        self.target_m
    }

    /// The peak speed reached, m/s (at most the bound).
    pub fn peak_velocity_m_s(&self) -> f64 {
        self.peak_velocity_m_s
    }

    /// The peak acceleration magnitude reached, m/s² (at most the bound).
    pub fn peak_acceleration_m_s2(&self) -> f64 {
        self.peak_acceleration_m_s2
    }

    /// The peak jerk magnitude reached, m/s³ (at most the bound).
    pub fn peak_jerk_m_s3(&self) -> f64 {
        self.peak_jerk_m_s3
    }
}

/// The generator's settings: the bounds and the loop's sample time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceSettings {
    /// The bounds.
    pub limits: ReferenceLimits,
    /// The loop's sample time, s (0.005 at 200 Hz).
    pub sample_time_s: f64,
}

/// Samples motion profiles at the loop rate, one [`step`](Self::step) per
/// sample. A new set point is accepted at rest.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceGenerator {
    settings: ReferenceSettings,
    profile: MotionProfile,
    sample_index: u64,
}

impl ReferenceGenerator {
    /// A generator at rest at `initial_position_m`.
    pub fn new(
        settings: ReferenceSettings,
        initial_position_m: f64,
    ) -> Result<Self, ReferenceError> {
        let t = settings.sample_time_s;
        if !(t.is_finite() && t > 0.0) {
            return Err(ReferenceError::InvalidSampleTime { sample_time_s: t });
        }
        let profile =
            MotionProfile::plan(initial_position_m, initial_position_m, &settings.limits)?;
        Ok(Self {
            settings,
            profile,
            sample_index: 0,
        })
    }

    /// Starts a move to `target_m` from the current set point; refused
    /// while a move is in progress.
    pub fn set_target(&mut self, target_m: f64) -> Result<(), ReferenceError> {
        if !self.is_at_rest() {
            return Err(ReferenceError::Busy {
                remaining_s: self.profile.duration_s - self.elapsed_s(),
            });
        }
        self.profile = MotionProfile::plan(self.profile.target_m, target_m, &self.settings.limits)?;
        self.sample_index = 0;
        Ok(())
    }

    /// The reference for the current sample; then advances one sample.
    /// Allocation-free.
    pub fn step(&mut self) -> ReferenceSample {
        let r = self.profile.sample(self.elapsed_s());
        if !self.is_at_rest() {
            self.sample_index += 1;
        }
        r
    }

    /// The time since the move started, s.
    pub fn elapsed_s(&self) -> f64 {
        self.sample_index as f64 * self.settings.sample_time_s
    }

    /// Whether the current move is complete (the set point is held).
    pub fn is_at_rest(&self) -> bool {
        self.elapsed_s() >= self.profile.duration_s
    }

    /// The current move.
    pub fn profile(&self) -> &MotionProfile {
        &self.profile
    }

    /// The settings.
    pub fn settings(&self) -> &ReferenceSettings {
        &self.settings
    }
}

/// A 2D move along the straight line between two points, with one profile
/// on the Euclidean distance: the bounds hold for the norms of the vector
/// velocity, acceleration, jerk and snap (two independent axes would let
/// the diagonal speed reach √2 v_max).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarMotionProfile {
    start_m: [f64; 2],
    target_m: [f64; 2],
    unit: [f64; 2],
    along: MotionProfile,
}

impl PlanarMotionProfile {
    /// Plans the move from `start_m` to `target_m` (x, y).
    pub fn plan(
        start_m: [f64; 2],
        target_m: [f64; 2],
        limits: &ReferenceLimits,
    ) -> Result<Self, ReferenceError> {
        for (name, p) in [("start", start_m), ("target", target_m)] {
            for c in p {
                if !c.is_finite() {
                    return Err(ReferenceError::NonFinitePosition { name, value: c });
                }
            }
        }
        let dx = target_m[0] - start_m[0];
        let dy = target_m[1] - start_m[1];
        let d = dx.hypot(dy);
        let unit = if d > 0.0 {
            [dx / d, dy / d]
        } else {
            [0.0, 0.0]
        };
        Ok(Self {
            start_m,
            target_m,
            unit,
            along: MotionProfile::plan(0.0, d, limits)?,
        })
    }

    /// The reference of each axis at `t_s` (the set point exactly from the
    /// end on).
    pub fn sample(&self, t_s: f64) -> [ReferenceSample; 2] {
        if t_s >= self.along.duration_s() {
            return [0, 1].map(|i| ReferenceSample {
                position_m: self.target_m[i],
                ..ReferenceSample::default()
            });
        }
        let r = self.along.sample(t_s);
        [0, 1].map(|i| ReferenceSample {
            position_m: self.start_m[i] + self.unit[i] * r.position_m,
            velocity_m_s: self.unit[i] * r.velocity_m_s,
            acceleration_m_s2: self.unit[i] * r.acceleration_m_s2,
            jerk_m_s3: self.unit[i] * r.jerk_m_s3,
            snap_m_s4: self.unit[i] * r.snap_m_s4,
        })
    }

    /// The profile along the line.
    pub fn along(&self) -> &MotionProfile {
        &self.along
    }

    /// The same move braked at `t_s` (see [`MotionProfile::braked_at`]):
    /// it stops early on the same line; `None` unless `t_s` is in the cruise.
    pub fn braked_at(&self, t_s: f64) -> Option<Self> {
        let along = self.along.braked_at(t_s)?;
        let d = along.target_m();
        Some(Self {
            target_m: [0, 1].map(|i| self.start_m[i] + self.unit[i] * d),
            along,
            ..*self
        })
    }

    /// The set point (x, y), m.
    pub fn target_m(&self) -> [f64; 2] {
        self.target_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limits_are_checked() {
        assert!(ReferenceLimits::builder().build().is_ok());
        let e = ReferenceLimits::builder().jerk_m_s3(0.0).build();
        assert!(matches!(
            e,
            Err(ReferenceError::NonPositiveLimit { name: "jerk", .. })
        ));
        assert!(ReferenceLimits::new(1.0, f64::NAN, 1.0, 1.0).is_err());
        assert!(ReferenceLimits::new(-1.0, 1.0, 1.0, 1.0).is_err());
    }

    #[test]
    fn long_move_saturates_every_bound() {
        let l = ReferenceLimits::builder().build().unwrap();
        let p = MotionProfile::plan(0.0, 3.0, &l).unwrap();
        let [t1, t2, t3, t4] = p.segment_durations_s();
        assert!((t1 - 0.05).abs() < 1e-12, "{t1}");
        assert!((t2 - 0.03).abs() < 1e-12, "{t2}");
        assert!((t3 - 0.12).abs() < 1e-12, "{t3}");
        // 2 (4 t1 + 2 t2 + t3) + t4 = 0.76 + t4, and V (Ta + t4) = 3 m.
        assert!((t4 - 2.62).abs() < 1e-12, "{t4}");
        assert!((p.peak_velocity_m_s() - 1.0).abs() < 1e-12);
        assert!((p.peak_acceleration_m_s2() - 4.0).abs() < 1e-12);
        assert!((p.peak_jerk_m_s3() - 50.0).abs() < 1e-12);
        // The middle is exactly half way.
        let m = p.sample(0.5 * p.duration_s());
        assert!((m.position_m - 1.5).abs() < 1e-12);
    }

    #[test]
    fn a_braked_move_is_the_same_until_the_brake_then_stops_within_the_bounds() {
        let l = ReferenceLimits::builder().build().unwrap();
        let p = MotionProfile::plan(0.0, 5.0, &l).unwrap();
        assert!(p.braked_at(0.1).is_none(), "still accelerating");
        assert!(p.braked_at(p.duration_s() - 0.1).is_none(), "decelerating");
        let t_brake = 2.0;
        let b = p.braked_at(t_brake).unwrap();
        let at_brake_m = p.sample(t_brake).position_m;
        assert!(
            b.target_m() < 5.0 && b.target_m() > at_brake_m,
            "{}",
            b.target_m()
        );
        let dt = 0.001;
        let mut prev = b.sample(0.0);
        let mut t = dt;
        while t < b.duration_s() + 0.1 {
            let s = b.sample(t);
            if t <= t_brake {
                let q = p.sample(t);
                assert!((s.position_m - q.position_m).abs() < 1e-9, "t = {t}");
                assert!((s.velocity_m_s - q.velocity_m_s).abs() < 1e-9, "t = {t}");
            }
            assert!(s.velocity_m_s.abs() <= 1.0 + 1e-9, "t = {t}: {s}");
            assert!(s.acceleration_m_s2.abs() <= 4.0 + 1e-9, "t = {t}: {s}");
            assert!((s.velocity_m_s - prev.velocity_m_s).abs() <= 4.0 * dt + 1e-9);
            assert!((s.acceleration_m_s2 - prev.acceleration_m_s2).abs() <= 50.0 * dt + 1e-9);
            prev = s;
            t += dt;
        }
        assert_eq!(prev.position_m, b.target_m());
        assert_eq!(prev.velocity_m_s, 0.0);
    }

    #[test]
    fn zero_move_and_reverse() {
        let l = ReferenceLimits::builder().build().unwrap();
        let p = MotionProfile::plan(2.0, 2.0, &l).unwrap();
        assert_eq!(p.duration_s(), 0.0);
        assert_eq!(p.sample(1.0).position_m, 2.0);
        let q = MotionProfile::plan(1.0, -1.0, &l).unwrap();
        let r = q.sample(0.3 * q.duration_s());
        assert!(r.velocity_m_s < 0.0 && r.position_m < 1.0);
        assert_eq!(q.sample(q.duration_s()).position_m, -1.0);
    }

    #[test]
    fn generator_refuses_a_set_point_while_moving() {
        let settings = ReferenceSettings {
            limits: ReferenceLimits::builder().build().unwrap(),
            sample_time_s: 0.005,
        };
        let mut g = ReferenceGenerator::new(settings, 0.0).unwrap();
        g.set_target(1.0).unwrap();
        g.step();
        assert!(matches!(
            g.set_target(2.0),
            Err(ReferenceError::Busy { .. })
        ));
        assert!(matches!(
            ReferenceGenerator::new(
                ReferenceSettings {
                    sample_time_s: 0.0,
                    ..settings
                },
                0.0
            ),
            Err(ReferenceError::InvalidSampleTime { .. })
        ));
    }
}
