//! The `/particles` message, `thermodem.Particles`: its schema (a serialized
//! `FileDescriptorSet`, built in code so no `protoc` is needed) and a hand-written encoder and
//! decoder. The `.proto` text it describes is [`PARTICLES_PROTO`], also in `docs/LOG_FORMAT.md`.
//!
//! Every per-particle quantity is a packed `repeated double`: on the wire that is one tag, one
//! length and 8 N (or 24 N) little-endian bytes, so a 10⁵-particle frame is ~9 MB and encodes
//! at memory speed.

use crate::error::{Error, Result};
use prost::Message as _;
use prost_types::field_descriptor_proto::{Label, Type};
use prost_types::{
    DescriptorProto, FieldDescriptorProto, FieldOptions, FileDescriptorProto, FileDescriptorSet,
};

/// Fully qualified name of the message (the MCAP schema name).
pub const PARTICLES_SCHEMA_NAME: &str = "thermodem.Particles";

/// The schema, as `.proto` text (documentation; the descriptor is built from the same table).
pub const PARTICLES_PROTO: &str = r#"syntax = "proto3";
package thermodem;

// One recorded frame of every particle. SI units. Vectors are interleaved x, y, z per
// particle (3 N values); scalars hold N values, particle-major.
message Particles {
  uint64 step = 1;                      // step index (0 = initial state)
  double time = 2;                      // simulation time [s]
  uint32 count = 3;                     // number of particles N
  repeated double position = 4 [packed = true];         // [m], 3 N
  repeated double velocity = 5 [packed = true];         // [m/s], 3 N
  repeated double density = 6 [packed = true];          // [kg/m^3], N
  repeated double pressure = 7 [packed = true];         // [Pa], N
  repeated double internal_energy = 8 [packed = true];  // [J], N
  repeated double temperature = 9 [packed = true];      // [K], N
  repeated double entropy = 10 [packed = true];         // [J/K] relative to the reference state, N
  // Rotation: only in runs with friction or spin (the schema of other runs ends at 10).
  repeated double angular_velocity = 11 [packed = true]; // [rad/s], 3 N
  repeated double orientation = 12 [packed = true];      // unit quaternion x, y, z, w, 4 N
}
"#;

const F_STEP: u32 = 1;
const F_TIME: u32 = 2;
const F_COUNT: u32 = 3;
const F_POSITION: u32 = 4;
const F_VELOCITY: u32 = 5;
const F_DENSITY: u32 = 6;
const F_PRESSURE: u32 = 7;
const F_INTERNAL_ENERGY: u32 = 8;
const F_TEMPERATURE: u32 = 9;
const F_ENTROPY: u32 = 10;
const F_ANGULAR_VELOCITY: u32 = 11;
const F_ORIENTATION: u32 = 12;

/// The serialized `FileDescriptorSet` of `thermodem/particles.proto`: the MCAP schema data of
/// a run without rotation (fields 1–10).
pub fn particles_descriptor_set() -> Vec<u8> {
    descriptor_set(false)
}

/// The schema data of a run with rotation: fields 11 (`angular_velocity`) and 12
/// (`orientation`) too.
pub fn particles_descriptor_set_with_rotation() -> Vec<u8> {
    descriptor_set(true)
}

