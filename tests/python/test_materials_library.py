"""The shipped material library from Python and the command line: every entry loads with its
source, names and aliases resolve, unknown names suggest the nearest ones, each entry's EOS
reproduces Steinberg's Us-up fit, and `thermodem materials [NAME]` lists and shows them."""

from __future__ import annotations

import pytest

import thermodem as td

from conftest import cli


def test_every_library_material_loads_with_its_source() -> None:
    names = td.materials()
    assert len(names) == 23 and names[0] == "steel-4340"
    for n in names:
        m = td.Material.named(n)
        assert m.name == n
        assert m.source and "UCRL-MA-106439" in m.source, (n, m.source)
        assert m.poisson_ratio is None and m.thermal_conductivity is None
        for a in m.aliases:
            assert td.Material.named(a) == m, (n, a)


@pytest.mark.parametrize(
    "alias,name",
    [("aluminum-6061-t6", "aluminium-6061-t6"), ("al-6061-t6", "aluminium-6061-t6"),
     ("Aluminum_2024_T4", "aluminium-2024-t4"), ("copper", "copper-ofhc"),
     ("ti6al4v", "ti-6al-4v"), ("lead", "lead")],
)
def test_aliases(alias: str, name: str) -> None:
    assert td.Material.named(alias).name == name
    s = td.Scene()
    s.add_particle((0, 0, 0), (0, 0, 0), 0.01, alias)
    assert s.materials[0].name == name


def test_unknown_name_suggests_the_nearest() -> None:
    with pytest.raises(td.SceneError, match="nearest library names: tungsten") as e:
        td.Material.named("tungstem")
    assert e.value.field == "material"
    with pytest.raises(td.SceneError, match="aluminium-6061-t6") as e:
        td.Scene().add_particle((0, 0, 0), (0, 0, 0), 0.01, "aluminum-6061")
    assert e.value.field == "particles[0].material"


def test_library_values_keep_their_gaps() -> None:
    # G0 and the melting curve from Uintah's SCG files where cited; None elsewhere.
    cu = td.Material.named("copper-ofhc")
    assert (cu.shear_modulus, cu.melt_temperature, cu.melt_a) == (47.7e9, 1790.0, 1.5)
    mo = td.Material.named("molybdenum")
    assert mo.shear_modulus == 125.0e9 and mo.melt_temperature is None
    for n in ("steel-4340", "gold", "uranium"):
        m = td.Material.named(n)
        assert (m.shear_modulus, m.melt_temperature, m.melt_a) == (None, None, None), n


@pytest.mark.parametrize("name", td.materials())
def test_hugoniot_matches_the_us_up_fit(name: str) -> None:
    m = td.Material.named(name)
    top = m.hugoniot_up_max
    assert 1000.0 < top <= 10_000.0 * (1 + 1e-12)
    for k in range(1, 9):
        up = top * k / 8
        h = m.hugoniot(up)
        us = h["us"]
        fit = m.sound_speed + m.s1 * up + m.s2 * up**2 / us + m.s3 * up**3 / us**2
        assert us == pytest.approx(fit, rel=1e-10)
        assert h["pressure"] == pytest.approx(m.density * us * up, rel=1e-12)
        assert h["compression"] == pytest.approx(us / (us - up), rel=1e-10)
        assert h["eos_pressure"] == pytest.approx(h["pressure"], rel=1e-8)
    with pytest.raises(td.SceneError, match="up"):
        m.hugoniot(top * 1.01)


def test_cli_lists_the_library() -> None:
    p = cli("materials")
    assert p.returncode == 0, p.stderr
    lines = p.stdout.strip().splitlines()
    assert lines[0].split()[:6] == ["name", "rho0", "kg/m3", "C0", "m/s", "S1"]
    assert len(lines) == 1 + len(td.materials())
    for n, line in zip(td.materials(), lines[1:]):
        m = td.Material.named(n)
        cols = line.split()
        assert cols[0] == n
        assert [float(c) for c in cols[1:6]] == pytest.approx(
            [m.density, m.sound_speed, m.s1, m.gamma0, m.specific_heat], rel=1e-5)
        assert m.source in line


def test_cli_shows_one_entry_with_its_hugoniot() -> None:
    p = cli("materials", "aluminum-6061-t6")
    assert p.returncode == 0, p.stderr
    out = p.stdout
    assert out.splitlines()[0].split() == ["name", "aluminium-6061-t6"]
    assert "source" in out and "SCG_Aluminum6061-T6.xml" in out
    assert "Principal Hugoniot" in out
    rows = [r.split() for r in out.split("Principal Hugoniot")[1].strip().splitlines()[2:]]
    assert len(rows) == 8
    m = td.Material.named("aluminium-6061-t6")
    for up, us, comp, p_fit, p_eos in ([float(c) for c in r] for r in rows):
        assert p_fit == pytest.approx(m.density * us * up / 1e9, rel=1e-3)
        assert p_eos == pytest.approx(p_fit, abs=1e-3)
        assert comp == pytest.approx(us / (us - up), rel=1e-3)


def test_cli_shows_aliases() -> None:
    p = cli("materials", "cu")
    assert p.returncode == 0, p.stderr
    assert [l for l in p.stdout.splitlines() if l.startswith("aliases")][0].split()[1:] == [
        "copper,", "cu,", "ofhc-copper"]


def test_cli_unknown_material_is_one_line() -> None:
    p = cli("materials", "coper")
    assert p.returncode == 1 and p.stdout == ""
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("thermodem: error: ")
    assert "coper" in lines[0] and "copper-ofhc" in lines[0]


INLINE = """
[[materials]]
name = "mine"
density = 8930.0
sound_speed = 3940.0
gamma0 = 2.02
b = 0.47
s1 = {s1}
specific_heat = {cp}

[[particles]]
position = [0.0, 0.0, 0.0]
radius = 0.01
material = "mine"
"""


@pytest.mark.parametrize(
    "s1,cp,field",
    [(1.489, -383.0, "specific_heat"), (1.489, 0.0, "specific_heat"),
     (2000.0, 383.0, "s1")],
)
def test_bad_inline_material_names_the_field(s1: float, cp: float, field: str) -> None:
    # A negative or zero c_p, and an S1 whose Hugoniot is singular at once (the cold curve's
    # denominator 1 - (S1 - 1) mu reaches zero at mu = 1/1999, below the 1e-3 a material must
    # reach), are SceneErrors naming the material and the field.
    with pytest.raises(td.SceneError, match=field) as e:
        td.Scene.from_toml_str(INLINE.format(s1=s1, cp=cp))
    assert '"mine"' in str(e.value)
