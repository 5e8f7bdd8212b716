//! The prediction-error fit: the parameters that minimize the weighted
//! one-step prediction errors of the Kalman predictor over the training
//! part of the data, by Levenberg-Marquardt with a forward-difference
//! Jacobian, in two stages (the second with the measurement weights set to
//! the first stage's residual variances). The command delay is one of the
//! parameters (started from the best of a grid at the nominal values): it
//! trades against the inertias, and a delay off by a tenth of a sample
//! moves them by several percent.
//!
//! # What one log cannot tell
//! The torque scales' common factor and the ball's inertia I_S move the
//! predictions almost alike (a correlation of 0.99 and more in every log
//! tried): the excitation's torque and the ball's inertia are only seen
//! against each other through the known masses. So I_S is estimated only
//! when at least one torque scale is kept (it anchors the scale), and it
//! is not in the default set (it is computed from the ball's mass and
//! radius, Eq. 2.53).
//!
//! # Why prediction error, and why it is unbiased in closed loop
//! The loop's torques depend on the noisy measurements, so an equation
//! error fit (least squares on the measured signals) is biased. The
//! prediction-error method with the logged commands as the input (the
//! "direct" approach) is consistent in closed loop when the predictor's
//! model of the noise is right; the predictor here models white
//! measurement noise, random-walk gyro biases and small process noise, and
//! the residual checks ([`Whiteness`]) say how far the data agree. The
//! excitation, independent of the noise, is what makes the parameters
//! identifiable.
//!
//! Two refinements were tried and left out, measured on 60 s logs of
//! `--noise thesis` with a 1.2 N m PRBS: an autoregressive whitening of
//! the errors (a richer noise model) and a 4th-order low-pass prefilter at
//! 6-40 Hz. Both moved the estimates further from the truth (2.5 σ and
//! 1.7 σ along the weak direction, against 0.7 σ without).
//!
//! # Confidence intervals
//! The covariance is the sandwich H⁻¹ S H⁻¹ with H = JᵀJ and S the sum
//! over one-second blocks of the outer products of the blocks' scores
//! Jᵀr: it holds when the residuals are correlated within a block (they
//! are: the gyro's vibration is not white). The 95% interval is ±1.96 σ.

use crate::data::{Sample, Segment};
use crate::error::IdentifyError;
use crate::model::{Belief, NY, OUTPUT_NAMES, SensorMaps, sample};
use crate::params::{Param, ParamValues};
use crate::predictor::{Delay, Noise, Predictor, predict_ahead, run, settled_bias};
use nalgebra::{DMatrix, DVector, SVector, Vector3};

/// The least balancing data a fit takes \[s\].
pub const MIN_DURATION_S: f64 = 20.0;
/// The fraction of each run held out of the fit (its end), for the FIT.
pub const HOLDOUT_FRACTION: f64 = 0.25;
/// Predictor samples discarded at a run's start (its transient) \[s\].
pub const WARMUP_S: f64 = 1.0;
/// The FIT's prediction horizon \[s\].
pub const FIT_HORIZON_S: f64 = 0.2;
/// Lags of the whiteness and cross-correlation checks.
pub const CHECK_LAGS: usize = 20;
/// The grid the delay's start is taken from \[samples\]: 0 to 4 by
/// quarters.
const DELAY_GRID: [f64; 17] = [
    0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.5, 2.75, 3.0, 3.25, 3.5, 3.75, 4.0,
];
/// The outputs whose prediction errors the fit minimizes: the encoders'
/// rates and the accelerometer. The gyro steers the predictor's state but
/// is left out of the cost: its errors are the vibration (Sec. 5.1.1) that
/// the loop feeds back into the torques, and they biased the fit along its
/// weak direction (1.2 σ in the tests' logs, 0.5 σ without them) while
/// adding almost no information (the intervals widen by under 15%).
pub const COST_OUTPUTS: [usize; 5] = [3, 4, 5, 6, 7];
/// An interval half-width past this fraction of the value (or past 0.5°
/// for an angle) is reported as not identifiable.
pub const IDENTIFIABLE_RELATIVE: f64 = 0.25;

