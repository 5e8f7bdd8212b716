//! Linear-phase low-pass FIR design on a dense frequency grid, and the
//! torque filter of the thesis (Sec. 5.1.2).
//!
//! # Method
//!
//! A type I linear-phase filter with N = 2L + 1 taps (symmetric,
//! h\[L−k\] = h\[L+k\]) has H(e^{jω}) = e^{−jωL} A(ω) with the real amplitude
//! A(ω) = Σ_{k=0}^{L} a_k cos(kω), h\[L\] = a_0, h\[L±k\] = a_k / 2. Its group
//! delay is L samples at every frequency. The design fits A(ω) to
//! D(ω) = 1 on the pass band \[0, f_p\] and D(ω) = 0 on the stop band
//! \[f_s, f_N\] (f_N the Nyquist frequency), sampled on a dense grid (4096
//! points shared by the bands in proportion to their widths, at least 64 per
//! band, both edges included), with band weights W_p, W_s:
//!
//! - [`FirMethod::Minimax`] (Parks-McClellan): minimises max_ω W(ω)|A(ω) − D(ω)|
//!   by the Remez exchange: on a reference of L + 2 grid points solve
//!   W(ω_i)(A(ω_i) − D(ω_i)) = (−1)^i δ for a_0..a_L and δ, take the
//!   alternating extrema of the error on the whole grid as the next
//!   reference, and stop when the largest error equals |δ| to 1e-9
//!   (equiripple). By the alternation theorem this is the unique minimax
//!   solution on the grid. Checked against SciPy's `remez`.
//! - [`FirMethod::WeightedLeastSquares`]: minimises Σ_g W_g Δω_g (A(ω_g) − D_g)²
//!   (the grid sum approximates the band integrals, as `firls` does; the
//!   weight multiplies the squared error) by the normal equations.
//!   Checked against SciPy's `firls`.
//!
//! Then, if asked, the taps are scaled to unit DC gain (Σh = 1), so that a
//! constant torque passes unchanged.
//!
//! The solver forms the (L+2)-square Remez system in the cosine basis; it is
//! well conditioned for the short filters this loop can afford (tested up to
//! 21 taps; beyond ~60 taps a barycentric form would be needed).
//!
//! # What 5 taps at 200 Hz can do (the thesis's torque filter)
//!
//! The thesis designed "a 4th order FIR filter with a pass band up to 17 Hz
//! and a stop band starting at 28 Hz" (MATLAB's Filter Design Toolbox, whose
//! default is equiripple). Five taps have three free amplitude coefficients,
//! far too few for an 11 Hz transition at f_s = 200 Hz: the equiripple design
//! with equal weights ([`thesis_torque_fir`]) has a weighted error
//! δ = 0.309 in both bands. Measured on a 10 000-point grid after scaling to
//! unit DC gain (test `thesis_torque_filter_figures`):
//!
//! | figure | value |
//! | --- | --- |
//! | taps | 0.23578, 0.17097, 0.18647, 0.17097, 0.23578 |
//! | pass band 0-17 Hz | 0 dB at DC falling monotonically: −0.24 dB at 5 Hz, −0.98 dB at 10 Hz, −3.00 dB at 17 Hz (a droop, not a ripple) |
//! | stop band 28-100 Hz | at most −10.0 dB (|H| ≤ 0.316, reached at 28 Hz, 55.8 Hz and 100 Hz); ≤ −12.3 dB over 30-40 Hz |
//! | zeros | 37.0 Hz and 77.5 Hz (|H| → 0: the 30-40 Hz noise of Fig. 5.12 is removed near 37 Hz) |
//! | group delay | 2 samples = 10 ms at every frequency (linear phase: φ = −2ω, plus π where A < 0) |
//!
//! So a 5-tap FIR can notch a narrow band (it has two zero pairs to place)
//! and roll off gently, but it cannot give a flat pass band to 17 Hz and
//! strong attenuation from 28 Hz: ≈ 3 dB of droop at 17 Hz and only 10 dB in
//! the stop band are the best minimax trade with equal weights (raising the
//! stop weight buys stop band attenuation with more droop). The least-squares
//! design is smoother (−2.2 dB at 17 Hz, −6.6 dB worst stop band, zeros at
//! 45.8 and 81.4 Hz). The 10 ms delay is ≈ 18° of phase at 5 Hz, which the
//! balance loop must tolerate; a biquad notch at the vibration frequency
//! ([`super::biquad`]) removes the same peak with less delay below it.

