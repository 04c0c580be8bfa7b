"""Independent reference model + accurate reference solver for thermodem.

Model: Son et al., "Thermomechanical Hamilton's equations for colliding
particles at high velocities" (spheres interacting through volume overlap and
a Steinberg Mie-Grueneisen EOS).  See benches/peers/README.md.

State vector layout (N particles), y of length 7N:
    y[0:3N]   positions c (N,3) row-major       [m]
    y[3N:6N]  momenta   p (N,3) row-major       [kg m/s]
    y[6N:7N]  internal energies U (N,)          [J]

Public API
----------
CASES                    dict of case definitions ("paper", "chain3", "chain3_close")
make_params(case)        -> dict of numpy arrays (per-particle material params, ...)
initial_state(prm)       -> y0
pressure(mu, E, prm, smooth=False)
rhs(t, y, prm, pairs=None)   general N-particle 3-D right-hand side
energy(y, prm)           total energy (kinetic + internal)
solve_reference(case, rtol=1e-13, method="DOP853") -> dict (event-located solve)
reference(case)          -> dict (the stored reference; rtol=1e-13, DOP853)
two_body_quadrature(prm, i, j, v_rel) -> dict (independent 1-D check)

Only numpy and scipy are needed.
"""
from __future__ import annotations

import json
import math
import os
import sys
import time

import numpy as np

try:
    from scipy.integrate import solve_ivp
    from scipy.optimize import minimize_scalar
except ImportError as exc:  # pragma: no cover
    raise ImportError(
        "benches/peers/model_ref.py needs scipy (pip install scipy)") from exc

HERE = os.path.dirname(os.path.abspath(__file__))
# The one stored copy of the reference: package data of thermodem, which
# `thermodem bench work-precision` reads from an installed package too.
REFERENCE_JSON = os.path.normpath(os.path.join(
    HERE, os.pardir, os.pardir, "python", "thermodem", "data", "reference.json"))

# ---------------------------------------------------------------- materials
STEEL_4340 = dict(rho0=7810.0, c=4578.0, gamma0=1.67, b=0.43,
                  S1=1.33, S2=0.0, S3=0.0, cp=448.0)
MAT_KEYS = ("rho0", "c", "gamma0", "b", "S1", "S2", "S3", "cp")

# ---------------------------------------------------------------- cases
CASES = {
    # paper example: head-on, 2 x 250 m/s, d0 = 4.5 cm, 25 us
    "paper": dict(
        positions=[[-0.0225, 0.0, 0.0], [0.0225, 0.0, 0.0]],
        velocities=[[250.0, 0.0, 0.0], [-250.0, 0.0, 0.0]],
        radii=[0.02, 0.02],
        materials=[STEEL_4340, STEEL_4340],
        t_end=25e-6, T0=293.15),
    # 3-sphere chain from the brief.  NB: with 5 mm gaps and t_end = 40 us
    # only the 0-1 collision happens (1-2 contact would start ~42.3 us).
    "chain3": dict(
        positions=[[0.0, 0.0, 0.0], [0.045, 0.0, 0.0], [0.090, 0.0, 0.0]],
        velocities=[[250.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]],
        radii=[0.02, 0.02, 0.02],
        materials=[STEEL_4340] * 3,
        t_end=40e-6, T0=293.15),
    # extra (not in the brief): 0.2 mm gap between spheres 1 and 2 so that
    # sphere 1 is in contact with both neighbours at the same time (genuine
    # 3-body interaction, several contact events, non-trivial final state).
    "chain3_close": dict(
        positions=[[0.0, 0.0, 0.0], [0.045, 0.0, 0.0], [0.0852, 0.0, 0.0]],
        velocities=[[250.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]],
        radii=[0.02, 0.02, 0.02],
        materials=[STEEL_4340] * 3,
        t_end=40e-6, T0=293.15),
}


