//! The planner: the sparse QP of the module documentation, set up once in
//! clarabel and re-solved with new `q` (the reference) and `b` (the
//! estimate) on each plan. clarabel allocates while it solves, so a planner
//! belongs on its own thread (or, in simulation, on the simulated clock), not
//! in the 200 Hz loop.

use super::{
    MAX_HORIZON, MpcError, MpcModel, MpcSettings, PLANAR_STATES, Plan, PlanarState,
    ReferencePreview,
};
use crate::control::StateVector;
use crate::lti::discretize::zoh;
use crate::riccati::solve_dare;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT,
    SecondOrderConeT, SolverStatus, SupportedConeT, ZeroConeT,
};
use nalgebra::{DMatrix, SMatrix};

/// Planar states.
const NX: usize = 8;
/// Planar inputs (τx, τy).
const NU: usize = 2;
/// Indices of ψx, ψy and of ẋ, ẏ in the planar state.
const TILT: [usize; 2] = [2, 3];
const SPEED: [usize; 2] = [4, 5];
/// The exact (linear) penalty on a bound's slack, per unit of the slack
/// relative to the bound: large enough that the slack stays zero whenever
/// the bounds can be met.
const SLACK_LINEAR: f64 = 1e8;
/// The terminal set's speed bound is this fraction below the speed limit:
/// braking (leaning back) first speeds the ball up (the non-minimum-phase
/// zero), so a plan that ends at the limit could only cruise on.
const TERMINAL_SPEED_MARGIN: f64 = 0.05;
/// The quadratic penalty on a bound's relative slack.
const SLACK_QUADRATIC: f64 = 1e5;

/// The linear MPC of [`super`] for one model and one set of settings.
pub struct MpcPlanner {
    settings: MpcSettings,
    a_d: SMatrix<f64, NX, NX>,
    q_diag: [f64; NX],
    p_terminal: SMatrix<f64, NX, NX>,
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

impl MpcPlanner {
    /// Sets the QP up for `model` (continuous time, discretized with a
    /// zero-order hold at `settings.step_s`).
    pub fn new(model: &MpcModel, settings: &MpcSettings) -> Result<Self, MpcError> {
        settings.validate()?;
        if !(model.a.iter().all(|v| v.is_finite())
            && model.b_virtual.iter().all(|v| v.is_finite())
            && model.wheel_from_virtual.iter().all(|v| v.is_finite()))
        {
            return Err(MpcError::Model("non-finite entries"));
        }
        // The planar states must not depend on yaw (ψz, ψ̇z) nor on τz.
        let scale = model.a.abs().max().max(model.b_virtual.abs().max());
        for &i in &PLANAR_STATES {
            if model.a[(i, 4)].abs() > 1e-9 * scale
                || model.a[(i, 9)].abs() > 1e-9 * scale
                || model.b_virtual[(i, 2)].abs() > 1e-9 * scale
            {
                return Err(MpcError::Model("the planar states couple to yaw"));
            }
        }
        let a = DMatrix::from_fn(NX, NX, |i, j| model.a[(PLANAR_STATES[i], PLANAR_STATES[j])]);
        let b = DMatrix::from_fn(NX, NU, |i, j| model.b_virtual[(PLANAR_STATES[i], j)]);
        let (a_d, b_d) = zoh(&a, &b, settings.step_s)?;
        let w = &settings.weights;
        let inv2 = |e: f64| 1.0 / (e * e);
        let q_diag = [
            inv2(w.position_m),
            inv2(w.position_m),
            inv2(w.tilt_rad),
            inv2(w.tilt_rad),
            inv2(w.velocity_m_s),
            inv2(w.velocity_m_s),
            inv2(w.tilt_rate_rad_s),
            inv2(w.tilt_rate_rad_s),
        ];
        let r = inv2(w.torque_nm);
        let q_mat = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&q_diag));
        let r_mat = DMatrix::from_diagonal_element(NU, NU, r);
        let dare = solve_dare(&a_d, &b_d, &q_mat, &r_mat)?;
        let p_terminal =
            SMatrix::<f64, NX, NX>::from_fn(|i, j| 0.5 * (dare.p[(i, j)] + dare.p[(j, i)]));

        let n = settings.horizon_steps;
        // States, inputs, then the slacks of the tilt and speed bounds.
        let nz = (NX + NU + 2) * n;
        let xi = |k: usize| NX * (k - 1); // x_k, k = 1..=N
        let ui = |k: usize| NX * n + NU * k; // u_k, k = 0..N-1
        let ei = |c: usize, k: usize| (NX + NU) * n + c * n + (k - 1); // slack c of x_k
        let limits = [settings.tilt_limit_rad, settings.speed_limit_m_s];

        // Cost: ½ zᵀ P z + qᵀ z, P = blockdiag(Q, .., Q, P_N, R, .., R).
        let mut p_trip = Vec::new();
        for k in 1..n {
            for (j, &qj) in q_diag.iter().enumerate() {
                p_trip.push((xi(k) + j, xi(k) + j, qj));
            }
        }
        for i in 0..NX {
            for j in i..NX {
                p_trip.push((xi(n) + i, xi(n) + j, p_terminal[(i, j)]));
            }
        }
        for k in 0..n {
            for j in 0..NU {
                p_trip.push((ui(k) + j, ui(k) + j, r));
            }
        }
        for (c, lim) in limits.iter().enumerate() {
            for k in 1..=n {
                p_trip.push((ei(c, k), ei(c, k), 2.0 * SLACK_QUADRATIC / (lim * lim)));
            }
        }
        let p_csc = csc(nz, nz, p_trip);

