//! Rotation in the log: `/particles` carries ω and orientations of a run with rotation (its
//! schema has fields 11 and 12), `/scene` poses carry the orientations, and a run without
//! rotation logs neither (its schema and messages as before).

use super::{protobuf, read, LogOptions, McapLogger};
use crate::material::Material;
use crate::observe::{Recorder, Tee};
use crate::scene::Scene;
use crate::settings::{RunSettings, StepperKind};
use foxglove::messages::SceneUpdate;
use prost::Message as _;

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("thermodem-rot-log-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// A frictional sphere hitting a wall obliquely (it leaves spinning), or a frictionless one.
fn impact(mu: f64) -> Scene {
    let mat = Material {
        name: "steel".into(),
        shear_modulus: Some(77e9),
        poisson_ratio: Some(0.29),
        friction: mu,
        ..Material::steel_4340()
    };
    let mut s = Scene::new();
    s.add_particle(
        [0.0, 0.0, 0.01 + 1e-7],
        [10.0, 0.0, -10.0],
        0.01,
        &mat,
        298.15,
    )
    .unwrap();
    s.add_wall([0.0; 3], [0.0, 0.0, 1.0]).unwrap();
    s.set_wall_friction(0, mu).unwrap();
    s
}

/// Logs `scene`, returns the recorder, the file's bytes and its path.
fn logged(scene: &Scene, name: &str) -> (Recorder, Vec<u8>, std::path::PathBuf) {
    let settings = RunSettings {
        stepper: StepperKind::Verlet,
        dt: Some(1e-9),
        t_end: 4e-6,
        record_every: 400,
        ..RunSettings::default()
    };
    let path = tmp(name);
    let mut rec = Recorder::default();
    let mut logger = McapLogger::create(&path, scene, &settings, &LogOptions::default()).unwrap();
    crate::simulate(scene, &settings, &mut Tee(&mut rec, &mut logger)).unwrap();
    drop(logger);
    let bytes = std::fs::read(&path).unwrap();
    (rec, bytes, path)
}

#[test]
fn a_spinning_run_logs_its_angular_velocities_and_orientations() {
    let (rec, bytes, path) = logged(&impact(0.2), "spin.mcap");
    let back = read(&path).unwrap();
    assert!(
        rec.angular_velocity.iter().any(|w| *w != 0.0),
        "the sphere must spin"
    );
    assert_eq!(back.recorder.angular_velocity, rec.angular_velocity);
    assert_eq!(back.recorder.orientation, rec.orientation);
    let n = rec.n;
    let frames = rec.frames();
    let mut schema_fields = 0;
    let mut scenes = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().unwrap();
        if m.channel.topic == "/particles" {
            let set = prost_types::FileDescriptorSet::decode(&schema.data[..]).unwrap();
            schema_fields = set.file[0].message_type[0].field.len();
        }
        if m.channel.topic == "/scene" {
            // The k-th /scene message: its sphere poses are the frame's orientations.
            let got = SceneUpdate::decode(&m.data[..]).unwrap();
            for (i, s) in got.entities[0].spheres.iter().enumerate() {
                let o = s.pose.as_ref().unwrap().orientation.as_ref().unwrap();
                let want = &rec.orientation[4 * (scenes * n + i)..4 * (scenes * n + i + 1)];
                assert_eq!([o.x, o.y, o.z, o.w], [want[0], want[1], want[2], want[3]]);
            }
            scenes += 1;
        }
    }
    assert_eq!(scenes, frames);
    assert_eq!(
        schema_fields, 12,
        "the rotation schema has fields 11 and 12"
    );
    let last = &rec.orientation[4 * (frames - 1) * n..];
    assert!(
        last[3] < 1.0,
        "the last orientation must have turned: {last:?}"
    );
}

#[test]
fn a_run_without_rotation_logs_no_rotation_fields() {
    let (rec, bytes, path) = logged(&impact(0.0), "still.mcap");
    assert!(rec.angular_velocity.is_empty());
    let back = read(&path).unwrap();
    assert!(back.recorder.angular_velocity.is_empty() && back.recorder.orientation.is_empty());
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic == "/particles" {
            let schema = m.channel.schema.as_ref().unwrap();
            assert_eq!(&schema.data[..], &protobuf::particles_descriptor_set()[..]);
            let p = protobuf::decode_particles(&m.data).unwrap();
            assert!(p.angular_velocity.is_empty() && p.orientation.is_empty());
        }
        if m.channel.topic == "/scene" {
            let got = SceneUpdate::decode(&m.data[..]).unwrap();
            let o = got.entities[0].spheres[0]
                .pose
                .as_ref()
                .unwrap()
                .orientation
                .unwrap();
            assert_eq!([o.x, o.y, o.z, o.w], [0.0, 0.0, 0.0, 1.0]);
        }
    }
}
