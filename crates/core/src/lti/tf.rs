//! Continuous-time SISO transfer functions `num(s) / den(s)`, and their
//! algebra: series, parallel, gain, unity feedback, sensitivity functions,
//! closed-loop poles, DC gain and pole-zero cancellation.
//!
//! Frequencies are in rad/s unless a name says `_hz`.

use super::poly::Polynomial;
use nalgebra::Complex;

/// The round-off allowance, in units of the machine epsilon, for deciding
/// that the leading coefficient of `den + num` cancelled exactly.
const CANCELLATION_ULPS: f64 = 8.0;

/// Why a transfer-function operation failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TfError {
    /// The denominator is the zero polynomial.
    #[error("the denominator of a transfer function is the zero polynomial")]
    ZeroDenominator,
    /// A coefficient is NaN or infinite.
    #[error("a coefficient of the transfer function is not finite")]
    NonFinite,
    /// `1 + L(s)` vanishes at `s → ∞` (a biproper loop with `L(∞) = −1`), so
    /// the closed loop is improper, or `1 + L ≡ 0`.
    #[error("the feedback loop is ill-posed: 1 + L(s) vanishes as s -> infinity")]
    IllPosedFeedback,
    /// The DC gain is infinite: a pole at the origin is not cancelled.
    #[error(
        "the transfer function has {count} uncancelled pole(s) at s = 0: its DC gain is infinite"
    )]
    PoleAtOrigin {
        /// How many poles at the origin remain after cancelling the zeros
        /// there.
        count: usize,
    },
}

/// A rational transfer function in the Laplace variable `s`.
#[derive(Debug, Clone, PartialEq)]
pub struct TransferFunction {
    num: Polynomial,
    den: Polynomial,
}

impl TransferFunction {
    /// `num / den`, normalised so that the denominator is monic. Returns
    /// `None` for a zero denominator (see [`try_new`](Self::try_new) for a
    /// typed error that also refuses non-finite coefficients).
    pub fn new(num: Polynomial, den: Polynomial) -> Option<Self> {
        if den.is_zero() {
            return None;
        }
        let k = 1.0 / den.leading();
        Some(Self {
            num: num.scale(k),
            den: den.scale(k),
        })
    }

    /// `num / den` with a monic denominator, refusing a zero denominator and
    /// non-finite coefficients.
    pub fn try_new(num: Polynomial, den: Polynomial) -> Result<Self, TfError> {
        if !num.is_finite() || !den.is_finite() {
            return Err(TfError::NonFinite);
        }
        let tf = Self::new(num, den).ok_or(TfError::ZeroDenominator)?;
        if !tf.num.is_finite() || !tf.den.is_finite() {
            return Err(TfError::NonFinite);
        }
        Ok(tf)
    }

    /// `num / den` from coefficient slices, highest power first.
    pub fn from_coeffs(num: &[f64], den: &[f64]) -> Result<Self, TfError> {
        Self::try_new(Polynomial::new(num.to_vec()), Polynomial::new(den.to_vec()))
    }

    /// The static gain `k` (numerator `k`, denominator `1`).
    pub fn gain(k: f64) -> Self {
        Self {
            num: Polynomial::constant(k),
            den: Polynomial::constant(1.0),
        }
    }

    /// The numerator, highest power first.
    pub fn num(&self) -> &Polynomial {
        &self.num
    }

    /// The (monic) denominator, highest power first.
    pub fn den(&self) -> &Polynomial {
        &self.den
    }

    /// The poles (roots of the denominator), in rad/s.
    pub fn poles(&self) -> Vec<Complex<f64>> {
        self.den.roots()
    }

    /// The zeros (roots of the numerator), in rad/s.
    pub fn zeros(&self) -> Vec<Complex<f64>> {
        if self.num.is_zero() {
            return Vec::new();
        }
        self.num.roots()
    }

    /// `deg den − deg num` (negative for an improper transfer function; the
    /// zero transfer function counts as strictly proper).
    pub fn relative_degree(&self) -> isize {
        if self.num.is_zero() {
            return isize::MAX;
        }
        self.den.degree() as isize - self.num.degree() as isize
    }

    /// Whether `deg num ≤ deg den`.
    pub fn is_proper(&self) -> bool {
        self.relative_degree() >= 0
    }

    /// Whether `deg num < deg den`.
    pub fn is_strictly_proper(&self) -> bool {
        self.relative_degree() > 0
    }

