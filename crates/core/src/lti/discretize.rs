//! Zero-order-hold discretization of a continuous state-space model, and the
//! matrix exponential it rests on.
//!
//! With the input held constant over each sample of length `dt`,
//! `x[k+1] = A_d x[k] + B_d u[k]` with
//!
//! ```text
//! exp([[A, B], [0, 0]] · dt) = [[A_d, B_d], [0, I]],
//! A_d = e^{A dt},   B_d = ∫₀^dt e^{A s} ds · B.
//! ```
//!
//! The exponential is computed by scaling and squaring with diagonal Padé
//! approximants of degree 3, 5, 7, 9 or 13, the degree and the number of
//! squarings chosen from the 1-norm so that the backward error is below the
//! unit round-off (Higham, "The scaling and squaring method for the matrix
//! exponential revisited", *SIAM J. Matrix Anal. Appl.* 26(4), 2005,
//! algorithm 2.3). This is the algorithm of scipy's `expm` and MATLAB's
//! `expm`, and hence of `scipy.signal.cont2discrete(..., method='zoh')`.

use nalgebra::DMatrix;

/// Why a model could not be discretized.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DiscretizeError {
    /// `A` is not square, or empty.
    #[error("matrix A must be square and non-empty, got {rows}x{cols}")]
    NotSquare {
        /// Rows of `A`.
        rows: usize,
        /// Columns of `A`.
        cols: usize,
    },
    /// `B` does not have as many rows as `A`.
    #[error("matrix B has {found} rows, expected {expected} (the order of A)")]
    DimensionMismatch {
        /// The order of `A`.
        expected: usize,
        /// The rows of `B`.
        found: usize,
    },
    /// The sample time is not finite and positive.
    #[error("sample time dt = {dt_s} s must be finite and positive")]
    InvalidStep {
        /// The sample time handed in, s.
        dt_s: f64,
    },
    /// A matrix holds a NaN or an infinity.
    #[error("matrix {matrix} has a non-finite entry")]
    NonFinite {
        /// `"A"` or `"B"`.
        matrix: &'static str,
    },
    /// The Padé denominator was singular or the result overflowed (the
    /// exponent's norm is too large for `f64`).
    #[error("matrix exponential of [[A, B], [0, 0]] dt failed: {reason}")]
    Exponential {
        /// What went wrong.
        reason: &'static str,
    },
}

/// Discretizes `ẋ = A x + B u` with a zero-order hold on the input.
///
/// * `a`: n×n state matrix, 1/s.
/// * `b`: n×m input matrix, state units per input unit per second.
/// * `dt_s`: sample time, s.
///
/// Returns `(A_d, B_d)`: n×n (dimensionless) and n×m (state units per input
/// unit).
pub fn zoh(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    dt_s: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>), DiscretizeError> {
    let n = a.nrows();
    if n == 0 || a.ncols() != n {
        return Err(DiscretizeError::NotSquare {
            rows: a.nrows(),
            cols: a.ncols(),
        });
    }
    if b.nrows() != n {
        return Err(DiscretizeError::DimensionMismatch {
            expected: n,
            found: b.nrows(),
        });
    }
    if !(dt_s.is_finite() && dt_s > 0.0) {
        return Err(DiscretizeError::InvalidStep { dt_s });
    }
    if a.iter().any(|v| !v.is_finite()) {
        return Err(DiscretizeError::NonFinite { matrix: "A" });
    }
    if b.iter().any(|v| !v.is_finite()) {
        return Err(DiscretizeError::NonFinite { matrix: "B" });
    }
    let m = b.ncols();
    let mut aug = DMatrix::<f64>::zeros(n + m, n + m);
    aug.view_mut((0, 0), (n, n)).copy_from(&(a * dt_s));
    aug.view_mut((0, n), (n, m)).copy_from(&(b * dt_s));
    let e = expm(&aug)?;
    let ad = e.view((0, 0), (n, n)).into_owned();
    let bd = e.view((0, n), (n, m)).into_owned();
    Ok((ad, bd))
}

