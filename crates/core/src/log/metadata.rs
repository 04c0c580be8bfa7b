//! The metadata records: `run` (everything needed to reproduce the run, with the engine's
//! version and git revision) before the first frame, and `summary` or `error` at the end.
//! Every value is JSON text.

use super::attachment::SCENE_ATTACHMENT;
use super::foxglove;
use super::options::LogOptions;
use crate::error::Error;
use crate::observe::Summary;
use crate::scene::Scene;
use crate::settings::RunSettings;
use mcap::records::Metadata;
use serde::Serialize;
use serde_json::{json, Value};
use std::collections::BTreeMap;

/// Version of the file layout, recorded as `run.format`.
pub const FORMAT: &str = "thermodem-run/1";

fn git_revision() -> Option<&'static str> {
    option_env!("THERMODEM_GIT_REVISION")
}

/// Serialises `v` as JSON text (the form of every metadata value).
fn js<T: Serialize + ?Sized>(v: &T) -> String {
    serde_json::to_string(v).expect("metadata values serialise")
}

/// The `run` metadata: settings, materials, particles, walls, versions. Every value is JSON.
pub(super) fn run_metadata(
    scene: &Scene,
    settings: &RunSettings,
    options: &LogOptions,
    [t_lo, t_hi]: [f64; 2],
) -> BTreeMap<String, String> {
    let dt = settings.step_size(scene);
    let n = scene.len();
    let mut m = BTreeMap::new();
    let mut put = |k: &str, v: String| {
        m.insert(k.to_string(), v);
    };
    put("format", js(FORMAT));
    put("version", js(crate::VERSION));
    put("git_revision", js(&git_revision()));
    put("stepper", js(&settings.stepper));
    put("dt", js(&dt));
    put(
        "dt_source",
        js(if settings.dt.is_some() {
            "settings"
        } else {
            "auto"
        }),
    );
    put("t_end", js(&settings.t_end));
    put("record_every", js(&settings.record_every));
    put("record_interval", js(&(settings.record_every as f64 * dt)));
    put("energy_tolerance", js(&settings.energy_tolerance));
    put("settings", js(settings));
    put("time_scale", js(&options.time_scale));
    put("log_time", js("round(time [s] * time_scale * 1e9) ns"));
    put("channels", js(&options.channels.names()));
    put("colour_map", js(foxglove::COLOUR_MAP));
    put("temperature_range", js(&[t_lo, t_hi]));
    put("particle_count", js(&n));
    put("materials", js(scene.materials()));
    #[derive(Serialize)]
    struct ParticleParameters<'a> {
        radius: &'a [f64],
        mass: Vec<f64>,
        material: &'a [u32],
        reference_temperature: &'a [f64],
    }
    put(
        "particles",
        js(&ParticleParameters {
            radius: scene.radii(),
            mass: (0..n).map(|i| scene.mass(i)).collect(),
            material: scene.material_indices(),
            reference_temperature: scene.temperatures(),
        }),
    );
    put(
        "walls",
        js(&scene
            .walls()
            .iter()
            .map(|w| {
                json!({"point": [w.point.x, w.point.y, w.point.z],
                            "normal": [w.normal.x, w.normal.y, w.normal.z]})
            })
            .collect::<Vec<_>>()),
    );
    put("allow_initial_overlap", js(&scene.allow_initial_overlap));
    put("scene_attachment", js(SCENE_ATTACHMENT));
    m
}

/// The `summary` record: every field of the run's [`Summary`], and `frames_written`.
pub(super) fn summary_record(summary: &Summary, frames: u64) -> Metadata {
    let mut m = BTreeMap::new();
    if let Value::Object(fields) = json!(summary) {
        for (k, v) in fields {
            m.insert(k, v.to_string());
        }
    }
    m.insert("frames_written".into(), js(&frames));
    Metadata {
        name: "summary".into(),
        metadata: m,
    }
}

/// The `error` record of a run that stopped on `e` after `frames` frames, the last at
/// (step, time) `last`.
pub(super) fn error_record(e: &Error, frames: u64, last: Option<(u64, f64)>) -> Metadata {
    let mut m = BTreeMap::new();
    m.insert("kind".into(), js(&format!("{:?}", e.kind())));
    m.insert("message".into(), js(&e.to_string()));
    m.insert("frames_written".into(), js(&frames));
    if let Some((step, time)) = last {
        m.insert("last_step".into(), js(&step));
        m.insert("last_time".into(), js(&time));
    }
    if let Error::Interrupted { time, steps } = e {
        m.insert("time".into(), js(time));
        m.insert("steps".into(), js(steps));
    }
    Metadata {
        name: "error".into(),
        metadata: m,
    }
}
