"""The paper's Figs. 2–5 from a run: velocity, pressure, temperature and the three energies
against time. Needs matplotlib (`pip install 'thermodem[plot]'`)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, List

if TYPE_CHECKING:
    from ._run import Run


def _pyplot():  # type: ignore[no-untyped-def]
    try:
        import matplotlib
    except ImportError:
        raise ImportError(
            "plotting needs matplotlib: pip install 'thermodem[plot]'"
        ) from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def paper_figures(run: "Run", directory: "str | Path") -> List[Path]:
    """Writes fig2_velocity.png, fig3_pressure.png, fig4_temperature.png and fig5_energy.png
    into `directory` (created if missing); returns their paths."""
    plt = _pyplot()
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    t_us = run.time * 1e6
    n = run.n_particles
    labels = [f"particle {i + 1}" for i in range(n)]
    written: List[Path] = []

    def save(fig, name: str) -> None:  # type: ignore[no-untyped-def]
        fig.tight_layout()
        p = out / name
        fig.savefig(p, dpi=120)
        plt.close(fig)
        written.append(p)

    fig, ax = plt.subplots(figsize=(6, 4))
    for i in range(n):
        ax.plot(t_us, run.velocity[:, i, 0], label=labels[i])
    ax.set(xlabel="time [μs]", ylabel="velocity $v_x$ [m/s]", title="Fig. 2: velocity")
    ax.grid(alpha=0.3)
    ax.legend()
    save(fig, "fig2_velocity.png")

    fig, ax = plt.subplots(figsize=(6, 4))
    for i in range(n):
        ax.plot(t_us, run.pressure[:, i] / 1e8, label=labels[i])
    ax.set(xlabel="time [μs]", ylabel="pressure [kbar]", title="Fig. 3: pressure")
    ax.grid(alpha=0.3)
    ax.legend()
    save(fig, "fig3_pressure.png")

    fig, ax = plt.subplots(figsize=(6, 4))
    for i in range(n):
        ax.plot(t_us, run.temperature[:, i] - 273.15, label=labels[i])
    ax.set(xlabel="time [μs]", ylabel="temperature [°C]", title="Fig. 4: temperature")
    ax.grid(alpha=0.3)
    ax.legend()
    save(fig, "fig4_temperature.png")

    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(t_us, run.kinetic_energy / 1e3, label="kinetic")
    ax.plot(t_us, run.internal_energy_total / 1e3, label="internal")
    ax.plot(t_us, run.total_energy / 1e3, label="total", linestyle="--")
    ax.set(xlabel="time [μs]", ylabel="energy [kJ]", title="Fig. 5: energies")
    ax.grid(alpha=0.3)
    ax.legend()
    save(fig, "fig5_energy.png")
    return written
