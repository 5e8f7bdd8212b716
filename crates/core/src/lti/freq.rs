//! Frequency responses and stability margins of SISO loops.
//!
//! Every figure is computed on a dense logarithmic grid and then refined:
//! crossings by bisection to machine precision, peaks by golden-section
//! search, so that gains are accurate to far better than 0.01 dB and phases
//! to far better than 0.01°.
//!
//! Crossings are found on polynomials in ω rather than on the phase, so
//! that phase wrapping and open-loop poles on the imaginary axis cannot
//! hide or invent one. With `L = N/D` and `s = jω`:
//!
//! * gain crossover, `|L| = 1`: a root of `g(ω) = |N(jω)|² − |D(jω)|²`;
//! * phase crossover, `L` real and negative: a root of
//!   `f(ω) = Im(N(jω) · conj D(jω))` with `Re(N · conj D) < 0`.
//!
//! # Margins of possibly unstable open loops
//!
//! The classical margins read off a Bode plot are only meaningful when the
//! closed loop is stable, and with open-loop poles in the right half plane
//! a loop can lose stability when its gain is *decreased*. The gain margins
//! here are therefore defined by the Nyquist criterion, as the range of the
//! gain factor `α` for which the closed loop of `α·L` stays stable:
//! the closed loop can only change stability at an `α` for which
//! `1 + α L(jω) = 0` for some `ω ∈ [0, ∞]`, i.e. at `α = −1/L(jω)` at a
//! phase crossover (including `ω = 0` when `L(0) < 0` and `ω = ∞` when
//! `L(∞) < 0`). The upward margin is the smallest such `α > 1` at which the
//! closed loop is really unstable just beyond (checked with the closed-loop
//! poles, so a root that only touches the axis does not count), the
//! downward margin the largest such `α < 1` at which it is unstable just
//! below. Each is infinite when no such `α` exists.
//!
//! The phase margin at a gain crossover `ω_c` is `180° + arg L(jω_c)`,
//! wrapped into (−180°, 180°]; with several crossovers the smallest is the
//! margin.

use super::tf::{TfError, TransferFunction};
use nalgebra::Complex;
use std::f64::consts::PI;

/// Default grid density, points per decade.
pub const DEFAULT_POINTS_PER_DECADE: usize = 400;

/// How far, in decades, the automatic grid extends beyond the smallest and
/// the largest pole or zero magnitude.
const GRID_MARGIN_DECADES: f64 = 3.0;

/// Why a frequency-domain computation failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FreqError {
    /// The frequency range is empty, negative or not finite where it must be.
    #[error(
        "invalid frequency range [{omega_min_rad_s}, {omega_max_rad_s}] rad/s: need 0 <= min < max"
    )]
    InvalidRange {
        /// Lower end, rad/s.
        omega_min_rad_s: f64,
        /// Upper end, rad/s.
        omega_max_rad_s: f64,
    },
    /// Fewer than 2 points per decade requested.
    #[error("grid density {points_per_decade} points per decade is below 2")]
    InvalidDensity {
        /// The requested density.
        points_per_decade: usize,
    },
    /// The loop algebra failed (e.g. an ill-posed feedback loop).
    #[error(transparent)]
    Tf(#[from] TfError),
}

/// A logarithmic frequency grid, `omega_min_rad_s` to `omega_max_rad_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrequencyGrid {
    /// Lowest frequency, rad/s (positive).
    pub omega_min_rad_s: f64,
    /// Highest frequency, rad/s.
    pub omega_max_rad_s: f64,
    /// Points per decade.
    pub points_per_decade: usize,
}