/// Padé coefficients `b_0 … b_m` of degree 3, 5, 7, 9 (Higham 2005, table 2.3
/// and eq. 2.4 ff.).
const PADE_3: [f64; 4] = [120.0, 60.0, 12.0, 1.0];
const PADE_5: [f64; 6] = [30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0];
const PADE_7: [f64; 8] = [
    17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0, 1512.0, 56.0, 1.0,
];
const PADE_9: [f64; 10] = [
    17643225600.0,
    8821612800.0,
    2075673600.0,
    302702400.0,
    30270240.0,
    2162160.0,
    110880.0,
    3960.0,
    90.0,
    1.0,
];
const PADE_13: [f64; 14] = [
    64764752532480000.0,
    32382376266240000.0,
    7771770303897600.0,
    1187353796428800.0,
    129060195264000.0,
    10559470521600.0,
    670442572800.0,
    33522128640.0,
    1323241920.0,
    40840800.0,
    960960.0,
    16380.0,
    182.0,
    1.0,
];

/// `θ_m`: the largest 1-norm for which the degree-m approximant meets the
/// unit round-off (Higham 2005, table 2.3).
const THETA_3: f64 = 1.495585217958292e-2;
const THETA_5: f64 = 2.539_398_330_063_23e-1;
const THETA_7: f64 = 9.504178996162932e-1;
const THETA_9: f64 = 2.097847961257068e0;
const THETA_13: f64 = 5.371920351148152e0;

