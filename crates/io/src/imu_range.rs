//! What an IMU can measure: a sample whose gyro or accelerometer value lies
//! beyond any MEMS IMU's full scale, or whose `averaged` count is 0 (the
//! protocol documents at least 1), is no measurement. The IMU link drops
//! it and counts it ([`crate::LinkCounters::out_of_range`]); it is not
//! fresh data, so a board that sends only such samples is a stale link at
//! the link's timeout. A NaN or an infinity is not range-checked here: the
//! protocol hands it to the loop, which faults on it in the same tick
//! (`non_finite`).

use crate::protocol::ImuSample;

/// The largest angular rate a MEMS gyro reports \[rad/s\]: 4000 °/s, the
/// widest full scale of common parts (most stop at 2000 °/s).
pub const GYRO_RANGE_RAD_S: f32 = 4000.0 * std::f32::consts::PI / 180.0;

/// The largest specific force a MEMS accelerometer reports \[m/s²\]: 32 g,
/// the widest full scale of common parts (most stop at 16 g).
pub const ACCEL_RANGE_M_S2: f32 = 32.0 * 9.806_65;

/// Whether `s` could have been measured: every finite gyro and accel value
/// within the ranges above, and at least one raw sample averaged.
pub fn plausible(s: &ImuSample) -> bool {
    let within = |v: &f32, range: f32| !v.is_finite() || v.abs() <= range;
    s.averaged >= 1
        && s.gyro_rad_s.iter().all(|v| within(v, GYRO_RANGE_RAD_S))
        && s.accel_m_s2.iter().all(|v| within(v, ACCEL_RANGE_M_S2))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_and_the_averaged_count() {
        let ok = ImuSample {
            gyro_rad_s: [1.0, -GYRO_RANGE_RAD_S, 0.0],
            accel_m_s2: [0.0, 0.0, ACCEL_RANGE_M_S2],
            temperature_c: 25.0,
            averaged: 1,
        };
        assert!(plausible(&ok));
        assert!(!plausible(&ImuSample { averaged: 0, ..ok }));
        let mut g = ok;
        g.gyro_rad_s[2] = 70.0;
        assert!(!plausible(&g));
        let mut a = ok;
        a.accel_m_s2[0] = -320.0;
        assert!(!plausible(&a));
        let mut nan = ok;
        nan.gyro_rad_s[0] = f32::NAN;
        assert!(plausible(&nan), "a NaN is the loop's to fault on");
    }
}