impl FrequencyGrid {
    /// A grid over `[omega_min_rad_s, omega_max_rad_s]`, both positive and
    /// finite, `min < max`.
    pub fn new(
        omega_min_rad_s: f64,
        omega_max_rad_s: f64,
        points_per_decade: usize,
    ) -> Result<Self, FreqError> {
        let ok = omega_min_rad_s.is_finite()
            && omega_max_rad_s.is_finite()
            && omega_min_rad_s > 0.0
            && omega_max_rad_s > omega_min_rad_s;
        if !ok {
            return Err(FreqError::InvalidRange {
                omega_min_rad_s,
                omega_max_rad_s,
            });
        }
        if points_per_decade < 2 {
            return Err(FreqError::InvalidDensity { points_per_decade });
        }
        Ok(Self {
            omega_min_rad_s,
            omega_max_rad_s,
            points_per_decade,
        })
    }

    /// A grid covering every pole and zero magnitude of `g` with three
    /// decades to spare on either side (1e-3 to 1e3 rad/s when `g` has no
    /// pole or zero off the origin), at [`DEFAULT_POINTS_PER_DECADE`].
    pub fn covering(g: &TransferFunction) -> Self {
        let (lo, hi) = characteristic_range(g);
        let m = 10f64.powf(GRID_MARGIN_DECADES);
        Self {
            omega_min_rad_s: lo / m,
            omega_max_rad_s: hi * m,
            points_per_decade: DEFAULT_POINTS_PER_DECADE,
        }
    }

    /// The grid's frequencies, rad/s, ascending, both ends included.
    pub fn omegas(&self) -> Vec<f64> {
        let decades = (self.omega_max_rad_s / self.omega_min_rad_s).log10();
        let n = ((decades * self.points_per_decade as f64).ceil() as usize).max(1);
        let (a, b) = (self.omega_min_rad_s.ln(), self.omega_max_rad_s.ln());
        (0..=n)
            .map(|i| {
                if i == n {
                    self.omega_max_rad_s
                } else {
                    (a + (b - a) * i as f64 / n as f64).exp()
                }
            })
            .collect()
    }
}

/// The smallest and largest magnitude of the non-zero poles and zeros of
/// `g`, rad/s (1 and 1 when there is none).
fn characteristic_range(g: &TransferFunction) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi: f64 = 0.0;
    for r in g.poles().into_iter().chain(g.zeros()) {
        let m = r.norm();
        if m > 1e-12 && m.is_finite() {
            lo = lo.min(m);
            hi = hi.max(m);
        }
    }
    if lo.is_finite() { (lo, hi) } else { (1.0, 1.0) }
}

/// One point of a Bode plot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodePoint {
    /// Frequency, rad/s.
    pub omega_rad_s: f64,
    /// Magnitude, dB.
    pub magnitude_db: f64,
    /// Phase, degrees, unwrapped along the grid (the first point in
    /// (−180°, 180°]).
    pub phase_deg: f64,
}

/// The Bode plot of `g` on `grid`.
pub fn bode(g: &TransferFunction, grid: &FrequencyGrid) -> Vec<BodePoint> {
    let mut out: Vec<BodePoint> = Vec::new();
    for w in grid.omegas() {
        let v = g.eval_jw(w);
        let mut phase = v.arg().to_degrees();
        if let Some(prev) = out.last() {
            phase += 360.0 * ((prev.phase_deg - phase) / 360.0).round();
        }
        out.push(BodePoint {
            omega_rad_s: w,
            magnitude_db: to_db(v.norm()),
            phase_deg: phase,
        });
    }
    out
}

/// `20 log10 |x|`, dB.
pub fn to_db(magnitude: f64) -> f64 {
    20.0 * magnitude.abs().log10()
}

/// A maximum of a magnitude over a frequency range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    /// The maximal magnitude (absolute, not dB).
    pub magnitude: f64,
    /// Where it is reached, rad/s (`f64::INFINITY` for the limit `ω → ∞`).
    pub omega_rad_s: f64,
}

impl Peak {
    /// The magnitude in dB.
    pub fn db(&self) -> f64 {
        to_db(self.magnitude)
    }

