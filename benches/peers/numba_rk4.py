"""Numba-jitted fixed-step classical RK4 peer for the thermodem model.

Same model as model_ref.py (Son et al. thermomechanical spheres, Steinberg
Mie-Grueneisen EOS), written as an independent loop implementation: N
particles in 3-D, all pairs checked every RHS call (contact iff
d < r_i + r_j), two-branch EOS, no event handling.  The time loop is fully
inside one @njit function and allocation-free (all scratch arrays are
allocated once before the loop).

    run(case, dt) -> (final_velocities (N,3), peak_pressure, max_rel_energy_error)

`case` is a case name from model_ref.CASES ("paper", "chain3",
"chain3_close") or a case dict of the same form.  The number of steps is
round(t_end / dt) and the step is adjusted to t_end / nsteps.
peak_pressure is the maximum over particles and steps of P_i at the step
points, refined by a parabola through the three samples around each local
maximum (O(dt^3) sampling error instead of O(dt^2)).
max_rel_energy_error = max_n |H_n - H_0| / H_0 over all steps.
"""
from __future__ import annotations

import os
import sys
import time

import numpy as np

try:
    from numba import njit
except ImportError as exc:  # pragma: no cover
    raise ImportError(
        "benches/peers/numba_rk4.py needs numba (pip install numba)") from exc

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import model_ref  # noqa: E402  (case definitions + reference.json only)


@njit(cache=False, fastmath=False)
def _pressure(mu, E, rho0, c, g0, b, S1, S2, S3):
    if mu > 0.0:
        den = 1.0 - (S1 - 1.0) * mu - S2 * mu * mu / (mu + 1.0) \
            - S3 * mu * mu * mu / ((mu + 1.0) * (mu + 1.0))
        pc = rho0 * c * c * mu * (1.0 + (1.0 - 0.5 * g0) * mu - 0.5 * b * mu * mu) \
            / (den * den)
    else:
        pc = rho0 * c * c * mu
    return pc + (g0 + b * mu) * E


@njit(cache=False, fastmath=False)
def _rhs(y, out, n, m, r, V0, mat, V, P, dVdt):
    """out = f(y).  y = [c (3N), p (3N), U (N)].  mat[:, k] = rho0,c,g0,b,S1,S2,S3."""
    ip = 3 * n
    iu = 6 * n
    for i in range(n):
        V[i] = V0[i]
        dVdt[i] = 0.0
        out[3 * i] = y[ip + 3 * i] / m[i]
        out[3 * i + 1] = y[ip + 3 * i + 1] / m[i]
        out[3 * i + 2] = y[ip + 3 * i + 2] / m[i]
        out[ip + 3 * i] = 0.0
        out[ip + 3 * i + 1] = 0.0
        out[ip + 3 * i + 2] = 0.0
    # pass 1: volumes
    for i in range(n):
        for j in range(i + 1, n):
            dx = y[3 * i] - y[3 * j]
            dy = y[3 * i + 1] - y[3 * j + 1]
            dz = y[3 * i + 2] - y[3 * j + 2]
            d = np.sqrt(dx * dx + dy * dy + dz * dz)
            R = r[i] + r[j]
            if d < R:
                s3 = (d / R) ** 3 - 1.0
                V[i] += V0[i] * s3
                V[j] += V0[j] * s3
    for i in range(n):
        mu = V0[i] / V[i] - 1.0
        P[i] = _pressure(mu, y[iu + i] / V0[i], mat[i, 0], mat[i, 1], mat[i, 2],
                         mat[i, 3], mat[i, 4], mat[i, 5], mat[i, 6])
    # pass 2: forces and dV/dt
    for i in range(n):
        for j in range(i + 1, n):
            dx = y[3 * i] - y[3 * j]
            dy = y[3 * i + 1] - y[3 * j + 1]
            dz = y[3 * i + 2] - y[3 * j + 2]
            d = np.sqrt(dx * dx + dy * dy + dz * dz)
            R = r[i] + r[j]
            if d < R:
                s = d / R
                dvi = 3.0 * V0[i] * s * s / R
                dvj = 3.0 * V0[j] * s * s / R
                nx = dx / d
                ny = dy / d
                nz = dz / d
                f = P[i] * dvi + P[j] * dvj
                out[ip + 3 * i] += f * nx
                out[ip + 3 * i + 1] += f * ny
                out[ip + 3 * i + 2] += f * nz
                out[ip + 3 * j] -= f * nx
                out[ip + 3 * j + 1] -= f * ny
                out[ip + 3 * j + 2] -= f * nz
                ddot = nx * (out[3 * i] - out[3 * j]) + ny * (out[3 * i + 1] - out[3 * j + 1]) \
                    + nz * (out[3 * i + 2] - out[3 * j + 2])
                dVdt[i] += dvi * ddot
                dVdt[j] += dvj * ddot
    for i in range(n):
        out[iu + i] = -P[i] * dVdt[i]


