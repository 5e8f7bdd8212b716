//! State-space realizations of SISO transfer functions: a fixed-size
//! discrete one for the 200 Hz loop, and a dynamically sized continuous one
//! for offline analysis and simulation.

use super::tf::TransferFunction;
use super::tustin::DiscreteTransferFunction;
use nalgebra::{DMatrix, DVector, RowSVector, SMatrix, SVector};

/// Why a realization could not be formed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StateSpaceError {
    /// The transfer function's order differs from the realization's `N`.
    #[error("transfer function of order {found} cannot be realized with {expected} states")]
    OrderMismatch {
        /// The realization's number of states.
        expected: usize,
        /// The order of the transfer function.
        found: usize,
    },
    /// The transfer function is improper.
    #[error("an improper transfer function has no state-space realization")]
    Improper,
}

/// A discrete SISO system `x[k+1] = A x[k] + B u[k]`, `y[k] = C x[k] + D u[k]`
/// with `N` states on the stack: [`step`](Self::step) allocates nothing.
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteStateSpace<const N: usize> {
    a: SMatrix<f64, N, N>,
    b: SVector<f64, N>,
    c: RowSVector<f64, N>,
    d: f64,
    x: SVector<f64, N>,
}

impl<const N: usize> DiscreteStateSpace<N> {
    /// A system from its matrices, with zero state.
    pub fn new(a: SMatrix<f64, N, N>, b: SVector<f64, N>, c: RowSVector<f64, N>, d: f64) -> Self {
        Self {
            a,
            b,
            c,
            d,
            x: SVector::zeros(),
        }
    }

    /// The controllable canonical realization of `h` (its order must be
    /// `N`), with zero state. For
    /// `h = (b₀ zⁿ + … + bₙ)/(zⁿ + a₁ zⁿ⁻¹ + … + aₙ)`:
    /// `A` has the first row `[−a₁ … −aₙ]` and ones on the subdiagonal,
    /// `B = e₁`, `C = [b₁ − b₀a₁, …, bₙ − b₀aₙ]`, `D = b₀`.
    pub fn from_tf(h: &DiscreteTransferFunction) -> Result<Self, StateSpaceError> {
        if h.order() != N {
            return Err(StateSpaceError::OrderMismatch {
                expected: N,
                found: h.order(),
            });
        }
        let den = h.den().coeffs();
        let num = h.num_padded();
        let b0 = num[0];
        let mut a = SMatrix::<f64, N, N>::zeros();
        let mut c = RowSVector::<f64, N>::zeros();
        for j in 0..N {
            a[(0, j)] = -den[j + 1];
            c[j] = num[j + 1] - b0 * den[j + 1];
        }
        for i in 1..N {
            a[(i, i - 1)] = 1.0;
        }
        let mut b = SVector::<f64, N>::zeros();
        if N > 0 {
            b[0] = 1.0;
        }
        Ok(Self::new(a, b, c, b0))
    }

    /// One sample: returns `y[k] = C x[k] + D u[k]` and advances the state
    /// to `x[k+1] = A x[k] + B u[k]`. Allocation-free.
    #[inline]
    pub fn step(&mut self, input: f64) -> f64 {
        let y = self.c.dot(&self.x.transpose()) + self.d * input;
        self.x = self.a * self.x + self.b * input;
        y
    }

    /// The output `C x + D u` at the current state, without advancing it.
    #[inline]
    pub fn output(&self, input: f64) -> f64 {
        self.c.dot(&self.x.transpose()) + self.d * input
    }

    /// Sets the state to zero.
    pub fn reset(&mut self) {
        self.x = SVector::zeros();
    }

    /// Sets the state to the equilibrium for a constant input `u` (so that
    /// the output starts at the DC gain times `u`, without a transient).
    /// Allocates: not for the loop.
    /// Returns `false` and leaves the state unchanged when `I − A` is
    /// singular (a pole at `z = 1`).
    pub fn set_steady_state(&mut self, input: f64) -> bool {
        // Offline use: the dynamically sized LU is fine here.
        let m =
            DMatrix::<f64>::identity(N, N) - DMatrix::from_iterator(N, N, self.a.iter().copied());
        let rhs = DVector::from_iterator(N, (self.b * input).iter().copied());
        match m.lu().solve(&rhs) {
            Some(x) if x.iter().all(|v| v.is_finite()) => {
                self.x = SVector::from_iterator(x.iter().copied());
                true
            }
            _ => false,
        }
    }

    /// The state.
    pub fn state(&self) -> &SVector<f64, N> {
        &self.x
    }

    /// Overwrites the state.
    pub fn set_state(&mut self, x: SVector<f64, N>) {
        self.x = x;
    }

    /// The state matrix `A`.
    pub fn a(&self) -> &SMatrix<f64, N, N> {
        &self.a
    }

    /// The input matrix `B`.
    pub fn b(&self) -> &SVector<f64, N> {
        &self.b
    }