    /// The value at a complex point `s` (rad/s).
    pub fn eval(&self, s: Complex<f64>) -> Complex<f64> {
        self.num.eval_complex(s) / self.den.eval_complex(s)
    }

    /// The frequency response at `omega_rad_s`.
    pub fn eval_jw(&self, omega_rad_s: f64) -> Complex<f64> {
        let s = Complex::new(0.0, omega_rad_s);
        self.num.eval_complex(s) / self.den.eval_complex(s)
    }

    /// The frequency response at `frequency_hz` (`s = j 2π f`).
    pub fn eval_hz(&self, frequency_hz: f64) -> Complex<f64> {
        self.eval_jw(2.0 * std::f64::consts::PI * frequency_hz)
    }

    /// The series connection `self * other`.
    pub fn series(&self, other: &TransferFunction) -> TransferFunction {
        TransferFunction {
            num: self.num.mul(&other.num),
            den: self.den.mul(&other.den),
        }
    }

    /// The parallel connection `self + other`.
    pub fn parallel(&self, other: &TransferFunction) -> TransferFunction {
        TransferFunction {
            num: self.num.mul(&other.den).add(&other.num.mul(&self.den)),
            den: self.den.mul(&other.den),
        }
    }

    /// The transfer function times the constant `k`.
    pub fn scale(&self, k: f64) -> TransferFunction {
        TransferFunction {
            num: self.num.scale(k),
            den: self.den.clone(),
        }
    }

    /// `1 + L` has the numerator `den + num`; this is it, with a leading
    /// coefficient that cancelled to round-off dropped.
    fn return_difference_num(&self) -> Result<Polynomial, TfError> {
        let p = self.den.add_cancelling(&self.num, CANCELLATION_ULPS);
        if p.is_zero() || p.degree() < self.den.degree() {
            return Err(TfError::IllPosedFeedback);
        }
        Ok(p)
    }

    /// The closed loop of unity negative feedback around the loop gain
    /// `L = self`: the complementary sensitivity `T = L / (1 + L)`.
    pub fn feedback(&self) -> Result<TransferFunction, TfError> {
        let den = self.return_difference_num()?;
        Self::try_new(self.num.clone(), den)
    }

    /// `self / (1 + self · h)`: the forward path `self` with `h` in the
    /// negative feedback path.
    pub fn feedback_with(&self, h: &TransferFunction) -> Result<TransferFunction, TfError> {
        // G / (1 + G H) = Ng Dh / (Dg Dh + Ng Nh)
        let loop_gain = self.series(h);
        let den = loop_gain.return_difference_num()?;
        Self::try_new(self.num.mul(&h.den), den)
    }

    /// The complementary sensitivity `T = L / (1 + L)` of the loop gain
    /// `L = self` (the same as [`feedback`](Self::feedback)).
    pub fn complementary_sensitivity(&self) -> Result<TransferFunction, TfError> {
        self.feedback()
    }

    /// The sensitivity `S = 1 / (1 + L)` of the loop gain `L = self`.
    pub fn sensitivity(&self) -> Result<TransferFunction, TfError> {
        let den = self.return_difference_num()?;
        Self::try_new(self.den.clone(), den)
    }

    /// The closed-loop poles of unity negative feedback around `L = self`:
    /// the roots of `den + num`, in rad/s, Newton-refined. A pole of `L`
    /// cancelled by a zero of `L` stays among them (it is a pole of the
    /// closed loop, uncontrollable or unobservable from the loop); use
    /// [`minreal`](Self::minreal) first to drop it.
    pub fn closed_loop_poles(&self) -> Result<Vec<Complex<f64>>, TfError> {
        Ok(self.return_difference_num()?.roots_refined())
    }

    /// Whether unity negative feedback around `L = self` is internally
    /// stable: every closed-loop pole (cancelled ones included) has a
    /// negative real part.
    pub fn closed_loop_is_stable(&self) -> Result<bool, TfError> {
        Ok(self.closed_loop_poles()?.iter().all(|p| p.re < 0.0))
    }

    /// Whether every pole has a negative real part.
    pub fn is_stable(&self) -> bool {
        self.den.roots_refined().iter().all(|p| p.re < 0.0)
    }