fn descriptor_set(rotation: bool) -> Vec<u8> {
    let scalar = |name: &str, number: u32, ty: Type| FieldDescriptorProto {
        name: Some(name.into()),
        number: Some(number as i32),
        label: Some(Label::Optional as i32),
        r#type: Some(ty as i32),
        json_name: Some(lower_camel(name)),
        ..Default::default()
    };
    let packed = |name: &str, number: u32| FieldDescriptorProto {
        label: Some(Label::Repeated as i32),
        options: Some(FieldOptions {
            packed: Some(true),
            ..Default::default()
        }),
        ..scalar(name, number, Type::Double)
    };
    let mut message = DescriptorProto {
        name: Some("Particles".into()),
        field: vec![
            scalar("step", F_STEP, Type::Uint64),
            scalar("time", F_TIME, Type::Double),
            scalar("count", F_COUNT, Type::Uint32),
            packed("position", F_POSITION),
            packed("velocity", F_VELOCITY),
            packed("density", F_DENSITY),
            packed("pressure", F_PRESSURE),
            packed("internal_energy", F_INTERNAL_ENERGY),
            packed("temperature", F_TEMPERATURE),
            packed("entropy", F_ENTROPY),
        ],
        ..Default::default()
    };
    if rotation {
        message
            .field
            .push(packed("angular_velocity", F_ANGULAR_VELOCITY));
        message.field.push(packed("orientation", F_ORIENTATION));
    }
    let file = FileDescriptorProto {
        name: Some("thermodem/particles.proto".into()),
        package: Some("thermodem".into()),
        message_type: vec![message],
        syntax: Some("proto3".into()),
        ..Default::default()
    };
    FileDescriptorSet { file: vec![file] }.encode_to_vec()
}

fn lower_camel(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let mut up = false;
    for c in s.chars() {
        if c == '_' {
            up = true;
        } else if up {
            out.extend(c.to_uppercase());
            up = false;
        } else {
            out.push(c);
        }
    }
    out
}

#[inline]
fn put_varint(buf: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        buf.push((v as u8) | 0x80);
        v >>= 7;
    }
    buf.push(v as u8);
}

#[inline]
fn put_tag(buf: &mut Vec<u8>, field: u32, wire: u8) {
    put_varint(buf, u64::from(field) << 3 | u64::from(wire));
}

/// Writes a packed repeated double field of `count` values produced by `values`.
#[inline]
fn put_packed(buf: &mut Vec<u8>, field: u32, count: usize, values: impl Iterator<Item = f64>) {
    put_tag(buf, field, 2);
    put_varint(buf, 8 * count as u64);
    let start = buf.len();
    for v in values {
        buf.extend_from_slice(&v.to_le_bytes());
    }
    debug_assert_eq!(buf.len() - start, 8 * count);
}

/// One frame's values, as the logger captured them: what `/particles` (and `/scene`) encode.
#[derive(Debug, Clone, Copy)]
pub struct FrameView<'a> {
    /// Step index.
    pub step: u64,
    /// Simulation time [s].
    pub time: f64,
    /// Positions [m].
    pub position: &'a [[f64; 3]],
    /// Velocities [m/s] (empty when `/particles` is off).
    pub velocity: &'a [[f64; 3]],
    /// Densities [kg/m³] (empty when `/particles` is off).
    pub density: &'a [f64],
    /// Pressures [Pa] (empty when `/particles` is off).
    pub pressure: &'a [f64],
    /// Internal energies [J] (empty when `/particles` is off).
    pub internal_energy: &'a [f64],
    /// Temperatures [K].
    pub temperature: &'a [f64],
    /// Entropies relative to the reference state [J/K] (empty when `/particles` is off).
    pub entropy: &'a [f64],
    /// Angular velocities [rad/s] (empty without rotation or when `/particles` is off).
    pub angular_velocity: &'a [[f64; 3]],
    /// Orientations, unit quaternions x, y, z, w (empty without rotation).
    pub orientation: &'a [[f64; 4]],
}