def make_params(case):
    """Case name or case dict -> parameter dict of numpy arrays."""
    cd = CASES[case] if isinstance(case, str) else case
    pos = np.array(cd["positions"], dtype=float).reshape(-1, 3)
    vel = np.array(cd["velocities"], dtype=float).reshape(-1, 3)
    r = np.array(cd["radii"], dtype=float)
    n = len(r)
    mats = cd["materials"]
    if isinstance(mats, dict):
        mats = [mats] * n
    prm = {k: np.array([float(m[k]) for m in mats]) for k in MAT_KEYS}
    prm["N"] = n
    prm["radius"] = r
    prm["V0"] = 4.0 / 3.0 * math.pi * r ** 3
    prm["m"] = prm["rho0"] * prm["V0"]
    prm["pos0"] = pos
    prm["vel0"] = vel
    prm["t_end"] = float(cd["t_end"])
    prm["T0"] = float(cd.get("T0", 293.15))
    prm["name"] = case if isinstance(case, str) else cd.get("name", "custom")
    iu, ju = np.triu_indices(n, 1)
    prm["all_I"], prm["all_J"] = iu, ju
    return prm


def initial_state(prm):
    n = prm["N"]
    y0 = np.zeros(7 * n)
    y0[:3 * n] = prm["pos0"].ravel()
    y0[3 * n:6 * n] = (prm["vel0"] * prm["m"][:, None]).ravel()
    return y0


def unpack(y, n):
    return (y[:3 * n].reshape(n, 3), y[3 * n:6 * n].reshape(n, 3),
            y[6 * n:7 * n])


# ---------------------------------------------------------------- EOS
def pressure(mu, E, prm, smooth=False):
    """Steinberg Mie-Grueneisen pressure.  mu = V0/V - 1, E = U/V0.

    smooth=False: the model's two branches (compressed formula for mu > 0,
    rho0 c^2 mu + (gamma0 + b mu) E for mu <= 0).
    smooth=True: compressed formula for all mu (analytic continuation; used
    inside event-delimited contact segments so the RHS is C-infinity there).
    """
    rho0, c, g0, b = prm["rho0"], prm["c"], prm["gamma0"], prm["b"]
    S1, S2, S3 = prm["S1"], prm["S2"], prm["S3"]
    mu = np.asarray(mu, dtype=float)
    den = 1.0 - (S1 - 1.0) * mu - S2 * mu ** 2 / (mu + 1.0) \
        - S3 * mu ** 3 / (mu + 1.0) ** 2
    pc = rho0 * c ** 2 * mu * (1.0 + (1.0 - 0.5 * g0) * mu - 0.5 * b * mu ** 2) \
        / den ** 2
    if not smooth:
        pc = np.where(mu > 0.0, pc, rho0 * c ** 2 * mu)
    return pc + (g0 + b * mu) * E


# ---------------------------------------------------------------- RHS
def _contacts(pos, prm, pairs):
    """Return I, J, d, n for the pairs considered in contact.

    pairs=None: automatic, d < r_i + r_j (the model as stated).
    pairs=(I, J): use exactly these pairs (event-delimited reference).
    """
    if pairs is None:
        I, J = prm["all_I"], prm["all_J"]
        dvec = pos[I] - pos[J]
        d = np.sqrt(np.einsum("ij,ij->i", dvec, dvec))
        sel = d < prm["radius"][I] + prm["radius"][J]
        I, J, dvec, d = I[sel], J[sel], dvec[sel], d[sel]
    else:
        I, J = pairs
        dvec = pos[I] - pos[J]
        d = np.sqrt(np.einsum("ij,ij->i", dvec, dvec))
    return I, J, d, dvec / d[:, None] if len(d) else dvec


def contact_fields(y, prm, pairs=None):
    """Volumes, pressures, dV/dt etc. (everything the RHS needs)."""
    n = prm["N"]
    pos, p, U = unpack(y, n)
    vel = p / prm["m"][:, None]
    I, J, d, nv = _contacts(pos, prm, pairs)
    V0 = prm["V0"]
    R = prm["radius"][I] + prm["radius"][J]
    s = d / R
    dVi = V0[I] * (s ** 3 - 1.0)
    dVj = V0[J] * (s ** 3 - 1.0)
    dVi_dd = 3.0 * V0[I] * s ** 2 / R
    dVj_dd = 3.0 * V0[J] * s ** 2 / R
    V = V0 + np.bincount(I, dVi, n) + np.bincount(J, dVj, n)
    mu = V0 / V - 1.0
    E = U / V0
    P = pressure(mu, E, prm, smooth=pairs is not None)
    ddot = np.einsum("ij,ij->i", nv, vel[I] - vel[J]) if len(d) else d
    dVdt = np.bincount(I, dVi_dd * ddot, n) + np.bincount(J, dVj_dd * ddot, n)
    return dict(I=I, J=J, d=d, n=nv, dVi_dd=dVi_dd, dVj_dd=dVj_dd, V=V,
                mu=mu, P=P, dVdt=dVdt, vel=vel)