/// How to fit.
#[derive(Debug, Clone, PartialEq)]
pub struct FitSettings {
    /// The parameters estimated; the others keep their nominal values.
    pub free: Vec<Param>,
    /// Levenberg-Marquardt iterations per stage, at most.
    pub max_iterations: usize,
}

impl Default for FitSettings {
    fn default() -> Self {
        Self {
            free: crate::params::default_params(),
            max_iterations: 30,
        }
    }
}

/// One parameter's estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Which.
    pub param: Param,
    /// The belief's value (SI).
    pub nominal: f64,
    /// The estimate (SI).
    pub value: f64,
    /// Its standard deviation (SI).
    pub sigma: f64,
    /// Whether it was estimated (false: kept at the nominal value).
    pub free: bool,
}

impl Estimate {
    /// The 95% interval (SI).
    pub fn interval(&self) -> (f64, f64) {
        (
            self.value - 1.96 * self.sigma,
            self.value + 1.96 * self.sigma,
        )
    }

    /// Whether the data pin it down (its interval within
    /// [`IDENTIFIABLE_RELATIVE`] of its value, or 0.5° for an angle).
    pub fn identifiable(&self) -> bool {
        let half = 1.96 * self.sigma;
        if !half.is_finite() {
            return false;
        }
        if self.param.is_angle() {
            half <= 0.5f64.to_radians()
        } else if self.param.is_loss() {
            // A loss that may be zero: its interval within its scale.
            half <= self.param.scale(0.0)
        } else {
            half <= IDENTIFIABLE_RELATIVE * self.value.abs()
        }
    }
}

/// The residual checks of one output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Whiteness {
    /// The largest |autocorrelation| of the normalized residual at lags
    /// 1..=[`CHECK_LAGS`].
    pub max_autocorrelation: f64,
    /// The largest |cross-correlation| with the excitation (any axis) at
    /// lags 0..=[`CHECK_LAGS`].
    pub max_cross_correlation: f64,
    /// The 95% bound for white, uncorrelated residuals, 1.96/√N.
    pub bound: f64,
}

impl Whiteness {
    /// Whether the residual is white within twice the bound (the 95% bound
    /// is met by chance at 1 lag in 20).
    pub fn white(&self) -> bool {
        self.max_autocorrelation <= 2.0 * self.bound
    }

    /// Whether the residual is uncorrelated with the excitation within
    /// twice the bound: nothing the excitation drives is left unmodelled.
    pub fn independent_of_excitation(&self) -> bool {
        self.max_cross_correlation <= 2.0 * self.bound
    }
}

/// The result.
#[derive(Debug, Clone, PartialEq)]
pub struct Identification {
    /// Every parameter, free or kept.
    pub estimates: Vec<Estimate>,
    /// The FIT of the [`FIT_HORIZON_S`]-ahead prediction on the held-out
    /// data, per output \[%\].
    pub fit_percent: [f64; NY],
    /// The residual checks per output (training data).
    pub whiteness: [Whiteness; NY],
    /// The residual standard deviation per output (SI units).
    pub residual_std: [f64; NY],
    /// The correlation matrix of the free parameters' estimates.
    pub correlation: DMatrix<f64>,
    /// Training and held-out samples used.
    pub samples: (usize, usize),
    /// Iterations taken (both stages).
    pub iterations: usize,
    /// What the user should know.
    pub warnings: Vec<String>,
}

/// Training (the start) and held-out (the end) ranges of a run, as indices
/// of the samples a prediction starts from.
fn split(seg: &Segment) -> (std::ops::Range<usize>, std::ops::Range<usize>) {
    let n = seg.samples.len();
    let cut = ((1.0 - HOLDOUT_FRACTION) * n as f64).round() as usize;
    (0..cut, cut..n)
}

