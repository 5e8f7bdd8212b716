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
  continuous and discretized by zero-order hold at dt = 0.005 s.

Each case holds A, B, Q, R (row-major nested lists), the kind ("care" or
"dare"), scipy's P (`solve_continuous_are` / `solve_discrete_are`) and a
reference P refined from scipy's by Newton steps whose residuals are evaluated
with mpmath at 50 significant digits (the linear solves in float64), with the
estimated relative error of scipy's P against it.

Usage: python3 scripts/gen_riccati_fixtures.py   (needs numpy, scipy, mpmath;
`pip install scipy numpy mpmath`). CI does not run it: the fixtures are
committed.
"""

import json
import math
import os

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
    main()