use super::{FilterError, check_positive, fir};
use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;

/// A low-pass specification.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LowPassSpec {
    /// Sample rate \[Hz\].
    pub fs_hz: f64,
    /// End of the pass band \[Hz\].
    pub pass_edge_hz: f64,
    /// Start of the stop band \[Hz\].
    pub stop_edge_hz: f64,
    /// Weight of the pass band error (> 0).
    pub pass_weight: f64,
    /// Weight of the stop band error (> 0).
    pub stop_weight: f64,
    /// Scale the result to unit DC gain (Σh = 1).
    pub normalize_dc: bool,
}

impl LowPassSpec {
    /// The thesis's torque filter spec (Sec. 5.1.2): 200 Hz, pass band to
    /// 17 Hz, stop band from 28 Hz, equal weights, unit DC gain.
    pub fn thesis_torque() -> Self {
        Self {
            fs_hz: 200.0,
            pass_edge_hz: 17.0,
            stop_edge_hz: 28.0,
            pass_weight: 1.0,
            stop_weight: 1.0,
            normalize_dc: true,
        }
    }

    fn validate(&self) -> Result<(), FilterError> {
        let fs = check_positive("fs_hz", self.fs_hz)?;
        let nyq = fs / 2.0;
        for (name, v) in [
            ("pass_edge_hz", self.pass_edge_hz),
            ("stop_edge_hz", self.stop_edge_hz),
        ] {
            if !(v.is_finite() && v > 0.0 && v < nyq) {
                return Err(FilterError::FrequencyOutOfRange {
                    name,
                    value_hz: v,
                    nyquist_hz: nyq,
                });
            }
        }
        if self.stop_edge_hz <= self.pass_edge_hz {
            return Err(FilterError::BandEdges {
                pass_hz: self.pass_edge_hz,
                stop_hz: self.stop_edge_hz,
            });
        }
        check_positive("pass_weight", self.pass_weight)?;
        check_positive("stop_weight", self.stop_weight)?;
        Ok(())
    }
}

/// The design method.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FirMethod {
    /// Parks-McClellan / Remez exchange: weighted minimax (equiripple).
    Minimax,
    /// Weighted least squares (weights on the squared error).
    WeightedLeastSquares,
}

impl FirMethod {
    fn name(self) -> &'static str {
        match self {
            Self::Minimax => "Remez",
            Self::WeightedLeastSquares => "least-squares",
        }
    }
}

/// The thesis's torque filter: 5 taps, minimax, spec
/// [`LowPassSpec::thesis_torque`]. See the module docs for its figures.
pub fn thesis_torque_fir() -> Result<[f64; 5], FilterError> {
    design_lowpass::<5>(&LowPassSpec::thesis_torque(), FirMethod::Minimax)
}

/// Designs an `N`-tap type I linear-phase low-pass filter (`N` odd, ≥ 3).
pub fn design_lowpass<const N: usize>(
    spec: &LowPassSpec,
    method: FirMethod,
) -> Result<[f64; N], FilterError> {
    spec.validate()?;
    if N < 3 || N.is_multiple_of(2) {
        return Err(FilterError::TapCount { taps: N });
    }
    let l = (N - 1) / 2;
    let grid = Grid::new(spec, 4096);
    let a = match method {
        FirMethod::Minimax => remez(&grid, l)?,
        FirMethod::WeightedLeastSquares => least_squares(&grid, l)?,
    };
    let mut h = [0.0; N];
    h[l] = a[0];
    for k in 1..=l {
        h[l - k] = a[k] / 2.0;
        h[l + k] = a[k] / 2.0;
    }
    if spec.normalize_dc {
        let dc: f64 = h.iter().sum();
        if dc.abs() < 1e-12 {
            return Err(FilterError::ZeroDcGain);
        }
        for v in &mut h {
            *v /= dc;
        }
    }
    Ok(h)
}

