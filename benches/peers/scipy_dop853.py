"""Naive peer: scipy solve_ivp(DOP853) with a plain numpy Python RHS.

Same model as model_ref.py, separate (vectorised-over-pairs) implementation
of the RHS.  Contact iff d < r_i + r_j is decided inside the RHS, with the
model's two-branch EOS; no event location, no restarts -- the adaptive step
controller has to cope with the kink (2-body) / jump (multi-contact) in the
force by itself.  This is what a competent user would write first.

    run(case, rtol) -> (final_velocities (N,3), peak_pressure, max_rel_energy_error)

Tolerances: rtol as given, atol per component = rtol * (r_min for
positions, m v_max for momenta, m v_max^2 for internal energies).
peak_pressure: P_i sampled on the dense output (16 points per accepted step)
and the largest sample refined by bounded scalar maximisation of the dense
output.  max_rel_energy_error: max |H - H0| / H0 over the accepted steps.
"""
from __future__ import annotations

import os
import sys
import time
import warnings

import numpy as np

try:
    from scipy.integrate import solve_ivp
    from scipy.optimize import minimize_scalar
except ImportError as exc:  # pragma: no cover
    raise ImportError(
        "benches/peers/scipy_dop853.py needs scipy (pip install scipy)") from exc

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import model_ref  # noqa: E402  (case definitions + reference.json only)


class Model:
    """Plain numpy RHS for N spheres (all pairs checked each call)."""

    def __init__(self, case):
        prm = model_ref.make_params(case)
        self.prm = prm
        self.n = n = prm["N"]
        self.m = prm["m"]
        self.V0 = prm["V0"]
        self.r = prm["radius"]
        self.I, self.J = np.triu_indices(n, 1)
        self.R = self.r[self.I] + self.r[self.J]
        for k in ("rho0", "c", "gamma0", "b", "S1", "S2", "S3"):
            setattr(self, k, prm[k])
        self.K = prm["rho0"] * prm["c"] ** 2
        self.y0 = model_ref.initial_state(prm)
        self.t_end = prm["t_end"]

    def pressure(self, V, U):
        mu = self.V0 / V - 1.0
        E = U / self.V0
        den = 1.0 - (self.S1 - 1.0) * mu - self.S2 * mu ** 2 / (mu + 1.0) \
            - self.S3 * mu ** 3 / (mu + 1.0) ** 2
        pc = self.K * mu * (1.0 + (1.0 - 0.5 * self.gamma0) * mu
                            - 0.5 * self.b * mu ** 2) / den ** 2
        return np.where(mu > 0.0, pc, self.K * mu) + (self.gamma0 + self.b * mu) * E

    def _geom(self, y):
        n = self.n
        c = y[:3 * n].reshape(n, 3)
        dx = c[self.I] - c[self.J]
        d = np.sqrt((dx * dx).sum(axis=1))
        on = d < self.R
        return dx, d, on

    def volumes(self, y):
        n = self.n
        dx, d, on = self._geom(y)
        s3 = np.where(on, (d / self.R) ** 3 - 1.0, 0.0)
        return (self.V0 + np.bincount(self.I, self.V0[self.I] * s3, n)
                + np.bincount(self.J, self.V0[self.J] * s3, n))

    def rhs(self, t, y):
        n = self.n
        I, J = self.I, self.J
        vel = y[3 * n:6 * n].reshape(n, 3) / self.m[:, None]
        U = y[6 * n:]
        out = np.zeros_like(y)
        out[:3 * n] = vel.ravel()
        dx, d, on = self._geom(y)
        if not on.any():
            return out
        I, J, dx, d, R = I[on], J[on], dx[on], d[on], self.R[on]
        s = d / R
        V = (self.V0 + np.bincount(I, self.V0[I] * (s ** 3 - 1.0), n)
             + np.bincount(J, self.V0[J] * (s ** 3 - 1.0), n))
        P = self.pressure(V, U)
        dvi = 3.0 * self.V0[I] * s ** 2 / R
        dvj = 3.0 * self.V0[J] * s ** 2 / R
        nv = dx / d[:, None]
        F = (P[I] * dvi + P[J] * dvj)[:, None] * nv
        dp = out[3 * n:6 * n].reshape(n, 3)
        np.add.at(dp, I, F)
        np.add.at(dp, J, -F)
        ddot = (nv * (vel[I] - vel[J])).sum(axis=1)
        dVdt = np.bincount(I, dvi * ddot, n) + np.bincount(J, dvj * ddot, n)
        out[6 * n:] = -P * dVdt
        return out

    def pressures(self, y):
        return self.pressure(self.volumes(y), y[6 * self.n:])

    def energy(self, Y):
        n = self.n
        p = Y[3 * n:6 * n].reshape(n, 3, -1)
        return ((p * p).sum(axis=1) / (2.0 * self.m[:, None])).sum(axis=0) \
            + Y[6 * n:].sum(axis=0)