/// Appends the `thermodem.Particles` encoding of `f` to `buf`.
pub fn encode_particles(f: &FrameView<'_>, buf: &mut Vec<u8>) {
    let n = f.position.len();
    buf.reserve(64 + 88 * n);
    put_tag(buf, F_STEP, 0);
    put_varint(buf, f.step);
    put_tag(buf, F_TIME, 1);
    buf.extend_from_slice(&f.time.to_le_bytes());
    put_tag(buf, F_COUNT, 0);
    put_varint(buf, n as u64);
    put_packed(buf, F_POSITION, 3 * n, f.position.iter().flatten().copied());
    put_packed(buf, F_VELOCITY, 3 * n, f.velocity.iter().flatten().copied());
    put_packed(buf, F_DENSITY, n, f.density.iter().copied());
    put_packed(buf, F_PRESSURE, n, f.pressure.iter().copied());
    put_packed(buf, F_INTERNAL_ENERGY, n, f.internal_energy.iter().copied());
    put_packed(buf, F_TEMPERATURE, n, f.temperature.iter().copied());
    put_packed(buf, F_ENTROPY, n, f.entropy.iter().copied());
    // Rotation: only a run with rotation writes these fields.
    if !f.angular_velocity.is_empty() {
        put_packed(
            buf,
            F_ANGULAR_VELOCITY,
            3 * n,
            f.angular_velocity.iter().flatten().copied(),
        );
        put_packed(
            buf,
            F_ORIENTATION,
            4 * n,
            f.orientation.iter().flatten().copied(),
        );
    }
}

/// A decoded `thermodem.Particles` message.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Particles {
    /// Step index.
    pub step: u64,
    /// Simulation time [s].
    pub time: f64,
    /// Number of particles.
    pub count: u32,
    /// Positions, 3 N [m].
    pub position: Vec<f64>,
    /// Velocities, 3 N [m/s].
    pub velocity: Vec<f64>,
    /// Densities, N [kg/m³].
    pub density: Vec<f64>,
    /// Pressures, N [Pa].
    pub pressure: Vec<f64>,
    /// Internal energies, N [J].
    pub internal_energy: Vec<f64>,
    /// Temperatures, N [K].
    pub temperature: Vec<f64>,
    /// Entropies, N [J/K].
    pub entropy: Vec<f64>,
    /// Angular velocities, 3 N [rad/s] (empty in a run without rotation).
    pub angular_velocity: Vec<f64>,
    /// Orientations, 4 N, unit quaternions x, y, z, w (empty in a run without rotation).
    pub orientation: Vec<f64>,
}

fn bad(what: impl std::fmt::Display) -> Error {
    Error::Io {
        path: PARTICLES_SCHEMA_NAME.into(),
        message: format!("malformed message: {what}"),
    }
}

struct Cursor<'a> {
    data: &'a [u8],
    at: usize,
}

impl<'a> Cursor<'a> {
    fn varint(&mut self) -> Result<u64> {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let b = *self
                .data
                .get(self.at)
                .ok_or_else(|| bad("truncated varint"))?;
            self.at += 1;
            v |= u64::from(b & 0x7f) << shift;
            if b < 0x80 {
                return Ok(v);
            }
        }
        Err(bad("varint longer than 10 bytes"))
    }
    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        let end = self
            .at
            .checked_add(n)
            .filter(|&e| e <= self.data.len())
            .ok_or_else(|| bad("field runs past the end"))?;
        let s = &self.data[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn f64(&mut self) -> Result<f64> {
        let b = self.take(8)?;
        Ok(f64::from_le_bytes(b.try_into().expect("8 bytes")))
    }
}