    /// The frequency in Hz.
    pub fn frequency_hz(&self) -> f64 {
        self.omega_rad_s / (2.0 * PI)
    }
}

/// The maximum of `|g(jω)|` over `omega_min_rad_s ≤ ω ≤ omega_max_rad_s`;
/// `omega_min_rad_s` may be 0 and `omega_max_rad_s` may be `f64::INFINITY`
/// (the limits at 0 and ∞ are then included). The open ends are gridded
/// three decades beyond `g`'s poles and zeros; a grid maximum is refined by
/// golden-section search.
pub fn peak_magnitude(
    g: &TransferFunction,
    omega_min_rad_s: f64,
    omega_max_rad_s: f64,
    points_per_decade: usize,
) -> Result<Peak, FreqError> {
    let valid = omega_min_rad_s >= 0.0
        && omega_min_rad_s.is_finite()
        && omega_max_rad_s > omega_min_rad_s
        && !omega_max_rad_s.is_nan();
    if !valid {
        return Err(FreqError::InvalidRange {
            omega_min_rad_s,
            omega_max_rad_s,
        });
    }
    if points_per_decade < 2 {
        return Err(FreqError::InvalidDensity { points_per_decade });
    }
    let auto = FrequencyGrid::covering(g);
    let lo = if omega_min_rad_s > 0.0 {
        omega_min_rad_s
    } else {
        auto.omega_min_rad_s
            .min(omega_max_rad_s / 10f64.powf(GRID_MARGIN_DECADES))
    };
    let hi = if omega_max_rad_s.is_finite() {
        omega_max_rad_s
    } else {
        auto.omega_max_rad_s
            .max(lo * 10f64.powf(GRID_MARGIN_DECADES))
    };
    let mag = |w: f64| g.eval_jw(w).norm();
    let mut best = Peak {
        magnitude: f64::NEG_INFINITY,
        omega_rad_s: lo,
    };
    let consider = |m: f64, w: f64, best: &mut Peak| {
        if m.is_finite() && m > best.magnitude {
            *best = Peak {
                magnitude: m,
                omega_rad_s: w,
            };
        }
    };
    if omega_min_rad_s == 0.0 {
        consider(mag(0.0), 0.0, &mut best);
    }
    if omega_max_rad_s == f64::INFINITY {
        consider(g.high_frequency_gain().abs(), f64::INFINITY, &mut best);
    }
    if hi > lo {
        let grid = FrequencyGrid::new(lo, hi, points_per_decade)?.omegas();
        let m: Vec<f64> = grid.iter().map(|w| mag(*w)).collect();
        for i in 0..grid.len() {
            consider(m[i], grid[i], &mut best);
            let interior = i > 0 && i + 1 < grid.len();
            if interior && m[i] >= m[i - 1] && m[i] >= m[i + 1] {
                let w = golden_max(&mag, grid[i - 1], grid[i + 1]);
                consider(mag(w), w, &mut best);
            }
        }
    }
    Ok(best)
}

/// The maximiser of `f` on `[a, b]` (unimodal there), searched in `ln ω`.
fn golden_max(f: &dyn Fn(f64) -> f64, a: f64, b: f64) -> f64 {
    let r = (5f64.sqrt() - 1.0) / 2.0;
    let (mut a, mut b) = (a.ln(), b.ln());
    let mut c = b - r * (b - a);
    let mut d = a + r * (b - a);
    let (mut fc, mut fd) = (f(c.exp()), f(d.exp()));
    for _ in 0..100 {
        if (b - a).abs() <= 1e-15 * a.abs().max(1.0) {
            break;
        }
        if fc > fd {
            b = d;
            d = c;
            fd = fc;
            c = b - r * (b - a);
            fc = f(c.exp());
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + r * (b - a);
            fd = f(d.exp());
        }
    }
    (0.5 * (a + b)).exp()
}