    /// The DC gain `lim_{s→0} num/den`, after cancelling common factors of
    /// `s`. An uncancelled pole at the origin is an error; an uncancelled
    /// zero there gives 0.
    pub fn dc_gain(&self) -> Result<f64, TfError> {
        let kn = self.num.origin_multiplicity();
        let kd = self.den.origin_multiplicity();
        if self.num.is_zero() {
            return Ok(0.0);
        }
        if kd > kn {
            return Err(TfError::PoleAtOrigin { count: kd - kn });
        }
        if kn > kd {
            return Ok(0.0);
        }
        Ok(self.num.coeff_of_power(kn) / self.den.coeff_of_power(kd))
    }

    /// The gain `lim_{s→∞} num/den`: 0 for a strictly proper, the ratio of
    /// the leading coefficients for a biproper and `±∞` for an improper
    /// transfer function.
    pub fn high_frequency_gain(&self) -> f64 {
        match self.relative_degree() {
            r if r > 0 => 0.0,
            0 => self.num.leading() / self.den.leading(),
            _ => f64::INFINITY.copysign(self.num.leading() / self.den.leading()),
        }
    }

    /// The transfer function with pole-zero pairs closer than
    /// `relative_tolerance · max(1, |p|)` cancelled (MATLAB's `minreal`).
    /// Complex pairs are cancelled with their conjugates; the gain
    /// (the ratio of the leading coefficients) is kept. Factors are
    /// removed by polynomial deflation, so the remaining coefficients keep
    /// their accuracy.
    pub fn minreal(&self, relative_tolerance: f64) -> TransferFunction {
        let mut num = self.num.clone();
        let mut den = self.den.clone();
        loop {
            if num.is_zero() || num.degree() == 0 || den.degree() == 0 {
                break;
            }
            let zeros = num.roots_refined();
            let poles = den.roots_refined();
            let mut found = None;
            'search: for z in &zeros {
                // Take each conjugate pair once, by its upper member.
                if z.im < 0.0 {
                    continue;
                }
                for p in &poles {
                    if (z - p).norm() <= relative_tolerance * p.norm().max(1.0) {
                        found = Some((*z, *p));
                        break 'search;
                    }
                }
            }
            let Some((z, p)) = found else { break };
            let real = z.im.abs() <= relative_tolerance * z.norm().max(1.0)
                && p.im.abs() <= relative_tolerance * p.norm().max(1.0);
            if real {
                num = deflate(&num, &Polynomial::new(vec![1.0, -z.re]));
                den = deflate(&den, &Polynomial::new(vec![1.0, -p.re]));
            } else {
                num = deflate(&num, &Polynomial::new(vec![1.0, -2.0 * z.re, z.norm_sqr()]));
                den = deflate(&den, &Polynomial::new(vec![1.0, -2.0 * p.re, p.norm_sqr()]));
            }
        }
        TransferFunction { num, den }
    }
}

