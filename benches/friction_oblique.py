#!/usr/bin/env python3
"""Oblique impact of a sphere on a frictional wall, over a sweep of incidence angles.

    python3 benches/friction_oblique.py [--out docs/img/friction_oblique.png]

A steel sphere (r = 1 cm, G0 = 77 GPa, nu = 0.29) hits a rigid wall with normal speed
v_n = 10 m/s, tangential speed v_t and no spin; sphere and wall have mu = 0.1. With e the
normal restitution of each run, it prints and plots, against Psi_1 = v_t / (mu (1+e) v_n),

* Psi_2 = (v_t' - r w') / (mu (1+e) v_n): the contact point's exit tangential velocity;
* r w' / (mu (1+e) v_n): the exit spin,

beside Coulomb's rigid-body lines (rolling without slip at exit for Psi_1 < 7/2, gross
sliding past it: Psi_2 = Psi_1 - 7/2 and r w' = 5/2 mu (1+e) v_n). Below the sliding
threshold the elastic tangential spring governs, as in the regimes of Maw, Barber and
Fawcett (Wear 38, 101 (1976)) and in Thornton's and Chung & Ooi's DEM benchmarks: while the
contact sticks, the contact point oscillates on the spring at sqrt(7/2 k_t/k_n) = 1.7 times
the normal frequency, so over one contact its phase runs about 1.7 pi and it leaves with
about cos(1.7 pi) = 0.6 of its incoming tangential velocity (the model's normal force is
close to linear, so this ratio does not depend on the speed).
"""

import argparse
from pathlib import Path

import numpy as np

import thermodem as td

SCENE = """
[run]
stepper = "verlet"
dt = 1e-10
t_end = 4e-6
record_every = 1000000

[[materials]]
name = "steel-frictional"
density = 7810.0
sound_speed = 4578.0
gamma0 = 1.67
b = 0.43
s1 = 1.33
specific_heat = 448.0
shear_modulus = 77e9
poisson_ratio = 0.29
friction = {mu}

[[particles]]
position = [0.0, 0.0, 0.0100001]
velocity = [{vt}, 0.0, -{vn}]
radius = 0.01
material = "steel-frictional"

[[walls]]
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
friction = {mu}
"""


def one(mu: float, vn: float, vt: float, r: float = 0.01) -> tuple:
    run = td.simulate(td.Scene.from_toml_str(SCENE.format(mu=mu, vn=vn, vt=vt)))
    v, w = run.velocity[-1, 0], run.angular_velocity[-1, 0]
    e = v[2] / vn
    scale = mu * (1 + e) * vn
    # The friction force -x at the contact point below the centre spins the sphere about +y;
    # the contact point's velocity is v_x - r w_y.
    psi1 = vt / scale
    psi2 = (v[0] - r * w[1]) / scale
    spin = r * w[1] / scale
    return psi1, psi2, spin, e


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=None, help="write the figure here (PNG)")
    args = ap.parse_args()
    mu, vn = 0.1, 10.0
    # Psi_1 from 0.05 to 8 (v_t = Psi_1 mu (1+e) v_n with e close to 1).
    rows = [one(mu, vn, vt) for vt in np.linspace(0.1, 16.0, 33)]
    print(f"{'Psi_1':>9}{'Psi_2':>10}{'r w/(mu(1+e)v_n)':>18}{'e':>10}   rigid-body Psi_2, spin")
    for p1, p2, s, e in rows:
        rig2 = max(p1 - 3.5, 0.0)
        rigs = min(5.0 / 7.0 * p1, 2.5)
        print(f"{p1:9.4f}{p2:10.4f}{s:18.5f}{e:10.6f}   {rig2:.4f}, {rigs:.5f}")
    if args.out:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        p1 = np.array([r[0] for r in rows])
        fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
        x = np.linspace(0.0, p1.max(), 400)
        a.plot(p1, [r[1] for r in rows], "o-", label="thermodem")
        a.plot(x, np.maximum(x - 3.5, 0), "k--", label="rigid body (Coulomb)")
        a.set_xlabel(r"$\Psi_1 = v_t / \mu(1+e)v_n$")
        a.set_ylabel(r"$\Psi_2 = (v_t' - r\omega')/\mu(1+e)v_n$")
        a.legend()
        a.set_title("exit tangential velocity of the contact point")
        b.plot(p1, [r[2] for r in rows], "o-", label="thermodem")
        b.plot(x, np.minimum(5 / 7 * x, 2.5), "k--", label="rigid body (Coulomb)")
        b.set_xlabel(r"$\Psi_1$")
        b.set_ylabel(r"$r\omega' / \mu(1+e)v_n$")
        b.legend()
        b.set_title("exit spin")
        fig.suptitle(rf"steel sphere on a wall, $\mu$ = {mu}, $v_n$ = {vn} m/s, r = 1 cm")
        fig.tight_layout()
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.out, dpi=110)
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
