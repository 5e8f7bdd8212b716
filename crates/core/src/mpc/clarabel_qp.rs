//! The QP in clarabel (the reference solver, `solver = "clarabel"`): sparse
//! (states, inputs and slacks are all decision variables), set up once and
//! re-solved with new `q` (the reference) and `b` (the estimate) on each
//! plan. clarabel allocates while it solves.

use super::qp::{MpcQp, NU, NX, SPEED, TERMINAL, TILT};
use super::{MpcError, MpcSettings, Plan, PlanarState, ReferencePreview};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT,
    SecondOrderConeT, SolverStatus, SupportedConeT, ZeroConeT,
};
use nalgebra::SMatrix;

/// clarabel set up with the QP.
pub(crate) struct ClarabelQp {
    solver: DefaultSolver<f64>,
    /// The linear cost term, updated per solve.
    q_buf: Vec<f64>,
    /// The constraints' right-hand side, updated per solve.
    b_buf: Vec<f64>,
}

/// Builds an upper-triangular CSC matrix from (row, col, value) triplets
/// (any order, at most one per entry).
fn csc(rows: usize, cols: usize, mut t: Vec<(usize, usize, f64)>) -> CscMatrix<f64> {
    t.sort_by_key(|e| (e.1, e.0));
    let mut colptr = vec![0usize; cols + 1];
    let mut rowval = Vec::with_capacity(t.len());
    let mut nzval = Vec::with_capacity(t.len());
    for &(r, c, v) in &t {
        colptr[c + 1] += 1;
        rowval.push(r);
        nzval.push(v);
    }
    for c in 0..cols {
        colptr[c + 1] += colptr[c];
    }
    CscMatrix::new(rows, cols, colptr, rowval, nzval)
}

impl ClarabelQp {
    /// Sets `qp` up in clarabel.
    pub fn new(qp: &MpcQp, settings: &MpcSettings) -> Result<Self, MpcError> {
        let n = qp.n;
        let (a_d, b_d) = (&qp.a_d, &qp.b_d);
        // States, inputs, then the slacks of the tilt and speed bounds.
        let nz = (NX + NU + 2) * n;
        let xi = |k: usize| NX * (k - 1); // x_k, k = 1..=N
        let ui = |k: usize| NX * n + NU * k; // u_k, k = 0..N-1
        let ei = |c: usize, k: usize| (NX + NU) * n + c * n + (k - 1); // slack c of x_k

        // Cost: ½ zᵀ P z + qᵀ z, P = blockdiag(Q, .., Q, P_N, R, .., R).
        let mut p_trip = Vec::new();
        for k in 1..n {
            for (j, &qj) in qp.q_diag.iter().enumerate() {
                p_trip.push((xi(k) + j, xi(k) + j, qj));
            }
        }
        for i in 0..NX {
            for j in i..NX {
                p_trip.push((xi(n) + i, xi(n) + j, qp.p_terminal[(i, j)]));
            }
        }
        for k in 0..n {
            for j in 0..NU {
                p_trip.push((ui(k) + j, ui(k) + j, qp.r));
            }
        }
        for c in 0..2 {
            for k in 1..=n {
                p_trip.push((ei(c, k), ei(c, k), qp.slack_quadratic[c]));
            }
        }
        let p_csc = csc(nz, nz, p_trip);

        // Constraints A z + s = b, s in the cones, rows in this order:
        let m = &qp.wheel_from_planar;
        let mut a_trip = Vec::new();
        let mut row = 0usize;
        // 1. Dynamics (zero cone): x_{k+1} − A x_k − B u_k = (A x₀ for k = 0).
        for k in 0..n {
            for i in 0..NX {
                a_trip.push((row + i, xi(k + 1) + i, 1.0));
                if k > 0 {
                    for j in 0..NX {
                        if a_d[(i, j)] != 0.0 {
                            a_trip.push((row + i, xi(k) + j, -a_d[(i, j)]));
                        }
                    }
                }
                for j in 0..NU {
                    if b_d[(i, j)] != 0.0 {
                        a_trip.push((row + i, ui(k) + j, -b_d[(i, j)]));
                    }
                }
            }
            row += NX;
        }
        // The terminal set (zero cone): upright and still, ψ_N = 0 and ψ̇_N = 0.
        for (o, &i) in TERMINAL.iter().enumerate() {
            a_trip.push((row + o, xi(n) + i, 1.0));
        }
        row += TERMINAL.len();
        let dyn_rows = row;
        // 2. Wheel torques (nonnegative cone): ±(M_i1 τx + M_i2 τy) ≤ limit.
        for k in 0..n {
            for i in 0..3 {
                for (sign, r) in [(1.0, row), (-1.0, row + 1)] {
                    for j in 0..NU {
                        if m[(i, j)] != 0.0 {
                            a_trip.push((r, ui(k) + j, sign * m[(i, j)]));
                        }
                    }
                }
                row += 2;
            }
        }
        let torque_rows = row - dyn_rows;
        // 3. The slacks are not negative (nonnegative cone): s = ε.
        for c in 0..2 {
            for k in 1..=n {
                a_trip.push((row, ei(c, k), -1.0));
                row += 1;
            }
        }
        // 4. Tilt and 5. speed (second-order cones of dimension 3):
        //    s = (limit + ε_k, x_k[i], x_k[j]), so A = (−e_ε, −e_i, −e_j).
        for (c, pair) in [TILT, SPEED].iter().enumerate() {
            for k in 1..=n {
                a_trip.push((row, ei(c, k), -1.0));
                for (o, &i) in pair.iter().enumerate() {
                    a_trip.push((row + 1 + o, xi(k) + i, -1.0));
                }
                row += 3;
            }
        }
        let rows = row;
        let a_csc = csc(rows, nz, a_trip);

        let mut b_buf = vec![0.0; rows];
        for v in &mut b_buf[dyn_rows..dyn_rows + torque_rows] {
            *v = qp.torque_limit_nm;
        }
        let soc0 = dyn_rows + torque_rows + 2 * n;
        for k in 1..=n {
            b_buf[soc0 + 3 * (k - 1)] = qp.tilt_limit_rad;
            b_buf[soc0 + 3 * (n + k - 1)] = qp.speed_bound_m_s(k);
        }
        let mut cones: Vec<SupportedConeT<f64>> =
            vec![ZeroConeT(dyn_rows), NonnegativeConeT(torque_rows + 2 * n)];
        cones.extend(std::iter::repeat_n(SecondOrderConeT(3), 2 * n));
        let mut q_buf = vec![0.0; nz];
        for c in 0..2 {
            for k in 1..=n {
                q_buf[ei(c, k)] = qp.slack_linear[c];
            }
        }
        let solver = DefaultSolver::new(
            &p_csc,
            &q_buf,
            &a_csc,
            &b_buf,
            &cones,
            Self::solver_settings(settings)?,
        )
        .map_err(|e| MpcError::Setup(e.to_string()))?;
        Ok(Self {
            solver,
            q_buf,
            b_buf,
        })
    }