def rhs(t, y, prm, pairs=None):
    """dy/dt for the N-particle model.  See module docstring for layout."""
    n = prm["N"]
    f = contact_fields(y, prm, pairs)
    I, J, P = f["I"], f["J"], f["P"]
    F = (P[I] * f["dVi_dd"] + P[J] * f["dVj_dd"])[:, None] * f["n"]
    dp = np.zeros((n, 3))
    np.add.at(dp, I, F)
    np.add.at(dp, J, -F)
    out = np.empty(7 * n)
    out[:3 * n] = f["vel"].ravel()
    out[3 * n:6 * n] = dp.ravel()
    out[6 * n:] = -P * f["dVdt"]
    return out


def energy(y, prm):
    n = prm["N"]
    y = np.asarray(y)
    if y.ndim == 1:
        _, p, U = unpack(y, n)
        return float(np.sum(p * p / (2.0 * prm["m"][:, None])) + U.sum())
    # (7N, K) array of states
    p = y[3 * n:6 * n].reshape(n, 3, -1)
    ke = np.sum(p * p, axis=1) / (2.0 * prm["m"][:, None])
    return ke.sum(axis=0) + y[6 * n:].sum(axis=0)


def default_atol(prm, tol):
    """Absolute tolerances scaled per component (length, momentum, energy)."""
    n = prm["N"]
    L = float(prm["radius"].min())
    vs = max(float(np.abs(prm["vel0"]).max()), 1.0)
    m = float(prm["m"].min())
    atol = np.empty(7 * n)
    # positions: scale = a typical compression depth (~ r v/c ~ 1e-2 r), not
    # r itself -- the solver integrates displacements from the segment start,
    # so this controls the error of d - (r_i + r_j) directly.
    atol[:3 * n] = tol * 1e-2 * L
    atol[3 * n:6 * n] = tol * m * vs
    atol[6 * n:] = tol * m * vs ** 2
    return atol


# solve_ivp's event root finder uses an absolute time tolerance of 4*eps
# (~9e-16); with t in seconds that is ~1e-13 m of relative travel, which
# matters because in multi-contact situations the force JUMPS at contact
# onset/separation (a compressed neighbour pushes at d = r_i + r_j).  So the
# reference integrates in tau = t / TIME_SCALE.
TIME_SCALE = 1e-6


def _ivp(fun, t0, t1, z0, method, rtol, atol, events=None, dense=False):
    ts = TIME_SCALE
    ft = (lambda tau, z: ts * fun(tau * ts, z))
    evs = None
    if events:
        evs = []
        for g in events:
            gt = (lambda tau, z, _g=g: _g(tau * ts, z))
            gt.terminal, gt.direction = g.terminal, g.direction
            evs.append(gt)
    s = solve_ivp(ft, (t0 / ts, t1 / ts), z0, method=method, rtol=rtol,
                  atol=atol, events=evs, dense_output=dense)
    if s.status < 0:
        raise RuntimeError(s.message)
    s.t = s.t * ts
    if events:
        s.t_events = [te * ts for te in s.t_events]
    if dense:
        s.sol = (lambda t, _sd=s.sol: _sd(t / ts))
    return s


