//! Steinberg's Us–up fit, the EOS's principal Hugoniot, the 1-D impedance match and the
//! melting curve, all from a [`Material`]'s coefficients (`docs/MATERIALS.md`).

use super::Material;
use crate::error::{Error, Result};

/// One point of a shock Hugoniot, SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HugoniotPoint {
    /// Particle velocity up [m/s].
    pub up: f64,
    /// Shock velocity Us [m/s].
    pub us: f64,
    /// Pressure P = rho0 Us up [Pa].
    pub pressure: f64,
    /// rho/rho0 = Us/(Us - up) [-].
    pub compression: f64,
}

/// The highest particle velocity [m/s] of the Hugoniot checks and tables. Past it the fits of
/// steel (mu_max = 2.34) and titanium (a pole of its S2/S3 fit) run to particle velocities of
/// tens of km/s, far beyond any impact this code models.
pub const HUGONIOT_UP_CEILING: f64 = 10_000.0;

/// Bisection of a function that changes sign on [lo, hi] (f(lo) <= 0 < f(hi)), to the last bit.
fn bisect(mut lo: f64, mut hi: f64, f: impl Fn(f64) -> f64) -> f64 {
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if f(mid) <= 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

impl Material {
    /// 1 - S1 x - S2 x² - S3 x³ with x = up/Us: Steinberg's fit Us = C0 + S1 up + S2 up²/Us +
    /// S3 up³/Us² divided by Us reads Us = C0 / that.
    fn fit_denominator(&self, x: f64) -> f64 {
        1.0 - x * (self.s1 + x * (self.s2 + x * self.s3))
    }

    /// Steinberg's Us–up fit at up/Us = `x`.
    fn fit_at(&self, x: f64) -> HugoniotPoint {
        let us = self.sound_speed / self.fit_denominator(x);
        let up = x * us;
        HugoniotPoint {
            up,
            us,
            pressure: self.density * us * up,
            compression: 1.0 / (1.0 - x),
        }
    }

    /// The largest up/Us of the checked range: the EOS's last physical compression mu_max
    /// (x = mu_max/(1 + mu_max), moved below a pole of the fit where rounding puts it on the
    /// far side), or the compression at which the fit reaches [`HUGONIOT_UP_CEILING`].
    fn x_top(&self) -> f64 {
        let mu = self.eos().mu_max();
        let mut x = if mu.is_finite() { mu / (1.0 + mu) } else { 1.0 };
        let mut k = 0;
        while !(self.fit_denominator(x) > 0.0 && self.fit_at(x).up.is_finite()) && k < 200 {
            x *= 1.0 - 1e-9;
            k += 1;
        }
        if self.fit_at(x).up > HUGONIOT_UP_CEILING {
            x = bisect(0.0, x, |x| self.fit_at(x).up - HUGONIOT_UP_CEILING);
        }
        x
    }

    /// The particle velocity [m/s] at which the checked range of Steinberg's fit ends: the
    /// EOS's last physical compression mu_max, or [`HUGONIOT_UP_CEILING`] if that comes first.
    pub fn hugoniot_up_max(&self) -> f64 {
        self.fit_at(self.x_top()).up
    }

    /// Steinberg's Us–up fit at particle velocity `up` [m/s], for 0 <= up <=
    /// [`Material::hugoniot_up_max`]; `None` outside (or where the fit's up is not
    /// monotonic in the compression, which no library material has).
    pub fn hugoniot_fit(&self, up: f64) -> Option<HugoniotPoint> {
        let x_top = self.x_top();
        if !(up >= 0.0 && up <= self.fit_at(x_top).up) {
            return None;
        }
        let x = bisect(0.0, x_top, |x| self.fit_at(x).up - up);
        let p = self.fit_at(x);
        ((p.up - up).abs() <= 1e-9 * (1.0 + up)).then_some(p)
    }

    /// The EOS's principal Hugoniot at compression mu = rho/rho0 - 1 > 0 [Pa]: the pressure
    /// P with P = P_c(mu) + Γ(mu) E and the Rankine–Hugoniot energy E = P x/2 per reference
    /// volume, x = mu/(1 + mu): P = P_c / (1 - Γ x/2).
    pub fn eos_hugoniot_pressure(&self, mu: f64) -> f64 {
        let eos = self.eos();
        let x = mu / (1.0 + mu);
        eos.cold_compression(mu).0 / (1.0 - 0.5 * eos.gruneisen(mu) * x)
    }

    /// The acoustic impedance rho0 C0 [kg/(m² s)].
    pub fn acoustic_impedance(&self) -> f64 {
        self.density * self.sound_speed
    }

    /// The melting temperature [K] at density `rho`, Steinberg's curve
    /// T_m = T_m0 exp(2a(1 - 1/η)) η^(2(γ0 - a - 1/3)), η = rho/rho0. An error naming the
    /// material and the field when it has no `melt_temperature` or `melt_a`.
    pub fn melting_temperature(&self, rho: f64) -> Result<f64> {
        Ok(self.melting_curve()?.at(rho))
    }

    /// Steinberg's melting curve of this material, or an error naming the material and the
    /// missing field ([`Material::melt_curve`]).
    pub fn melting_curve(&self) -> Result<MeltingCurve> {
        let (tm0, a) = self.melt_curve()?;
        Ok(self.curve_through(tm0, a))
    }

    /// Steinberg's melting curve of this material, `None` when it has no `melt_temperature`
    /// or `melt_a`: what a run asks of every material, without building the error.
    pub fn melting_curve_if_known(&self) -> Option<MeltingCurve> {
        let (tm0, a) = self.melt_temperature.zip(self.melt_a)?;
        Some(self.curve_through(tm0, a))
    }

    fn curve_through(&self, tm0: f64, a: f64) -> MeltingCurve {
        MeltingCurve {
            tm0,
            a,
            power: 2.0 * (self.gamma0 - a - 1.0 / 3.0),
            rho0: self.density,
        }
    }

    /// (T_m0, a), or an error naming the material and the missing field.
    pub fn melt_curve(&self) -> Result<(f64, f64)> {
        let missing = |field: &str| {
            Error::invalid(
                format!("material {:?}: {field}", self.name),
                "None",
                "the melting curve needs melt_temperature and melt_a (docs/MATERIALS.md)",
            )
        };
        Ok((
            self.melt_temperature
                .ok_or_else(|| missing("melt_temperature"))?,
            self.melt_a.ok_or_else(|| missing("melt_a"))?,
        ))
    }
}

/// Steinberg's melting curve T_m(ρ) = T_m0 exp(2a(1 − 1/η)) η^(2(γ0 − a − 1/3)), η = ρ/ρ0
/// (Steinberg 1996; the form of Uintah's `SCGMeltTemp::computeMeltingTemp`, with the EOS's
/// γ0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeltingCurve {
    /// T_m0 [K], the melting temperature at ρ0.
    pub tm0: f64,
    /// Steinberg's a [-].
    pub a: f64,
    /// 2(γ0 − a − 1/3) [-].
    pub power: f64,
    /// ρ0 [kg/m³].
    pub rho0: f64,
}