/// Decodes a `thermodem.Particles` message (packed or unpacked repeated fields; unknown fields
/// are skipped, as protobuf requires).
pub fn decode_particles(data: &[u8]) -> Result<Particles> {
    let mut m = Particles::default();
    let mut c = Cursor { data, at: 0 };
    while c.at < data.len() {
        let key = c.varint()?;
        let (field, wire) = ((key >> 3) as u32, (key & 7) as u8);
        let target = match field {
            F_POSITION => Some(&mut m.position),
            F_VELOCITY => Some(&mut m.velocity),
            F_DENSITY => Some(&mut m.density),
            F_PRESSURE => Some(&mut m.pressure),
            F_INTERNAL_ENERGY => Some(&mut m.internal_energy),
            F_TEMPERATURE => Some(&mut m.temperature),
            F_ENTROPY => Some(&mut m.entropy),
            F_ANGULAR_VELOCITY => Some(&mut m.angular_velocity),
            F_ORIENTATION => Some(&mut m.orientation),
            _ => None,
        };
        match (field, wire, target) {
            (F_STEP, 0, _) => m.step = c.varint()?,
            (F_TIME, 1, _) => m.time = c.f64()?,
            (F_COUNT, 0, _) => m.count = c.varint()? as u32,
            (_, 2, Some(v)) => {
                let len = c.varint()? as usize;
                let values = c.take(len)?.chunks_exact(8);
                if !values.remainder().is_empty() {
                    return Err(bad(format!("packed field {field} of {len} bytes")));
                }
                v.extend(values.map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes"))));
            }
            (_, 1, Some(v)) => v.push(c.f64()?),
            (_, 0, _) => {
                c.varint()?;
            }
            (_, 1, _) => {
                c.take(8)?;
            }
            (_, 2, _) => {
                let len = c.varint()? as usize;
                c.take(len)?;
            }
            (_, 5, _) => {
                c.take(4)?;
            }
            _ => return Err(bad(format!("field {field} has wire type {wire}"))),
        }
    }
    let n = m.count as usize;
    let spin = !(m.angular_velocity.is_empty() && m.orientation.is_empty());
    for (name, len, want) in [
        (
            "angular_velocity",
            m.angular_velocity.len(),
            3 * n * spin as usize,
        ),
        ("orientation", m.orientation.len(), 4 * n * spin as usize),
        ("position", m.position.len(), 3 * n),
        ("velocity", m.velocity.len(), 3 * n),
        ("density", m.density.len(), n),
        ("pressure", m.pressure.len(), n),
        ("internal_energy", m.internal_energy.len(), n),
        ("temperature", m.temperature.len(), n),
        ("entropy", m.entropy.len(), n),
    ] {
        if len != want {
            return Err(bad(format!(
                "{name} has {len} values for {n} particles (expected {want})"
            )));
        }
    }
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn descriptor_names_the_message_and_packs_every_array() {
        let set = FileDescriptorSet::decode(particles_descriptor_set().as_slice()).unwrap();
        assert_eq!(set.file.len(), 1);
        let f = &set.file[0];
        assert_eq!(f.package(), "thermodem");
        assert_eq!(f.syntax(), "proto3");
        let m = &f.message_type[0];
        assert_eq!(
            format!("{}.{}", f.package(), m.name()),
            PARTICLES_SCHEMA_NAME
        );
        let repeated: Vec<_> = m
            .field
            .iter()
            .filter(|x| x.label() == Label::Repeated)
            .collect();
        assert_eq!(repeated.len(), 7);
        for x in repeated {
            assert_eq!(x.r#type(), Type::Double, "{}", x.name());
            assert!(x.options.as_ref().unwrap().packed(), "{}", x.name());
            assert!(PARTICLES_PROTO.contains(&format!(" {} = {}", x.name(), x.number())));
        }
        assert_eq!(lower_camel("internal_energy"), "internalEnergy");
    }

    #[test]
    fn decoder_rejects_inconsistent_lengths_and_truncation() {
        let mut buf = Vec::new();
        put_tag(&mut buf, F_COUNT, 0);
        put_varint(&mut buf, 2);
        put_packed(&mut buf, F_DENSITY, 1, [1.0].into_iter());
        let e = decode_particles(&buf).unwrap_err().to_string();
        assert!(e.contains("position has 0 values for 2 particles"), "{e}");
        let e = decode_particles(&buf[..buf.len() - 1])
            .unwrap_err()
            .to_string();
        assert!(e.contains("past the end"), "{e}");
    }

    #[test]
    fn varints_round_trip() {
        for v in [0u64, 1, 127, 128, 300, u32::MAX as u64, u64::MAX] {
            let mut b = Vec::new();
            put_varint(&mut b, v);
            let mut c = Cursor { data: &b, at: 0 };
            assert_eq!(c.varint().unwrap(), v);
            assert_eq!(c.at, b.len());
        }
    }
}
