//! The melting watch (`docs/MODEL.md` §Melting): each particle's homologous temperature
//! T/T_m(ρ) against its material's Steinberg melting curve, its largest value over the run,
//! and the first time each particle passes 1.
//!
//! The model melts nothing: the watch only reports (`on_melt = "warn"`) or stops the run
//! (`"stop"`, [`Error::Melted`]). A run builds a watch only when `on_melt` is not `"ignore"`
//! and some material of the scene has a melting curve; otherwise nothing here runs.

use crate::error::{Error, Result};
use crate::material::{Material, MeltingCurve};
use crate::model::Eval;
use crate::settings::OnMelt;
use crate::state::{Properties, State};
use serde::{Deserialize, Serialize};

/// The first time a particle's temperature passed its melting temperature.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeltEvent {
    /// The particle, in the scene's numbering.
    pub particle: usize,
    /// The end of the step at which T first exceeded T_m [s].
    pub time: f64,
    /// Its temperature then [K].
    pub temperature: f64,
    /// Its melting temperature T_m(ρ) then [K].
    pub melting_temperature: f64,
    /// Its density then [kg/m³].
    pub density: f64,
}

/// The watch of a run whose scene has at least one material with a melting curve.
pub(crate) struct MeltWatch {
    stop: bool,
    /// Each material's curve, `None` for a material without one (skipped).
    curves: Vec<Option<MeltingCurve>>,
    names: Vec<String>,
    /// Per particle, in the run's numbering: a particle is looked at exactly only when
    /// U >= f·low[i] − high[i], with f = min(max T/T_m so far, 1), low = floor·m c_p and
    /// high = T0 m c_p (that is T >= f·floor), or when its volume exceeds its rest volume
    /// (ρ < ρ0, where T_m may be below the floor). `low` is +∞ for particles without a curve.
    low: Vec<f64>,
    high: Vec<f64>,
    melted: Vec<bool>,
    max_homologous: f64,
    events: Vec<MeltEvent>,
}

/// The homologous temperature T/T_m of particle `i`, with T_m and ρ, or `None` without a curve.
#[inline]
fn homologous(
    curve: &MeltingCurve,
    i: usize,
    st: &State,
    ev: &Eval,
    props: &Properties,
) -> (f64, f64, f64, f64) {
    let t = props.temperature(i, st.internal_energy[i]);
    let rho = props.mass[i] / ev.volume[i];
    let tm = curve.at(rho);
    (t / tm, t, tm, rho)
}

impl MeltWatch {
    /// The watch of a run of `materials` with constants `props` (the run's numbering), or
    /// `None` when `on_melt` is `"ignore"` or no material has a melting curve.
    pub(crate) fn new(materials: &[Material], props: &Properties, on_melt: OnMelt) -> Option<Self> {
        if on_melt == OnMelt::Ignore {
            return None;
        }
        let curves: Vec<Option<MeltingCurve>> = materials
            .iter()
            .map(Material::melting_curve_if_known)
            .collect();
        if curves.iter().all(Option::is_none) {
            return None;
        }
        let floors: Vec<f64> = materials
            .iter()
            .zip(&curves)
            .map(|(m, c)| {
                c.map_or(f64::INFINITY, |c| {
                    let mu = m.eos().mu_max();
                    c.floor(1.0 + mu)
                })
            })
            .collect();
        let n = props.len();
        let heat = |i: usize| props.specific_heat[i] * props.mass[i];
        Some(MeltWatch {
            stop: on_melt == OnMelt::Stop,
            curves,
            names: materials.iter().map(|m| m.name.clone()).collect(),
            low: (0..n)
                .map(|i| floors[props.material[i] as usize] * heat(i))
                .collect(),
            high: (0..n).map(|i| props.t0[i] * heat(i)).collect(),
            melted: vec![false; n],
            max_homologous: f64::NEG_INFINITY,
            events: Vec::new(),
        })
    }

    /// The names of the materials of the scene that have no melting curve (not watched).
    pub(crate) fn unwatched(materials: &[Material]) -> Vec<String> {
        materials
            .iter()
            .filter(|m| m.melting_curve_if_known().is_none())
            .map(|m| m.name.clone())
            .collect()
    }

    /// Looks at the state `(st, ev)` at time `t` (`props` in the run's numbering, `scene_index`
    /// mapping its particles to the scene's). With `on_melt = "stop"` the first particle past
    /// T_m is [`Error::Melted`] (in the run's numbering, which the loop maps back).
    pub(crate) fn observe(
        &mut self,
        t: f64,
        (st, ev): (&State, &Eval),
        props: &Properties,
        scene_index: impl Fn(usize) -> usize,
    ) -> Result<()> {
        let f = self.max_homologous.min(1.0);
        for i in 0..st.len() {
            let u = st.internal_energy[i];
            if !(u >= f * self.low[i] - self.high[i] || ev.volume[i] > props.rest_volume[i]) {
                continue;
            }
            let m = props.material[i] as usize;
            let Some(curve) = &self.curves[m] else {
                continue;
            };
            let (h, temp, tm, rho) = homologous(curve, i, st, ev, props);
            if h > self.max_homologous {
                self.max_homologous = h;
            }
            if h > 1.0 && !self.melted[i] {
                if self.stop {
                    return Err(Error::Melted {
                        particle: i,
                        time: t,
                        temperature: temp,
                        melting_temperature: tm,
                        homologous: h,
                        density: rho,
                        material: self.names[m].clone(),
                    });
                }
                self.melted[i] = true;
                self.events.push(MeltEvent {
                    particle: scene_index(i),
                    time: t,
                    temperature: temp,
                    melting_temperature: tm,
                    density: rho,
                });
            }
        }
        Ok(())
    }

    /// Follows a renumbering: new particle k is old particle `order[k]`.
    pub(crate) fn permute(&mut self, order: &[u32]) {
        self.low = crate::state::permuted(&self.low, order);
        self.high = crate::state::permuted(&self.high, order);
        self.melted = crate::state::permuted(&self.melted, order);
    }

    /// The watch's state for a checkpoint (`run::checkpoint`): per particle in the run's
    /// numbering whether it has passed T_m, the largest T/T_m so far, and the passings.
    pub(crate) fn state(&self) -> (&[bool], f64, &[MeltEvent]) {
        (&self.melted, self.max_homologous, &self.events)
    }

    /// Takes the state of a resumed run ([`MeltWatch::state`]); `melted` must be one per
    /// particle.
    pub(crate) fn restore(
        &mut self,
        melted: Vec<bool>,
        max_homologous: f64,
        events: Vec<MeltEvent>,
    ) {
        if melted.len() == self.melted.len() {
            self.melted = melted;
        }
        self.max_homologous = max_homologous;
        self.events = events;
    }

    /// The largest T/T_m of a watched particle, and the first passings in time order.
    pub(crate) fn finish(self) -> (f64, Vec<MeltEvent>) {
        (self.max_homologous, self.events)
    }
}