fn norm1(m: &DMatrix<f64>) -> f64 {
    m.column_iter()
        .map(|c| c.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// The matrix exponential `e^M` of a square matrix, by scaling and squaring
/// with Padé approximants (Higham 2005). `m` is dimensionless (a rate matrix
/// times a time).
pub fn expm(m: &DMatrix<f64>) -> Result<DMatrix<f64>, DiscretizeError> {
    let n = m.nrows();
    if n == 0 || m.ncols() != n {
        return Err(DiscretizeError::NotSquare {
            rows: m.nrows(),
            cols: m.ncols(),
        });
    }
    if m.iter().any(|v| !v.is_finite()) {
        return Err(DiscretizeError::NonFinite { matrix: "A" });
    }
    let ident = DMatrix::<f64>::identity(n, n);
    let norm = norm1(m);
    let a2 = m * m;
    let (u, v, squarings) = if norm <= THETA_9 {
        let coeffs: &[f64] = if norm <= THETA_3 {
            &PADE_3
        } else if norm <= THETA_5 {
            &PADE_5
        } else if norm <= THETA_7 {
            &PADE_7
        } else {
            &PADE_9
        };
        // U = M Σ b_{2k+1} M^{2k},  V = Σ b_{2k} M^{2k}.
        let mut odd = &ident * coeffs[1];
        let mut even = &ident * coeffs[0];
        let mut power = ident.clone();
        for pair in coeffs[2..].chunks(2) {
            power = &power * &a2;
            even += &power * pair[0];
            if let Some(c) = pair.get(1) {
                odd += &power * *c;
            }
        }
        (m * odd, even, 0_i32)
    } else {
        let s = (norm / THETA_13).log2().ceil().max(0.0);
        if s > 1000.0 {
            return Err(DiscretizeError::Exponential {
                reason: "norm too large",
            });
        }
        let s = s as i32;
        let scale = 2f64.powi(-s);
        let a1 = m * scale;
        let a2 = &a2 * (scale * scale);
        let a4 = &a2 * &a2;
        let a6 = &a4 * &a2;
        let b = &PADE_13;
        let inner_u = &a6 * b[13] + &a4 * b[11] + &a2 * b[9];
        let u = &a1 * (&a6 * inner_u + &a6 * b[7] + &a4 * b[5] + &a2 * b[3] + &ident * b[1]);
        let inner_v = &a6 * b[12] + &a4 * b[10] + &a2 * b[8];
        let v = &a6 * inner_v + &a6 * b[6] + &a4 * b[4] + &a2 * b[2] + &ident * b[0];
        (u, v, s)
    };
    // r = (V − U)⁻¹ (V + U).
    let mut r = &v + &u;
    let denominator = v - u;
    if !denominator.lu().solve_mut(&mut r) {
        return Err(DiscretizeError::Exponential {
            reason: "singular Pade denominator",
        });
    }
    for _ in 0..squarings {
        r = &r * &r;
    }
    if r.iter().any(|v| !v.is_finite()) {
        return Err(DiscretizeError::Exponential { reason: "overflow" });
    }
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rel(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
        (a - b).norm() / b.norm()
    }

    #[test]
    fn double_integrator_closed_form() {
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        for dt in [1e-4, 0.005, 0.1, 1.0, 37.0] {
            let (ad, bd) = zoh(&a, &b, dt).unwrap();
            let ad_exact = DMatrix::from_row_slice(2, 2, &[1.0, dt, 0.0, 1.0]);
            let bd_exact = DMatrix::from_row_slice(2, 1, &[dt * dt / 2.0, dt]);
            assert!(
                rel(&ad, &ad_exact) < 1e-15,
                "dt {dt}: {}",
                rel(&ad, &ad_exact)
            );
            assert!(
                rel(&bd, &bd_exact) < 1e-15,
                "dt {dt}: {}",
                rel(&bd, &bd_exact)
            );
        }
    }

    #[test]
    fn harmonic_oscillator_closed_form() {
        for omega in [0.3, 2.0, 25.0] {
            let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -omega * omega, 0.0]);
            let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
            for dt in [1e-3, 0.005, 0.1, 1.0, 10.0] {
                let (ad, bd) = zoh(&a, &b, dt).unwrap();
                let (s, c) = (omega * dt).sin_cos();
                let ad_exact = DMatrix::from_row_slice(2, 2, &[c, s / omega, -omega * s, c]);
                // 1 − cos x = 2 sin²(x/2), without cancellation.
                let one_minus_cos = 2.0 * (0.5 * omega * dt).sin().powi(2);
                let bd_exact =
                    DMatrix::from_row_slice(2, 1, &[one_minus_cos / (omega * omega), s / omega]);
                // The conditioning of e^{A dt} grows with ‖A dt‖₁; allow for it.
                let tol = 4e-15 * (1.0 + omega.max(1.0).powi(2) * dt);
                assert!(
                    rel(&ad, &ad_exact) < tol,
                    "w {omega} dt {dt}: {}",
                    rel(&ad, &ad_exact)
                );
                assert!(
                    rel(&bd, &bd_exact) < tol,
                    "w {omega} dt {dt}: {}",
                    rel(&bd, &bd_exact)
                );
            }
        }
    }

    #[test]
    fn exponential_of_diagonal_and_every_pade_degree() {
        for x in [1e-3, 0.1, 0.5, 1.5, 4.0, 30.0, -30.0] {
            let m = DMatrix::from_row_slice(2, 2, &[x, 0.0, 0.0, -0.5 * x]);
            let e = expm(&m).unwrap();
            assert!(
                (e[(0, 0)] / x.exp() - 1.0).abs() < 1e-14 * (1.0 + x.abs()),
                "x {x}"
            );
            assert!((e[(1, 1)] / (-0.5 * x).exp() - 1.0).abs() < 1e-14 * (1.0 + x.abs()));
            assert_eq!(e[(0, 1)], 0.0);
        }
    }

    #[test]
    fn bad_inputs_are_refused() {
        let a = DMatrix::<f64>::zeros(2, 3);
        let b = DMatrix::<f64>::zeros(2, 1);
        assert!(matches!(
            zoh(&a, &b, 0.1),
            Err(DiscretizeError::NotSquare { .. })
        ));
        let a = DMatrix::<f64>::zeros(2, 2);
        let b3 = DMatrix::<f64>::zeros(3, 1);
        assert!(matches!(
            zoh(&a, &b3, 0.1),
            Err(DiscretizeError::DimensionMismatch {
                expected: 2,
                found: 3
            })
        ));
        assert!(matches!(
            zoh(&a, &b, 0.0),
            Err(DiscretizeError::InvalidStep { .. })
        ));
        assert!(matches!(
            zoh(&a, &b, f64::NAN),
            Err(DiscretizeError::InvalidStep { .. })
        ));
        let mut an = a.clone();
        an[(0, 1)] = f64::INFINITY;
        assert!(matches!(
            zoh(&an, &b, 0.1),
            Err(DiscretizeError::NonFinite { matrix: "A" })
        ));
    }
}
