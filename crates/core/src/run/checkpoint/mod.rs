//! Checkpoints of fixed-step runs: the whole state of a run at a step boundary, written
//! atomically, from which [`resume`](crate::run::resume) continues the run bit for bit
//! (`docs/CHECKPOINTS.md`).
//!
//! A run continues bit for bit when it steps from the same numbers through the same
//! operations in the same order. So a checkpoint holds, besides the state (positions,
//! momenta, internal energies, spins and springs) and the step counter:
//! * the run's numbering of the particles (`run::numbering`), since the pair sums run in it;
//! * the neighbour lists and the positions of their last build, so that the resumed run sums
//!   the same pairs in the same order and rebuilds its lists at the same steps;
//! * the last evaluation (volumes, pressures, forces), which the next step starts from;
//! * the tracker's peaks, contact times, error origins and largest errors, so that the
//!   summary of a resumed run is the summary of the whole run.
//!
//! The container is `format`'s: named sections behind a magic line, with a CRC-32.

mod format;

use crate::error::{Error, Result};
use crate::model::Eval;
use crate::neighbours::{Ghost, SearchSnapshot};
use crate::observe::MeltEvent;
use crate::rotation::{Layout, Rotation, Springs};
use crate::scene::Scene;
use crate::settings::RunSettings;
use crate::state::State;
use format::{Parsed, Sections};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use std::path::Path;

/// A fixed-step run's state at a step boundary ([`Checkpoint::read`], [`Checkpoint::write`]).
#[derive(Debug, Clone)]
pub struct Checkpoint {
    /// The scene the run started from.
    pub scene: Scene,
    /// The run's settings, with the step size it ran at as `dt`.
    pub settings: RunSettings,
    /// Steps taken.
    pub step: u64,
    /// Simulation time reached [s].
    pub time: f64,
    /// The scene index of each particle in the run's numbering (`None`: the scene's).
    pub(crate) original: Option<Vec<u32>>,
    /// The state, in the run's numbering.
    pub(crate) state: State,
    pub(crate) eval: Eval,
    pub(crate) search: SearchSnapshot,
    /// The tracker's scalars (`Tracker::scalars`).
    pub(crate) tracker: Vec<(String, f64)>,
    /// The melting watch's state (`MeltWatch::state`), for a run that watches.
    pub(crate) melt: Option<MeltState>,
}

/// The melting watch's state as the books lend it: passed flags, largest T/T_m, passings.
pub(crate) type MeltView<'a> = (&'a [bool], f64, &'a [MeltEvent]);

/// What the books lend a checkpoint: the tracker's scalars and the melting watch's state.
pub(crate) type Tracked<'a> = (Vec<(&'static str, f64)>, Option<MeltView<'a>>);

/// The melting watch's state in a checkpoint: per particle in the run's numbering whether it
/// has passed T_m, the largest T/T_m so far, and the passings.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct MeltState {
    pub(crate) melted: Vec<bool>,
    pub(crate) max_homologous: f64,
    pub(crate) events: Vec<MeltEvent>,
}

/// Vectors as x, y, z, x, y, z, ...
fn flat3(v: &[Vector3<f64>]) -> Vec<f64> {
    v.iter().flat_map(|x| [x.x, x.y, x.z]).collect()
}

fn vectors(flat: &[f64]) -> Vec<Vector3<f64>> {
    flat.chunks_exact(3)
        .map(|c| Vector3::new(c[0], c[1], c[2]))
        .collect()
}

/// A run's state as a checkpoint holds it, borrowed from the run loop, which writes it
/// without copying the state ([`View::write`]).
pub(crate) struct View<'a> {
    /// The scene the run started from, as TOML.
    pub(crate) scene_toml: &'a str,
    /// The run's settings, `dt` the step it runs at.
    pub(crate) settings: &'a RunSettings,
    pub(crate) step: u64,
    pub(crate) time: f64,
    pub(crate) original: Option<&'a [u32]>,
    pub(crate) state: &'a State,
    pub(crate) eval: &'a Eval,
    pub(crate) search: SearchSnapshot,
    pub(crate) tracker: Vec<(&'a str, f64)>,
    pub(crate) melt: Option<MeltView<'a>>,
}