/// The largest `|S(jω)| = |1/(1 + L(jω))|` for `0 ≤ ω ≤ omega_max_rad_s`:
/// how well disturbances up to that frequency are attenuated (requirement
/// 2 of Sec. 4.2.1: at most −14 dB up to 2 Hz).
pub fn max_sensitivity_up_to(
    loop_gain: &TransferFunction,
    omega_max_rad_s: f64,
) -> Result<Peak, FreqError> {
    let s = loop_gain.sensitivity()?;
    peak_magnitude(&s, 0.0, omega_max_rad_s, DEFAULT_POINTS_PER_DECADE)
}

/// The largest `|T(jω)| = |L/(1 + L)|` for `ω ≥ omega_min_rad_s`: how well
/// the closed loop attenuates high frequencies (requirement 3 of Sec.
/// 4.2.1: at most −14 dB above 100 Hz).
pub fn max_complementary_above(
    loop_gain: &TransferFunction,
    omega_min_rad_s: f64,
) -> Result<Peak, FreqError> {
    let t = loop_gain.feedback()?;
    peak_magnitude(
        &t,
        omega_min_rad_s,
        f64::INFINITY,
        DEFAULT_POINTS_PER_DECADE,
    )
}

/// A frequency where `|L(jω)| = 1`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GainCrossover {
    /// The crossover frequency, rad/s.
    pub omega_rad_s: f64,
    /// `180° + arg L(jω)`, wrapped into (−180°, 180°], degrees.
    pub phase_margin_deg: f64,
}

impl GainCrossover {
    /// The crossover frequency in Hz (the thesis's "bandwidth", footnote 7).
    pub fn frequency_hz(&self) -> f64 {
        self.omega_rad_s / (2.0 * PI)
    }
}

/// A frequency where `L(jω)` is real and negative: the closed loop of
/// `α L` has a pole at `jω` for `α = critical_gain`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseCrossover {
    /// The frequency, rad/s (0 for `L(0) < 0`, `f64::INFINITY` for
    /// `L(∞) < 0`).
    pub omega_rad_s: f64,
    /// `α = −1/L(jω) > 0`.
    pub critical_gain: f64,
}

impl PhaseCrossover {
    /// The critical gain in dB (`20 log10 α`).
    pub fn critical_gain_db(&self) -> f64 {
        to_db(self.critical_gain)
    }
}

/// A gain margin: by how much the loop gain can be raised (upward) or
/// lowered (downward) before the closed loop becomes unstable.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GainMargin {
    /// The margin, dB, non-negative (`f64::INFINITY` when the gain can be
    /// changed without bound in that direction).
    pub db: f64,
    /// The phase-crossover frequency where stability is lost, rad/s
    /// (`None` for an infinite margin).
    pub omega_rad_s: Option<f64>,
}

impl GainMargin {
    fn infinite() -> Self {
        Self {
            db: f64::INFINITY,
            omega_rad_s: None,
        }
    }
}

/// The stability margins of a loop gain `L` under unity negative feedback.
#[derive(Debug, Clone, PartialEq)]
pub struct Margins {
    /// Whether every closed-loop pole (roots of `den + num`, cancelled ones
    /// included) has a negative real part.
    pub closed_loop_stable: bool,
    /// The closed-loop poles, rad/s.
    pub closed_loop_poles: Vec<Complex<f64>>,
    /// Every gain crossover on the grid, ascending.
    pub gain_crossovers: Vec<GainCrossover>,
    /// Every phase crossover on `[0, ∞]`, ascending.
    pub phase_crossovers: Vec<PhaseCrossover>,
    /// The smallest phase margin over the gain crossovers, degrees
    /// (`f64::INFINITY` without a crossover).
    pub phase_margin_deg: f64,
    /// The crossover frequency of that smallest phase margin, rad/s.
    pub crossover_omega_rad_s: Option<f64>,
    /// The Nyquist upward gain margin (`None` if the closed loop is
    /// unstable at the nominal gain).
    pub upward_gain_margin: Option<GainMargin>,
    /// The Nyquist downward gain margin (`None` if the closed loop is
    /// unstable at the nominal gain).
    pub downward_gain_margin: Option<GainMargin>,
    /// The peak of `|S(jω)|` over `[0, ∞]`.
    pub peak_sensitivity: Peak,
    /// `1 / max |S|`.
    pub modulus_margin: f64,
}