        // Constraints A z + s = b, s in the cones, rows in this order:
        let m = &model.wheel_from_virtual;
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
        // The terminal set (zero cone): upright and still, ψ_N = 0 and
        // ψ̇_N = 0. With u = 0 the ball then rolls on at its speed, within
        // every bound, for ever: the shifted plan stays feasible, so the
        // bounds cannot trap a later plan (the non-minimum-phase zero would:
        // a ball at the speed limit that still leans forward has to speed up
        // further to lean back).
        for (o, &i) in [2usize, 3, 6, 7].iter().enumerate() {
            a_trip.push((row + o, xi(n) + i, 1.0));
        }
        row += 4;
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
        let torque_limit = settings.planned_torque_limit_nm();
        for v in &mut b_buf[dyn_rows..dyn_rows + torque_rows] {
            *v = torque_limit;
        }
        let soc0 = dyn_rows + torque_rows + 2 * n;
        for k in 0..n {
            b_buf[soc0 + 3 * k] = settings.tilt_limit_rad;
            b_buf[soc0 + 3 * (n + k)] = settings.speed_limit_m_s;
        }
        // The terminal set's speed: below the bound by a margin, from which
        // the ball can still be braked within the bound.
        b_buf[soc0 + 3 * (2 * n - 1)] = settings.speed_limit_m_s * (1.0 - TERMINAL_SPEED_MARGIN);
        let mut cones: Vec<SupportedConeT<f64>> =
            vec![ZeroConeT(dyn_rows), NonnegativeConeT(torque_rows + 2 * n)];
        cones.extend(std::iter::repeat_n(SecondOrderConeT(3), 2 * n));
        let mut q_buf = vec![0.0; nz];
        for (c, lim) in limits.iter().enumerate() {
            for k in 1..=n {
                q_buf[ei(c, k)] = SLACK_LINEAR / lim;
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
            settings: *settings,
            a_d: SMatrix::<f64, NX, NX>::from_fn(|i, j| a_d[(i, j)]),
            q_diag,
            p_terminal,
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

    /// The settings.
    pub fn settings(&self) -> &MpcSettings {
        &self.settings
    }

    /// The discretized planar state matrix A (at the step).
    pub fn a_discrete(&self) -> &SMatrix<f64, NX, NX> {
        &self.a_d
    }

    /// The terminal weight P (the DARE's solution).
    pub fn terminal_weight(&self) -> &SMatrix<f64, NX, NX> {
        &self.p_terminal
    }

    /// Plans from the estimate `x0` (10 states; yaw is ignored) at `t0_s`
    /// along `preview` (at least `horizon_steps` samples).
    pub fn solve(
        &mut self,
        t0_s: f64,
        x0: &StateVector,
        preview: &ReferencePreview,
    ) -> Result<Plan, MpcError> {
        let n = self.settings.horizon_steps;
        if preview.len < n {
            return Err(MpcError::PreviewTooShort {
                len: preview.len,
                horizon: n,
            });
        }
        if !t0_s.is_finite() {
            return Err(MpcError::NonFinite("time"));
        }
        let x0p: PlanarState = PLANAR_STATES.map(|i| x0[i]);
        if !x0p.iter().all(|v| v.is_finite()) {
            return Err(MpcError::NonFinite("estimate"));
        }
        if !(preview.position_m[..n]
            .iter()
            .flatten()
            .all(|v| v.is_finite())
            && preview.velocity_m_s[..n]
                .iter()
                .flatten()
                .all(|v| v.is_finite()))
        {
            return Err(MpcError::NonFinite("reference preview"));
        }
        // q = −W r_k for each state block (W = Q, or P at the end).
        for k in 1..=n {
            let p = preview.position_m[k - 1];
            let v = preview.velocity_m_s[k - 1];
            let r: PlanarState = [p[0], p[1], 0.0, 0.0, v[0], v[1], 0.0, 0.0];
            let off = NX * (k - 1);
            if k < n {
                for (j, (q, r)) in self.q_diag.iter().zip(r).enumerate() {
                    self.q_buf[off + j] = -q * r;
                }
            } else {
                let rv = SMatrix::<f64, NX, 1>::from_column_slice(&r);
                let g = self.p_terminal * rv;
                for j in 0..NX {
                    self.q_buf[off + j] = -g[j];
                }
            }
        }
        let ax0 = self.a_d * SMatrix::<f64, NX, 1>::from_column_slice(&x0p);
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
            other => return Err(MpcError::Solve(format!("{other:?}"))),
        }
        if !sol.x.iter().all(|v| v.is_finite()) {
            return Err(MpcError::NonFinite("solution"));
        }
        let mut plan = Plan {
            t0_s,
            step_s: self.settings.step_s,
            len: n,
            iterations: sol.iterations,
            ..Plan::default()
        };
        plan.states[0] = x0p;
        for k in 1..=n {
            plan.states[k].copy_from_slice(&sol.x[NX * (k - 1)..NX * k]);
        }
        for k in 0..n {
            let o = NX * n + NU * k;
            plan.inputs_nm[k] = [sol.x[o], sol.x[o + 1]];
        }
        debug_assert!(n <= MAX_HORIZON);
        Ok(plan)
    }
}