impl View<'_> {
    /// The file's bytes.
    fn to_bytes(&self) -> std::result::Result<Vec<u8>, String> {
        let mut s = Sections::new();
        s.text("scene", self.scene_toml);
        let settings = toml::to_string(self.settings)
            .map_err(|e| format!("the run settings do not serialise: {e}"))?;
        s.text("settings", &settings);
        s.u64s("step", &[self.step]);
        s.f64s("time", &[self.time]);
        if let Some(original) = self.original {
            s.u32s("numbering", original);
        }
        let st = self.state;
        s.f64s("position", &flat3(&st.position));
        s.f64s("momentum", &flat3(&st.momentum));
        s.f64s("internal_energy", &st.internal_energy);
        s.f64s("wall_work", &[st.wall_work]);
        // Heat conduction: each wall's heat, and RK4's heat rates.
        if !st.wall_heat.is_empty() {
            s.f64s("wall_heat", &st.wall_heat);
        }
        if !self.eval.heat.is_empty() {
            s.f64s("eval.heat", &self.eval.heat);
            s.f64s("eval.wall_heat", &self.eval.wall_heat);
        }
        // Pistons: each one's displacement and velocity.
        if !st.pistons.is_empty() {
            let flat: Vec<f64> = st
                .pistons
                .iter()
                .flat_map(|p| p.displacement.iter().chain(p.velocity.iter()).copied())
                .collect::<Vec<f64>>();
            s.f64s("pistons", &flat);
        }
        let ev = self.eval;
        s.f64s("eval.volume", &ev.volume);
        s.f64s("eval.pressure", &ev.pressure);
        s.f64s("eval.force", &flat3(&ev.force));
        s.f64s("eval.volume_rate", &ev.volume_rate);
        s.u32s("eval.contacts", &ev.contacts);
        s.u64s(
            "eval.particles_in_contact",
            &[ev.particles_in_contact as u64],
        );
        s.f64s("eval.viscous", &ev.viscous);
        let sr = &self.search;
        s.u32s("search.order", &sr.order);
        s.u32s("search.start", &sr.start);
        s.u32s("search.list", &sr.list);
        s.u64s("search.builds", &[sr.builds]);
        if !sr.ghosts.is_empty() || !sr.offset.is_empty() {
            let slots: Vec<u32> = sr.ghosts.iter().map(|g| g.slot).collect();
            let shifts: Vec<f64> = sr.ghosts.iter().flat_map(|g| g.shift).collect();
            s.u32s("search.ghost_slot", &slots);
            s.f64s("search.ghost_shift", &shifts);
            s.f64s("search.offset", &sr.offset.concat());
        }
        if let Some(x) = &sr.built_at {
            s.f64s("search.built_at", &flat3(x));
        }
        let names: Vec<&str> = self.tracker.iter().map(|(k, _)| *k).collect();
        s.text("tracker.names", &names.join("\n"));
        let values: Vec<f64> = self.tracker.iter().map(|(_, v)| *v).collect();
        s.f64s("tracker.values", &values);
        if let Some(r) = &st.rotation {
            write_rotation(&mut s, r);
        }
        if let Some((melted, max, events)) = self.melt {
            let flags: Vec<u32> = melted.iter().map(|&m| u32::from(m)).collect();
            s.u32s("melt.melted", &flags);
            s.f64s("melt.max_homologous", &[max]);
            let rows: Vec<f64> = events
                .iter()
                .flat_map(|e| {
                    [
                        e.particle as f64,
                        e.time,
                        e.temperature,
                        e.melting_temperature,
                        e.density,
                    ]
                })
                .collect();
            s.f64s("melt.events", &rows);
        }
        Ok(s.finish())
    }

    /// Writes the checkpoint to `path` atomically.
    pub(crate) fn write(&self, path: &Path) -> Result<()> {
        let bytes = self.to_bytes().map_err(|message| Error::Io {
            path: path.display().to_string(),
            message,
        })?;
        format::write_atomic(path, &bytes)
    }
}