impl MeltingCurve {
    /// T_m [K] at density `rho` [kg/m³].
    #[inline]
    pub fn at(&self, rho: f64) -> f64 {
        let eta = rho / self.rho0;
        self.tm0 * (2.0 * self.a * (1.0 - 1.0 / eta)).exp() * eta.powf(self.power)
    }

    /// A lower bound of T_m over ρ0 <= ρ <= ρ0 η_max: T_m0 when the curve rises over that
    /// range (d ln T_m/dη = 2(a/η + (γ0 − a − 1/3))/η >= 0: a >= 0, and γ0 − a − 1/3 >= 0 or
    /// η_max <= a/(a + 1/3 − γ0)), which every library curve does up to its EOS's mu_max;
    /// else 0 (no bound).
    pub fn floor(&self, eta_max: f64) -> f64 {
        let c = 0.5 * self.power;
        let rises = self.a >= 0.0 && (c >= 0.0 || eta_max <= self.a / -c);
        if rises {
            self.tm0
        } else {
            0.0
        }
    }
}

/// The 1-D shock impedance match of `a` striking `b` head-on at closing speed `dv` [m/s]:
/// the interface pressure [Pa] at which both Hugoniots meet, P_a(up_a) = P_b(dv - up_a), and
/// up_a. `None` when the match falls outside either fit's range.
pub fn impedance_match(a: &Material, b: &Material, dv: f64) -> Option<(f64, f64)> {
    let (ma, mb) = (a.hugoniot_up_max(), b.hugoniot_up_max());
    let lo = (dv - mb).max(0.0);
    let hi = ma.min(dv);
    if !(dv > 0.0 && lo <= hi) {
        return None;
    }
    let f = |ua: f64| {
        let pa = a.hugoniot_fit(ua).map_or(f64::INFINITY, |p| p.pressure);
        let pb = b
            .hugoniot_fit((dv - ua).max(0.0))
            .map_or(f64::INFINITY, |p| p.pressure);
        pa - pb
    };
    if f(lo) > 0.0 || f(hi) < 0.0 {
        return None;
    }
    let ua = bisect(lo, hi, f);
    Some((a.hugoniot_fit(ua)?.pressure, ua))
}

