//! A bounded test signal on the virtual torques while the robot balances,
//! for system identification (`bbr identify`): a pseudo-random binary
//! sequence (PRBS) or a multisine, each axis (x, y, z) its own signal so
//! that the three are uncorrelated.
//!
//! ```toml
//! [excite]
//! kind = "prbs"                 # or "multisine"
//! amplitude_nm = [1.2, 1.2, 0.3] # peak per virtual torque x, y, z [N m]
//! band_hz = [0.1, 5.0]          # the band the signal covers [Hz]
//! start_s = 2.0                 # after the loop starts [s]
//! seed = 1
//! ```
//!
//! * PRBS: a 15-bit maximal-length shift register per axis (period 32767
//!   clock periods), clocked every `hold` ticks with hold = ⌊rate / (2.5
//!   f_hi)⌋ (at least 1), so that its spectrum is flat within 1 dB up to
//!   f_hi; its value is ±amplitude.
//! * Multisine: 8 sines per axis on a grid of multiples of 0.1 Hz spread
//!   logarithmically over the band, the axes on interleaved frequencies,
//!   Schroeder phases, scaled so that the peak over its 10 s period is the
//!   amplitude.
//!
//! The signal's peak never exceeds the amplitude, and the amplitude has a
//! ceiling (half the motors' limit, [`ExcitationSettings::validate`]); the
//! safety limits act on the sum of the controller's torque and the signal as
//! on any torque. Evaluating it ([`Excitation::at`]) allocates nothing.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Sines per axis of the multisine.
pub const MULTISINE_SINES: usize = 8;
/// The multisine's frequency grid and inverse period \[Hz\].
pub const MULTISINE_RESOLUTION_HZ: f64 = 0.1;
/// The longest excitation a command may ask for \[s\].
pub const MAX_EXCITATION_S: f64 = 600.0;

/// Which signal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ExcitationKind {
    /// A pseudo-random binary sequence.
    #[default]
    Prbs,
    /// A sum of sines.
    Multisine,
}

impl ExcitationKind {
    /// The name in configs and logs.
    pub fn name(self) -> &'static str {
        match self {
            Self::Prbs => "prbs",
            Self::Multisine => "multisine",
        }
    }
}

/// `[excite]`: the signal's shape and size.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExcitationSettings {
    /// The signal.
    #[serde(default)]
    pub kind: ExcitationKind,
    /// Peak of the signal per virtual torque x, y, z \[N m\] (each in
    /// \[0, max_torque_nm / 2\]).
    #[serde(default = "default_amplitude")]
    pub amplitude_nm: [f64; 3],
    /// The band \[f_lo, f_hi\] \[Hz\] (0 < f_lo < f_hi ≤ rate / 4).
    #[serde(default = "default_band")]
    pub band_hz: [f64; 2],
    /// When the signal starts, after the loop's first tick \[s\] (0..=3600).
    #[serde(default = "default_start")]
    pub start_s: f64,
    /// The seed of the PRBS's registers and the multisine's grid offsets.
    #[serde(default = "default_seed")]
    pub seed: u64,
}

/// 1.2 N m in x and y, 0.3 N m in yaw: large enough that the noise the
/// loop feeds back does not bias an identification (see
/// `config/robot.toml`'s `[excite]`), a third of the motors' 3.75 N m.
fn default_amplitude() -> [f64; 3] {
    [1.2, 1.2, 0.3]
}
fn default_band() -> [f64; 2] {
    [0.1, 5.0]
}
fn default_start() -> f64 {
    2.0
}
fn default_seed() -> u64 {
    1
}

impl Default for ExcitationSettings {
    fn default() -> Self {
        Self {
            kind: ExcitationKind::default(),
            amplitude_nm: default_amplitude(),
            band_hz: default_band(),
            start_s: default_start(),
            seed: default_seed(),
        }
    }
}

/// Settings that cannot be used, naming the field.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ExcitationError {
    /// A value outside its range.
    #[error("excite.{field} = {value}: {rule}")]
    OutOfRange {
        /// The field.
        field: String,
        /// The value as given.
        value: String,
        /// The rule it breaks.
        rule: String,
    },
}

fn out_of_range(field: &str, value: f64, rule: String) -> ExcitationError {
    ExcitationError::OutOfRange {
        field: field.to_string(),
        value: format!("{value}"),
        rule,
    }
}