impl Checkpoint {
    /// Writes the checkpoint to `path` atomically (a temporary file beside it, renamed over
    /// it): a crash mid-write leaves the previous file whole.
    pub fn write(&self, path: &Path) -> Result<()> {
        View {
            scene_toml: &self.scene.to_toml_string(),
            settings: &self.settings,
            step: self.step,
            time: self.time,
            original: self.original.as_deref(),
            state: &self.state,
            eval: &self.eval,
            search: self.search.clone(),
            tracker: self.tracker.iter().map(|(k, v)| (k.as_str(), *v)).collect(),
            melt: self
                .melt
                .as_ref()
                .map(|m| (&m.melted[..], m.max_homologous, &m.events[..])),
        }
        .write(path)
    }

    /// Reads a checkpoint written by [`Checkpoint::write`]. A file that is not one, or is
    /// damaged or inconsistent, is an [`Error::Io`] naming the path and what is wrong.
    pub fn read(path: &Path) -> Result<Checkpoint> {
        let bytes = std::fs::read(path).map_err(|e| Error::Io {
            path: path.display().to_string(),
            message: format!("cannot read the checkpoint: {e}"),
        })?;
        Checkpoint::from_bytes(path, &bytes)
    }

    fn from_bytes(path: &Path, bytes: &[u8]) -> Result<Checkpoint> {
        let f = Parsed::new(path, bytes)?;
        let scene = Scene::from_toml_str(f.text("scene")?)
            .map_err(|e| f.invalid("scene", format!("does not load: {e}")))?;
        let settings: RunSettings = toml::from_str(f.text("settings")?)
            .map_err(|e| f.invalid("settings", format!("do not load: {e}")))?;
        let n = scene.len();
        let one_u64 = |name: &str| f.u64s(name, Some(1)).map(|v| v[0]);
        let original = if f.has("numbering") {
            let o = f.u32s("numbering", Some(n))?;
            let mut seen = vec![false; n];
            for &i in &o {
                match seen.get_mut(i as usize) {
                    Some(s) if !*s => *s = true,
                    _ => return Err(f.invalid("numbering", "is not a permutation")),
                }
            }
            Some(o)
        } else {
            None
        };
        let v3 = |name: &str| f.f64s(name, Some(3 * n)).map(|v| vectors(&v));
        let mut state = State {
            position: v3("position")?,
            momentum: v3("momentum")?,
            internal_energy: f.f64s("internal_energy", Some(n))?,
            rotation: None,
            wall_work: f.f64s("wall_work", Some(1))?[0],
            pistons: if !scene.pistons().is_empty() {
                f.f64s("pistons", Some(6 * scene.pistons().len()))?
                    .chunks_exact(6)
                    .map(|c| crate::scene::PistonState {
                        displacement: Vector3::new(c[0], c[1], c[2]),
                        velocity: Vector3::new(c[3], c[4], c[5]),
                    })
                    .collect()
            } else {
                Vec::new()
            },
            wall_heat: optional(&f, "wall_heat", scene.walls().len())?,
        };
        let eval = Eval {
            volume: f.f64s("eval.volume", Some(n))?,
            pressure: f.f64s("eval.pressure", Some(n))?,
            force: v3("eval.force")?,
            volume_rate: f.f64s("eval.volume_rate", Some(n))?,
            contacts: f.u32s("eval.contacts", Some(n))?,
            particles_in_contact: one_u64("eval.particles_in_contact")? as usize,
            viscous: f.f64s("eval.viscous", Some(n))?,
            heat: optional(&f, "eval.heat", n)?,
            wall_heat: optional(&f, "eval.wall_heat", scene.walls().len())?,
        };
        let search = SearchSnapshot {
            order: f.u32s("search.order", None)?,
            start: f.u32s("search.start", None)?,
            list: f.u32s("search.list", None)?,
            ghosts: if f.has("search.ghost_slot") {
                let slots = f.u32s("search.ghost_slot", None)?;
                let shifts = f.f64s("search.ghost_shift", Some(3 * slots.len()))?;
                slots
                    .iter()
                    .zip(shifts.chunks_exact(3))
                    .map(|(&slot, c)| Ghost {
                        slot,
                        shift: [c[0], c[1], c[2]],
                    })
                    .collect()
            } else {
                Vec::new()
            },
            offset: if f.has("search.offset") {
                f.f64s("search.offset", Some(3 * n))?
                    .chunks_exact(3)
                    .map(|c| [c[0], c[1], c[2]])
                    .collect()
            } else {
                Vec::new()
            },
            builds: one_u64("search.builds")?,
            built_at: if f.has("search.built_at") {
                Some(v3("search.built_at")?)
            } else {
                None
            },
        };
        search.check(n).map_err(|why| f.invalid("search", why))?;
        let names = f.text("tracker.names")?;
        let names: Vec<String> = names.split('\n').map(str::to_string).collect();
        let values = f.f64s("tracker.values", Some(names.len()))?;
        let tracker = names.into_iter().zip(values).collect();
        if f.has("rotation.angular_velocity") {
            state.rotation = Some(Box::new(read_rotation(&f, &scene, original.as_deref())?));
        }
        let melt = if f.has("melt.melted") {
            let melted = f.u32s("melt.melted", Some(n))?;
            let rows = f.f64s("melt.events", None)?;
            if rows.len() % 5 != 0 {
                return Err(f.invalid("melt.events", "is not rows of 5"));
            }
            let events = rows
                .chunks_exact(5)
                .map(|r| {
                    let particle = r[0] as usize;
                    (particle < n && r[0] == particle as f64)
                        .then_some(MeltEvent {
                            particle,
                            time: r[1],
                            temperature: r[2],
                            melting_temperature: r[3],
                            density: r[4],
                        })
                        .ok_or_else(|| f.invalid("melt.events", "names a particle out of range"))
                })
                .collect::<Result<Vec<_>>>()?;
            Some(MeltState {
                melted: melted.iter().map(|&m| m != 0).collect(),
                max_homologous: f.f64s("melt.max_homologous", Some(1))?[0],
                events,
            })
        } else {
            None
        };
        let time = f.f64s("time", Some(1))?[0];
        if !time.is_finite() || time < 0.0 {
            return Err(f.invalid("time", format!("{time} is not a time")));
        }
        if !settings.dt.is_some_and(|dt| dt.is_finite() && dt > 0.0) {
            return Err(f.invalid("settings", "hold no step size dt"));
        }
        Ok(Checkpoint {
            scene,
            settings,
            step: one_u64("step")?,
            time,
            original,
            state,
            eval,
            search,
            tracker,
            melt,
        })
    }