/// A run's weighted prediction errors and the index they count from.
type RunErrors = (Vec<SVector<f64, NY>>, usize);

/// Everything one cost evaluation needs.
struct Problem<'a> {
    belief: &'a Belief,
    maps: SensorMaps,
    segments: &'a [Segment],
    nominal: ParamValues,
    free: Vec<Param>,
    warmup: usize,
    /// The gyro's bias each run starts from (see `settled_bias`).
    initial_bias: Vec<Vector3<f64>>,
}

impl Problem<'_> {
    fn values(&self, x: &DVector<f64>) -> ParamValues {
        let mut v = self.nominal;
        for (i, p) in self.free.iter().enumerate() {
            v[p.index()] = x[i] * p.scale(self.nominal[p.index()]);
        }
        v
    }

    fn x_of(&self, v: &ParamValues) -> DVector<f64> {
        DVector::from_iterator(
            self.free.len(),
            self.free
                .iter()
                .map(|p| v[p.index()] / p.scale(self.nominal[p.index()])),
        )
    }

    fn clamp(&self, x: &mut DVector<f64>) {
        for (i, p) in self.free.iter().enumerate() {
            let nom = self.nominal[p.index()];
            let (lo, hi) = p.bounds(nom);
            let s = p.scale(nom);
            x[i] = x[i].clamp(lo / s, hi / s);
        }
    }

    /// The command delay of `v` in samples.
    fn delay(&self, v: &ParamValues) -> Delay {
        Delay::of(v[Param::CommandDelay.index()] * self.belief.rate_hz)
    }

    fn predictor(&self, v: &ParamValues, noise: &Noise) -> Result<Predictor, IdentifyError> {
        Predictor::new(sample(self.belief, &self.maps, v)?, noise)
    }

    /// The weighted training residuals (outputs in order, tick by tick).
    fn residuals(
        &self,
        v: &ParamValues,
        noise: &Noise,
        out: &mut Vec<f64>,
    ) -> Result<(), IdentifyError> {
        out.clear();
        for (errors, start) in self.errors(v, noise)? {
            for e in &errors[start..] {
                out.extend(COST_OUTPUTS.iter().map(|&i| e[i]));
            }
        }
        if out.iter().any(|r| !r.is_finite()) {
            return Err(IdentifyError::Model(
                "the prediction errors are not finite".into(),
            ));
        }
        Ok(())
    }

    /// The weighted prediction errors over each run's training part, and
    /// the index from which they count (after the warm-up).
    fn errors(&self, v: &ParamValues, noise: &Noise) -> Result<Vec<RunErrors>, IdentifyError> {
        let p = self.predictor(v, noise)?;
        let delay = self.delay(v);
        let w: SVector<f64, NY> = noise.r.map(|r| 1.0 / r.sqrt());
        let mut out = Vec::new();
        for (i, seg) in self.segments.iter().enumerate() {
            let (train, _) = split(seg);
            let mut errors = Vec::with_capacity(train.len());
            run(
                &p,
                &seg.samples,
                delay,
                self.belief.rate_hz,
                &self.initial_bias[i],
                |k, eps, _| {
                    if train.contains(&k) {
                        errors.push(eps.component_mul(&w));
                    }
                },
            );
            let start = self.warmup.min(errors.len());
            out.push((errors, start));
        }
        Ok(out)
    }

    /// Each run's gyro bias as the predictor of `v` settles on it.
    fn settle(&mut self, v: &ParamValues, noise: &Noise) -> Result<(), IdentifyError> {
        let p = self.predictor(v, noise)?;
        let delay = self.delay(v);
        self.initial_bias = self
            .segments
            .iter()
            .map(|seg| settled_bias(&p, &seg.samples, delay, self.belief.rate_hz))
            .collect();
        Ok(())
    }

    fn cost(&self, v: &ParamValues, noise: &Noise) -> Result<f64, IdentifyError> {
        let mut r = Vec::new();
        self.residuals(v, noise, &mut r)?;
        Ok(r.iter().map(|x| x * x).sum())
    }

    /// The Jacobian of the residuals at x, column by column.
    fn jacobian(
        &self,
        x: &DVector<f64>,
        r0: &[f64],
        noise: &Noise,
    ) -> Result<DMatrix<f64>, IdentifyError> {
        let h = 1e-5;
        let mut j = DMatrix::<f64>::zeros(r0.len(), x.len());
        let mut r = Vec::with_capacity(r0.len());
        for i in 0..x.len() {
            let mut xi = x.clone();
            xi[i] += h;
            self.residuals(&self.values(&xi), noise, &mut r)?;
            for (row, (a, b)) in r.iter().zip(r0).enumerate() {
                j[(row, i)] = (a - b) / h;
            }
        }
        Ok(j)
    }

    /// Levenberg-Marquardt from `x`; returns the optimum and the iterations.
    fn minimize(
        &self,
        mut x: DVector<f64>,
        noise: &Noise,
        max_iterations: usize,
    ) -> Result<(DVector<f64>, usize), IdentifyError> {
        let mut r = Vec::new();
        self.residuals(&self.values(&x), noise, &mut r)?;
        let mut cost: f64 = r.iter().map(|v| v * v).sum();
        let mut lambda = 1e-3;
        let mut iterations = 0;
        while iterations < max_iterations {
            iterations += 1;
            let j = self.jacobian(&x, &r, noise)?;
            let jtj = j.transpose() * &j;
            let jtr = j.transpose() * DVector::from_column_slice(&r);
            let mut improved = false;
            for _ in 0..10 {
                let mut a = jtj.clone();
                for i in 0..a.nrows() {
                    a[(i, i)] += lambda * jtj[(i, i)].max(1e-12);
                }
                let Some(step) = a.cholesky().map(|c| c.solve(&(-&jtr))) else {
                    lambda *= 10.0;
                    continue;
                };
                let mut trial = &x + &step;
                self.clamp(&mut trial);
                let mut rt = Vec::new();
                match self.residuals(&self.values(&trial), noise, &mut rt) {
                    Ok(()) => {
                        let c: f64 = rt.iter().map(|v| v * v).sum();
                        if c < cost {
                            let rel = (cost - c) / cost.max(1e-300);
                            let moved = (&trial - &x).amax();
                            x = trial;
                            r = rt;
                            cost = c;
                            lambda = (lambda / 10.0).max(1e-9);
                            improved = true;
                            if rel < 1e-10 || moved < 1e-7 {
                                return Ok((x, iterations));
                            }
                            break;
                        }
                        lambda *= 10.0;
                    }
                    Err(_) => lambda *= 10.0,
                }
            }
            if !improved {
                break;
            }
        }
        Ok((x, iterations))
    }
}