@njit(cache=False, fastmath=False)
def _energy(y, n, m):
    H = 0.0
    for i in range(n):
        px = y[3 * n + 3 * i]
        py = y[3 * n + 3 * i + 1]
        pz = y[3 * n + 3 * i + 2]
        H += (px * px + py * py + pz * pz) / (2.0 * m[i]) + y[6 * n + i]
    return H


@njit(cache=False, fastmath=False)
def _integrate(y0, n, m, r, V0, mat, dt, nsteps):
    ny = y0.size
    y = y0.copy()
    k1 = np.empty(ny)
    k2 = np.empty(ny)
    k3 = np.empty(ny)
    k4 = np.empty(ny)
    yt = np.empty(ny)
    V = np.empty(n)
    P = np.empty(n)
    dVdt = np.empty(n)
    Pm1 = np.zeros(n)      # P at step k-1
    Pk = np.zeros(n)       # P at step k
    H0 = _energy(y, n, m)
    maxerr = 0.0
    peak = -np.inf
    h2 = 0.5 * dt
    h6 = dt / 6.0
    for step in range(nsteps + 1):
        _rhs(y, k1, n, m, r, V0, mat, V, P, dVdt)   # P now = P(y_step)
        # peak tracking with parabolic refinement at interior local maxima
        for i in range(n):
            if P[i] > peak:
                peak = P[i]
            if step >= 2 and Pk[i] >= Pm1[i] and Pk[i] >= P[i]:
                curv = 2.0 * Pk[i] - Pm1[i] - P[i]
                if curv > 0.0:
                    diff = Pm1[i] - P[i]
                    pv = Pk[i] + diff * diff / (8.0 * curv)
                    if pv > peak:
                        peak = pv
            Pm1[i] = Pk[i]
            Pk[i] = P[i]
        err = abs(_energy(y, n, m) - H0) / H0
        if err > maxerr:
            maxerr = err
        if step == nsteps:
            break
        for q in range(ny):
            yt[q] = y[q] + h2 * k1[q]
        _rhs(yt, k2, n, m, r, V0, mat, V, P, dVdt)
        for q in range(ny):
            yt[q] = y[q] + h2 * k2[q]
        _rhs(yt, k3, n, m, r, V0, mat, V, P, dVdt)
        for q in range(ny):
            yt[q] = y[q] + dt * k3[q]
        _rhs(yt, k4, n, m, r, V0, mat, V, P, dVdt)
        for q in range(ny):
            y[q] += h6 * (k1[q] + 2.0 * (k2[q] + k3[q]) + k4[q])
    return y, peak, maxerr


def _setup(case):
    prm = model_ref.make_params(case)
    n = prm["N"]
    mat = np.ascontiguousarray(np.stack(
        [prm[k] for k in ("rho0", "c", "gamma0", "b", "S1", "S2", "S3")], axis=1))
    y0 = model_ref.initial_state(prm)
    return prm, n, mat, y0


def run(case, dt, return_state=False):
    """Fixed-step RK4.  Returns (final_velocities (N,3), peak_pressure, max_energy_error)."""
    prm, n, mat, y0 = _setup(case)
    nsteps = max(1, int(round(prm["t_end"] / dt)))
    h = prm["t_end"] / nsteps
    y, peak, maxerr = _integrate(y0, n, prm["m"], prm["radius"], prm["V0"], mat,
                                 h, nsteps)
    vel = y[3 * n:6 * n].reshape(n, 3) / prm["m"][:, None]
    if return_state:
        return vel, float(peak), float(maxerr), y
    return vel, float(peak), float(maxerr)


def warmup():
    run("paper", 1e-6)


def main():
    warmup()
    ref_all = {c: model_ref.load_reference(c) for c in ("paper", "chain3", "chain3_close")}
    dts = [1e-8, 5e-9, 2e-9, 1e-9, 5e-10, 2e-10, 1e-10, 5e-11, 2e-11]
    for case, ref in ref_all.items():
        print(f"== {case}  (reference: {model_ref.REFERENCE_JSON})")
        print(f"{'dt [s]':>9s} {'steps':>8s} {'dv_rel':>10s} {'dP_rel':>10s} "
              f"{'max dE/E':>10s} {'wall [s]':>9s}")
        for dt in dts:
            t0 = time.perf_counter()
            v, P, e = run(case, dt)
            el = time.perf_counter() - t0
            dv = model_ref.rel_vel_error(v, ref["final_velocities"])
            dP = abs(P / ref["peak_pressure"] - 1.0)
            nst = int(round(ref["t_end"] / dt))
            print(f"{dt:9.1e} {nst:8d} {dv:10.3e} {dP:10.3e} {e:10.3e} {el:9.4f}")
        v, P, e = run(case, 1e-9)
        print(f"  dt=1ns: v_final={v[:, 0].tolist()}  P_peak={P!r}")


if __name__ == "__main__":
    main()