impl Margins {
    /// The crossover frequency of the smallest phase margin, Hz.
    pub fn crossover_hz(&self) -> Option<f64> {
        self.crossover_omega_rad_s.map(|w| w / (2.0 * PI))
    }

    /// The upward gain margin in dB (`None` if the closed loop is unstable).
    pub fn gain_margin_db(&self) -> Option<f64> {
        self.upward_gain_margin.map(|m| m.db)
    }

    /// The downward gain margin in dB (`None` if the closed loop is
    /// unstable).
    pub fn downward_gain_margin_db(&self) -> Option<f64> {
        self.downward_gain_margin.map(|m| m.db)
    }
}

/// The margins of the loop gain `loop_gain` on `grid` (use
/// [`FrequencyGrid::covering`] unless the loop has features outside it).
pub fn margins(loop_gain: &TransferFunction, grid: &FrequencyGrid) -> Result<Margins, FreqError> {
    let closed_loop_poles = loop_gain.closed_loop_poles()?;
    let closed_loop_stable = closed_loop_poles.iter().all(|p| p.re < 0.0);
    let omegas = grid.omegas();
    let n = loop_gain.num();
    let d = loop_gain.den();
    let jw = |w: f64| Complex::new(0.0, w);
    let cross = |w: f64| n.eval_complex(jw(w)) * d.eval_complex(jw(w)).conj();
    let g = |w: f64| n.eval_complex(jw(w)).norm_sqr() - d.eval_complex(jw(w)).norm_sqr();
    let f = |w: f64| cross(w).im;

    let gain_crossovers: Vec<GainCrossover> = sign_change_roots(&g, &omegas)
        .into_iter()
        .map(|w| GainCrossover {
            omega_rad_s: w,
            phase_margin_deg: wrap_deg(180.0 + loop_gain.eval_jw(w).arg().to_degrees()),
        })
        .collect();

    let mut phase_crossovers = Vec::new();
    if d.eval(0.0) != 0.0 {
        let l0 = n.eval(0.0) / d.eval(0.0);
        if l0 < 0.0 {
            phase_crossovers.push(PhaseCrossover {
                omega_rad_s: 0.0,
                critical_gain: -1.0 / l0,
            });
        }
    }
    for w in sign_change_roots(&f, &omegas) {
        let dv = d.eval_complex(jw(w));
        if dv.norm() == 0.0 {
            continue;
        }
        let l = n.eval_complex(jw(w)) / dv;
        if l.re < 0.0 {
            phase_crossovers.push(PhaseCrossover {
                omega_rad_s: w,
                critical_gain: 1.0 / l.norm(),
            });
        }
    }
    let l_inf = loop_gain.high_frequency_gain();
    if loop_gain.relative_degree() == 0 && l_inf < 0.0 {
        phase_crossovers.push(PhaseCrossover {
            omega_rad_s: f64::INFINITY,
            critical_gain: -1.0 / l_inf,
        });
    }

    let (phase_margin_deg, crossover_omega_rad_s) =
        gain_crossovers
            .iter()
            .fold((f64::INFINITY, None), |(pm, w), c| {
                if c.phase_margin_deg < pm {
                    (c.phase_margin_deg, Some(c.omega_rad_s))
                } else {
                    (pm, w)
                }
            });

    let (upward_gain_margin, downward_gain_margin) = if closed_loop_stable {
        (
            Some(gain_margin(loop_gain, &phase_crossovers, true)?),
            Some(gain_margin(loop_gain, &phase_crossovers, false)?),
        )
    } else {
        (None, None)
    };

    let s = loop_gain.sensitivity()?;
    let peak_sensitivity = peak_magnitude(&s, 0.0, f64::INFINITY, grid.points_per_decade)?;
    Ok(Margins {
        closed_loop_stable,
        closed_loop_poles,
        gain_crossovers,
        phase_crossovers,
        phase_margin_deg,
        crossover_omega_rad_s,
        upward_gain_margin,
        downward_gain_margin,
        modulus_margin: 1.0 / peak_sensitivity.magnitude,
        peak_sensitivity,
    })
}