/// The dense grid: frequencies \[rad/sample\], desired amplitude, weight, the
/// grid spacing (for the least-squares integral), and where each band ends.
struct Grid {
    w: Vec<f64>,
    d: Vec<f64>,
    weight: Vec<f64>,
    dw: Vec<f64>,
    /// Half-open index ranges of the bands.
    bands: [(usize, usize); 2],
}

impl Grid {
    fn new(spec: &LowPassSpec, total: usize) -> Self {
        let to_w = |f: f64| 2.0 * PI * f / spec.fs_hz;
        let bands = [
            (0.0, to_w(spec.pass_edge_hz), 1.0, spec.pass_weight),
            (to_w(spec.stop_edge_hz), PI, 0.0, spec.stop_weight),
        ];
        let span: f64 = bands.iter().map(|b| b.1 - b.0).sum();
        let mut g = Grid {
            w: Vec::with_capacity(total + 128),
            d: Vec::new(),
            weight: Vec::new(),
            dw: Vec::new(),
            bands: [(0, 0); 2],
        };
        for (bi, &(lo, hi, d, wt)) in bands.iter().enumerate() {
            let n = (((hi - lo) / span * total as f64).round() as usize).max(64);
            let step = (hi - lo) / (n - 1) as f64;
            let start = g.w.len();
            for i in 0..n {
                g.w.push(lo + step * i as f64);
                g.d.push(d);
                g.weight.push(wt);
                // Trapezoid rule: half weight at the band's ends.
                g.dw.push(if i == 0 || i == n - 1 {
                    step / 2.0
                } else {
                    step
                });
            }
            g.bands[bi] = (start, g.w.len());
        }
        g
    }
}

fn amplitude(a: &[f64], w: f64) -> f64 {
    a.iter()
        .enumerate()
        .map(|(k, ak)| ak * (k as f64 * w).cos())
        .sum()
}

fn least_squares(g: &Grid, l: usize) -> Result<Vec<f64>, FilterError> {
    let n = l + 1;
    let mut ata = DMatrix::<f64>::zeros(n, n);
    let mut atb = DVector::<f64>::zeros(n);
    for i in 0..g.w.len() {
        let c = g.weight[i] * g.dw[i];
        for r in 0..n {
            let cr = (r as f64 * g.w[i]).cos();
            atb[r] += c * cr * g.d[i];
            for s in 0..n {
                ata[(r, s)] += c * cr * (s as f64 * g.w[i]).cos();
            }
        }
    }
    let x = ata
        .cholesky()
        .map(|ch| ch.solve(&atb))
        .ok_or(FilterError::Singular {
            method: FirMethod::WeightedLeastSquares.name(),
        })?;
    Ok(x.iter().copied().collect())
}

/// Solves the reference system: a_0..a_L and δ.
fn remez_solve(g: &Grid, l: usize, reference: &[usize]) -> Result<(Vec<f64>, f64), FilterError> {
    let r = l + 2;
    let mut m = DMatrix::<f64>::zeros(r, r);
    let mut rhs = DVector::<f64>::zeros(r);
    for (i, &j) in reference.iter().enumerate() {
        for k in 0..=l {
            m[(i, k)] = (k as f64 * g.w[j]).cos();
        }
        let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
        m[(i, l + 1)] = -sign / g.weight[j];
        rhs[i] = g.d[j];
    }
    let x = m.lu().solve(&rhs).ok_or(FilterError::Singular {
        method: FirMethod::Minimax.name(),
    })?;
    if x.iter().any(|v| !v.is_finite()) {
        return Err(FilterError::Singular {
            method: FirMethod::Minimax.name(),
        });
    }
    Ok((x.rows(0, l + 1).iter().copied().collect(), x[l + 1]))
}

fn remez(g: &Grid, l: usize) -> Result<Vec<f64>, FilterError> {
    const MAX_ITER: usize = 100;
    let r = l + 2;
    let n = g.w.len();
    let mut reference: Vec<usize> = (0..r)
        .map(|i| ((i as f64) * (n - 1) as f64 / (r - 1) as f64).round() as usize)
        .collect();
    let mut err = vec![0.0; n];
    for _ in 0..MAX_ITER {
        let (a, delta) = remez_solve(g, l, &reference)?;
        for (i, e) in err.iter_mut().enumerate() {
            *e = g.weight[i] * (amplitude(&a, g.w[i]) - g.d[i]);
        }
        let max_err = err.iter().fold(0.0_f64, |m, e| m.max(e.abs()));
        if max_err - delta.abs() <= 1e-9 * delta.abs().max(1e-300) {
            return Ok(a);
        }
        let next = extremal_set(g, &err, r, delta.abs());
        if next.len() < r {
            // Fewer alternations than needed: the exchange cannot go on.
            break;
        }
        if next == reference {
            return Ok(a);
        }
        reference = next;
    }
    Err(FilterError::NotConverged {
        iterations: MAX_ITER,
    })
}