/// Fits the parameters of `settings.free` to `segments`, starting from
/// (and keeping the others at) `nominal`.
pub fn fit(
    belief: &Belief,
    segments: &[Segment],
    nominal: &ParamValues,
    settings: &FitSettings,
) -> Result<Identification, IdentifyError> {
    let rate = belief.rate_hz;
    let total: usize = segments.iter().map(|s| s.samples.len()).sum();
    let total_s = total as f64 / rate;
    if total_s < MIN_DURATION_S {
        return Err(IdentifyError::TooShort {
            seconds: total_s,
            needed: MIN_DURATION_S,
        });
    }
    let excitation_rms = excitation_rms(segments);
    if excitation_rms.iter().all(|e| *e == 0.0) {
        return Err(IdentifyError::NoExcitation);
    }
    let mut warnings = Vec::new();
    // A parameter whose excitation is absent is kept (and says so). The
    // torque scales need every axis: a wheel's torque is the sum of its
    // shares of the three virtual torques, and with one of them missing the
    // scales trade against the inertias of the others.
    let mut free = Vec::new();
    for p in &settings.free {
        let (needs, every): (&[usize], bool) = match p {
            Param::IBx => (&[0], false),
            Param::IBy => (&[1], false),
            Param::IBz => (&[2], false),
            Param::L | Param::IS => (&[0, 1], false),
            Param::TorqueScale1 | Param::TorqueScale2 | Param::TorqueScale3 => (&[0, 1, 2], true),
            Param::ImuRoll | Param::ImuPitch | Param::CommandDelay => (&[], false),
            Param::RollingViscous => (&[0, 1], false),
            Param::YawViscous => (&[2], false),
        };
        let missing: Vec<&str> = needs
            .iter()
            .filter(|&&a| excitation_rms[a] == 0.0)
            .map(|&a| ["excitation_x", "excitation_y", "excitation_z"][a])
            .collect();
        let lacking = if every {
            !missing.is_empty()
        } else {
            !needs.is_empty() && missing.len() == needs.len()
        };
        if lacking {
            warnings.push(format!(
                "{p}: not identifiable from this log: its excitation ({}) is zero; kept at its nominal value",
                missing.join(", ")
            ));
        } else {
            free.push(*p);
        }
    }
    let scales = [
        Param::TorqueScale1,
        Param::TorqueScale2,
        Param::TorqueScale3,
    ];
    if free.contains(&Param::IS) && scales.iter().all(|s| free.contains(s)) {
        return Err(IdentifyError::ScaleAndBallInertia);
    }
    if free.is_empty() {
        return Err(IdentifyError::NothingToFit);
    }
    let mut problem = Problem {
        belief,
        maps: SensorMaps::new(belief)?,
        segments,
        nominal: *nominal,
        free,
        warmup: (WARMUP_S * rate).round() as usize,
        initial_bias: vec![Vector3::zeros(); segments.len()],
    };
    problem.settle(nominal, &Noise::start())?;
    let mut noise = Noise::start();
    let mut start = *nominal;
    if problem.free.contains(&Param::CommandDelay) {
        let mut best = f64::INFINITY;
        for d in DELAY_GRID {
            let mut v = *nominal;
            v[Param::CommandDelay.index()] = d / rate;
            let c = problem.cost(&v, &noise)?;
            if c < best {
                best = c;
                start = v;
            }
        }
    }
    problem.settle(&start, &noise)?;
    let x0 = problem.x_of(&start);
    let (x1, it1) = problem.minimize(x0, &noise, settings.max_iterations)?;
    // Stage 2: weights from the residuals of stage 1.
    let v1 = problem.values(&x1);
    let std1 = residual_std(&problem, &v1, &noise)?;
    for (r, s) in noise.r.iter_mut().zip(std1) {
        *r = (s * s).max(1e-12);
    }
    problem.settle(&v1, &noise)?;
    let (x, it2) = problem.minimize(x1, &noise, settings.max_iterations)?;
    let values = problem.values(&x);
    // The covariance (sandwich over one-second blocks).
    let mut r = Vec::new();
    problem.residuals(&values, &noise, &mut r)?;
    let j = problem.jacobian(&x, &r, &noise)?;
    let h = j.transpose() * &j;
    let h_inv = h.try_inverse().ok_or(IdentifyError::Singular)?;
    let block_rows = (rate.round() as usize) * COST_OUTPUTS.len();
    let nfree = problem.free.len();
    let mut s = DMatrix::<f64>::zeros(nfree, nfree);
    let mut row = 0;
    while row < r.len() {
        let end = (row + block_rows).min(r.len());
        let jb = j.rows(row, end - row);
        let rb = DVector::from_column_slice(&r[row..end]);
        let g = jb.transpose() * rb;
        s += &g * g.transpose();
        row = end;
    }
    let cov_x = &h_inv * s * &h_inv;
    let mut estimates = Vec::new();
    for p in Param::ALL {
        let nom = nominal[p.index()];
        let (sigma, free) = match problem.free.iter().position(|q| *q == p) {
            Some(i) => (cov_x[(i, i)].max(0.0).sqrt() * p.scale(nom), true),
            None => (0.0, false),
        };
        estimates.push(Estimate {
            param: p,
            nominal: nom,
            value: values[p.index()],
            sigma,
            free,
        });
    }
    let mut correlation = DMatrix::<f64>::zeros(nfree, nfree);
    for a in 0..nfree {
        for b in 0..nfree {
            correlation[(a, b)] = cov_x[(a, b)] / (cov_x[(a, a)] * cov_x[(b, b)]).sqrt();
        }
    }
    for e in estimates.iter().filter(|e| e.free) {
        if !e.identifiable() {
            warnings.push(format!(
                "{}: not identifiable from this log: its 95% interval is ±{:.3} {} (the excitation did not move it enough)",
                e.param,
                e.param.to_display(1.96 * e.sigma),
                e.param.display_unit()
            ));
        }
    }
    for a in 0..nfree {
        for b in a + 1..nfree {
            let c = correlation[(a, b)];
            if c.abs() > 0.995 {
                warnings.push(format!(
                    "{} and {} are hard to tell apart in this log (correlation {c:.3})",
                    problem.free[a], problem.free[b]
                ));
            }
        }
    }
    let predictor = problem.predictor(&values, &noise)?;
    let delay = problem.delay(&values);
    let fit_percent = holdout_fit(&problem, &predictor, delay);
    let whiteness = checks(&problem, &predictor, &noise, delay);
    let residual_std = residual_std(&problem, &values, &noise)?;
    for (i, w) in whiteness.iter().enumerate() {
        if !w.independent_of_excitation() {
            warnings.push(format!(
                "{}: the residual still follows the excitation (cross-correlation {:.3}, bound {:.3}): the model misses something the excitation drives",
                OUTPUT_NAMES[i], w.max_cross_correlation, w.bound
            ));
        }
    }
    let train: usize = segments.iter().map(|s| split(s).0.len()).sum();
    Ok(Identification {
        estimates,
        fit_percent,
        whiteness,
        residual_std,
        correlation,
        samples: (train, total - train),
        iterations: it1 + it2,
        warnings,
    })
}