impl ExcitationSettings {
    /// Checks every value: finite, within its range, the amplitude at most
    /// half of `max_torque_nm`, the band within a quarter of `rate_hz`.
    pub fn validate(&self, max_torque_nm: f64, rate_hz: f64) -> Result<(), ExcitationError> {
        let ceiling = max_torque_nm / 2.0;
        for (k, a) in self.amplitude_nm.iter().enumerate() {
            if !(a.is_finite() && *a >= 0.0 && *a <= ceiling) {
                return Err(out_of_range(
                    &format!("amplitude_nm[{k}]"),
                    *a,
                    format!("must be in [0, {ceiling}] N m (half of [motors] max_torque_nm)"),
                ));
            }
        }
        let [lo, hi] = self.band_hz;
        let top = rate_hz / 4.0;
        if !(lo.is_finite() && lo > 0.0 && lo < top) {
            return Err(out_of_range(
                "band_hz[0]",
                lo,
                format!("must be in (0, {top}) Hz"),
            ));
        }
        if !(hi.is_finite() && hi > lo && hi <= top) {
            return Err(out_of_range(
                "band_hz[1]",
                hi,
                format!(
                    "must be in ({lo}, {top}] Hz (above band_hz[0], at most a quarter of the loop rate)"
                ),
            ));
        }
        if !(self.start_s.is_finite() && (0.0..=3600.0).contains(&self.start_s)) {
            return Err(out_of_range(
                "start_s",
                self.start_s,
                "must be in [0, 3600] s".to_string(),
            ));
        }
        Ok(())
    }
}

/// Taps of a 15-bit maximal-length Fibonacci LFSR (x¹⁵ + x¹⁴ + 1).
const LFSR_BITS: u32 = 15;

/// One axis's signal state.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Axis {
    amplitude_nm: f64,
    lfsr: u16,
    freqs_hz: [f64; MULTISINE_SINES],
    phases_rad: [f64; MULTISINE_SINES],
    /// Per-sine amplitude, scaled so that the peak is `amplitude_nm`.
    sine_nm: f64,
}

/// A running excitation: the signal from `start_ns` for `duration_ns`, zero
/// outside, on the loop's clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Excitation {
    settings: ExcitationSettings,
    start_ns: u64,
    end_ns: u64,
    period_ns: u64,
    hold_ticks: u64,
    axes: [Axis; 3],
    /// The register clock last taken (tick index from the start).
    clocked: u64,
    value: Vector3<f64>,
}

