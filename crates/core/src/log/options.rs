//! What a log writes and how: [`LogOptions`] (channels, time scale, colour range, compression,
//! chunk size), [`Channels`], and the log time of a simulation time.

use crate::error::{Error, Result};
use crate::scene::Scene;

/// Default playback scale: 1 μs of simulation is 0.1 s of log time.
pub const DEFAULT_TIME_SCALE: f64 = 1e5;
/// Target uncompressed size of a zstd chunk [bytes]. Each chunk is compressed in one call when
/// it closes: 128 KiB compresses faster and smaller than 1 MiB (zstd fits its tables to the
/// input) and bounds the compression left for the end of a run.
pub const DEFAULT_CHUNK_SIZE: u64 = 128 * 1024;

/// Which channels a log writes. Nothing is computed for a channel that is off.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Channels {
    /// `/particles`: every particle's state per frame.
    pub particles: bool,
    /// `/energy`: energy totals per frame.
    pub energy: bool,
    /// `/scene`: `foxglove.SceneUpdate` spheres per frame.
    pub scene: bool,
}

impl Default for Channels {
    fn default() -> Self {
        Channels::ALL
    }
}

impl Channels {
    /// Every channel.
    pub const ALL: Channels = Channels {
        particles: true,
        energy: true,
        scene: true,
    };
    /// The channel names, in file order.
    pub const NAMES: [&'static str; 3] = ["particles", "energy", "scene"];

    /// Parses channel names (`particles`, `energy`, `scene`, with or without the leading `/`).
    pub fn parse<S: AsRef<str>>(names: &[S]) -> Result<Channels> {
        let mut c = Channels {
            particles: false,
            energy: false,
            scene: false,
        };
        for name in names {
            match name.as_ref().trim_start_matches('/') {
                "particles" => c.particles = true,
                "energy" => c.energy = true,
                "scene" => c.scene = true,
                other => {
                    return Err(Error::invalid(
                        "log_channels",
                        format!("{other:?}"),
                        format!("unknown channel (known: {})", Channels::NAMES.join(", ")),
                    ))
                }
            }
        }
        Ok(c)
    }

    /// The names of the channels that are on.
    pub fn names(&self) -> Vec<&'static str> {
        let on = [self.particles, self.energy, self.scene];
        Channels::NAMES
            .iter()
            .zip(on)
            .filter(|(_, on)| *on)
            .map(|(n, _)| *n)
            .collect()
    }
}

/// How to log a run.
#[derive(Debug, Clone, PartialEq)]
pub struct LogOptions {
    /// Channels to write.
    pub channels: Channels,
    /// Log time [ns] = round(simulation time [s] × `time_scale` × 10⁹).
    pub time_scale: f64,
    /// Temperatures [K] mapped to the ends of the colour map; `None` picks
    /// [min T0, min T0 + ΔT], where ΔT = max over particles of ½|v0|²/c_p (at least 1 K) is the
    /// rise of a particle whose kinetic energy all turns to heat.
    pub temperature_range: Option<[f64; 2]>,
    /// zstd level (1 fastest … 19); 0 is zstd's default (3).
    pub compression_level: u32,
    /// Target uncompressed chunk size [bytes].
    pub chunk_size: u64,
}

impl Default for LogOptions {
    fn default() -> Self {
        LogOptions {
            channels: Channels::ALL,
            time_scale: DEFAULT_TIME_SCALE,
            temperature_range: None,
            compression_level: 1,
            chunk_size: DEFAULT_CHUNK_SIZE,
        }
    }
}

impl LogOptions {
    pub(super) fn validate(&self) -> Result<()> {
        crate::error::require_positive("log time_scale", self.time_scale)?;
        if let Some([lo, hi]) = self.temperature_range {
            if !(lo.is_finite() && hi.is_finite() && hi > lo) {
                return Err(Error::invalid(
                    "log temperature_range",
                    format!("[{lo}, {hi}]"),
                    "must be finite with hi > lo",
                ));
            }
        }
        if self.compression_level > 19 {
            return Err(Error::invalid(
                "log compression_level",
                self.compression_level,
                "must be 0 (default) to 19",
            ));
        }
        if self.chunk_size == 0 {
            return Err(Error::invalid("log chunk_size", 0, "must be >= 1"));
        }
        Ok(())
    }
}

/// The default colour range of a scene (see [`LogOptions::temperature_range`]).
pub fn default_temperature_range(scene: &Scene) -> [f64; 2] {
    let mats = scene.materials();
    let t_lo = scene
        .temperatures()
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    let mut rise: f64 = 1.0;
    for i in 0..scene.len() {
        let cp = mats[scene.material_indices()[i] as usize].specific_heat;
        rise = rise.max(0.5 * scene.velocities()[i].norm_squared() / cp);
    }
    let t_lo = if t_lo.is_finite() { t_lo } else { 0.0 };
    if !scene.conduction() {
        return [t_lo, t_lo + rise];
    }
    // Heat conduction: the scale spans every start and bath temperature, so that a sphere
    // cooled by a colder neighbour or wall shows as well as one heated.
    let baths = (0..scene.walls().len()).filter_map(|w| scene.wall_bath(w).map(|b| b.temperature));
    let starts = scene.temperatures().iter().copied();
    let (lo, hi) = starts
        .chain(baths)
        .fold((t_lo, t_lo), |(a, b), t| (a.min(t), b.max(t)));
    [lo, hi + rise]
}

/// Log time [ns] of simulation time `t` [s]: round(t × `time_scale` × 10⁹).
pub fn log_time(t: f64, time_scale: f64) -> u64 {
    (t * time_scale * 1e9).round().max(0.0) as u64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn channels_parse_and_name() {
        let c = Channels::parse(&["/energy", "scene"]).unwrap();
        assert_eq!(
            c,
            Channels {
                particles: false,
                energy: true,
                scene: true
            }
        );
        assert_eq!(c.names(), vec!["energy", "scene"]);
        let e = Channels::parse(&["pressure"]).unwrap_err().to_string();
        assert!(
            e.contains("\"pressure\"") && e.contains("particles, energy, scene"),
            "{e}"
        );
    }

    #[test]
    fn default_time_scale_plays_the_paper_in_seconds() {
        let playback = Scene::paper().run.t_end * DEFAULT_TIME_SCALE;
        assert!((1.0..=10.0).contains(&playback), "{playback} s");
    }

    #[test]
    fn default_colour_range_spans_the_papers_heating() {
        let [lo, hi] = default_temperature_range(&Scene::paper());
        assert_eq!(lo, crate::scene::DEFAULT_TEMPERATURE);
        // ½ v² / c_p = 250² / (2 · 448) K: the paper's peak rise.
        assert!((hi - lo - 250.0f64.powi(2) / 896.0).abs() < 1e-9);
    }

    #[test]
    fn bad_options_are_named() {
        let o = LogOptions {
            time_scale: 0.0,
            ..LogOptions::default()
        };
        assert!(o.validate().unwrap_err().to_string().contains("time_scale"));
        let o = LogOptions {
            temperature_range: Some([300.0, 300.0]),
            ..LogOptions::default()
        };
        assert!(o
            .validate()
            .unwrap_err()
            .to_string()
            .contains("temperature_range"));
    }
}