/// The excitation's RMS per axis over the data \[N m\].
pub fn excitation_rms(segments: &[Segment]) -> [f64; 3] {
    let mut sum = [0.0; 3];
    let mut n = 0usize;
    for s in segments.iter().flat_map(|s| &s.samples) {
        for (a, v) in sum.iter_mut().enumerate() {
            *v += s.excitation_nm[a] * s.excitation_nm[a];
        }
        n += 1;
    }
    sum.map(|v| if n == 0 { 0.0 } else { (v / n as f64).sqrt() })
}

fn residual_std(
    problem: &Problem<'_>,
    v: &ParamValues,
    noise: &Noise,
) -> Result<[f64; NY], IdentifyError> {
    let p = problem.predictor(v, noise)?;
    let delay = problem.delay(v);
    let mut sum = [0.0; NY];
    let mut n = 0usize;
    for (i, seg) in problem.segments.iter().enumerate() {
        let (train, _) = split(seg);
        run(
            &p,
            &seg.samples,
            delay,
            problem.belief.rate_hz,
            &problem.initial_bias[i],
            |k, eps, _| {
                if k >= delay.first() + problem.warmup && train.contains(&k) {
                    for i in 0..NY {
                        sum[i] += eps[i] * eps[i];
                    }
                    n += 1;
                }
            },
        );
    }
    Ok(sum.map(|s| (s / n.max(1) as f64).sqrt()))
}