/// The alternating extrema of `err` for the next reference: local extrema in
/// each band (band edges included) with |E| ≥ |δ|, same-sign neighbours
/// merged (keeping the larger), then trimmed to `r` points keeping
/// alternation.
fn extremal_set(g: &Grid, err: &[f64], r: usize, delta: f64) -> Vec<usize> {
    let mut cand: Vec<usize> = Vec::new();
    for &(s, e) in &g.bands {
        for j in s..e {
            let v = err[j];
            if v == 0.0 || v.abs() < delta * (1.0 - 1e-12) {
                continue;
            }
            let sgn = v.signum();
            let left_ok = j == s || sgn * v >= sgn * err[j - 1];
            let right_ok = j + 1 == e || sgn * v > sgn * err[j + 1];
            if left_ok && right_ok {
                cand.push(j);
            }
        }
    }
    // Alternation: of consecutive same-sign extrema keep the largest.
    let mut alt: Vec<usize> = Vec::with_capacity(cand.len());
    for j in cand {
        match alt.last() {
            Some(&last) if err[last].signum() == err[j].signum() => {
                if err[j].abs() > err[last].abs()
                    && let Some(slot) = alt.last_mut()
                {
                    *slot = j;
                }
            }
            _ => alt.push(j),
        }
    }
    // Too many: drop the smallest, at an end alone, inside with a neighbour.
    while alt.len() > r {
        let excess = alt.len() - r;
        let first = err[alt[0]].abs();
        let last = err[alt[alt.len() - 1]].abs();
        if excess == 1 {
            if first < last {
                alt.remove(0);
            } else {
                alt.pop();
            }
            continue;
        }
        let (mut jmin, mut vmin) = (0, f64::INFINITY);
        for (i, &j) in alt.iter().enumerate() {
            if err[j].abs() < vmin {
                vmin = err[j].abs();
                jmin = i;
            }
        }
        if jmin == 0 || jmin == alt.len() - 1 {
            alt.remove(jmin);
        } else {
            let nb = if err[alt[jmin - 1]].abs() < err[alt[jmin + 1]].abs() {
                jmin - 1
            } else {
                jmin + 1
            };
            let lo = jmin.min(nb);
            alt.remove(lo);
            alt.remove(lo);
        }
    }
    alt
}

/// Figures of a low-pass filter measured against its spec on a fine grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LowPassReport {
    /// Gain at DC \[dB\].
    pub dc_gain_db: f64,
    /// Smallest gain in the pass band \[dB\].
    pub pass_min_db: f64,
    /// Largest gain in the pass band \[dB\].
    pub pass_max_db: f64,
    /// Gain at the pass band edge \[dB\].
    pub pass_edge_db: f64,
    /// Largest gain in the stop band \[dB\] (minus the worst attenuation).
    pub stop_max_db: f64,
    /// Where in the stop band the gain is largest \[Hz\].
    pub stop_max_at_hz: f64,
    /// Group delay at DC \[samples\] (for a symmetric filter, at every
    /// frequency).
    pub group_delay_samples: f64,
    /// Group delay at DC \[s\].
    pub group_delay_s: f64,
}