    fn solver_settings(s: &MpcSettings) -> Result<DefaultSettings<f64>, MpcError> {
        DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(s.max_iterations)
            .time_limit(s.time_limit_s)
            .tol_gap_abs(s.tolerance)
            .tol_gap_rel(s.tolerance)
            .tol_feas(s.tolerance)
            // Data updates (q and b per solve) need the problem as given.
            .presolve_enable(false)
            .input_sparse_dropzeros(false)
            .build()
            .map_err(|e| MpcError::Setup(e.to_string()))
    }

    /// Solves from the planar estimate `x0` along `preview` (checked by the
    /// caller) into `plan`'s states x₁..x_N, inputs and iterations.
    pub fn solve(
        &mut self,
        qp: &MpcQp,
        x0: &PlanarState,
        preview: &ReferencePreview,
        plan: &mut Plan,
    ) -> Result<(), MpcError> {
        let n = qp.n;
        // q = −W r_k for each state block (W = Q, or P at the end).
        for k in 1..=n {
            let g = qp.state_linear_cost(preview, k);
            self.q_buf[NX * (k - 1)..NX * k].copy_from_slice(g.as_slice());
        }
        let ax0 = qp.a_d * SMatrix::<f64, NX, 1>::from_column_slice(x0);
        self.b_buf[..NX].copy_from_slice(ax0.as_slice());
        self.solver
            .update_q(&self.q_buf)
            .map_err(|e| MpcError::Setup(e.to_string()))?;
        self.solver
            .update_b(&self.b_buf)
            .map_err(|e| MpcError::Setup(e.to_string()))?;
        self.solver.solve();
        let sol = &self.solver.solution;
        match sol.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {}
            SolverStatus::MaxIterations | SolverStatus::MaxTime => {
                return Err(MpcError::Capped {
                    iterations: sol.iterations,
                });
            }
            other => return Err(MpcError::Solve(format!("{other:?}"))),
        }
        if !sol.x.iter().all(|v| v.is_finite()) {
            return Err(MpcError::NonFinite("solution"));
        }
        plan.iterations = sol.iterations;
        for k in 1..=n {
            plan.states[k].copy_from_slice(&sol.x[NX * (k - 1)..NX * k]);
        }
        for k in 0..n {
            let o = NX * n + NU * k;
            plan.inputs_nm[k] = [sol.x[o], sol.x[o + 1]];
        }
        Ok(())
    }
}