/// FIT = 100 (1 − ‖y − ŷ‖ / ‖y − ȳ‖) of the horizon-ahead prediction on the
/// held-out part of every run.
fn holdout_fit(problem: &Problem<'_>, p: &Predictor, delay: Delay) -> [f64; NY] {
    let horizon = (FIT_HORIZON_S * problem.belief.rate_hz).round() as usize;
    let rate = problem.belief.rate_hz;
    let mut pairs: Vec<(SVector<f64, NY>, SVector<f64, NY>)> = Vec::new();
    for (i, seg) in problem.segments.iter().enumerate() {
        let (_, held) = split(seg);
        let s: &[Sample] = &seg.samples;
        run(p, s, delay, rate, &problem.initial_bias[i], |k, _, z| {
            if held.contains(&k)
                && k + horizon < s.len()
                && (k - held.start) % 5 == 0
                && let Some(yhat) = predict_ahead(p, s, delay, k, z, horizon)
            {
                let y = crate::predictor::measured(&s[k + horizon - 1], &s[k + horizon], rate);
                pairs.push((y, yhat));
            }
        });
    }
    let mut out = [f64::NAN; NY];
    if pairs.is_empty() {
        return out;
    }
    for (i, o) in out.iter_mut().enumerate() {
        let mean = pairs.iter().map(|(y, _)| y[i]).sum::<f64>() / pairs.len() as f64;
        let err: f64 = pairs.iter().map(|(y, h)| (y[i] - h[i]).powi(2)).sum();
        let var: f64 = pairs.iter().map(|(y, _)| (y[i] - mean).powi(2)).sum();
        *o = 100.0 * (1.0 - (err / var.max(1e-300)).sqrt());
    }
    out
}