impl Excitation {
    /// The signal of `settings` (validated against `max_torque_nm` and the
    /// loop's `rate_hz`) for `duration_s` (0 < d ≤ [`MAX_EXCITATION_S`]),
    /// starting `settings.start_s` after the clock's zero.
    pub fn new(
        settings: &ExcitationSettings,
        duration_s: f64,
        max_torque_nm: f64,
        rate_hz: f64,
    ) -> Result<Self, ExcitationError> {
        settings.validate(max_torque_nm, rate_hz)?;
        if !(duration_s.is_finite() && duration_s > 0.0 && duration_s <= MAX_EXCITATION_S) {
            return Err(out_of_range(
                "duration_s",
                duration_s,
                format!("must be in (0, {MAX_EXCITATION_S}] s"),
            ));
        }
        let period_ns = (1e9 / rate_hz).round() as u64;
        let start_ns = (settings.start_s * 1e9).round() as u64;
        let end_ns = start_ns + (duration_s * 1e9).round() as u64;
        let [lo, hi] = settings.band_hz;
        let hold_ticks = ((rate_hz / (2.5 * hi)).floor() as u64).max(1);
        let mut axes = [Axis {
            amplitude_nm: 0.0,
            lfsr: 1,
            freqs_hz: [0.0; MULTISINE_SINES],
            phases_rad: [0.0; MULTISINE_SINES],
            sine_nm: 0.0,
        }; 3];
        // The multisine's grid: 3 × 8 log-spaced points over the band, on
        // multiples of the resolution, dealt to the axes in turn.
        let n = 3 * MULTISINE_SINES;
        let mut grid = [0.0f64; 3 * MULTISINE_SINES];
        let (l_lo, l_hi) = (lo.max(MULTISINE_RESOLUTION_HZ).ln(), hi.ln());
        let mut last = 0.0;
        for (i, g) in grid.iter_mut().enumerate() {
            let f = (l_lo + (l_hi - l_lo) * i as f64 / (n - 1) as f64).exp();
            let mut q = (f / MULTISINE_RESOLUTION_HZ).round() * MULTISINE_RESOLUTION_HZ;
            if q <= last {
                q = last + MULTISINE_RESOLUTION_HZ;
            }
            *g = q;
            last = q;
        }
        for (j, axis) in axes.iter_mut().enumerate() {
            axis.amplitude_nm = settings.amplitude_nm[j];
            // A non-zero register start per axis and seed.
            let mixed = settings
                .seed
                .wrapping_mul(0x9E37_79B9_7F4A_7C15)
                .wrapping_add(0x1234_5678_9ABC_DEF1u64.wrapping_mul(j as u64 + 1));
            let start = ((mixed >> 17) & 0x7FFF) as u16;
            axis.lfsr = if start == 0 { 0x2A5 } else { start };
            for k in 0..MULTISINE_SINES {
                axis.freqs_hz[k] = grid[k * 3 + j];
                // Schroeder's phases: low crest factor.
                axis.phases_rad[k] =
                    -std::f64::consts::PI * (k * (k + 1)) as f64 / MULTISINE_SINES as f64;
            }
            let period_s = 1.0 / MULTISINE_RESOLUTION_HZ;
            let samples = (period_s * rate_hz).round() as usize;
            let mut peak: f64 = 0.0;
            for s in 0..samples {
                let t = s as f64 / rate_hz;
                peak = peak.max(unit_multisine(axis, t).abs());
            }
            axis.sine_nm = if peak > 0.0 {
                axis.amplitude_nm / peak
            } else {
                0.0
            };
        }
        Ok(Self {
            settings: *settings,
            start_ns,
            end_ns,
            period_ns,
            hold_ticks,
            axes,
            clocked: 0,
            value: Vector3::zeros(),
        })
    }

    /// The settings.
    pub fn settings(&self) -> &ExcitationSettings {
        &self.settings
    }

    /// When the signal starts and ends on the loop's clock \[ns\].
    pub fn window_ns(&self) -> (u64, u64) {
        (self.start_ns, self.end_ns)
    }

    /// Stops the signal from `t_ns` on.
    pub fn stop_at(&mut self, t_ns: u64) {
        self.end_ns = self.end_ns.min(t_ns);
    }

    /// The signal at `t_ns` on the loop's clock \[N m\] (zero outside its
    /// window). The PRBS advances with the ticks it is asked for, so ask in
    /// time order.
    pub fn at(&mut self, t_ns: u64) -> Vector3<f64> {
        if t_ns < self.start_ns || t_ns >= self.end_ns {
            return Vector3::zeros();
        }
        let since_ns = t_ns - self.start_ns;
        match self.settings.kind {
            ExcitationKind::Prbs => {
                let tick = since_ns / self.period_ns.max(1);
                let clock = tick / self.hold_ticks + 1;
                while self.clocked < clock {
                    for axis in &mut self.axes {
                        let bit =
                            ((axis.lfsr >> (LFSR_BITS - 1)) ^ (axis.lfsr >> (LFSR_BITS - 2))) & 1;
                        axis.lfsr = ((axis.lfsr << 1) | bit) & 0x7FFF;
                    }
                    self.clocked += 1;
                }
                for (j, axis) in self.axes.iter().enumerate() {
                    self.value[j] = if axis.lfsr & 1 == 1 {
                        axis.amplitude_nm
                    } else {
                        -axis.amplitude_nm
                    };
                }
            }
            ExcitationKind::Multisine => {
                let t = since_ns as f64 * 1e-9;
                for (j, axis) in self.axes.iter().enumerate() {
                    self.value[j] = axis.sine_nm * unit_multisine(axis, t);
                }
            }
        }
        self.value
    }
}