impl LowPassReport {
    /// Measures `taps` on `points` frequencies per band.
    pub fn measure(taps: &[f64], spec: &LowPassSpec, points: usize) -> Self {
        let points = points.max(2);
        let db = |f: f64| fir::response(taps, f, spec.fs_hz).magnitude_db;
        let sweep = |lo: f64, hi: f64| {
            (0..points).map(move |i| lo + (hi - lo) * i as f64 / (points - 1) as f64)
        };
        let (mut pmin, mut pmax) = (f64::INFINITY, f64::NEG_INFINITY);
        for f in sweep(0.0, spec.pass_edge_hz) {
            let v = db(f);
            pmin = pmin.min(v);
            pmax = pmax.max(v);
        }
        let (mut smax, mut sat) = (f64::NEG_INFINITY, spec.stop_edge_hz);
        for f in sweep(spec.stop_edge_hz, spec.fs_hz / 2.0) {
            let v = db(f);
            if v > smax {
                smax = v;
                sat = f;
            }
        }
        let dc = fir::response(taps, 0.0, spec.fs_hz);
        Self {
            dc_gain_db: dc.magnitude_db,
            pass_min_db: pmin,
            pass_max_db: pmax,
            pass_edge_db: db(spec.pass_edge_hz),
            stop_max_db: smax,
            stop_max_at_hz: sat,
            group_delay_samples: dc.group_delay_samples,
            group_delay_s: dc.group_delay_samples / spec.fs_hz,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(fp: f64, fst: f64, wp: f64, ws: f64, norm: bool) -> LowPassSpec {
        LowPassSpec {
            fs_hz: 200.0,
            pass_edge_hz: fp,
            stop_edge_hz: fst,
            pass_weight: wp,
            stop_weight: ws,
            normalize_dc: norm,
        }
    }

    fn close(a: &[f64], b: &[f64], tol: f64) {
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() < tol, "{a:?} vs {b:?}");
        }
    }

    // References: scipy.signal.remez / firls (SciPy 1.17, grid_density=512
    // for remez), computed offline.
    #[test]
    fn remez_matches_scipy() {
        let h =
            design_lowpass::<5>(&spec(17.0, 28.0, 1.0, 1.0, false), FirMethod::Minimax).unwrap();
        close(
            &h,
            &[
                0.230239344865,
                0.166958526128,
                0.182092310746,
                0.166958526128,
                0.230239344865,
            ],
            2e-5,
        );
        let h =
            design_lowpass::<7>(&spec(10.0, 40.0, 2.0, 1.0, false), FirMethod::Minimax).unwrap();
        close(
            &h,
            &[
                0.02138527751,
                0.158693318198,
                0.216188702022,
                0.257169486409,
                0.216188702022,
                0.158693318198,
                0.02138527751,
            ],
            2e-5,
        );
        let h =
            design_lowpass::<21>(&spec(17.0, 28.0, 1.0, 4.0, false), FirMethod::Minimax).unwrap();
        let want = [
            0.007804014109,
            -0.019099715774,
            -0.031274764002,
            -0.041930520744,
            -0.039620411902,
            -0.016365663556,
            0.029315292435,
            0.090473811511,
            0.152923436196,
            0.199672805519,
            0.217005726678,
        ];
        close(&h[..11], &want, 2e-5);
    }

    #[test]
    fn remez_result_is_equiripple() {
        // L + 2 = 4 alternations of size δ for 5 taps: |W(A − D)| ≤ δ
        // everywhere and = δ at the band edges.
        let s = spec(17.0, 28.0, 1.0, 1.0, false);
        let h = design_lowpass::<5>(&s, FirMethod::Minimax).unwrap();
        let a = |f: f64| {
            let w = 2.0 * PI * f / 200.0;
            h[2] + 2.0 * h[1] * w.cos() + 2.0 * h[0] * (2.0 * w).cos()
        };
        let delta = 1.0 - a(17.0);
        assert!((delta - 0.3087).abs() < 1e-3, "δ = {delta}");
        assert!((a(28.0) - delta).abs() < 1e-6);
        assert!((a(100.0) - delta).abs() < 1e-6);
        for i in 0..=1000 {
            let f = 17.0 * i as f64 / 1000.0;
            assert!((1.0 - a(f)).abs() <= delta + 1e-6);
            let f = 28.0 + 72.0 * i as f64 / 1000.0;
            assert!(a(f).abs() <= delta + 1e-6);
        }
    }