# ---------------------------------------------------------------- reference
def solve_reference(case, rtol=1e-13, method="DOP853", atol_scale=None,
                    refine_peaks=True, keep_segments=False):
    """Event-located accurate solve.

    The contact set is kept fixed inside each integration segment; every
    onset (d = r_i + r_j, decreasing) and separation (increasing) is located
    as a terminal event and the integration is restarted there, so the kink
    of the force at d = r_i + r_j is never stepped over.  Inside a segment
    the compressed EOS branch is used analytically (smooth=True), so the
    dense output across an event step is that of a smooth problem.
    Minima of each contacting particle's volume (dV_i/dt = 0, upward) are
    located as non-terminal events: P_i, rho_i and U_i are monotone
    functions of V_i along a solution (dU_i = -P_i dV_i), so these are the
    pressure / density / temperature peaks.
    """
    prm = make_params(case)
    n = prm["N"]
    t_end = prm["t_end"]
    atol = default_atol(prm, rtol if atol_scale is None else atol_scale)
    y = initial_state(prm)
    H0 = energy(y, prm)
    AI, AJ = prm["all_I"], prm["all_J"]
    Rall = prm["radius"][AI] + prm["radius"][AJ]
    pos = y[:3 * n].reshape(n, 3)
    active = set(int(k) for k in np.nonzero(
        np.linalg.norm(pos[AI] - pos[AJ], axis=1) < Rall)[0])
    t = 0.0
    open_contacts = {k: 0.0 for k in active}
    contacts = []
    peaks = []            # (t, particle, V)
    max_err = 0.0
    nfev = 0
    nsteps = 0
    segments = []
    def step_to(fun, t0, z0, t1):
        """Integrate (no events) from t0 to t1: a real, error-controlled
        final step lands on t1 (instead of an interpolated event state)."""
        if t1 <= t0:
            return z0.copy(), 0
        s = _ivp(fun, t0, t1, z0, method, rtol, atol)
        return s.y[:, -1].copy(), s.nfev

    while t < t_end:
        act = sorted(active)
        pairs = (AI[act], AJ[act])
        # integrate displacements from the segment-start positions
        off = np.zeros(7 * n)
        off[:3 * n] = y[:3 * n]
        z0 = y - off
        fun = (lambda tt, zz, _p=pairs, _o=off: rhs(tt, zz + _o, prm, _p))
        events = []
        kinds = []
        for k in range(len(AI)):
            i, j, Rk = int(AI[k]), int(AJ[k]), float(Rall[k])
            dc0 = off[3 * i:3 * i + 3] - off[3 * j:3 * j + 3]

            def g(tt, zz, i=i, j=j, Rk=Rk, dc0=dc0):
                dx = dc0 + (zz[3 * i:3 * i + 3] - zz[3 * j:3 * j + 3])
                return math.sqrt(dx[0] ** 2 + dx[1] ** 2 + dx[2] ** 2) - Rk
            g.terminal = True
            g.direction = 1.0 if k in active else -1.0
            events.append(g)
            kinds.append(("pair", k))
        in_contact = sorted(set(pairs[0].tolist()) | set(pairs[1].tolist()))
        for i in in_contact:
            def gv(tt, zz, i=i, _p=pairs, _o=off):
                return contact_fields(zz + _o, prm, _p)["dVdt"][i]
            gv.terminal = False
            gv.direction = 1.0
            events.append(gv)
            kinds.append(("vmin", i))
        sol = _ivp(fun, t, t_end, z0, method, rtol, atol, events, dense=True)
        nfev += sol.nfev
        nsteps += len(sol.t) - 1
        segments.append((sol.t[0], sol.t[-1], pairs,
                         (lambda tt, _s=sol.sol, _o=off: _s(tt) + _o),
                         sol.t, sol.y + off[:, None]))
        Y = sol.y + off[:, None]
        max_err = max(max_err, float(np.max(np.abs(energy(Y, prm) - H0))) / H0)
        for (kind, idx), te, ye in zip(kinds, sol.t_events, sol.y_events):
            if kind == "vmin":
                for tk, yk in zip(te, ye):
                    peaks.append((float(tk), idx, yk + off, pairs, fun, t, z0, off))
        if sol.status == 1:
            # first terminal (pair) event
            hit = None
            for (kind, idx), te in zip(kinds, sol.t_events):
                if kind == "pair" and len(te):
                    if hit is None or te[0] < hit[0]:
                        hit = (float(te[0]), idx)
            t_ev, k = hit
            zev, nf = step_to(fun, t, z0, t_ev)
            nfev += nf
            t, y = t_ev, zev + off
            i, j = int(AI[k]), int(AJ[k])
            if k in active:
                active.discard(k)
                contacts.append(dict(pair=[i, j], t_start=open_contacts.pop(k),
                                     t_end=t))
            else:
                active.add(k)
                open_contacts[k] = t
        else:
            t = float(sol.t[-1])
            y = Y[:, -1].copy()
    for k, ts in open_contacts.items():
        contacts.append(dict(pair=[int(AI[k]), int(AJ[k])], t_start=ts, t_end=None))
    for cc in contacts:
        cc["duration"] = None if cc["t_end"] is None else cc["t_end"] - cc["t_start"]
    contacts.sort(key=lambda c: c["t_start"])

    # ---- peaks: evaluate at volume-minimum events (accurate root location)
    best = dict(P=-np.inf, rho=-np.inf, dT=-np.inf)
    for tk, i, yk, pairs, fun, ts0, zs0, off in peaks:
        # replace the interpolated event state by a stepped one
        zk, nf = step_to(fun, ts0, zs0, tk)
        nfev += nf
        yk = zk + off
        f = contact_fields(yk, prm, pairs)
        P = float(f["P"][i])
        rho = float(prm["m"][i] / f["V"][i])
        dT = float(yk[6 * n + i] / (prm["cp"][i] * prm["m"][i]))
        if P > best["P"]:
            best.update(P=P, P_t=tk, P_i=i)
        if rho > best["rho"]:
            best.update(rho=rho, rho_t=tk, rho_i=i)
        if dT > best["dT"]:
            best.update(dT=dT, dT_i=i)
    # ---- independent check of the peak: maximise P_i(t) on dense output
    P_dense = None
    if refine_peaks and peaks:
        P_dense = -np.inf
        for (t0s, t1s, pairs, dsol, _, _) in segments:
            inc = sorted(set(pairs[0].tolist()) | set(pairs[1].tolist()))
            if not inc:
                continue
            ts = np.linspace(t0s, t1s, 401)
            for i in inc:
                Pi = np.array([contact_fields(dsol(tt), prm, pairs)["P"][i] for tt in ts])
                k = int(np.argmax(Pi))
                a, b_ = ts[max(k - 1, 0)], ts[min(k + 1, len(ts) - 1)]
                r_ = minimize_scalar(lambda tt: -contact_fields(dsol(tt), prm, pairs)["P"][i],
                                     bounds=(a, b_), method="bounded",
                                     options=dict(xatol=1e-16))
                P_dense = max(P_dense, float(-r_.fun), float(Pi.max()))
    pos, p, U = unpack(y, n)
    out = dict(
        case=prm["name"], N=n, t_end=t_end, method=method, rtol=rtol,
        final_velocities=(p / prm["m"][:, None]).tolist(),
        final_positions=pos.tolist(),
        final_internal_energies=U.tolist(),
        peak_pressure=best["P"] if peaks else 0.0,
        peak_pressure_time=best.get("P_t"), peak_pressure_particle=best.get("P_i"),
        peak_pressure_dense_maximisation=P_dense,
        peak_density=best["rho"] if peaks else float(prm["rho0"].max()),
        peak_density_time=best.get("rho_t"),
        max_temperature_rise=best["dT"] if peaks else 0.0,
        contacts=contacts,
        contact_start=contacts[0]["t_start"] if contacts else None,
        contact_end=contacts[-1]["t_end"] if contacts else None,
        max_rel_energy_error=max_err,
        n_segments=len(segments), nfev=int(nfev), nsteps=int(nsteps),
    )
    if keep_segments:
        out["_segments"] = segments
    return out


