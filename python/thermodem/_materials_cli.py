"""`thermodem materials [NAME]`: the shipped material library, and one entry with its
Hugoniot table."""

from __future__ import annotations

import argparse
from typing import Any, List

from . import _core


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "materials",
        help="list the material library, or show one material with its Hugoniot",
        description="Without NAME: one line per library material (name, rho0, C0, S1, gamma0, "
        "c_p, source). With NAME (a name or an alias, e.g. aluminum-6061-t6): every field of "
        "the entry and its principal Hugoniot from Steinberg's Us-up fit beside the EOS's.",
    )
    p.add_argument("name", nargs="?", metavar="NAME", help="a library material")
    p.set_defaults(func=_cmd_materials)


def _fmt(v: Any) -> str:
    if v is None:
        return "None"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def listing() -> str:
    rows = [("name", "rho0 kg/m3", "C0 m/s", "S1", "gamma0", "c_p J/(kg K)", "source")]
    for n in _core.materials():
        m = _core.Material.named(n)
        rows.append((n, _fmt(m.density), _fmt(m.sound_speed), _fmt(m.s1), _fmt(m.gamma0),
                     _fmt(m.specific_heat), m.source or ""))
    widths = [max(len(r[k]) for r in rows) for k in range(6)]
    return "\n".join(
        "  ".join(c.ljust(w) if k == 0 else c.rjust(w) for k, (c, w) in enumerate(zip(r, widths)))
        + "  " + r[6]
        for r in rows
    )


def hugoniot_table(m: "_core.Material", n: int = 8) -> List[str]:
    """Steinberg's Us-up fit at n particle velocities to up_max, with the EOS's pressure."""
    up_max = m.hugoniot_up_max
    lines = [f"Principal Hugoniot to up_max = {up_max:.0f} m/s (the EOS's mu_max or 10 km/s, "
             "docs/MATERIALS.md):",
             f"{'up m/s':>10} {'Us m/s':>10} {'rho/rho0':>9} {'P fit GPa':>10} {'P EOS GPa':>10}"]
    for k in range(1, n + 1):
        h = m.hugoniot(up_max * k / n)
        lines.append(f"{h['up']:>10.1f} {h['us']:>10.1f} {h['compression']:>9.4f} "
                     f"{h['pressure'] / 1e9:>10.3f} {h['eos_pressure'] / 1e9:>10.3f}")
    return lines


def entry(name: str) -> str:
    m = _core.Material.named(name)
    d = m.to_dict()
    w = max(len(k) for k in d)
    out = [f"{k.ljust(w)}  {_fmt(v)}" for k, v in d.items()]
    out.append(f"{'aliases'.ljust(w)}  {', '.join(m.aliases) or '-'}")
    out.append("")
    out.extend(hugoniot_table(m))
    return "\n".join(out)


def _cmd_materials(args: argparse.Namespace) -> int:
    print(entry(args.name) if args.name else listing())
    return 0