def run(case, rtol, return_solution=False):
    """DOP853 at the given rtol.  Returns (v_final (N,3), peak_pressure, max_energy_error)."""
    mdl = Model(case)
    atol = model_ref.default_atol(mdl.prm, rtol) * 1.0
    atol[:3 * mdl.n] = rtol * float(mdl.r.min())      # naive: length scale = r
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")                 # rtol < 100 eps clipping
        sol = solve_ivp(mdl.rhs, (0.0, mdl.t_end), mdl.y0, method="DOP853",
                        rtol=rtol, atol=atol, dense_output=True)
    sol.wall_solve = time.perf_counter() - t0
    if sol.status < 0:
        raise RuntimeError(sol.message)
    n = mdl.n
    H = mdl.energy(sol.y)
    maxerr = float(np.max(np.abs(H - H[0])) / H[0])
    # peak pressure: sample dense output, refine best sample
    ts = np.unique(np.concatenate([np.linspace(a, b, 17) for a, b in
                                   zip(sol.t[:-1], sol.t[1:])]))
    Ys = sol.sol(ts)
    Ps = np.array([mdl.pressures(Ys[:, k]) for k in range(len(ts))])  # (K, N)
    k, i = np.unravel_index(np.argmax(Ps), Ps.shape)
    peak = float(Ps[k, i])
    if 0 < k < len(ts) - 1 and peak > 0.0:
        res = minimize_scalar(lambda tt: -mdl.pressures(sol.sol(tt))[i],
                              bounds=(ts[k - 1], ts[k + 1]), method="bounded",
                              options=dict(xatol=1e-18))
        peak = max(peak, float(-res.fun))
    vel = sol.y[3 * n:6 * n, -1].reshape(n, 3) / mdl.m[:, None]
    if return_solution:
        return vel, peak, maxerr, sol
    return vel, peak, maxerr


def main():
    for case in ("paper", "chain3", "chain3_close"):
        ref = model_ref.load_reference(case)
        print(f"== {case}")
        print(f"{'rtol':>8s} {'nfev':>7s} {'dv_rel':>10s} {'dP_rel':>10s} "
              f"{'max dE/E':>10s} {'solve [s]':>9s} {'total [s]':>9s}")
        for rtol in (1e-6, 1e-8, 1e-10, 1e-11, 1e-12, 1e-13, 1e-14):
            t0 = time.perf_counter()
            v, P, e, sol = run(case, rtol, return_solution=True)
            el = time.perf_counter() - t0
            dv = model_ref.rel_vel_error(v, ref["final_velocities"])
            dP = abs(P / ref["peak_pressure"] - 1.0)
            print(f"{rtol:8.0e} {sol.nfev:7d} {dv:10.3e} {dP:10.3e} {e:10.3e} {sol.wall_solve:9.3f} {el:9.3f}")


if __name__ == "__main__":
    main()