def reference(case):
    """The reference solution (DOP853, rtol = 1e-13, event located)."""
    return solve_reference(case, rtol=1e-13, method="DOP853")


def load_reference(case, path=REFERENCE_JSON):
    """Read a stored reference (dict) from reference.json."""
    with open(path) as fh:
        return json.load(fh)[case]


# ---------------------------------------------------------------- 1-D check
def two_body_quadrature(prm, i, j, v_rel, rtol=1e-14):
    """Independent check for an isolated central collision of i and j.

    Along a contact U_k is a function of V_k only (dU_k/dV_k = -P(V_k,U_k)),
    and in the centre-of-mass frame 0.5 mu_red ddot^2 + U_i + U_j = KE_rel.
    Integrate U_i(d), U_j(d) from d = R downwards until U_i + U_j = KE_rel
    (d_min -> peak pressure/density/U), then the contact duration is
    2 * int_{d_min}^{R} dd / sqrt(2 (KE_rel - U_i - U_j) / mu_red).
    """
    R = float(prm["radius"][i] + prm["radius"][j])
    V0 = prm["V0"]
    mi, mj = float(prm["m"][i]), float(prm["m"][j])
    mred = mi * mj / (mi + mj)
    KE = 0.5 * mred * v_rel ** 2
    sub = lambda k: {key: float(np.asarray(prm[key])[k]) for key in MAT_KEYS}
    pi_, pj_ = sub(i), sub(j)

    def f(d, u):
        s = d / R
        out = np.empty(2)
        for q, (k, pk) in enumerate(((i, pi_), (j, pj_))):
            V = V0[k] * s ** 3
            mu = V0[k] / V - 1.0
            P = float(pressure(mu, u[q] / V0[k], pk, smooth=True))
            out[q] = -P * 3.0 * V0[k] * s ** 2 / R
        return out

    ev = lambda d, u: u[0] + u[1] - KE
    ev.terminal = True
    sol = solve_ivp(f, (R, 0.9 * R), [0.0, 0.0], method="DOP853", rtol=rtol,
                    atol=1e-30, events=ev, dense_output=True)
    dmin = float(sol.t_events[0][0])
    u_min = sol.y_events[0][0]
    res = {}
    for q, k in enumerate((i, j)):
        V = V0[k] * (dmin / R) ** 3
        mu = V0[k] / V - 1.0
        res[k] = dict(P=float(pressure(mu, u_min[q] / V0[k], sub(k), smooth=True)),
                      rho=float(prm["m"][k] / V), U=float(u_min[q]),
                      dT=float(u_min[q] / (prm["cp"][k] * prm["m"][k])))

    # Duration without cancellation: integrate back up from d_min with
    # d = d_min + s^2, state (U_i, U_j, gap = KE - U_i - U_j, t_half);
    # dt/ds = 2 s / sqrt(2 gap / mred) stays finite at s = 0 (gap ~ F s^2).
    def g2(s, y):
        d = dmin + s * s
        du = f(d, y[:2])
        dgap = -(du[0] + du[1]) * 2.0 * s
        if s == 0.0 or y[2] <= 0.0:
            Fm = -(du[0] + du[1])          # = d gap / d d at d_min
            dt = 2.0 / math.sqrt(2.0 * Fm / mred)
        else:
            dt = 2.0 * s / math.sqrt(2.0 * y[2] / mred)
        return [du[0] * 2.0 * s, du[1] * 2.0 * s, dgap, dt]
    s2 = solve_ivp(g2, (0.0, math.sqrt(R - dmin)), [u_min[0], u_min[1], 0.0, 0.0],
                   method="DOP853", rtol=rtol, atol=[1e-30, 1e-30, 1e-30, 1e-30])
    val = float(s2.y[3, -1])
    err = float(abs(s2.y[0, -1]) + abs(s2.y[1, -1]))  # U back at d = R (should be 0)
    return dict(d_min=dmin, duration=2.0 * val, U_at_R_residual=err,
                peak_pressure=max(r_["P"] for r_ in res.values()),
                peak_density=max(r_["rho"] for r_ in res.values()),
                max_temperature_rise=max(r_["dT"] for r_ in res.values()),
                per_particle=res)


