//! A fixed-step classical Runge-Kutta integrator, generic over the model, on
//! stack-allocated vectors (no heap allocation).

use nalgebra::SVector;

/// A continuous-time model `ẋ = f(x, u)` with `NX` states and `NU` inputs.
pub trait Dynamics<const NX: usize, const NU: usize> {
    /// The time derivative of the state.
    fn derivative(&self, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> SVector<f64, NX>;
}

/// One classical RK4 step of length `dt_s` with the input held constant.
pub fn rk4_step<D, const NX: usize, const NU: usize>(
    model: &D,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
    dt_s: f64,
) -> SVector<f64, NX>
where
    D: Dynamics<NX, NU> + ?Sized,
{
    let k1 = model.derivative(x, u);
    let k2 = model.derivative(&(x + k1 * (0.5 * dt_s)), u);
    let k3 = model.derivative(&(x + k2 * (0.5 * dt_s)), u);
    let k4 = model.derivative(&(x + k3 * dt_s), u);
    x + (k1 + (k2 + k3) * 2.0 + k4) * (dt_s / 6.0)
}

/// [`rk4_step`] in place.
pub fn rk4_step_mut<D, const NX: usize, const NU: usize>(
    model: &D,
    x: &mut SVector<f64, NX>,
    u: &SVector<f64, NU>,
    dt_s: f64,
) where
    D: Dynamics<NX, NU> + ?Sized,
{
    *x = rk4_step(model, x, u, dt_s);
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    struct Oscillator;
    impl Dynamics<2, 1> for Oscillator {
        fn derivative(&self, x: &Vector2<f64>, u: &SVector<f64, 1>) -> Vector2<f64> {
            Vector2::new(x[1], -x[0] + u[0])
        }
    }

    #[test]
    fn fourth_order_convergence_on_a_harmonic_oscillator() {
        let err = |dt: f64| {
            let mut x = Vector2::new(1.0, 0.0);
            let n = (1.0 / dt).round() as usize;
            for _ in 0..n {
                rk4_step_mut(&Oscillator, &mut x, &SVector::<f64, 1>::zeros(), dt);
            }
            (x[0] - 1.0f64.cos()).abs()
        };
        let ratio = err(0.02) / err(0.01);
        assert!((ratio - 16.0).abs() < 1.0, "ratio {ratio}");
    }
}