/// The gain margin in one direction (see the module documentation).
fn gain_margin(
    loop_gain: &TransferFunction,
    crossings: &[PhaseCrossover],
    upward: bool,
) -> Result<GainMargin, FreqError> {
    let mut c: Vec<PhaseCrossover> = crossings
        .iter()
        .copied()
        .filter(|p| {
            if upward {
                p.critical_gain > 1.0
            } else {
                p.critical_gain < 1.0
            }
        })
        .collect();
    // Nearest to the nominal gain first.
    c.sort_by(|a, b| {
        let key = |p: &PhaseCrossover| p.critical_gain.ln().abs();
        key(a).total_cmp(&key(b))
    });
    for (i, p) in c.iter().enumerate() {
        let beyond = match c.get(i + 1) {
            Some(next) => (p.critical_gain * next.critical_gain).sqrt(),
            None if upward => 2.0 * p.critical_gain,
            None => 0.5 * p.critical_gain,
        };
        if !loop_gain.scale(beyond).closed_loop_is_stable()? {
            return Ok(GainMargin {
                db: to_db(p.critical_gain).abs(),
                omega_rad_s: Some(p.omega_rad_s),
            });
        }
    }
    Ok(GainMargin::infinite())
}

/// `x` wrapped into (−180, 180].
fn wrap_deg(x: f64) -> f64 {
    let mut y = x % 360.0;
    if y > 180.0 {
        y -= 360.0;
    } else if y <= -180.0 {
        y += 360.0;
    }
    y
}

/// The roots of `h` on the grid: exact zeros at grid points and sign
/// changes between neighbours, each refined by bisection.
fn sign_change_roots(h: &dyn Fn(f64) -> f64, omegas: &[f64]) -> Vec<f64> {
    let vals: Vec<f64> = omegas.iter().map(|w| h(*w)).collect();
    let mut roots = Vec::new();
    for i in 0..omegas.len() {
        if vals[i] == 0.0 {
            roots.push(omegas[i]);
            continue;
        }
        if i + 1 < omegas.len() && vals[i + 1] != 0.0 && (vals[i] < 0.0) != (vals[i + 1] < 0.0) {
            roots.push(bisect(h, omegas[i], omegas[i + 1], vals[i]));
        }
    }
    roots
}