    /// The state's step size [s].
    pub fn dt(&self) -> f64 {
        self.settings.dt.unwrap_or(f64::NAN)
    }

    /// The tracker's scalar `name`, or an error naming the missing section.
    pub(crate) fn tracked(&self, name: &str) -> Result<f64> {
        self.tracker
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, v)| *v)
            .ok_or_else(|| Error::Io {
                path: String::new(),
                message: format!("the checkpoint's tracker has no {name:?}"),
            })
    }

    /// Positions, velocities and internal energies in the scene's numbering.
    pub fn positions(&self) -> Vec<Vector3<f64>> {
        self.in_scene_order(&self.state.position)
    }

    /// Momenta in the scene's numbering [kg m/s].
    pub fn momenta(&self) -> Vec<Vector3<f64>> {
        self.in_scene_order(&self.state.momentum)
    }

    /// Internal energies in the scene's numbering [J].
    pub fn internal_energies(&self) -> Vec<f64> {
        self.in_scene_order(&self.state.internal_energy)
    }

    fn in_scene_order<T: Copy + Default>(&self, v: &[T]) -> Vec<T> {
        match &self.original {
            None => v.to_vec(),
            Some(original) => {
                let mut out = vec![T::default(); v.len()];
                for (x, &i) in v.iter().zip(original) {
                    out[i as usize] = *x;
                }
                out
            }
        }
    }
}

