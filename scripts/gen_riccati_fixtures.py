#!/usr/bin/env python3
"""Generate the Riccati fixtures of crates/core/tests/riccati.rs with scipy.

Writes, with a fixed seed (the output is reproducible for a given scipy/numpy):

* crates/core/tests/fixtures/riccati_random.json: random stabilizable and
  detectable systems of 1 to 12 states, for the CARE and the DARE, including
  ill-conditioned ones (eigenvalues near the imaginary axis or the unit circle,
  lightly damped modes, expensive control, large norm ratios, rank-deficient
  Q, integrators);
* crates/core/tests/fixtures/riccati_robot.json: the 10-state ball-balancing
  robot (the "thesis" and the "physical" mass matrices) with Bryson weights,
  continuous and discretized by zero-order hold at dt = 0.005 s;
* crates/core/tests/fixtures/riccati_carex.json: examples of the CAREX
  collection (Benner, Laub & Mehrmann, TU Chemnitz SPC 95_22, 1995; Abels &
  Benner, SLICOT Working Note 1999-14, 1999; data as in SLICOT's BB01AD),
  ill-conditioned and near-marginal parameter choices among them, with the
  stabilizing solution of the float64 data computed by Newton steps entirely
  in 80-digit arithmetic from the published closed form where there is one.

Each case holds A, B, Q, R (row-major nested lists), the kind ("care" or
"dare"), scipy's P (`solve_continuous_are` / `solve_discrete_are`) and a
reference P refined from scipy's by Newton steps whose residuals are evaluated
with mpmath at 50 significant digits (the linear solves in float64), with the
estimated relative error of scipy's P against it (the CAREX reference is
computed as described above instead).

Usage: python3 scripts/gen_riccati_fixtures.py [carex]   (all three files, or
with `carex` only the CAREX one; needs numpy, scipy, mpmath;
`pip install scipy numpy mpmath`). CI does not run it: the fixtures are
committed.
"""

import json
import math
import os
import sys

import mpmath
import numpy as np
import scipy
import scipy.linalg as sla
import scipy.signal as ssig

SEED = 20240613
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT_DIR = os.path.join(ROOT, "crates", "core", "tests", "fixtures")
mpmath.mp.dps = 50
MAX_SCIPY_ERROR = 1e-9


# ---------------------------------------------------------------------------
# Reference solutions: Newton refinement with residuals in extended precision.
# ---------------------------------------------------------------------------


def to_mp(x):
    return mpmath.matrix([[mpmath.mpf(float(v)) for v in row] for row in np.atleast_2d(x)])


def mp_to_np(x):
    return np.array([[float(x[i, j]) for j in range(x.cols)] for i in range(x.rows)])


def mp_sym(x):
    return (x + x.T) / 2


def mp_fro(x):
    return mpmath.sqrt(sum(x[i, j] ** 2 for i in range(x.rows) for j in range(x.cols)))


def care_residual_mp(a, b, q, r, p):
    g = b * mpmath.inverse(r) * b.T
    res = a.T * p + p * a - p * g * p + q
    scale = 2 * mp_fro(a.T * p) + mp_fro(p * g * p) + mp_fro(q)
    return mp_sym(res), res, scale, a - g * p


def dare_residual_mp(a, b, q, r, p):
    s = r + b.T * p * b
    k = mpmath.inverse(s) * (b.T * p * a)
    coupling = (a.T * p * b) * k
    res = a.T * p * a - p - coupling + q
    scale = mp_fro(a.T * p * a) + mp_fro(p) + mp_fro(coupling) + mp_fro(q)
    return mp_sym(res), res, scale, a - b * k


def reference(kind, a, b, q, r, p0, steps=8):
    """Newton-refined P (mpmath matrix) and its relative residual."""
    am, bm, qm, rm = to_mp(a), to_mp(b), to_mp(q), to_mp(r)
    p = to_mp(p0)
    p = mp_sym(p)
    resid = care_residual_mp if kind == "care" else dare_residual_mp
    for _ in range(steps):
        res, _, scale, ac = resid(am, bm, qm, rm, p)
        acf = mp_to_np(ac)
        resf = mp_to_np(res)
        if kind == "care":
            # ac' D + D ac = -res
            d = sla.solve_continuous_lyapunov(acf.T, -resf)
        else:
            # ac' D ac - D = -res  <=>  D = ac' D ac + res
            d = sla.solve_discrete_lyapunov(acf.T, resf)
        d = (d + d.T) / 2
        p = mp_sym(p + to_mp(d))
    res, _, scale, _ = resid(am, bm, qm, rm, p)
    return p, float(mp_fro(res) / scale)


