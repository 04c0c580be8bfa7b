"""The paper's example (Son et al., §IV, Table I): its printed figures beside ours.

The rows are those of docs/PAPER.md; the "required" column is what tests/paper.rs and
tests/python/test_paper.py assert. The paper prints c_s0 = 457.8 m/s, a unit slip of
Steinberg's 0.4578 cm/μs; thermodem uses 4578 m/s (docs/MODEL.md).
"""

from __future__ import annotations

from typing import Any, Dict, List, Tuple

#: Initial speed of each sphere [m/s] and steel's specific heat [J/(kg K)] (Table I).
V0 = 250.0
CP = 448.0
#: The temperature rise the first law gives: all kinetic energy stored, v0²/(2 c_p) [K].
TEMPERATURE_RISE = V0**2 / (2 * CP)


def table(summary: Dict[str, Any]) -> List[Tuple[str, str, str, str]]:
    """Rows (quantity, paper, thermodem, required) for a summary of the paper's run."""

    def us(x: Any) -> str:
        return "none" if x is None else f"{x * 1e6:.4f} μs"

    v = summary["final_velocities"]
    vel = ", ".join(f"{p[0]:.9f}" for p in v) + " m/s"
    t_max = summary["max_temperature"]
    return [
        ("contact start", "10 μs", us(summary["contact_start"]), "10.000 μs ± 1 ns"),
        ("contact duration", "4.4 μs", us(summary["contact_duration"]), "4.407 μs ± 0.005 μs"),
        (
            "peak pressure",
            "97.9 kbar",
            f"{summary['peak_pressure'] / 1e8:.2f} kbar",
            "98.2 kbar ± 0.6 %",
        ),
        ("peak density", "8237 kg/m³", f"{summary['peak_density']:.2f} kg/m³", "8239 kg/m³ ± 0.05 %"),
        (
            "max temperature rise",
            "95.9 °C − T0",
            f"{summary['max_temperature_rise']:.6f} K",
            f"v0²/(2 c_p) = {TEMPERATURE_RISE:.6f} K ± 1e-6 rel.",
        ),
        ("max temperature", "95.9 °C", f"{t_max - 273.15:.2f} °C (T0 = 25 °C)", "T0 + rise"),
        ("final velocities", "exchange", vel, "∓250 m/s ± 1e-6 rel."),
        ("max ΔE/E during run", '"conserved"', f"{summary['max_energy_error']:.2e}", "≤ 1e-12"),
    ]


def holds(summary: Dict[str, Any]) -> List[bool]:
    """Whether each row's requirement (`table`'s last column) holds for `summary`: the
    assertions of tests/paper.rs on the paper's RK4 run at dt = 1 ns."""

    def rel(x: Any, ref: float, tol: float) -> bool:
        return x is not None and abs(x / ref - 1.0) <= tol

    start, dur = summary["contact_start"], summary["contact_duration"]
    rise = summary["max_temperature_rise"]
    v = summary["final_velocities"]
    return [
        start is not None and abs(start - 10e-6) <= 1e-9,
        dur is not None and abs(dur - 4.407e-6) <= 0.005e-6,
        rel(summary["peak_pressure"] / 1e8, 98.2, 0.006),
        rel(summary["peak_density"], 8239.0, 5e-4),
        rel(rise, TEMPERATURE_RISE, 1e-6),
        abs(summary["max_temperature"] - (298.15 + rise)) <= 1e-6 * (298.15 + abs(rise)),
        len(v) == 2 and rel(v[0][0], -V0, 1e-6) and rel(v[1][0], V0, 1e-6),
        summary["max_energy_error"] <= 1e-12,
    ]


def failed(summary: Dict[str, Any]) -> List[str]:
    """The quantities whose requirement does not hold."""
    return [r[0] for r, ok in zip(table(summary), holds(summary)) if not ok]


def render(summary: Dict[str, Any], version: str) -> str:
    """The table as Markdown, with a header line naming the run. The last column says whether
    each requirement holds (✓) or not (✗)."""
    rows = [r + ("✓" if ok else "✗",) for r, ok in zip(table(summary), holds(summary))]
    head = ("quantity", "paper", "thermodem", "required", "holds")
    widths = [max(len(r[i]) for r in rows + [head]) for i in range(5)]

    def line(cells: Tuple[str, ...]) -> str:
        return "| " + " | ".join(c.ljust(w) for c, w in zip(cells, widths)) + " |"

    out = [
        f"thermodem {version} — the paper's example (Son et al., Table I): "
        f"{summary['stepper']} at dt = {summary['dt']:g} s, {summary['steps']} steps, "
        f"{summary['wall_time'] * 1e3:.1f} ms stepping",
        "",
        line(head),
        "| " + " | ".join("-" * w for w in widths) + " |",
    ]
    out += [line(r) for r in rows]
    bad = failed(summary)
    out += [""]
    if bad:
        out += [
            f"✗ {len(bad)} of {len(rows)} requirements do not hold ({', '.join(bad)}): they are "
            "set for RK4 at dt = 1 ns, the paper's run.",
        ]
    out += [
        "c_s0 = 4578 m/s (the paper prints 457.8 m/s, a unit slip). Discrepancies with the paper",
        "are explained in docs/PAPER.md and docs/MODEL.md.",
    ]
    return "\n".join(out)