# ---------------------------------------------------------------- helpers
def rel_vel_error(v, vref):
    """max-abs final-velocity error relative to max |v_ref|."""
    v = np.asarray(v, float)
    vref = np.asarray(vref, float)
    return float(np.max(np.abs(v - vref)) / np.max(np.abs(vref)))


def _fmt(res):
    lines = [f"== {res['case']}  ({res['method']}, rtol={res['rtol']:g}, "
             f"{res['n_segments']} segments, {res['nsteps']} steps, nfev={res['nfev']})"]
    for k, v in enumerate(res["final_velocities"]):
        lines.append(f"  v_final[{k}] = {v!r}")
    lines.append(f"  U_final            = {res['final_internal_energies']!r}")
    lines.append(f"  peak_pressure      = {res['peak_pressure']!r} Pa "
                 f"(particle {res['peak_pressure_particle']}, t={res['peak_pressure_time']!r})")
    lines.append(f"  (dense-max check)  = {res['peak_pressure_dense_maximisation']!r}")
    lines.append(f"  peak_density       = {res['peak_density']!r} kg/m^3")
    lines.append(f"  max dT = U/(cp m)  = {res['max_temperature_rise']!r} K")
    for c in res["contacts"]:
        lines.append(f"  contact {c['pair']}: t_start={c['t_start']!r} t_end={c['t_end']!r} "
                     f"duration={c['duration']!r}")
    lines.append(f"  max rel energy err = {res['max_rel_energy_error']!r}")
    return "\n".join(lines)


