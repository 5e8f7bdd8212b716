//! The second-order cone of dimension 3, K = {(t, x) : t ≥ ‖x‖, x ∈ ℝ²}, as
//! the interior-point method needs it: its Jordan algebra, the
//! Nesterov–Todd scaling of a primal-dual pair, and the step to its
//! boundary (Vandenberghe, "The CVXOPT linear and quadratic cone program
//! solvers", 2010, Sec. 4). The nonnegative orthant's counterparts are
//! one-liners in the solver.

use nalgebra::{Matrix3, Vector3};

/// ‖x‖ of v = (t, x): √(x₁² + x₂²), without `hypot`'s care for overflow
/// (a tenth of a solve's time; the iterates are far from 1e154).
pub(crate) fn radius(v: &Vector3<f64>) -> f64 {
    (v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// `t² − ‖x‖²` (positive inside the cone).
pub(crate) fn det(v: &Vector3<f64>) -> f64 {
    let r = radius(v);
    (v[0] - r) * (v[0] + r)
}

/// The Jordan product u ∘ v = (uᵀv, u₀ v₁ + v₀ u₁).
pub(crate) fn jordan(u: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(
        u.dot(v),
        u[0] * v[1] + v[0] * u[1],
        u[0] * v[2] + v[0] * u[2],
    )
}

/// x with v ∘ x = d (v inside the cone).
pub(crate) fn jordan_solve(v: &Vector3<f64>, d: &Vector3<f64>) -> Vector3<f64> {
    let x0 = (v[0] * d[0] - v[1] * d[1] - v[2] * d[2]) / det(v);
    Vector3::new(x0, (d[1] - x0 * v[1]) / v[0], (d[2] - x0 * v[2]) / v[0])
}

/// The identity e = (1, 0, 0).
pub(crate) fn identity() -> Vector3<f64> {
    Vector3::new(1.0, 0.0, 0.0)
}

/// The Nesterov–Todd scaling W of a pair (s, λ) inside the cone: the
/// symmetric W with W λ = W⁻¹ s (= v, the scaled point).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct NtScaling {
    /// w̄ (w̄ᵀ J w̄ = 1).
    w: Vector3<f64>,
    /// η = (det s / det λ)^¼.
    eta: f64,
}

impl Default for NtScaling {
    fn default() -> Self {
        Self {
            w: identity(),
            eta: 1.0,
        }
    }
}

impl NtScaling {
    /// The scaling of `s` and `lambda`, or `None` if either is not strictly
    /// inside the cone.
    pub fn new(s: &Vector3<f64>, lambda: &Vector3<f64>) -> Option<Self> {
        let (ds, dl) = (det(s), det(lambda));
        if !(ds > 0.0 && dl > 0.0 && s[0] > 0.0 && lambda[0] > 0.0) {
            return None;
        }
        let (ns, nl) = (ds.sqrt(), dl.sqrt());
        let sb = s / ns;
        let lb = lambda / nl;
        let gamma = (0.5 * (1.0 + sb.dot(&lb))).sqrt();
        let w = Vector3::new(sb[0] + lb[0], sb[1] - lb[1], sb[2] - lb[2]) / (2.0 * gamma);
        Some(Self {
            w,
            eta: (ns / nl).sqrt(),
        })
    }

    /// W x.
    pub fn apply(&self, x: &Vector3<f64>) -> Vector3<f64> {
        let w = &self.w;
        let w1x1 = w[1] * x[1] + w[2] * x[2];
        let c = x[0] + w1x1 / (1.0 + w[0]);
        self.eta * Vector3::new(w[0] * x[0] + w1x1, x[1] + c * w[1], x[2] + c * w[2])
    }

    /// W⁻¹ x.
    pub fn apply_inverse(&self, x: &Vector3<f64>) -> Vector3<f64> {
        let w = &self.w;
        let w1x1 = w[1] * x[1] + w[2] * x[2];
        let c = -x[0] + w1x1 / (1.0 + w[0]);
        Vector3::new(w[0] * x[0] - w1x1, x[1] + c * w[1], x[2] + c * w[2]) / self.eta
    }

    /// W⁻² = η⁻² (2 J w̄ w̄ᵀ J − J).
    pub fn inverse_squared(&self) -> Matrix3<f64> {
        let jw = Vector3::new(self.w[0], -self.w[1], -self.w[2]);
        let mut m = 2.0 * jw * jw.transpose();
        m[(0, 0)] -= 1.0;
        m[(1, 1)] += 1.0;
        m[(2, 2)] += 1.0;
        m / (self.eta * self.eta)
    }
}

/// The least of `alpha` and [`max_step`]: `alpha` itself, without solving
/// for the boundary, when x + α d is inside the cone by more than rounding.
pub(crate) fn max_step_within(x: &Vector3<f64>, d: &Vector3<f64>, alpha: f64) -> f64 {
    if alpha.is_finite() {
        let y = x + alpha * d;
        let r2 = y[1] * y[1] + y[2] * y[2];
        if y[0] > 0.0 && y[0] * y[0] > r2 * (1.0 + 1e-12) {
            return alpha;
        }
    }
    max_step(x, d).min(alpha)
}

/// The largest α ≥ 0 with x + α d in the cone (x inside it), or
/// `f64::INFINITY` if every α is.
pub(crate) fn max_step(x: &Vector3<f64>, d: &Vector3<f64>) -> f64 {
    let dn = radius(d);
    if d[0] >= dn {
        return f64::INFINITY;
    }
    // q(α) = det(x + α d) = a α² + 2 b α + c, c > 0; the first positive root.
    let a = d[0] * d[0] - d[1] * d[1] - d[2] * d[2];
    let b = x[0] * d[0] - x[1] * d[1] - x[2] * d[2];
    let c = det(x).max(0.0);
    let disc = b * b - a * c;
    let mut alpha = f64::INFINITY;
    if a.abs() <= 1e-300 {
        if b < 0.0 {
            alpha = -c / (2.0 * b);
        }
    } else if disc >= 0.0 {
        let sq = disc.sqrt();
        // The roots (−b ± √disc)/a, computed without cancellation.
        let t = -(b + b.signum() * sq);
        for r in [t / a, if t != 0.0 { c / t } else { f64::INFINITY }] {
            if r > 0.0 && r < alpha {
                alpha = r;
            }
        }
    }
    // x₀ + α d₀ must stay positive too (the root could be on −K's side).
    if d[0] < 0.0 {
        alpha = alpha.min(-x[0] / d[0]);
    }
    alpha
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scaling_maps_lambda_and_s_to_one_point() {
        let s = Vector3::new(2.0, 0.7, -1.1);
        let l = Vector3::new(0.5, -0.2, 0.3);
        let Some(w) = NtScaling::new(&s, &l) else {
            panic!("inside");
        };
        let v1 = w.apply(&l);
        let v2 = w.apply_inverse(&s);
        assert!((v1 - v2).amax() < 1e-12, "{v1} {v2}");
        let back = w.apply_inverse(&w.apply(&s));
        assert!((back - s).amax() < 1e-12);
        // W⁻² against W⁻¹ applied twice.
        let x = Vector3::new(0.3, 1.0, -2.0);
        let m = w.inverse_squared() * x;
        let m2 = w.apply_inverse(&w.apply_inverse(&x));
        assert!((m - m2).amax() < 1e-12, "{m} {m2}");
    }

    #[test]
    fn jordan_solve_inverts_the_product() {
        let v = Vector3::new(1.5, 0.3, -0.4);
        let d = Vector3::new(0.2, -1.0, 0.7);
        let x = jordan_solve(&v, &d);
        assert!((jordan(&v, &x) - d).amax() < 1e-12);
    }

    /// Directions from (1, 0.2, 0.1) that leave the cone.
    fn leaving() -> [Vector3<f64>; 4] {
        [
            Vector3::new(0.0, 1.0, 0.0),
            Vector3::new(-1.0, 0.0, 0.3),
            Vector3::new(-2.0, 0.1, 0.1),
            Vector3::new(0.5, 3.0, -1.0),
        ]
    }

    #[test]
    fn the_step_stops_on_the_boundary() {
        let x = Vector3::new(1.0, 0.2, 0.1);
        for d in leaving() {
            let a = max_step(&x, &d);
            assert!(a.is_finite() && a > 0.0, "{d}: {a}");
            let y = x + a * d;
            assert!(det(&y).abs() < 1e-9 && y[0] >= -1e-12, "{d}: {y}");
            assert!(det(&(x + 0.999 * a * d)) > 0.0);
        }
        assert!(max_step(&x, &Vector3::new(1.0, 0.5, 0.0)).is_infinite());
    }

    #[test]
    fn the_step_within_a_bound_is_the_step_or_the_bound() {
        let x = Vector3::new(1.0, 0.2, 0.1);
        // And one that stays inside.
        for d in leaving().into_iter().chain([Vector3::new(1.0, 0.5, 0.0)]) {
            let full = max_step(&x, &d);
            for bound in [f64::INFINITY, 10.0, 1.0, 0.5, 0.1, 1e-3] {
                let a = max_step_within(&x, &d, bound);
                assert_eq!(a, full.min(bound), "{d}, bound {bound}");
            }
        }
    }
}
