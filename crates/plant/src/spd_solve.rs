//! Solving M q̈ = rhs for the 5×5 symmetric positive definite mass matrix
//! of the 3D model: a plain Cholesky factorization on stack arrays, several
//! times faster than nalgebra's generic one at this size (it is the hot
//! spot of the simulator).

use nalgebra::{SMatrix, SVector};

/// Solves `m x = rhs` for symmetric positive definite `m`; `None` if `m` is
/// not positive definite (or not finite).
#[inline]
#[allow(clippy::needless_range_loop)] // index loops read like the textbook factorization
pub fn solve_spd5(m: &SMatrix<f64, 5, 5>, rhs: &SVector<f64, 5>) -> Option<SVector<f64, 5>> {
    let mut l = [[0.0f64; 5]; 5];
    for j in 0..5 {
        let mut d = m[(j, j)];
        for k in 0..j {
            d -= l[j][k] * l[j][k];
        }
        if !(d > 0.0 && d.is_finite()) {
            return None;
        }
        let djj = d.sqrt();
        l[j][j] = djj;
        let inv = 1.0 / djj;
        for i in (j + 1)..5 {
            let mut s = m[(i, j)];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            l[i][j] = s * inv;
        }
    }
    let mut y = [0.0f64; 5];
    for i in 0..5 {
        let mut s = rhs[i];
        for k in 0..i {
            s -= l[i][k] * y[k];
        }
        y[i] = s / l[i][i];
    }
    let mut x = [0.0f64; 5];
    for i in (0..5).rev() {
        let mut s = y[i];
        for k in (i + 1)..5 {
            s -= l[k][i] * x[k];
        }
        x[i] = s / l[i][i];
    }
    Some(SVector::<f64, 5>::from_column_slice(&x))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agrees_with_nalgebra_and_refuses_indefinite() {
        let a = SMatrix::<f64, 5, 5>::from_fn(|i, j| ((i * 7 + j * 3) % 11) as f64 - 5.0);
        let m = a * a.transpose() + SMatrix::<f64, 5, 5>::identity();
        let rhs = SVector::<f64, 5>::new(1.0, -2.0, 3.0, 0.5, -1.5);
        let ours = solve_spd5(&m, &rhs).unwrap();
        let reference = m.cholesky().unwrap().solve(&rhs);
        assert!((ours - reference).norm() < 1e-10 * reference.norm());
        let mut bad = m;
        bad[(2, 2)] = -1.0;
        assert!(solve_spd5(&bad, &rhs).is_none());
    }
}