fn unit_multisine(axis: &Axis, t_s: f64) -> f64 {
    let mut sum = 0.0;
    for k in 0..MULTISINE_SINES {
        sum += (std::f64::consts::TAU * axis.freqs_hz[k] * t_s + axis.phases_rad[k]).sin();
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;

    const RATE_HZ: f64 = 200.0;

    fn series(kind: ExcitationKind, seconds: f64) -> Vec<Vector3<f64>> {
        let s = ExcitationSettings {
            kind,
            start_s: 0.0,
            ..ExcitationSettings::default()
        };
        let mut e = Excitation::new(&s, seconds, 3.75, RATE_HZ).unwrap();
        (0..(seconds * RATE_HZ) as u64 + 10)
            .map(|k| e.at(k * 5_000_000))
            .collect()
    }

    #[test]
    fn the_peak_never_exceeds_the_amplitude_and_is_reached() {
        for kind in [ExcitationKind::Prbs, ExcitationKind::Multisine] {
            let v = series(kind, 30.0);
            for j in 0..3 {
                let a = ExcitationSettings::default().amplitude_nm[j];
                let peak = v.iter().map(|x| x[j].abs()).fold(0.0, f64::max);
                assert!(peak <= a * (1.0 + 1e-12), "{kind:?} axis {j}: {peak} > {a}");
                assert!(peak >= 0.95 * a, "{kind:?} axis {j}: peak {peak} of {a}");
            }
        }
    }

    #[test]
    fn the_axes_are_uncorrelated_and_zero_mean() {
        for kind in [ExcitationKind::Prbs, ExcitationKind::Multisine] {
            let v = series(kind, 60.0);
            let n = (60.0 * RATE_HZ) as usize;
            let v = &v[..n];
            let rms = |j: usize| (v.iter().map(|x| x[j] * x[j]).sum::<f64>() / n as f64).sqrt();
            for j in 0..3 {
                let mean = v.iter().map(|x| x[j]).sum::<f64>() / n as f64;
                assert!(mean.abs() < 0.1 * rms(j), "{kind:?} axis {j} mean {mean}");
                for k in j + 1..3 {
                    let c = v.iter().map(|x| x[j] * x[k]).sum::<f64>() / n as f64;
                    let r = c / (rms(j) * rms(k));
                    assert!(r.abs() < 0.1, "{kind:?} axes {j},{k}: correlation {r}");
                }
            }
        }
    }

    #[test]
    fn the_prbs_register_has_its_full_period() {
        // A maximal-length 15-bit register returns to its start after 2^15 - 1 clocks.
        let mut r: u16 = 1;
        let mut period = 0;
        loop {
            let bit = ((r >> 14) ^ (r >> 13)) & 1;
            r = ((r << 1) | bit) & 0x7FFF;
            period += 1;
            if r == 1 {
                break;
            }
        }
        assert_eq!(period, 32767);
    }

    #[test]
    fn outside_its_window_the_signal_is_zero() {
        let s = ExcitationSettings {
            start_s: 1.0,
            ..ExcitationSettings::default()
        };
        let mut e = Excitation::new(&s, 2.0, 3.75, RATE_HZ).unwrap();
        assert_eq!(e.at(999_000_000), Vector3::zeros());
        assert_ne!(e.at(1_000_000_000), Vector3::zeros());
        assert_eq!(e.at(3_000_000_000), Vector3::zeros());
        e.stop_at(1_500_000_000);
        assert_eq!(e.at(1_600_000_000), Vector3::zeros());
    }

    #[test]
    fn bad_settings_are_refused_naming_the_field() {
        let bad = |f: &dyn Fn(&mut ExcitationSettings), field: &str| {
            let mut s = ExcitationSettings::default();
            f(&mut s);
            let e = Excitation::new(&s, 10.0, 3.75, RATE_HZ)
                .unwrap_err()
                .to_string();
            assert!(e.contains(field), "{e}");
        };
        bad(&|s| s.amplitude_nm[1] = f64::NAN, "amplitude_nm[1]");
        bad(&|s| s.amplitude_nm[0] = 1.9, "amplitude_nm[0]");
        bad(&|s| s.amplitude_nm[2] = -0.1, "amplitude_nm[2]");
        bad(&|s| s.band_hz[0] = 0.0, "band_hz[0]");
        bad(&|s| s.band_hz[1] = 60.0, "band_hz[1]");
        bad(&|s| s.band_hz = [3.0, 2.0], "band_hz[1]");
        bad(&|s| s.start_s = f64::INFINITY, "start_s");
        let e = Excitation::new(&ExcitationSettings::default(), 1e308, 3.75, RATE_HZ)
            .unwrap_err()
            .to_string();
        assert!(e.contains("duration_s"), "{e}");
    }
}