    #[test]
    fn least_squares_matches_scipy() {
        let h = design_lowpass::<5>(
            &spec(17.0, 28.0, 1.0, 1.0, false),
            FirMethod::WeightedLeastSquares,
        )
        .unwrap();
        close(
            &h,
            &[
                0.15153523613,
                0.213040297465,
                0.236600315482,
                0.213040297465,
                0.15153523613,
            ],
            2e-5,
        );
        let h = design_lowpass::<21>(
            &spec(17.0, 28.0, 1.0, 4.0, false),
            FirMethod::WeightedLeastSquares,
        )
        .unwrap();
        let want = [
            0.001447847706,
            -0.00760762653,
            -0.020946313414,
            -0.032119654453,
            -0.031775587948,
            -0.011637019262,
            0.030881353357,
            0.089785013831,
            0.151173392145,
            0.197687645464,
            0.215031933457,
        ];
        close(&h[..11], &want, 2e-5);
    }

    #[test]
    fn thesis_torque_filter_figures() {
        let h = thesis_torque_fir().unwrap();
        let s = LowPassSpec::thesis_torque();
        close(&h, &[0.23578, 0.17097, 0.18647, 0.17097, 0.23578], 5e-5);
        let r = LowPassReport::measure(&h, &s, 10_000);
        assert!(r.dc_gain_db.abs() < 1e-12);
        assert!(r.pass_max_db.abs() < 1e-9, "monotone droop: max at DC");
        assert!((r.pass_min_db - -3.00).abs() < 0.01, "{r:?}");
        assert!((r.pass_edge_db - r.pass_min_db).abs() < 1e-9);
        assert!((r.stop_max_db - -10.0).abs() < 0.02, "{r:?}");
        assert!((r.group_delay_samples - 2.0).abs() < 1e-12);
        assert!((r.group_delay_s - 0.010).abs() < 1e-14);
        let at = |f: f64| fir::response(&h, f, 200.0).magnitude_db;
        assert!((at(5.0) - -0.240).abs() < 0.005 && (at(10.0) - -0.981).abs() < 0.005);
        assert!((at(55.8) - -10.0).abs() < 0.02);
        let worst_30_40 = (0..=1000)
            .map(|i| at(30.0 + 10.0 * f64::from(i) / 1000.0))
            .fold(f64::NEG_INFINITY, f64::max);
        assert!((worst_30_40 - -12.33).abs() < 0.01, "{worst_30_40}");
        // The zeros at 37.0 and 77.5 Hz.
        for f0 in [37.0, 77.5] {
            let p = fir::response(&h, f0, 200.0);
            assert!(p.magnitude < 0.01, "|H({f0})| = {}", p.magnitude);
        }
        // Group delay is 2 samples wherever it is defined.
        for f in [5.0, 17.0, 28.0, 60.0, 90.0] {
            let p = fir::response(&h, f, 200.0);
            assert!((p.group_delay_samples - 2.0).abs() < 1e-9);
        }
        // The least-squares alternative.
        let hl = design_lowpass::<5>(&s, FirMethod::WeightedLeastSquares).unwrap();
        let rl = LowPassReport::measure(&hl, &s, 10_000);
        assert!((rl.pass_edge_db - -2.20).abs() < 0.02, "{rl:?}");
        assert!((rl.stop_max_db - -6.6).abs() < 0.05, "{rl:?}");
    }

    #[test]
    fn bad_specs_are_refused() {
        let m = FirMethod::Minimax;
        assert!(matches!(
            design_lowpass::<4>(&LowPassSpec::thesis_torque(), m),
            Err(FilterError::TapCount { taps: 4 })
        ));
        assert!(matches!(
            design_lowpass::<1>(&LowPassSpec::thesis_torque(), m),
            Err(FilterError::TapCount { taps: 1 })
        ));
        assert!(matches!(
            design_lowpass::<5>(&spec(30.0, 20.0, 1.0, 1.0, true), m),
            Err(FilterError::BandEdges { .. })
        ));
        assert!(matches!(
            design_lowpass::<5>(&spec(17.0, 120.0, 1.0, 1.0, true), m),
            Err(FilterError::FrequencyOutOfRange { .. })
        ));
        assert!(matches!(
            design_lowpass::<5>(&spec(17.0, 28.0, 0.0, 1.0, true), m),
            Err(FilterError::NotPositive { .. })
        ));
        let mut s = LowPassSpec::thesis_torque();
        s.fs_hz = f64::NAN;
        assert!(matches!(
            design_lowpass::<5>(&s, m),
            Err(FilterError::NotPositive { .. })
        ));
    }
}