/// The residuals' autocorrelation and their cross-correlation with the
/// excitation, per output (training data, normalized residuals).
fn checks(problem: &Problem<'_>, p: &Predictor, noise: &Noise, delay: Delay) -> [Whiteness; NY] {
    let mut eps: Vec<SVector<f64, NY>> = Vec::new();
    let mut exc: Vec<[f64; 3]> = Vec::new();
    for (i, seg) in problem.segments.iter().enumerate() {
        let (train, _) = split(seg);
        run(
            p,
            &seg.samples,
            delay,
            problem.belief.rate_hz,
            &problem.initial_bias[i],
            |k, e, _| {
                if k >= delay.first() + problem.warmup && train.contains(&k) {
                    eps.push(e.component_div(&noise.r.map(f64::sqrt)));
                    let x = seg.samples[k].excitation_nm;
                    exc.push([x[0], x[1], x[2]]);
                }
            },
        );
    }
    let n = eps.len();
    let bound = 1.96 / (n.max(1) as f64).sqrt();
    let mut out = [Whiteness {
        max_autocorrelation: 0.0,
        max_cross_correlation: 0.0,
        bound,
    }; NY];
    let centred = |v: &mut Vec<f64>| {
        let m = v.iter().sum::<f64>() / v.len().max(1) as f64;
        v.iter_mut().for_each(|x| *x -= m);
        v.iter().map(|x| x * x).sum::<f64>().sqrt()
    };
    let mut ex: Vec<(Vec<f64>, f64)> = Vec::new();
    for a in 0..3 {
        let mut v: Vec<f64> = exc.iter().map(|e| e[a]).collect();
        let norm = centred(&mut v);
        if norm > 0.0 {
            ex.push((v, norm));
        }
    }
    for (i, w) in out.iter_mut().enumerate() {
        let mut v: Vec<f64> = eps.iter().map(|e| e[i]).collect();
        let norm = centred(&mut v);
        if norm == 0.0 || n < 2 * CHECK_LAGS {
            continue;
        }
        for lag in 1..=CHECK_LAGS {
            let c: f64 = (lag..n).map(|k| v[k] * v[k - lag]).sum::<f64>() / (norm * norm);
            w.max_autocorrelation = w.max_autocorrelation.max(c.abs());
        }
        for (e, en) in &ex {
            for lag in 0..=CHECK_LAGS {
                let c: f64 = (lag..n).map(|k| v[k] * e[k - lag]).sum::<f64>() / (norm * en);
                w.max_cross_correlation = w.max_cross_correlation.max(c.abs());
            }
        }
    }
    out
}