/// The acoustic (elastic, low-speed) estimate of the interface pressure [Pa]:
/// Z_a Z_b/(Z_a + Z_b) dv, Z = rho0 C0.
pub fn acoustic_match(a: &Material, b: &Material, dv: f64) -> f64 {
    let (za, zb) = (a.acoustic_impedance(), b.acoustic_impedance());
    za * zb / (za + zb) * dv
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::{library, library_entries, Material};

    /// Steinberg's EOS rows as FronTier's mg-eos.c prints them (g/cc, cm/us, -, -, -,
    /// Mbar cc/(g K)): an independent transcription in other units, so that a unit slip in
    /// data/materials.toml (the paper's 457.8 m/s) fails here.
    const REFERENCE: [(&str, [f64; 6]); 23] = [
        ("steel-4340", [7.810, 0.4578, 1.330, 0.0, 0.0, 0.448e-5]),
        (
            "stainless-steel-304",
            [7.900, 0.4570, 1.490, 0.0, 0.0, 0.423e-5],
        ),
        ("copper-ofhc", [8.930, 0.3940, 1.489, 0.0, 0.0, 0.383e-5]),
        (
            "aluminium-1100-o",
            [2.707, 0.5386, 1.339, 0.0, 0.0, 0.884e-5],
        ),
        (
            "aluminium-2024-t4",
            [2.785, 0.5328, 1.338, 0.0, 0.0, 0.863e-5],
        ),
        (
            "aluminium-6061-t6",
            [2.703, 0.5240, 1.400, 0.0, 0.0, 0.885e-5],
        ),
        (
            "aluminium-7075-t6",
            [2.804, 0.5200, 1.360, 0.0, 0.0, 0.848e-5],
        ),
        ("tantalum", [16.690, 0.3410, 1.200, 0.0, 0.0, 0.135e-5]),
        ("tungsten", [19.300, 0.4030, 1.237, 0.0, 0.0, 0.129e-5]),
        (
            "tungsten-carbide",
            [14.900, 0.5190, 1.160, 0.0, 0.0, 0.160e-5],
        ),
        ("titanium", [4.510, 0.5020, 1.536, -5.138, 10.82, 0.500e-5]),
        ("ti-6al-4v", [4.419, 0.5130, 1.028, 0.0, 0.0, 0.525e-5]),
        ("lead", [11.340, 0.2006, 1.429, 0.8506, -1.64, 0.124e-5]),
        ("gold", [19.300, 0.3080, 1.560, 0.0, 0.0, 0.128e-5]),
        ("silver", [10.490, 0.3270, 1.550, 0.0, 0.0, 0.233e-5]),
        ("platinum", [21.440, 0.3640, 1.540, 0.0, 0.0, 0.128e-5]),
        ("molybdenum", [10.200, 0.5143, 1.255, 0.0, 0.0, 0.243e-5]),
        ("beryllium-s200", [1.850, 0.8000, 1.124, 0.0, 0.0, 1.820e-5]),
        (
            "magnesium-az31b-h24",
            [1.780, 0.4520, 1.242, 0.0, 0.0, 0.999e-5],
        ),
        ("uranium", [19.050, 0.2480, 1.530, 0.0, 0.0, 0.108e-5]),
        ("zinc", [7.139, 0.3030, 1.550, 0.0, 0.0, 0.389e-5]),
        ("tin", [7.287, 0.2590, 1.490, 0.0, 0.0, 0.220e-5]),
        (
            "lithium-fluoride",
            [2.638, 0.5150, 1.350, 0.0, 0.0, 1.560e-5],
        ),
    ];

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * a.abs().max(b.abs())
    }

    #[test]
    fn every_library_material_matches_the_reference_transcription() {
        for m in library() {
            let row = REFERENCE.iter().find(|(n, _)| *n == m.name);
            let [rho, c0, s1, s2, s3, cp] = row
                .unwrap_or_else(|| panic!("{}: add its Steinberg row to REFERENCE", m.name))
                .1;
            let want = [rho * 1e3, c0 * 1e4, s1, s2, s3, cp * 1e8];
            let got = [m.density, m.sound_speed, m.s1, m.s2, m.s3, m.specific_heat];
            for (k, (g, w)) in got.iter().zip(want).enumerate() {
                assert!(
                    close(*g, w, 1e-12),
                    "{} column {k}: {g} against {w}",
                    m.name
                );
            }
        }
    }

    #[test]
    fn every_library_material_is_physically_plausible() {
        // Catches unit slips a transcription check cannot (a new entry without a reference
        // row): metals and LiF have bulk moduli of 10-500 GPa and C0 of 1-10 km/s.
        for m in library() {
            let k = m.eos().bulk_modulus();
            assert!((1e10..5e11).contains(&k), "{}: rho0 C0² = {k:e} Pa", m.name);
            assert!((1e3..1e4).contains(&m.sound_speed), "{}: C0", m.name);
            assert!((1.0..2.5).contains(&m.s1), "{}: S1", m.name);
            if let Some(g) = m.shear_modulus {
                // Poisson's ratio from K and G must be physical.
                let nu = (3.0 * k - 2.0 * g) / (2.0 * (3.0 * k + g));
                assert!(
                    (0.0..0.5).contains(&nu),
                    "{}: K and G0 give nu = {nu}",
                    m.name
                );
            }
            if let Ok((tm0, _)) = m.melt_curve() {
                assert!((300.0..6000.0).contains(&tm0), "{}: T_m0 = {tm0}", m.name);
            }
        }
    }

    #[test]
    fn every_library_material_reproduces_its_us_up_fit() {
        for m in library() {
            let up_max = m.hugoniot_up_max();
            assert!(up_max > 500.0, "{}: up_max = {up_max}", m.name);
            let mut ups: Vec<f64> = (1..=10).map(|k| up_max * f64::from(k) / 10.0).collect();
            ups.extend(
                [100.0, 500.0, 1000.0, 2000.0]
                    .iter()
                    .filter(|&&u| u < up_max),
            );
            ups.sort_by(f64::total_cmp);
            ups.dedup_by(|a, b| (*a - *b).abs() < 1.0);
            let mut last = 0.0;
            let mut worst = 0.0_f64;
            let n = ups.len();
            for up in ups {
                let h = m
                    .hugoniot_fit(up)
                    .unwrap_or_else(|| panic!("{} at {up}", m.name));
                // The fit itself: Us = C0 + S1 up + S2 up²/Us + S3 up³/Us².
                let us = m.sound_speed
                    + m.s1 * up
                    + m.s2 * up * up / h.us
                    + m.s3 * up * up * up / (h.us * h.us);
                assert!(
                    close(h.us, us, 1e-10),
                    "{} up {up}: Us {} against {us}",
                    m.name,
                    h.us
                );
                assert!(close(h.up, up, 1e-10));
                assert!(close(h.pressure, m.density * h.us * up, 1e-12));
                assert!(close(h.compression, h.us / (h.us - up), 1e-10));
                // The EOS's principal Hugoniot at that compression.
                let p = m.eos_hugoniot_pressure(h.compression - 1.0);
                worst = worst.max((p - h.pressure).abs() / h.pressure);
                assert!(
                    close(p, h.pressure, 1e-12),
                    "{} up {up}: EOS {p:e} Pa against the fit's {:e} Pa",
                    m.name,
                    h.pressure
                );
                if up < up_max * 0.95 {
                    assert!(h.pressure > last, "{}: P not rising at {up}", m.name);
                    last = h.pressure;
                }
            }
            // `-- --nocapture` prints the table of docs/MATERIALS.md §Hugoniot checks.
            println!(
                "{:<20} up_max {:>7.0} m/s  P_max {:>7.1} GPa  {n:>2} points  worst |P_EOS/P_fit - 1| {worst:.1e}",
                m.name,
                up_max,
                m.hugoniot_fit(up_max).map_or(f64::NAN, |h| h.pressure) / 1e9
            );
        }
    }

    #[test]
    fn sign_slips_in_s2_and_s3_are_caught() {
        // The EOS with S2 and S3 of the wrong sign no longer reproduces the fit.
        for name in ["titanium", "lead"] {
            let m = Material::named(name).unwrap();
            let flipped = Material {
                s2: -m.s2,
                s3: -m.s3,
                ..m.clone()
            };
            let h = m.hugoniot_fit(0.5 * m.hugoniot_up_max()).unwrap();
            let p = flipped.eos_hugoniot_pressure(h.compression - 1.0);
            assert!(
                !close(p, h.pressure, 1e-3),
                "{name}: {p:e} {:e}",
                h.pressure
            );
        }
    }

    #[test]
    fn steel_at_the_papers_speed() {
        // 4340 at up = 250 m/s: Us = 4578 + 1.33 * 250 = 4910.5 m/s, P = 9.588 GPa.
        let h = Material::steel_4340().hugoniot_fit(250.0).unwrap();
        assert!(close(h.us, 4910.5, 1e-12) && close(h.pressure, 7810.0 * 4910.5 * 250.0, 1e-12));
        // Symmetric impact: the match is at dv/2, and the acoustic estimate is Z dv/2.
        let s = Material::steel_4340();
        let (p, ua) = impedance_match(&s, &s, 500.0).unwrap();
        assert!(close(ua, 250.0, 1e-9) && close(p, h.pressure, 1e-9));
        assert!(close(
            acoustic_match(&s, &s, 500.0),
            7810.0 * 4578.0 * 250.0,
            1e-12
        ));
    }

    #[test]
    fn impedance_match_of_different_metals() {
        let w = Material::named("tungsten").unwrap();
        let al = Material::named("aluminium-6061-t6").unwrap();
        let (p, uw) = impedance_match(&w, &al, 1000.0).unwrap();
        // The soft aluminium takes most of the particle velocity.
        assert!(uw < 300.0, "{uw}");
        let pal = al.hugoniot_fit(1000.0 - uw).unwrap().pressure;
        assert!(close(p, pal, 1e-9));
        assert!(p > acoustic_match(&w, &al, 1000.0));
    }

    #[test]
    fn impedance_table_of_three_pairs() {
        // docs/MATERIALS.md §Impedance matching (`-- --nocapture` prints it): the shock match
        // lies above the acoustic estimate by the Us(up) > C0 stiffening of both Hugoniots,
        // about S1 up/C0 of each side at low speed.
        for (a, b) in [
            ("tungsten", "aluminium-6061-t6"),
            ("copper-ofhc", "steel-4340"),
            ("titanium", "lead"),
        ] {
            let (ma, mb) = (Material::named(a).unwrap(), Material::named(b).unwrap());
            for dv in [100.0, 500.0, 2000.0] {
                let (p, ua) = impedance_match(&ma, &mb, dv).unwrap();
                let pb = mb.hugoniot_fit(dv - ua).unwrap().pressure;
                assert!(close(p, pb, 1e-9), "{a}/{b} at {dv}: {p:e} against {pb:e}");
                let pa = acoustic_match(&ma, &mb, dv);
                let ratio = p / pa;
                // Both Hugoniots are stiffer than their acoustic line: the ratio exceeds 1 and
                // is within the larger side's S1 dv/C0 of it.
                let bound = 1.0 + ma.s1.max(mb.s1) * dv / ma.sound_speed.min(mb.sound_speed);
                assert!(ratio > 1.0 && ratio < bound, "{a}/{b} at {dv}: {ratio}");
                println!(
                    "{a:>12} on {b:<18} dv {dv:>5.0} m/s  up_a {ua:>7.1} m/s  P_shock {:>7.3} GPa  P_acoustic {:>7.3} GPa  ratio {ratio:.4}",
                    p / 1e9,
                    pa / 1e9
                );
            }
        }
    }

    #[test]
    fn melting_curve_at_the_reference_density_and_missing() {
        let cu = Material::named("copper-ofhc").unwrap();
        assert_eq!(cu.melting_temperature(cu.density).unwrap(), 1790.0);
        // Compression raises T_m: exponent 2(2.02 - 1.5 - 1/3) > 0 and exp(2a(1 - 1/η)) > 1.
        assert!(cu.melting_temperature(1.1 * cu.density).unwrap() > 1790.0);
        let e = Material::steel_4340()
            .melting_temperature(7810.0)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("steel-4340") && e.contains("melt_temperature"),
            "{e}"
        );
        assert!(library_entries()
            .iter()
            .any(|e| e.material.melt_curve().is_ok()));
    }
}
