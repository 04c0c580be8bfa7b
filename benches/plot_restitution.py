"""Plot the restitution sweep written by `cargo run --release --example restitution -- FILE.csv`.

Usage: python benches/plot_restitution.py FILE.csv docs/img/restitution.png  (needs matplotlib)
"""
import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main(src: str, dst: str) -> None:
    rows = list(csv.DictReader(open(src)))
    vel = [r for r in rows if r["sweep"] == "velocity"]
    coef = [r for r in rows if r["sweep"] == "coefficient" and float(r["k"]) > 0]
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2))
    v = [float(r["v0_m_s"]) for r in vel]
    a.plot(v, [float(r["restitution"]) for r in vel], "o-", label="restitution")
    a.set_xlabel("impact speed per sphere [m/s]")
    a.set_ylabel("coefficient of restitution")
    a.set_ylim(0, 1)
    a.grid(alpha=0.3)
    a2 = a.twinx()
    a2.plot(v, [float(r["final_T_C"]) for r in vel], "s--", color="C3", label="final temperature")
    a2.set_ylabel("temperature after separation [°C]", color="C3")
    a.set_title("LS-DYNA bulk viscosity (0.06, 1.5), steel on steel")
    k = [float(r["k"]) for r in coef]
    b.semilogx(k, [float(r["restitution"]) for r in coef], "o-", label="restitution")
    b.set_xlabel("viscosity scale k (coefficients k·(0.06, 1.5))")
    b.set_ylabel("coefficient of restitution")
    b.grid(alpha=0.3)
    b2 = b.twinx()
    b2.semilogx(k, [float(r["final_T_C"]) for r in coef], "s--", color="C3")
    b2.axhline(95.9, color="k", lw=0.8, ls=":")
    b2.text(k[0], 95.0, "paper: 95.9 °C", va="top", fontsize=8)
    b2.set_ylabel("temperature after separation [°C]", color="C3")
    b.set_title("250 m/s per sphere, T0 = 25 °C")
    fig.tight_layout()
    fig.savefig(dst, dpi=110)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
