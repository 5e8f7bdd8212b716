//! Bryson's rule (Eq. 4.4) with an output selection N (Eq. 4.2).

use nalgebra::DMatrix;
use thiserror::Error;

/// A weight that Bryson's rule cannot use.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum BrysonError {
    /// A maximum error or input is not positive and finite.
    #[error("{what} {index} is {value}: a maximum acceptable value must be positive and finite")]
    NotPositive {
        /// `"error"` or `"input"`.
        what: &'static str,
        /// Its index.
        index: usize,
        /// The value.
        value: f64,
    },
    /// The output selection does not fit the number of errors.
    #[error("the output selection N has {rows} rows, but {errors} maximum errors are given")]
    Mismatch {
        /// Rows of N.
        rows: usize,
        /// Number of maximum errors.
        errors: usize,
    },
}

/// `Q = Nᵀ Q' N` with `Q'_ii = 1/e_i,max²` and `R_jj = ρ/u_j,max²` (the cost of
/// Eq. 4.2 is x'Qx + u'ρRu: ρ is folded into the returned R).
///
/// * `selection`: N, one row per controlled output (outputs in the units of
///   `max_errors`), columns the states.
/// * `max_errors`: maximum acceptable |e_i| of each output.
/// * `max_inputs`: maximum acceptable |u_j| of each input.
pub fn bryson_weights(
    selection: &DMatrix<f64>,
    max_errors: &[f64],
    max_inputs: &[f64],
    rho: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>), BrysonError> {
    let check = |what, values: &[f64]| {
        values
            .iter()
            .enumerate()
            .find(|(_, v)| !(v.is_finite() && **v > 0.0))
            .map_or(Ok(()), |(index, v)| {
                Err(BrysonError::NotPositive {
                    what,
                    index,
                    value: *v,
                })
            })
    };
    check("error", max_errors)?;
    check("input", max_inputs)?;
    if !(rho.is_finite() && rho > 0.0) {
        return Err(BrysonError::NotPositive {
            what: "rho",
            index: 0,
            value: rho,
        });
    }
    if selection.nrows() != max_errors.len() {
        return Err(BrysonError::Mismatch {
            rows: selection.nrows(),
            errors: max_errors.len(),
        });
    }
    let q_out = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
        max_errors.len(),
        max_errors.iter().map(|e| 1.0 / (e * e)),
    ));
    let q = selection.transpose() * q_out * selection;
    let r = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
        max_inputs.len(),
        max_inputs.iter().map(|u| rho / (u * u)),
    ));
    Ok((q, r))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diagonal_weights_and_selection() {
        let n = DMatrix::from_row_slice(1, 2, &[0.0, 1.0]);
        let (q, r) = bryson_weights(&n, &[0.5], &[3.75, 2.0], 0.25).unwrap();
        assert_eq!(q, DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 0.0, 4.0]));
        assert!((r[(0, 0)] - 0.25 / 3.75f64.powi(2)).abs() < 1e-15);
        assert!((r[(1, 1)] - 0.0625).abs() < 1e-15);
        assert!(matches!(
            bryson_weights(&n, &[0.0], &[1.0], 1.0),
            Err(BrysonError::NotPositive { what: "error", .. })
        ));
        assert!(matches!(
            bryson_weights(&n, &[1.0, 2.0], &[1.0], 1.0),
            Err(BrysonError::Mismatch { .. })
        ));
    }
}