/// The quotient of `p` divided by the monic `divisor` (the remainder, the
/// round-off of an exact factor, is dropped).
fn deflate(p: &Polynomial, divisor: &Polynomial) -> Polynomial {
    let d = divisor.coeffs();
    let m = d.len() - 1;
    let mut r: Vec<f64> = p.coeffs().to_vec();
    if r.len() <= m {
        return p.clone();
    }
    let qn = r.len() - m;
    let mut q = vec![0.0; qn];
    for i in 0..qn {
        let c = r[i];
        q[i] = c;
        for (j, dj) in d.iter().enumerate().skip(1) {
            r[i + j] -= c * dj;
        }
    }
    Polynomial::new(q)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tf(num: &[f64], den: &[f64]) -> TransferFunction {
        TransferFunction::from_coeffs(num, den).unwrap()
    }

    #[test]
    fn normalises_and_evaluates() {
        let tf = TransferFunction::new(
            Polynomial::new(vec![-7.088]),
            Polynomial::new(vec![2.0, 0.0, -22.98]),
        )
        .unwrap();
        assert_eq!(tf.den().coeffs(), &[1.0, 0.0, -11.49]);
        assert!((tf.num().coeffs()[0] + 3.544).abs() < 1e-12);
        let mut p: Vec<f64> = tf.poles().iter().map(|p| p.re).collect();
        p.sort_by(f64::total_cmp);
        assert!((p[1] - 11.49f64.sqrt()).abs() < 1e-12);
        let g = tf.eval_jw(0.0);
        assert!((g.re - 3.544 / 11.49).abs() < 1e-12 && g.im == 0.0);
        assert!(
            TransferFunction::new(Polynomial::new(vec![1.0]), Polynomial::new(vec![0.0])).is_none()
        );
        assert_eq!(
            TransferFunction::from_coeffs(&[1.0], &[0.0]),
            Err(TfError::ZeroDenominator)
        );
        assert_eq!(
            TransferFunction::from_coeffs(&[f64::NAN], &[1.0]),
            Err(TfError::NonFinite)
        );
    }

    #[test]
    fn feedback_sensitivity_and_parallel() {
        // L = 2 / (s + 1): T = 2 / (s + 3), S = (s + 1) / (s + 3).
        let l = tf(&[2.0], &[1.0, 1.0]);
        let t = l.feedback().unwrap();
        assert_eq!(t.num().coeffs(), &[2.0]);
        assert_eq!(t.den().coeffs(), &[1.0, 3.0]);
        let s = l.sensitivity().unwrap();
        assert_eq!(s.num().coeffs(), &[1.0, 1.0]);
        // S + T = 1 at every frequency.
        for w in [0.0, 0.3, 10.0] {
            let sum = s.eval_jw(w) + t.eval_jw(w);
            assert!((sum - Complex::new(1.0, 0.0)).norm() < 1e-14);
        }
        assert_eq!(t.closed_loop_poles().unwrap().len(), 1);
        let p = l.closed_loop_poles().unwrap();
        assert!((p[0].re + 3.0).abs() < 1e-14);
        assert!(l.closed_loop_is_stable().unwrap());
        // G/(1 + G H) with H = 1 is the unity feedback.
        assert_eq!(l.feedback_with(&TransferFunction::gain(1.0)).unwrap(), t);
        let par = l.parallel(&TransferFunction::gain(1.0));
        assert_eq!(par.num().coeffs(), &[1.0, 3.0]);
        assert_eq!(l.scale(3.0).num().coeffs(), &[6.0]);
    }

    #[test]
    fn ill_posed_feedback_is_refused() {
        // L(∞) = −1 exactly.
        let l = tf(&[-1.0, 2.0], &[1.0, 1.0]);
        assert_eq!(l.feedback(), Err(TfError::IllPosedFeedback));
        // L(∞) = −1 up to round-off: 0.1 + 0.2 ≠ 0.3 in binary.
        let l = tf(&[-(0.1 + 0.2), 2.0], &[0.3, 1.0]);
        assert_eq!(l.sensitivity(), Err(TfError::IllPosedFeedback));
    }

    #[test]
    fn dc_and_high_frequency_gains() {
        assert_eq!(tf(&[2.0], &[1.0, 4.0]).dc_gain(), Ok(0.5));
        assert_eq!(
            tf(&[1.0], &[1.0, 0.0, 0.0]).dc_gain(),
            Err(TfError::PoleAtOrigin { count: 2 })
        );
        // s / (s (s + 2)) = 1 / (s + 2).
        assert_eq!(tf(&[1.0, 0.0], &[1.0, 2.0, 0.0]).dc_gain(), Ok(0.5));
        assert_eq!(tf(&[1.0, 0.0], &[1.0, 2.0]).dc_gain(), Ok(0.0));
        assert_eq!(tf(&[3.0, 1.0], &[2.0, 1.0]).high_frequency_gain(), 1.5);
        assert_eq!(tf(&[1.0], &[2.0, 1.0]).high_frequency_gain(), 0.0);
        assert!(tf(&[1.0, 0.0, 0.0], &[2.0, 1.0]).high_frequency_gain() == f64::INFINITY);
    }

    #[test]
    fn minreal_cancels_real_and_complex_pairs() {
        // (s + 2)(s² + 2s + 5) / ((s + 2)(s² + 2s + 5)(s + 7)) = 1/(s + 7).
        let common = Polynomial::new(vec![1.0, 2.0]).mul(&Polynomial::new(vec![1.0, 2.0, 5.0]));
        let g = TransferFunction::new(
            common.scale(3.0),
            common.mul(&Polynomial::new(vec![1.0, 7.0])),
        )
        .unwrap();
        let m = g.minreal(1e-8);
        assert_eq!(m.num().degree(), 0);
        assert_eq!(m.den().degree(), 1);
        assert!((m.num().coeffs()[0] - 3.0).abs() < 1e-12);
        assert!((m.den().coeffs()[1] - 7.0).abs() < 1e-12);
        // Nothing to cancel: unchanged.
        let h = tf(&[1.0, 1.0], &[1.0, 3.0, 2.5]);
        assert_eq!(h.minreal(1e-8), h);
    }
}
