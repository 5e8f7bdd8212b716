//! The wheel encoders: the wheel angles relative to the body, quantized to
//! whole counts, count = ⌊φ / (2π) · cpr⌋ with cpr the counts per wheel turn
//! (the motor encoder's counts per motor turn times the gear ratio). The
//! counts start at zero with the angle.

use super::SensorError;
use super::profile::EncoderConfig;
use nalgebra::Vector3;
use std::f64::consts::TAU;

/// One reading of the three encoders: the counts and the angle they stand
/// for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EncoderReading {
    /// The counts of wheels 1..3.
    pub counts: [i64; 3],
    /// The measured wheel angles \[rad\]: counts · 2π / cpr when quantized,
    /// the exact angles otherwise.
    pub angle_rad: Vector3<f64>,
}

/// The three wheel encoders.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Encoders {
    counts_per_rev: f64,
    quantized: bool,
}

impl Encoders {
    /// The encoders of `config`. Fails if the counts per revolution are not
    /// positive and finite.
    pub fn new(config: &EncoderConfig) -> Result<Self, SensorError> {
        config.validate()?;
        Ok(Self {
            counts_per_rev: config.counts_per_wheel_rev,
            quantized: config.quantized,
        })
    }

    /// Counts per wheel revolution.
    pub fn counts_per_rev(&self) -> f64 {
        self.counts_per_rev
    }

    /// The angle of one count \[rad\].
    pub fn rad_per_count(&self) -> f64 {
        TAU / self.counts_per_rev
    }

    /// The count of one wheel at angle `angle_rad` \[rad\]: ⌊φ/(2π)·cpr⌋
    /// (saturating at the range of i64; NaN gives 0).
    pub fn count(&self, angle_rad: f64) -> i64 {
        (angle_rad / TAU * self.counts_per_rev).floor() as i64
    }

    /// The angle a count stands for, count · 2π / cpr \[rad\] (the lower edge
    /// of the count's interval).
    pub fn angle_from_count(&self, count: i64) -> f64 {
        count as f64 * TAU / self.counts_per_rev
    }

    /// The reading at the wheel angles `angles_rad` \[rad\].
    pub fn sample(&self, angles_rad: &Vector3<f64>) -> EncoderReading {
        let counts = [
            self.count(angles_rad[0]),
            self.count(angles_rad[1]),
            self.count(angles_rad[2]),
        ];
        let angle_rad = if self.quantized {
            Vector3::new(
                self.angle_from_count(counts[0]),
                self.angle_from_count(counts[1]),
                self.angle_from_count(counts[2]),
            )
        } else {
            *angles_rad
        };
        EncoderReading { counts, angle_rad }
    }
}
