//! Time responses of linear systems for the design checks: exact
//! zero-order-hold discretization and stepping.

use bbr_core::lti::discretize::{DiscretizeError, zoh};
use nalgebra::{DMatrix, DVector};

/// A continuous linear system ẋ = A x + B w with one scalar input w (a
/// disturbance or reference), sampled with a zero-order hold.
#[derive(Debug, Clone, PartialEq)]
pub struct Sampled {
    phi: DMatrix<f64>,
    gamma: DVector<f64>,
    /// The sample time \[s\].
    pub dt_s: f64,
}

impl Sampled {
    /// Discretizes (A, b) at `dt_s`.
    pub fn new(a: &DMatrix<f64>, b: &DVector<f64>, dt_s: f64) -> Result<Self, DiscretizeError> {
        let bm = DMatrix::from_column_slice(b.len(), 1, b.as_slice());
        let (phi, gamma) = zoh(a, &bm, dt_s)?;
        Ok(Self {
            phi,
            gamma: gamma.column(0).into_owned(),
            dt_s,
        })
    }

    /// The states at t = 0, dt, ..., for `duration_s`, from `x0` with the
    /// input `w(t)` held over each sample.
    pub fn run(
        &self,
        x0: &DVector<f64>,
        duration_s: f64,
        w: impl Fn(f64) -> f64,
    ) -> Vec<DVector<f64>> {
        let n = (duration_s / self.dt_s).round() as usize;
        let mut out = Vec::with_capacity(n + 1);
        let mut x = x0.clone();
        for k in 0..=n {
            out.push(x.clone());
            x = &self.phi * &x + &self.gamma * w(k as f64 * self.dt_s);
        }
        out
    }
}

/// The time after which |y − target| stays within `band` (0 if always),
/// or `None` if it is still outside at the end.
pub fn settling_time_s(y: &[f64], target: f64, band: f64, dt_s: f64) -> Option<f64> {
    match y.iter().rposition(|v| (v - target).abs() > band) {
        None => Some(0.0),
        Some(i) if i + 1 == y.len() => None,
        Some(i) => Some((i + 1) as f64 * dt_s),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_order_decay_is_exact() {
        let s = Sampled::new(
            &DMatrix::from_element(1, 1, -2.0),
            &DVector::from_element(1, 1.0),
            0.01,
        )
        .unwrap();
        let xs = s.run(&DVector::from_element(1, 1.0), 1.0, |_| 0.0);
        assert!((xs[100][0] - (-2.0f64).exp()).abs() < 1e-12);
        let y: Vec<f64> = xs.iter().map(|x| x[0]).collect();
        // e^{-2t} < 0.1 after t = ln(10)/2 = 1.1513 s: not settled within 1 s.
        assert_eq!(settling_time_s(&y, 0.0, 0.1, 0.01), None);
        let t = settling_time_s(&y, 0.0, 0.5, 0.01).unwrap();
        assert!((t - 0.35).abs() < 1e-12, "{t}");
    }
}