# ---------------------------------------------------------------------------
# Random systems.
# ---------------------------------------------------------------------------


def with_eigenvalues(rng, eigs, cond=3.0):
    """A real matrix V D V^-1 with the given eigenvalues (conjugate pairs as
    complex numbers with positive imaginary part stand for both)."""
    blocks = []
    for z in eigs:
        if isinstance(z, complex) and z.imag != 0.0:
            blocks.append(np.array([[z.real, z.imag], [-z.imag, z.real]]))
        else:
            blocks.append(np.array([[float(np.real(z))]]))
    d = sla.block_diag(*blocks)
    n = d.shape[0]
    u, _ = np.linalg.qr(rng.standard_normal((n, n)))
    w, _ = np.linalg.qr(rng.standard_normal((n, n)))
    s = np.exp(np.linspace(0.0, math.log(cond), n))
    v = u @ np.diag(s) @ w.T
    return v @ d @ np.linalg.inv(v)


def random_spd(rng, m, spread=1.0):
    l = rng.standard_normal((m, m))
    return l @ l.T / m + spread * np.eye(m)


def random_psd(rng, n, rank):
    c = rng.standard_normal((rank, n))
    return c.T @ c


def sym(x):
    return (x + x.T) / 2


def continuous_cases(rng):
    cases = []
    # Generic systems of every size.
    for n in [1, 2, 3, 4, 5, 6, 8, 10, 12]:
        m = int(rng.integers(1, min(n, 4) + 1))
        a = rng.standard_normal((n, n))
        b = rng.standard_normal((n, m))
        q = random_psd(rng, n, int(rng.integers(1, n + 1))) + 1e-3 * np.eye(n)
        r = random_spd(rng, m)
        cases.append((f"care_generic_n{n}_m{m}", a, b, sym(q), sym(r)))
    # Lightly damped or slightly unstable modes near the imaginary axis.
    for i, (n, eps) in enumerate([(4, 1e-3), (6, -1e-4), (8, 1e-5), (10, -1e-6)]):
        omegas = np.sort(rng.uniform(0.5, 20.0, n // 2))
        eigs = [complex(eps * w, w) for w in omegas]
        a = with_eigenvalues(rng, eigs)
        m = 1 + i % 3
        b = rng.standard_normal((n, m))
        q = random_psd(rng, n, n)
        r = random_spd(rng, m)
        cases.append((f"care_near_axis_n{n}_eps{eps:g}", a, b, sym(q), sym(r)))
    # Lightly damped plant and expensive control: closed-loop poles near the axis.
    for i, (n, zeta, rho) in enumerate([(4, 1e-2, 1e3), (6, 1e-3, 1e2), (8, 5e-3, 1e4)]):
        omegas = np.sort(rng.uniform(1.0, 10.0, n // 2))
        eigs = [complex(-zeta * w, w * math.sqrt(1 - zeta * zeta)) for w in omegas]
        a = with_eigenvalues(rng, eigs)
        m = 1 + i % 2
        b = rng.standard_normal((n, m))
        q = random_psd(rng, n, max(1, n // 2))
        r = rho * random_spd(rng, m)
        cases.append((f"care_expensive_control_n{n}", a, b, sym(q), sym(r)))
    # Large norm ratios: stiff A, badly scaled B, Q and R spanning decades.
    for i, n in enumerate([5, 7, 9, 12]):
        eigs = list(-np.logspace(-2, 2.5, n)) if i % 2 == 0 else list(np.logspace(-2, 2, n) * rng.choice([-1, 1], n))
        a = with_eigenvalues(rng, [float(e) for e in eigs], cond=10.0)
        m = 1 + (i + 1) % 3
        b = rng.standard_normal((n, m)) * np.logspace(-2, 1, n)[:, None]
        q = np.diag(np.logspace(-3, 3, n)[rng.permutation(n)])
        r = np.diag(np.logspace(-3, 2, m))
        cases.append((f"care_norm_ratio_n{n}_m{m}", a, b, sym(q), sym(r)))
    # Chains of integrators (eigenvalues exactly 0, Jordan blocks), rank-deficient Q.
    for n, m in [(6, 2), (12, 3)]:
        a = np.zeros((n, n))
        per = n // m
        b = np.zeros((n, m))
        for j in range(m):
            for k in range(per - 1):
                a[j * per + k, j * per + k + 1] = 1.0
            b[j * per + per - 1, j] = 1.0 + j
        a += 0.3 * rng.standard_normal((n, n)) * (rng.random((n, n)) < 0.15)
        c = np.zeros((m, n))
        for j in range(m):
            c[j, j * per] = 1.0
        q = c.T @ c
        r = np.eye(m) * 0.1
        cases.append((f"care_integrators_n{n}_m{m}", a, b, sym(q), sym(r)))
    # Rank-deficient Q on a generic unstable plant.
    n, m = 12, 3
    a = rng.standard_normal((n, n)) / math.sqrt(n)
    b = rng.standard_normal((n, m))
    q = random_psd(rng, n, 2)
    r = random_spd(rng, m)
    cases.append(("care_rank2_q_n12_m3", a, b, sym(q), sym(r)))
    return cases


def discrete_cases(rng):
    cases = []
    for n in [1, 2, 3, 4, 5, 6, 8, 10, 12]:
        m = int(rng.integers(1, min(n, 4) + 1))
        a = rng.standard_normal((n, n)) * (1.2 / math.sqrt(n))
        b = rng.standard_normal((n, m))
        q = random_psd(rng, n, int(rng.integers(1, n + 1))) + 1e-3 * np.eye(n)
        r = random_spd(rng, m)
        cases.append((f"dare_generic_n{n}_m{m}", a, b, sym(q), sym(r)))
    # Eigenvalues near the unit circle, inside and outside.
    for i, (n, eps) in enumerate([(4, 1e-3), (6, -1e-4), (8, 1e-5), (10, -1e-6)]):
        thetas = np.sort(rng.uniform(0.05, 3.0, n // 2))
        eigs = [complex((1 + eps) * math.cos(t), (1 + eps) * math.sin(t)) for t in thetas]
        a = with_eigenvalues(rng, eigs)
        m = 1 + i % 3
        b = rng.standard_normal((n, m))
        q = random_psd(rng, n, n)
        r = random_spd(rng, m)
        cases.append((f"dare_near_circle_n{n}_eps{eps:g}", a, b, sym(q), sym(r)))
    # Lightly damped sampled plant and expensive control.
    for i, (n, zeta, rho) in enumerate([(4, 1e-2, 1e3), (6, 1e-3, 1e2), (8, 5e-3, 1e4)]):
        omegas = np.sort(rng.uniform(1.0, 10.0, n // 2))
        dt = 0.01
        eigs = [
            complex(
                math.exp(-zeta * w * dt) * math.cos(w * dt * math.sqrt(1 - zeta * zeta)),
                math.exp(-zeta * w * dt) * math.sin(w * dt * math.sqrt(1 - zeta * zeta)),
            )
            for w in omegas
        ]
        a = with_eigenvalues(rng, eigs)
        m = 1 + i % 2
        b = rng.standard_normal((n, m)) * dt
        q = random_psd(rng, n, max(1, n // 2))
        r = rho * random_spd(rng, m)
        cases.append((f"dare_expensive_control_n{n}", a, b, sym(q), sym(r)))
    # Large norm ratios.
    for i, n in enumerate([5, 7, 9, 12]):
        mags = np.logspace(-3, 0.3, n) * rng.choice([-1, 1], n)
        a = with_eigenvalues(rng, [float(e) for e in mags], cond=10.0)
        m = 1 + i % 3
        b = rng.standard_normal((n, m)) * np.logspace(-3, 1, n)[:, None]
        q = np.diag(np.logspace(-4, 4, n)[rng.permutation(n)])
        r = np.diag(np.logspace(-3, 2, m))
        cases.append((f"dare_norm_ratio_n{n}_m{m}", a, b, sym(q), sym(r)))
    # Sampled chains of integrators (eigenvalues exactly 1), rank-deficient Q.
    for n, m in [(6, 2), (12, 3)]:
        ac = np.zeros((n, n))
        per = n // m
        bc = np.zeros((n, m))
        for j in range(m):
            for k in range(per - 1):
                ac[j * per + k, j * per + k + 1] = 1.0
            bc[j * per + per - 1, j] = 1.0 + j
        a, b, _, _, _ = ssig.cont2discrete((ac, bc, np.eye(n), np.zeros((n, m))), 0.01, method="zoh")
        c = np.zeros((m, n))
        for j in range(m):
            c[j, j * per] = 1.0
        q = c.T @ c
        r = np.eye(m) * 0.1
        cases.append((f"dare_integrators_n{n}_m{m}", a, b, sym(q), sym(r)))
    # Singular A (a dead-beat mode) with rank-deficient Q.
    n, m = 12, 3
    a = rng.standard_normal((n, n)) / math.sqrt(n)
    a[:, 0] = 0.0
    b = rng.standard_normal((n, m))
    q = random_psd(rng, n, 2)
    r = random_spd(rng, m)
    cases.append(("dare_singular_a_rank2_q_n12_m3", a, b, sym(q), sym(r)))
    return cases


# ---------------------------------------------------------------------------
# The ball-balancing robot.
# ---------------------------------------------------------------------------

ROBOT_K = 39.7305  # N m / rad, gravity stiffness of the lean angle
ROBOT_R_W = 0.05  # m, omni-wheel radius
ROBOT_R_S = 0.115  # m, ball radius
ROBOT_YAW_GAIN = 26.5  # rad/s^2 per N m
ROBOT_M = {
    "thesis": [[16.0923, 8.0126], [8.0126, 7.44705]],
    "physical": [[16.0923, 3.9626], [3.9626, 2.5263]],
}
DT_S = 0.005
RHO = 0.25
TAU_MAX = 3.75  # N m per input


def robot_model(name):
    """Continuous (A, B) with state (x_S, y_S, psi_x, psi_y, psi_z, rates)
    and inputs (tau_x, tau_y, tau_z).

    y plane: M [y''; psi_x''] = [0; K psi_x] + [1/r_W; -r_S/r_W] tau_x
    x plane: M [x''; psi_y''] = [0; K psi_y] + [-1/r_W; r_S/r_W] tau_y
    yaw:     psi_z'' = 26.5 tau_z
    """
    m_inv = np.linalg.inv(np.array(ROBOT_M[name]))
    a = np.zeros((10, 10))
    b = np.zeros((10, 3))
    for i in range(5):
        a[i, i + 5] = 1.0
    lean = m_inv @ np.array([0.0, ROBOT_K])
    # y plane: y_S = 1, psi_x = 2, rates 6, 7, input tau_x = 0.
    a[6, 2], a[7, 2] = lean
    b[6, 0], b[7, 0] = m_inv @ np.array([1.0 / ROBOT_R_W, -ROBOT_R_S / ROBOT_R_W])
    # x plane: x_S = 0, psi_y = 3, rates 5, 8, input tau_y = 1.
    a[5, 3], a[8, 3] = lean
    b[5, 1], b[8, 1] = m_inv @ np.array([-1.0 / ROBOT_R_W, ROBOT_R_S / ROBOT_R_W])
    b[9, 2] = ROBOT_YAW_GAIN
    return a, b


def robot_weights():
    """Bryson weights: 1/max^2 for the coordinates, 1/(3 max)^2 for their
    rates; R = rho diag(1/3.75^2, 1/3.75^2, 1/3.75^2)."""
    deg = math.pi / 180.0
    maxima = [0.5, 0.5, 10 * deg, 10 * deg, 60 * deg]
    q = np.diag([1.0 / x**2 for x in maxima] + [1.0 / (3 * x) ** 2 for x in maxima])
    r = RHO * np.diag([1.0 / TAU_MAX**2] * 3)
    return q, r


# ---------------------------------------------------------------------------
# CAREX (Benner, Laub & Mehrmann, SPC 95_22, 1995; Abels & Benner, SLICOT
# Working Note 1999-14): our own copies of several published examples.
# ---------------------------------------------------------------------------

CAREX_DPS = 80


def mpf_matrix(rows):
    return mpmath.matrix([[mpmath.mpf(v) for v in row] for row in rows])


def carex_kron_lyapunov(f, rhs):
    """D with F^T D + D F = rhs, by the Kronecker form in mpmath (n <= ~12)."""
    n = f.rows
    size = n * n
    big = mpmath.zeros(size, size)
    for i in range(n):
        for j in range(n):
            row = i * n + j  # D[i, j]
            for k in range(n):
                # (F^T D)[i, j] = sum_k F[k, i] D[k, j]
                big[row, k * n + j] += f[k, i]
                # (D F)[i, j] = sum_k D[i, k] F[k, j]
                big[row, i * n + k] += f[k, j]
    vec = mpmath.matrix([rhs[i, j] for i in range(n) for j in range(n)])
    sol = mpmath.lu_solve(big, vec)
    d = mpmath.zeros(n, n)
    for i in range(n):
        for j in range(n):
            d[i, j] = sol[i * n + j]
    return mp_sym(d)


def carex_reference(a, b, q, r, x0, steps=12):
    """The stabilizing solution of the CARE with the float64 data (a, b, q,
    r), by Newton-Kleinman steps entirely in CAREX_DPS-digit arithmetic
    (Kronecker-form Lyapunov solves) from x0 (an mpmath matrix: the
    published closed form, or scipy's answer where there is none)."""
    with mpmath.workdps(CAREX_DPS):
        am, bm, qm, rm = to_mp(a), to_mp(b), to_mp(q), to_mp(r)
        g = bm * mpmath.inverse(rm) * bm.T
        p = mp_sym(x0)
        for _ in range(steps):
            res = am.T * p + p * am - p * g * p + qm
            f = am - g * p
            d = carex_kron_lyapunov(f, -res)
            p = mp_sym(p + d)
            if mp_fro(d) <= mpmath.mpf(10) ** (-CAREX_DPS + 10) * mp_fro(p):
                break
        res = am.T * p + p * am - p * g * p + qm
        scale = 2 * mp_fro(am.T * p) + mp_fro(p * g * p) + mp_fro(qm)
        return p, float(mp_fro(res) / scale)


def carex_cases():
    """(name, description, A, B, Q, R, published X as an mpmath matrix or
    None). The data are float64; where the collection gives X in closed form
    it is evaluated at CAREX_DPS digits from the float64 parameters."""
    mp = mpmath.mpf
    sqrt = mpmath.sqrt
    cases = []
    with mpmath.workdps(CAREX_DPS):
        # Ex. 1.1 (Laub 1979, Ex. 1): double integrator.
        a = np.array([[0.0, 1.0], [0.0, 0.0]])
        b = np.array([[0.0], [1.0]])
        q = np.diag([1.0, 2.0])
        r = np.eye(1)
        x = mpf_matrix([[2, 1], [1, 2]])
        cases.append(("carex_1_1", "Laub 1979, Ex. 1", a, b, q, r, x))
        # Ex. 1.2 (Laub 1979, Ex. 2): uncontrollable-unobservable data.
        a = np.array([[4.0, 3.0], [-4.5, -3.5]])
        b = np.array([[1.0], [-1.0]])
        q = np.array([[9.0, 6.0], [6.0, 4.0]])
        t = 1 + sqrt(2)
        x = mpf_matrix([[9, 6], [6, 4]]) * t
        cases.append(("carex_1_2", "Laub 1979, Ex. 2", a, b, q, r, x))
        # Ex. 2.1 (Arnold & Laub 1984, Ex. 1): (A, B) unstabilizable as eps -> 0.
        for eps in [1e-6, 1e-8]:
            e = mp(eps)
            a = np.diag([1.0, -2.0])
            b = np.array([[eps], [0.0]])
            c = np.array([[1.0, 1.0]])
            q = c.T @ c
            t = sqrt(1 + e * e)
            x12 = 1 / (2 + t)
            x = mpmath.matrix(
                [[(1 + t) / (e * e), x12], [x12, (1 - e * x12) * (1 + e * x12) / 4]]
            )
            cases.append(
                (f"carex_2_1_eps{eps:g}", "Arnold & Laub 1984, Ex. 1, eps = %g" % eps, a, b, q, r, x)
            )
        # Ex. 2.3 (Kenney, Laub & Wette 1989, Ex. 2): ill-conditioned as eps -> oo;
        # as eps -> 0 the first state becomes uncontrollable and the closed
        # loop has an eigenvalue near -eps (near-marginal).
        for eps in [1e7, 1e9, 5e-13]:
            e = mp(eps)
            a = np.array([[0.0, eps], [0.0, 0.0]])
            b = np.array([[0.0], [1.0]])
            q = np.eye(2)
            t = sqrt(1 + 2 * e)
            x = mpmath.matrix([[t / e, 1], [1, t]])
            cases.append(
                (
                    f"carex_2_3_eps{eps:g}",
                    "Kenney, Laub & Wette 1989, Ex. 2, eps = %g" % eps,
                    a,
                    b,
                    q,
                    r,
                    x,
                )
            )
        # Ex. 2.4 (Bai & Qian 1994): ill-conditioned Hamiltonian as eps -> 0.
        for eps in [1e-6, 1e-8]:
            # A = [[1 + eps, 1], [1, 1 + eps]], B = R = I, Q = eps^2 I; the
            # closed form is evaluated for the rounded diagonal and Q.
            d = 1.0 + eps
            qq = eps * eps
            a = np.array([[d, 1.0], [1.0, d]])
            b = np.eye(2)
            q = qq * np.eye(2)
            r2 = np.eye(2)
            # Eigenvectors (1, 1)/sqrt2, (1, -1)/sqrt2 of A with eigenvalues
            # d + 1, d - 1: scalar CAREs 2 l x - x^2 + q = 0.
            lp, lm = mp(d) + 1, mp(d) - 1
            xp = lp + sqrt(lp * lp + mp(qq))
            xm = lm + sqrt(lm * lm + mp(qq))
            x = mpmath.matrix([[xp + xm, xp - xm], [xp - xm, xp + xm]]) / 2
            cases.append(
                (f"carex_2_4_eps{eps:g}", "Bai & Qian 1994, eps = %g" % eps, a, b, q, r2, x)
            )
        # Ex. 2.6 (Petkov, Christov & Konstantinov 1987): increasingly badly
        # scaled Hamiltonian as eps -> oo. A = eps V diag(1,2,3) V, G = I/eps
        # (B = I, R = eps I), Q = V diag(1/eps, 1, eps) V, V = I - (2/3) e e^T.
        for eps in [1e3, 1e5, 1e7]:
            e = mp(eps)
            vm = mpmath.eye(3) - mpmath.ones(3, 3) * mp(2) / 3
            v = mp_to_np(vm)
            a = v @ np.diag([eps, 2 * eps, 3 * eps]) @ v
            q = v @ np.diag([1.0 / eps, 1.0, eps]) @ v
            a = (a + a.T) / 2
            q = (q + q.T) / 2
            b = np.eye(3)
            r3 = eps * np.eye(3)
            e2 = e * e
            xd = mpmath.diag(
                [e2 + sqrt(e2 * e2 + 1), 2 * e2 + sqrt(4 * e2 * e2 + e), 3 * e2 + e * sqrt(9 * e2 + 1)]
            )
            x = vm * xd * vm  # for the exact data; refined for the rounded one
            cases.append(
                (f"carex_2_6_eps{eps:g}", "Petkov, Christov & Konstantinov 1987, eps = %g" % eps, a, b, q, r3, x)
            )
        # Ex. 2.8 (Arnold & Laub 1984, Ex. 2): poor separation of the
        # closed-loop spectrum as eps -> 0; no closed form.
        for eps in [1e-6, 1e-7]:
            a = np.array(
                [[-eps, 1, 0, 0], [-1, -eps, 0, 0], [0, 0, eps, 1], [0, 0, -1, eps]], dtype=float
            )
            b = np.ones((4, 1))
            c = np.ones((1, 4))
            q = c.T @ c
            cases.append((f"carex_2_8_eps{eps:g}", "Arnold & Laub 1984, Ex. 2, eps = %g" % eps, a, b, q, r, None))
        # Ex. 3.2 (Laub 1979, Ex. 5): circulant matrices, closed form.
        n = 8
        a = -2.0 * np.eye(n)
        for i in range(n - 1):
            a[i, i + 1] = a[i + 1, i] = 1.0
        a[0, n - 1] = a[n - 1, 0] = 1.0
        w = 2 * mpmath.pi / n
        cs = [mpmath.cos(w * i) for i in range(n)]
        lam = [-2 + 2 * c + sqrt(5 + 4 * c * (c - 2)) for c in cs]
        first = [sum(lam[i] * mpmath.cos(w * i * j) for i in range(n)) / n for j in range(n)]
        x = mpmath.matrix(n, n)
        for i in range(n):
            for j in range(n):
                x[i, j] = first[(i - j) % n]
        cases.append((f"carex_3_2_n{n}", "Laub 1979, Ex. 5, n = %d" % n, a, np.eye(n), np.eye(n), np.eye(n), x))
        # Ex. 4.1 (Laub 1979, Ex. 6): chain of n integrators, ill-conditioned.
        for n, qq, rr in [(10, 1.0, 1.0), (21, 1.0, 1.0)]:
            a = np.diag(np.ones(n - 1), 1)
            b = np.zeros((n, 1))
            b[n - 1, 0] = 1.0
            q = np.zeros((n, n))
            q[0, 0] = qq
            cases.append(
                (f"carex_4_1_n{n}", "Laub 1979, Ex. 6, n = %d, q = %g, r = %g" % (n, qq, rr), a, b, q, np.array([[rr]]), None)
            )
    return cases


def make_carex_case(name, description, a, b, q, r, x_published):
    p_scipy = sla.solve_continuous_are(a, b, q, r)
    try:
        p_scipy_unbalanced = sla.solve_continuous_are(a, b, q, r, balanced=False)
    except np.linalg.LinAlgError:
        p_scipy_unbalanced = None
    x0 = x_published if x_published is not None else to_mp(p_scipy)
    p_ref, ref_residual = carex_reference(a, b, q, r, x0)
    with mpmath.workdps(CAREX_DPS):
        norm_ref = mp_fro(p_ref)
        err = float(mp_fro(to_mp(p_scipy) - p_ref) / norm_ref)
        err_unbal = (
            float(mp_fro(to_mp(p_scipy_unbalanced) - p_ref) / norm_ref)
            if p_scipy_unbalanced is not None
            else None
        )
        published_vs_ref = (
            float(mp_fro(x_published - p_ref) / norm_ref) if x_published is not None else None
        )
        g = to_mp(b) * mpmath.inverse(to_mp(r)) * to_mp(b).T
        cl = mp_to_np(to_mp(a) - g * p_ref)
        # The reference as an unevaluated sum hi + lo of float64 matrices, so
        # that errors below the rounding of hi can be measured.
        p_ref_lo = mp_to_np(p_ref - to_mp(mp_to_np(p_ref)))
    eig = np.linalg.eigvals(cl)
    a_norm = float(np.linalg.norm(a))
    margin = float(np.min(np.abs(eig.real)))
    print(
        f"{name:24s} n={a.shape[0]:2d} scipy_err={err:.2e} (unbalanced {err_unbal if err_unbal is None else f'{err_unbal:.2e}'}) "
        f"published_vs_ref={published_vs_ref if published_vs_ref is None else f'{published_vs_ref:.1e}'} "
        f"ref_res={ref_residual:.1e} |P|={float(norm_ref):.2e} max_re_cl={float(np.max(eig.real)):.3e}"
    )
    return {
        "name": name,
        "description": description,
        "kind": "care",
        "n": int(a.shape[0]),
        "m": int(b.shape[1]),
        "a": a.tolist(),
        "b": b.tolist(),
        "q": q.tolist(),
        "r": r.tolist(),
        "p": p_scipy.tolist(),
        "p_reference": mp_to_np(p_ref).tolist(),
        "p_reference_lo": p_ref_lo.tolist(),
        "scipy_relative_error": err,
        "scipy_unbalanced_relative_error": err_unbal,
        "published_solution": x_published is not None,
        "published_vs_reference": published_vs_ref,
        "reference_relative_residual": ref_residual,
        "closed_loop_eigenvalues_re": [float(v) for v in eig.real],
        "closed_loop_eigenvalues_im": [float(v) for v in eig.imag],
        "closed_loop_min_abs_re_over_norm_a": margin / a_norm,
    }


def carex_main():
    cases = [make_carex_case(*c) for c in carex_cases()]
    doc = header(
        "CAREX examples (Benner, Laub & Mehrmann, TU Chemnitz SPC 95_22, 1995; "
        "Abels & Benner, SLICOT Working Note 1999-14), data as in SLICOT's BB01AD; "
        "p is scipy's solve_continuous_are (balanced=True), p_reference the "
        "stabilizing solution of the float64 data by Newton steps in %d-digit "
        "arithmetic from the published closed form (or scipy's P where none is "
        "published), rounded to float64, and p_reference_lo what that rounding "
        "left off; scipy_relative_error = |p - p_reference|_F / |p_reference|_F." % CAREX_DPS
    )
    doc["cases"] = cases
    with open(os.path.join(OUT_DIR, "riccati_carex.json"), "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")


# ---------------------------------------------------------------------------


def solve(kind, a, b, q, r):
    if kind == "care":
        return sla.solve_continuous_are(a, b, q, r)
    return sla.solve_discrete_are(a, b, q, r)


def make_case(name, kind, a, b, q, r, extra=None):
    p = solve(kind, a, b, q, r)
    p_ref, ref_residual = reference(kind, a, b, q, r, p)
    p_ref_np = mp_to_np(p_ref)
    # Error of scipy's P against the reference, in extended precision.
    err = float(mp_fro(to_mp(p) - p_ref) / mp_fro(p_ref))
    if kind == "care":
        k = np.linalg.solve(r, b.T @ p_ref_np)
        cl = np.linalg.eigvals(a - b @ k)
        stable = bool(np.all(cl.real < 0))
    else:
        k = np.linalg.solve(r + b.T @ p_ref_np @ b, b.T @ p_ref_np @ a)
        cl = np.linalg.eigvals(a - b @ k)
        stable = bool(np.all(np.abs(cl) < 1))
    if not stable:
        raise RuntimeError(f"{name}: closed loop not stable")
    # The tests compare with scipy to 1e-8: scipy itself must be well inside that.
    if err > MAX_SCIPY_ERROR:
        raise RuntimeError(f"{name}: scipy's P is off by {err:.2e}, make the case milder")
    margin = float(np.max(cl.real)) if kind == "care" else float(np.max(np.abs(cl)))
    print(
        f"{name:40s} n={a.shape[0]:2d} m={b.shape[1]} scipy_err={err:.2e} "
        f"ref_res={ref_residual:.1e} |P|={np.linalg.norm(p):.2e} cl_margin={margin:.6g}"
    )
    case = {
        "name": name,
        "kind": kind,
        "n": int(a.shape[0]),
        "m": int(b.shape[1]),
        "a": a.tolist(),
        "b": b.tolist(),
        "q": q.tolist(),
        "r": r.tolist(),
        "p": p.tolist(),
        "p_reference": p_ref_np.tolist(),
        "scipy_relative_error": err,
    }
    if extra:
        case.update(extra)
    return case


def header(description):
    return {
        "generator": "scripts/gen_riccati_fixtures.py",
        "seed": SEED,
        "scipy_version": scipy.__version__,
        "numpy_version": np.__version__,
        "description": description,
    }


def main():
    rng = np.random.default_rng(SEED)
    cases = []
    for name, a, b, q, r in continuous_cases(rng):
        cases.append(make_case(name, "care", a, b, q, r))
    for name, a, b, q, r in discrete_cases(rng):
        cases.append(make_case(name, "dare", a, b, q, r))
    random_doc = header(
        "Random stabilizable and detectable systems; p is scipy's solution, "
        "p_reference the Newton-refined one (residuals in 50-digit arithmetic)."
    )
    random_doc["cases"] = cases

    robot_cases = []
    q, r = robot_weights()
    for model in ["thesis", "physical"]:
        a, b = robot_model(model)
        robot_cases.append(make_case(f"robot_{model}_care", "care", a, b, q, r))
        n, m = b.shape
        ad, bd, _, _, _ = ssig.cont2discrete((a, b, np.eye(n), np.zeros((n, m))), DT_S, method="zoh")
        robot_cases.append(
            make_case(
                f"robot_{model}_dare",
                "dare",
                ad,
                bd,
                q,
                r,
                extra={"continuous": {"a": a.tolist(), "b": b.tolist(), "dt_s": DT_S}},
            )
        )
    robot_doc = header(
        "Ball-balancing robot, 10 states (x_S, y_S, psi_x, psi_y, psi_z, rates), "
        "3 torques; Bryson weights, rho = 0.25; the dare cases are the "
        "continuous model discretized by scipy.signal.cont2discrete(method='zoh') "
        "at dt_s, the continuous matrices kept under 'continuous'."
    )
    robot_doc["cases"] = robot_cases

    os.makedirs(OUT_DIR, exist_ok=True)
    for file, doc in [("riccati_random.json", random_doc), ("riccati_robot.json", robot_doc)]:
        with open(os.path.join(OUT_DIR, file), "w") as f:
            json.dump(doc, f, indent=1)
            f.write("\n")


if __name__ == "__main__":
    if sys.argv[1:] == ["carex"]:
        carex_main()
    else:
        main()
        carex_main()