/// The checkpoints a fixed-step run writes: at the end, when it is interrupted, and every
/// `checkpoint_every` steps, all to one path (each replacing the last, atomically).
pub(crate) struct Writer<'s> {
    path: std::path::PathBuf,
    every: Option<u64>,
    scene: &'s Scene,
    /// The scene as TOML, made at the first write (it takes ~30 μs a particle).
    scene_toml: std::cell::OnceCell<String>,
    /// The run's settings with the step it runs at.
    settings: RunSettings,
}

impl<'s> Writer<'s> {
    /// The writer of a run of `scene` with `settings` at step `dt`, if it writes any.
    pub(crate) fn of(scene: &'s Scene, settings: &RunSettings, dt: f64) -> Option<Writer<'s>> {
        let path = settings.checkpoint.as_ref()?;
        Some(Writer {
            path: path.into(),
            every: settings.checkpoint_every,
            scene,
            scene_toml: std::cell::OnceCell::new(),
            settings: RunSettings {
                dt: Some(dt),
                ..settings.clone()
            },
        })
    }

    /// Whether a checkpoint is due after step `k` of `n_steps`.
    pub(crate) fn due(&self, k: u64, n_steps: u64) -> bool {
        k == n_steps || self.every.is_some_and(|e| k.is_multiple_of(e))
    }

    /// The next step after `k` at which a periodic checkpoint is due.
    pub(crate) fn next_due(&self, k: u64) -> Option<u64> {
        self.every.map(|e| (k / e + 1).saturating_mul(e))
    }

    /// Writes the run's state after step `step`, at `time`.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn write(
        &self,
        (step, time): (u64, f64),
        original: Option<&[u32]>,
        (state, eval): (&State, &Eval),
        search: &dyn crate::neighbours::NeighbourSearch,
        (tracker, melt): Tracked,
    ) -> Result<()> {
        View {
            scene_toml: self.scene_toml.get_or_init(|| self.scene.to_toml_string()),
            settings: &self.settings,
            step,
            time,
            original,
            state,
            eval,
            search: search.snapshot(),
            tracker,
            melt,
        }
        .write(&self.path)
    }
}

fn write_rotation(s: &mut Sections, r: &Rotation) {
    s.f64s("rotation.angular_velocity", &flat3(&r.angular_velocity));
    let q: Vec<f64> = r
        .orientation
        .iter()
        .flat_map(|q| {
            let c = q.quaternion().coords;
            [c.x, c.y, c.z, c.w]
        })
        .collect();
    s.f64s("rotation.orientation", &q);
    s.f64s("rotation.torque", &flat3(&r.torque));
    s.f64s("rotation.force", &flat3(&r.force));
    s.f64s("rotation.stored", &[r.stored]);
    s.f64s("rotation.heat", &[r.heat]);
    let sp = &r.springs;
    s.f64s("springs.pair_xi", &flat3(&sp.pair_xi));
    let l = sp.layout();
    s.u64s("springs.builds", &[l.builds]);
    s.u32s("springs.order", &l.order);
    s.u32s("springs.start", &l.start);
    s.u32s("springs.list", &l.list);
    // Periodic boundaries: each ghost's real slot, and each entry's whole boxes.
    if !(l.ghost_slot.is_empty() && l.image.is_empty()) {
        s.u32s("springs.ghost_slot", &l.ghost_slot);
        let image: Vec<u32> = l.image.iter().flatten().map(|&c| c as u32).collect();
        s.u32s("springs.image", &image);
    }
    let keys: Vec<u64> = sp.walls.keys().copied().collect();
    let xis: Vec<Vector3<f64>> = sp.walls.values().copied().collect();
    s.u64s("springs.wall_keys", &keys);
    s.f64s("springs.wall_xi", &flat3(&xis));
}