def convergence_study(cases=("paper", "chain3", "chain3_close")):
    """Compare DOP853 at several rtol and Radau against the stored rtol=1e-13."""
    import warnings
    rows = []
    for case in cases:
        ref = solve_reference(case, 1e-13, "DOP853", refine_peaks=False)
        for method, rtol in (("DOP853", 1e-11), ("DOP853", 1e-12),
                             ("DOP853", 2.5e-14), ("Radau", 1e-12), ("Radau", 1e-13)):
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                r = solve_reference(case, rtol, method, refine_peaks=False)
            el = time.perf_counter() - t0
            dv = rel_vel_error(r["final_velocities"], ref["final_velocities"])
            dP = abs(r["peak_pressure"] / ref["peak_pressure"] - 1.0)
            dr = abs(r["peak_density"] / ref["peak_density"] - 1.0)
            dtc = max(abs(a["t_end"] - b["t_end"]) for a, b in
                      zip(r["contacts"], ref["contacts"]) if a["t_end"] and b["t_end"])
            rows.append((case, method, rtol, dv, dP, dr, dtc, r["nfev"], el))
    print(f"{'case':13s} {'method':7s} {'rtol':>8s} {'dv_rel':>9s} {'dPpeak':>9s} "
          f"{'drho':>9s} {'dt_sep[s]':>9s} {'nfev':>7s} {'time':>6s}")
    for row in rows:
        print(f"{row[0]:13s} {row[1]:7s} {row[2]:8.1e} {row[3]:9.2e} {row[4]:9.2e} "
              f"{row[5]:9.2e} {row[6]:9.2e} {row[7]:7d} {row[8]:6.2f}")
    return rows


def quadrature_checks(refs):
    print("\n== independent 1-D quadrature check (isolated central collision)")
    for case, (i, j, vrel) in (("paper", (0, 1, 500.0)), ("chain3", (0, 1, 250.0))):
        prm = make_params(case)
        q = two_body_quadrature(prm, i, j, vrel)
        r = refs[case]
        c0 = r["contacts"][0]
        print(f"  {case}: quad P_peak={q['peak_pressure']!r} rho={q['peak_density']!r} "
              f"dT={q['max_temperature_rise']!r} duration={q['duration']!r}")
        print(f"  {case}: rel diff vs ODE reference: P {q['peak_pressure']/r['peak_pressure']-1:.2e}"
              f"  rho {q['peak_density']/r['peak_density']-1:.2e}"
              f"  dT {q['max_temperature_rise']/r['max_temperature_rise']-1:.2e}"
              f"  duration {q['duration']/c0['duration']-1:.2e}")


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    refs = {}
    t0 = time.perf_counter()
    for case in ("paper", "chain3", "chain3_close"):
        refs[case] = reference(case)
        print(_fmt(refs[case]))
    print(f"(reference solves: {time.perf_counter() - t0:.1f} s)")
    refs["meta"] = dict(
        generator="benches/peers/model_ref.py",
        solver="scipy solve_ivp DOP853, rtol=1e-13, atol=1e-13*(r_min, m v_max, m v_max^2), "
               "terminal events at contact onset/separation, restart per event, "
               "peaks located as dV_i/dt = 0 events",
        numpy=np.__version__, scipy=__import__("scipy").__version__)
    with open(REFERENCE_JSON, "w") as fh:
        json.dump(refs, fh, indent=1)
    print(f"wrote {REFERENCE_JSON}")
    quadrature_checks(refs)
    if "--convergence" in argv:
        print()
        convergence_study()


if __name__ == "__main__":
    main()