    /// The output matrix `C`.
    pub fn c(&self) -> &RowSVector<f64, N> {
        &self.c
    }

    /// The feedthrough `D`.
    pub fn d(&self) -> f64 {
        self.d
    }
}

/// A continuous SISO system `ẋ = A x + B u`, `y = C x + D u` (dynamically
/// sized; for analysis and simulation, not for the loop).
#[derive(Debug, Clone, PartialEq)]
pub struct ContinuousStateSpace {
    /// State matrix, 1/s.
    pub a: DMatrix<f64>,
    /// Input column.
    pub b: DVector<f64>,
    /// Output row (stored as a column).
    pub c: DVector<f64>,
    /// Feedthrough.
    pub d: f64,
}

impl ContinuousStateSpace {
    /// The controllable canonical realization of a proper `tf` (same layout
    /// as [`DiscreteStateSpace::from_tf`]).
    pub fn from_tf(tf: &TransferFunction) -> Result<Self, StateSpaceError> {
        if !tf.is_proper() {
            return Err(StateSpaceError::Improper);
        }
        let n = tf.den().degree();
        let den = tf.den().coeffs();
        let mut num = vec![0.0; n + 1 - tf.num().coeffs().len().min(n + 1)];
        num.extend_from_slice(tf.num().coeffs());
        let b0 = num[0];
        let mut a = DMatrix::<f64>::zeros(n, n);
        let mut c = DVector::<f64>::zeros(n);
        for j in 0..n {
            a[(0, j)] = -den[j + 1];
            c[j] = num[j + 1] - b0 * den[j + 1];
        }
        for i in 1..n {
            a[(i, i - 1)] = 1.0;
        }
        let mut b = DVector::<f64>::zeros(n);
        if n > 0 {
            b[0] = 1.0;
        }
        Ok(Self { a, b, c, d: b0 })
    }

    /// The order (number of states).
    pub fn order(&self) -> usize {
        self.a.nrows()
    }

    /// `ẋ` at state `x` and input `u`.
    pub fn derivative(&self, x: &DVector<f64>, u: f64) -> DVector<f64> {
        &self.a * x + &self.b * u
    }

    /// The output at state `x` and input `u`.
    pub fn output(&self, x: &DVector<f64>, u: f64) -> f64 {
        self.c.dot(x) + self.d * u
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lti::tustin::{Prewarp, tustin};
    use nalgebra::Complex;

    #[test]
    fn realization_has_the_transfer_function() {
        let g = TransferFunction::from_coeffs(&[2.0, 3.0, 1.0], &[1.0, 5.0, 6.0]).unwrap();
        let h = tustin(&g, 0.01, Prewarp::None).unwrap();
        let ss = DiscreteStateSpace::<2>::from_tf(&h).unwrap();
        // C (zI − A)⁻¹ B + D at a test point.
        let z = Complex::new(0.3, 0.8);
        let m =
            SMatrix::<Complex<f64>, 2, 2>::identity() * z - ss.a().map(|v| Complex::new(v, 0.0));
        let inv = m.try_inverse().unwrap();
        let b = ss.b().map(|v| Complex::new(v, 0.0));
        let c = ss.c().map(|v| Complex::new(v, 0.0));
        let val = (c * inv * b)[0] + ss.d();
        assert!((val - h.eval_z(z)).norm() < 1e-12);
    }

    #[test]
    fn impulse_response_and_steady_state() {
        // H(z) = 1/(z − 0.5): impulse response 0, 1, 0.5, 0.25, ...
        let g = TransferFunction::from_coeffs(&[1.0], &[1.0, 1.0]).unwrap();
        let h = tustin(&g, 0.1, Prewarp::None).unwrap();
        let mut ss = DiscreteStateSpace::<1>::from_tf(&h).unwrap();
        let y0 = ss.step(1.0);
        assert!((y0 - h.num().coeffs()[0]).abs() < 1e-15);
        ss.reset();
        assert!(ss.set_steady_state(2.0));
        for _ in 0..3 {
            assert!((ss.step(2.0) - 2.0).abs() < 1e-12);
        }
        assert_eq!(
            DiscreteStateSpace::<3>::from_tf(&h),
            Err(StateSpaceError::OrderMismatch {
                expected: 3,
                found: 1
            })
        );
    }

    #[test]
    fn continuous_realization() {
        let g = TransferFunction::from_coeffs(&[2.0, 3.0, 1.0], &[1.0, 5.0, 6.0]).unwrap();
        let ss = ContinuousStateSpace::from_tf(&g).unwrap();
        assert_eq!(ss.order(), 2);
        assert_eq!(ss.d, 2.0);
        let improper = TransferFunction::from_coeffs(&[1.0, 0.0], &[1.0]).unwrap();
        assert_eq!(
            ContinuousStateSpace::from_tf(&improper),
            Err(StateSpaceError::Improper)
        );
    }
}