/// Bisection of `h` on `[a, b]` where `h(a) = ha` and `h(b)` differ in
/// sign, to adjacent floating-point numbers.
fn bisect(h: &dyn Fn(f64) -> f64, mut a: f64, mut b: f64, mut ha: f64) -> f64 {
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if m <= a || m >= b {
            break;
        }
        let hm = h(m);
        if hm == 0.0 {
            return m;
        }
        if (hm < 0.0) == (ha < 0.0) {
            a = m;
            ha = hm;
        } else {
            b = m;
        }
    }
    0.5 * (a + b)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tf(num: &[f64], den: &[f64]) -> TransferFunction {
        TransferFunction::from_coeffs(num, den).unwrap()
    }

    #[test]
    fn third_order_lag_has_textbook_margins() {
        // L = K / (s + 1)^3: phase crossover at ω = √3 where |L| = K/8,
        // so the gain margin is 8/K.
        let k = 2.0;
        let l = tf(&[k], &[1.0, 3.0, 3.0, 1.0]);
        let m = margins(&l, &FrequencyGrid::covering(&l)).unwrap();
        assert!(m.closed_loop_stable);
        let gm = m.upward_gain_margin.unwrap();
        assert!((gm.db - to_db(8.0 / k)).abs() < 1e-9, "{gm:?}");
        assert!((gm.omega_rad_s.unwrap() - 3f64.sqrt()).abs() < 1e-9);
        assert_eq!(m.downward_gain_margin.unwrap().db, f64::INFINITY);
        // Crossover: (1 + ω²)^{3/2} = 2.
        let wc = (2f64.powf(2.0 / 3.0) - 1.0).sqrt();
        assert!((m.crossover_omega_rad_s.unwrap() - wc).abs() < 1e-12);
        let pm = 180.0 - 3.0 * wc.atan().to_degrees();
        assert!((m.phase_margin_deg - pm).abs() < 1e-9);
        assert!(m.modulus_margin > 0.0 && m.modulus_margin < 1.0);
    }

    #[test]
    fn every_gain_crossover_is_found_and_the_smallest_margin_reported() {
        // 0.2/(s (s² + 0.02 s + 1)): |L| falls through 1 at 0.2 rad/s, then
        // rises through it and falls again around the resonance at 1 rad/s.
        let l = tf(&[0.2], &[1.0, 0.02, 1.0, 0.0]);
        let m = margins(&l, &FrequencyGrid::covering(&l)).unwrap();
        assert_eq!(m.gain_crossovers.len(), 3);
        for c in &m.gain_crossovers {
            assert!((l.eval_jw(c.omega_rad_s).norm() - 1.0).abs() < 1e-12);
        }
        let min = m
            .gain_crossovers
            .iter()
            .map(|c| c.phase_margin_deg)
            .fold(f64::INFINITY, f64::min);
        assert_eq!(m.phase_margin_deg, min);
    }

    #[test]
    fn unstable_closed_loop_has_no_gain_margin() {
        let l = tf(&[27.0], &[1.0, 3.0, 3.0, 1.0]);
        let m = margins(&l, &FrequencyGrid::covering(&l)).unwrap();
        assert!(!m.closed_loop_stable);
        assert!(m.upward_gain_margin.is_none());
        assert!(m.phase_margin_deg < 0.0);
    }

    #[test]
    fn peaks_of_a_resonance() {
        // 1/(s² + 2ζ s + 1): peak 1/(2ζ√(1−ζ²)) at √(1 − 2ζ²).
        let z = 0.1;
        let g = tf(&[1.0], &[1.0, 2.0 * z, 1.0]);
        let p = peak_magnitude(&g, 0.0, f64::INFINITY, 50).unwrap();
        assert!((p.magnitude - 1.0 / (2.0 * z * (1.0 - z * z).sqrt())).abs() < 1e-10);
        assert!((p.omega_rad_s - (1.0 - 2.0 * z * z).sqrt()).abs() < 1e-6);
        let p = peak_magnitude(&g, 2.0, f64::INFINITY, 50).unwrap();
        assert_eq!(p.omega_rad_s, 2.0);
        assert!(peak_magnitude(&g, 2.0, 1.0, 50).is_err());
    }

    #[test]
    fn bode_phase_is_unwrapped() {
        let g = tf(&[1.0], &[1.0, 3.0, 3.0, 1.0]);
        let b = bode(&g, &FrequencyGrid::new(1e-3, 1e4, 20).unwrap());
        assert!((b.last().unwrap().phase_deg + 270.0).abs() < 0.1);
        assert!(b[0].magnitude_db.abs() < 1e-3);
    }

    #[test]
    fn wrapping() {
        assert_eq!(wrap_deg(190.0), -170.0);
        assert_eq!(wrap_deg(-180.0), 180.0);
        assert_eq!(wrap_deg(540.0), 180.0);
    }
}