fn read_rotation(f: &Parsed, scene: &Scene, original: Option<&[u32]>) -> Result<Rotation> {
    let n = scene.len();
    let v3 = |name: &str| f.f64s(name, Some(3 * n)).map(|v| vectors(&v));
    let mut r = Rotation::from_scene(scene);
    if let Some(o) = original {
        r.permute(o);
    }
    r.angular_velocity = v3("rotation.angular_velocity")?;
    r.orientation = f
        .f64s("rotation.orientation", Some(4 * n))?
        .chunks_exact(4)
        .map(|c| UnitQuaternion::new_unchecked(Quaternion::new(c[3], c[0], c[1], c[2])))
        .collect();
    r.torque = v3("rotation.torque")?;
    r.force = v3("rotation.force")?;
    r.stored = f.f64s("rotation.stored", Some(1))?[0];
    r.heat = f.f64s("rotation.heat", Some(1))?[0];
    let pair_xi = vectors(&f.f64s("springs.pair_xi", None)?);
    let layout = SearchSnapshot {
        order: f.u32s("springs.order", None)?,
        start: f.u32s("springs.start", None)?,
        list: f.u32s("springs.list", None)?,
        builds: f.u64s("springs.builds", Some(1))?[0],
        // Periodic boundaries: the ghost partner slots N + g the rows may name.
        ghosts: match f.has("springs.ghost_slot") {
            true => f
                .u32s("springs.ghost_slot", None)?
                .into_iter()
                .map(|slot| Ghost {
                    slot,
                    shift: [0.0; 3],
                })
                .collect(),
            false => Vec::new(),
        },
        ..SearchSnapshot::default()
    };
    let empty = layout.order.is_empty() && layout.start.is_empty() && layout.list.is_empty();
    if !empty {
        layout
            .check(layout.order.len())
            .map_err(|why| f.invalid("springs", why))?;
        if layout.order.len() != n {
            return Err(f.invalid("springs", "the layout is not one slot per particle"));
        }
    }
    if pair_xi.len() != layout.list.len() && !(empty && pair_xi.is_empty()) {
        return Err(f.invalid("springs.pair_xi", "is not one spring per list entry"));
    }
    let keys = f.u64s("springs.wall_keys", None)?;
    let xis = vectors(&f.f64s("springs.wall_xi", Some(3 * keys.len()))?);
    let walls = scene.walls().len();
    if keys
        .iter()
        .any(|k| (k >> 32) as usize >= n || (k & 0xffff_ffff) as usize >= walls)
    {
        return Err(f.invalid("springs.wall_keys", "names a particle or wall out of range"));
    }
    let (ghost_slot, image) = read_spring_images(f, &layout)?;
    let SearchSnapshot {
        order,
        start,
        list,
        builds,
        ..
    } = layout;
    let layout = Layout {
        builds,
        order,
        start,
        list,
        ghost_slot,
        image,
    };
    r.springs = Springs::restored(pair_xi, layout, keys.into_iter().zip(xis));
    Ok(r)
}

/// The periodic part of the springs' layout (empty when the file has none): each ghost's
/// real slot (below the slot count) and each entry's whole boxes (one triple per entry).
#[allow(clippy::type_complexity)]
fn read_spring_images(f: &Parsed, layout: &SearchSnapshot) -> Result<(Vec<u32>, Vec<[i32; 3]>)> {
    if !f.has("springs.ghost_slot") {
        return Ok((Vec::new(), Vec::new()));
    }
    // The slots were checked with the layout (`SearchSnapshot::check`).
    let ghost_slot = layout.ghosts.iter().map(|g| g.slot).collect();
    let raw = f.u32s("springs.image", None)?;
    if raw.len() != 3 * layout.list.len() {
        return Err(f.invalid("springs.image", "is not one image per list entry"));
    }
    let image = raw
        .chunks_exact(3)
        .map(|c| [c[0] as i32, c[1] as i32, c[2] as i32])
        .collect();
    Ok((ghost_slot, image))
}

/// Section `name` of `count` floats, or empty when the file has none (heat conduction's
/// sections, written only for a scene that conducts).
fn optional(f: &Parsed, name: &str, count: usize) -> Result<Vec<f64>> {
    if f.has(name) {
        f.f64s(name, Some(count))
    } else {
        Ok(Vec::new())
    }
}
#[cfg(test)]
mod tests;
