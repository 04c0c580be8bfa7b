//! The `/scene` channel: `foxglove.SceneUpdate` with one `SpherePrimitive` per particle, encoded
//! with the `foxglove` crate's prost types under Foxglove's own schema (its serialized
//! `FileDescriptorSet`), so that Foxglove's 3D panel replays the run.
//!
//! One `SceneEntity` with id `particles` in frame `world` holds every sphere; each update
//! replaces it. Spheres are sized by their diameter and coloured by temperature on
//! [`COLOUR_MAP`] over the logger's temperature range.

use foxglove::messages::SceneUpdate;
use foxglove::Encode;

/// The colour map's name, as recorded in the metadata.
pub const COLOUR_MAP: &str = "viridis";

/// Viridis (van der Walt & Smith, matplotlib's default), as the five colours of R's
/// `viridisLite::viridis(5)`: #440154, #3B528B, #21908C, #5DC863, #FDE725, at 0, ¼, ½, ¾, 1.
const VIRIDIS: [[u8; 3]; 5] = [
    [0x44, 0x01, 0x54],
    [0x3b, 0x52, 0x8b],
    [0x21, 0x90, 0x8c],
    [0x5d, 0xc8, 0x63],
    [0xfd, 0xe7, 0x25],
];

/// The colour of `x` in [0, 1] (clamped; NaN maps to 0): linear interpolation in sRGB between
/// the five viridis anchors. Returns r, g, b in [0, 1].
pub fn viridis(x: f64) -> [f64; 3] {
    let x = if x.is_nan() { 0.0 } else { x.clamp(0.0, 1.0) };
    let s = x * (VIRIDIS.len() - 1) as f64;
    let k = (s.floor() as usize).min(VIRIDIS.len() - 2);
    let w = s - k as f64;
    let mut rgb = [0.0; 3];
    for c in 0..3 {
        let a = f64::from(VIRIDIS[k][c]) / 255.0;
        let b = f64::from(VIRIDIS[k + 1][c]) / 255.0;
        rgb[c] = a + w * (b - a);
    }
    rgb
}

/// The schema name, encoding and data of `foxglove.SceneUpdate`, from the foxglove crate.
pub fn scene_update_schema() -> (String, String, Vec<u8>) {
    let s = SceneUpdate::get_schema().expect("foxglove.SceneUpdate has a schema");
    (s.name, s.encoding, s.data.into_owned())
}

/// Levels of the colour lookup table: temperatures are quantised to 1/255 of the range.
pub const COLOUR_LEVELS: usize = 256;

/// Bytes of one encoded `SpherePrimitive` field of a `SceneEntity` (tag and length included).
const SPHERE_FIELD: usize = 111;
/// The same with the pose's full orientation (x, y, z, w: 27 bytes more, a 2-byte length).
const SPHERE_FIELD_TURNED: usize = 139;
/// The `color` field of a sphere: tag 3, length 36, r g b a as doubles.
type ColourField = [u8; 38];

/// Hand-written encoder of `foxglove.SceneUpdate` (one entity `particles` in frame `world`,
/// one sphere per particle), writing straight from the frame into the message buffer: no
/// per-sphere structs, O(N) doubles of state. Every sphere is 111 bytes; every field is
/// written, zeros included, which protobuf decoders read as the same message the `foxglove`
/// crate's prost types encode (tested against them).
pub struct SceneEncoder {
    diameter: Vec<f64>,
    lut: Vec<ColourField>,
    t_lo: f64,
    t_span: f64,
}

#[inline]
fn put_varint(buf: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        buf.push((v as u8) | 0x80);
        v >>= 7;
    }
    buf.push(v as u8);
}

/// Bytes of the varint encoding of `v`.
#[inline]
fn varint_len(v: u64) -> usize {
    (64 - (v | 1).leading_zeros() as usize).div_ceil(7)
}

#[inline]
fn put_f64(buf: &mut Vec<u8>, tag: u8, v: f64) {
    buf.push(tag);
    buf.extend_from_slice(&v.to_le_bytes());
}

/// A `Vector3` field with tag `tag`: x, y, z as doubles (29 bytes).
#[inline]
fn put_vector3(buf: &mut Vec<u8>, tag: u8, x: f64, y: f64, z: f64) {
    buf.extend_from_slice(&[tag, 27]);
    put_f64(buf, 0x09, x);
    put_f64(buf, 0x11, y);
    put_f64(buf, 0x19, z);
}

impl SceneEncoder {
    /// An encoder for particles of the given radii [m], colouring temperatures in
    /// `[t_lo, t_hi]` [K] on [`COLOUR_MAP`] in [`COLOUR_LEVELS`] levels.
    pub fn new(radius: &[f64], t_lo: f64, t_hi: f64) -> SceneEncoder {
        let lut = (0..COLOUR_LEVELS)
            .map(|k| {
                let [r, g, b] = viridis(k as f64 / (COLOUR_LEVELS - 1) as f64);
                let mut f = Vec::with_capacity(38);
                f.extend_from_slice(&[0x1a, 36]);
                for (tag, v) in [(0x09, r), (0x11, g), (0x19, b), (0x21, 1.0)] {
                    put_f64(&mut f, tag, v);
                }
                f.try_into().expect("38 bytes")
            })
            .collect();
        SceneEncoder {
            diameter: radius.iter().map(|r| 2.0 * r).collect(),
            lut,
            t_lo,
            t_span: t_hi - t_lo,
        }
    }

    /// The colour of temperature `t` [K]: r, g, b, a.
    pub fn colour(&self, t: f64) -> [f64; 4] {
        let f = &self.lut[self.level(t)];
        let at = |k: usize| f64::from_le_bytes(f[3 + 9 * k..11 + 9 * k].try_into().expect("8"));
        [at(0), at(1), at(2), at(3)]
    }

    #[inline]
    fn level(&self, t: f64) -> usize {
        let x = (t - self.t_lo) / self.t_span;
        let x = if x.is_nan() { 0.0 } else { x.clamp(0.0, 1.0) };
        (x * (COLOUR_LEVELS - 1) as f64).round() as usize
    }

    /// Appends the `foxglove.SceneUpdate` of spheres at `position` [m] with `temperature` [K],
    /// stamped with `log_time` [ns], to `buf`. `orientation` (unit quaternions x, y, z, w) is
    /// each sphere's pose orientation, or empty for the identity (a run without rotation, whose
    /// bytes it leaves as they were).
    pub fn encode(
        &self,
        position: &[[f64; 3]],
        orientation: &[[f64; 4]],
        temperature: &[f64],
        log_time: u64,
        buf: &mut Vec<u8>,
    ) {
        let n = self.diameter.len();
        assert_eq!(
            position.len(),
            n,
            "the scene encoder was built for {n} particles"
        );
        assert_eq!(temperature.len(), n, "one temperature per particle");
        let turned = !orientation.is_empty();
        assert!(
            !turned || orientation.len() == n,
            "one orientation per particle"
        );
        let sphere_field = if turned {
            SPHERE_FIELD_TURNED
        } else {
            SPHERE_FIELD
        };
        // SceneEntity: timestamp (1) {seconds (1), nanos (2)}, frame_id (2), id (3), spheres (9).
        let (secs, nanos) = (log_time / 1_000_000_000, log_time % 1_000_000_000);
        let ts_len = 2 + varint_len(secs) + varint_len(nanos);
        const IDS: &[u8] = b"\x12\x05world\x1a\x09particles";
        let entity_len = 1 + varint_len(ts_len as u64) + ts_len + IDS.len() + sphere_field * n;
        buf.reserve(entity_len + 12);
        buf.push(0x12); // SceneUpdate.entities
        put_varint(buf, entity_len as u64);
        buf.push(0x0a);
        put_varint(buf, ts_len as u64);
        buf.push(0x08);
        put_varint(buf, secs);
        buf.push(0x10);
        put_varint(buf, nanos);
        buf.extend_from_slice(IDS);
        for i in 0..n {
            let start = buf.len();
            let [x, y, z] = position[i];
            let d = self.diameter[i];
            // spheres (9): pose (1) {position (1), orientation (2) {w (4) = 1}}, size (2), color (3).
            if turned {
                // The pose's orientation in full: {x (1), y (2), z (3), w (4)}.
                let [qx, qy, qz, qw] = orientation[i];
                buf.extend_from_slice(&[0x4a, 136, 1, 0x0a, 67]);
                put_vector3(buf, 0x0a, x, y, z);
                buf.extend_from_slice(&[0x12, 36]);
                put_f64(buf, 0x09, qx);
                put_f64(buf, 0x11, qy);
                put_f64(buf, 0x19, qz);
                put_f64(buf, 0x21, qw);
            } else {
                buf.extend_from_slice(&[0x4a, 109, 0x0a, 40]);
                put_vector3(buf, 0x0a, x, y, z);
                buf.extend_from_slice(&[0x12, 9]);
                put_f64(buf, 0x21, 1.0);
            }
            put_vector3(buf, 0x12, d, d, d);
            buf.extend_from_slice(&self.lut[self.level(temperature[i])]);
            debug_assert_eq!(buf.len() - start, sphere_field);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viridis_hits_its_anchors_and_clamps() {
        let hex = |c: [u8; 3]| c.map(|v| f64::from(v) / 255.0);
        assert_eq!(viridis(0.0), hex(VIRIDIS[0]));
        assert_eq!(viridis(0.5), hex(VIRIDIS[2]));
        assert_eq!(viridis(1.0), hex(VIRIDIS[4]));
        assert_eq!(viridis(-3.0), viridis(0.0));
        assert_eq!(viridis(7.0), viridis(1.0));
        assert_eq!(viridis(f64::NAN), viridis(0.0));
        let mid = viridis(0.125);
        for c in 0..3 {
            let want = 0.5 * (hex(VIRIDIS[0])[c] + hex(VIRIDIS[1])[c]);
            assert!((mid[c] - want).abs() < 1e-15);
        }
    }

    #[test]
    fn hand_encoding_decodes_as_foxgloves_scene_update() {
        use foxglove::messages::{
            Color, Pose, Quaternion, SceneEntity, SpherePrimitive, Timestamp, Vector3,
        };
        use prost::Message as _;
        let pos = [[0.0, 0.0, 0.0], [0.1, -0.2, 0.3], [-1.5, 2.5e-3, 7.0]];
        let radii = [0.01, 0.02, 0.03];
        let temps = [290.0, 350.0, 1e9];
        let enc = SceneEncoder::new(&radii, 300.0, 400.0);
        let mut buf = vec![0xff]; // appends after what is there
        let log_time = 12_345_678_901;
        enc.encode(&pos, &[], &temps, log_time, &mut buf);
        let got = SceneUpdate::decode(&buf[1..]).unwrap();

        let spheres = (0..3)
            .map(|i| {
                let [r, g, b, a] = enc.colour(temps[i]);
                let d = 2.0 * radii[i];
                SpherePrimitive {
                    pose: Some(Pose {
                        position: Some(Vector3 {
                            x: pos[i][0],
                            y: pos[i][1],
                            z: pos[i][2],
                        }),
                        orientation: Some(Quaternion {
                            x: 0.0,
                            y: 0.0,
                            z: 0.0,
                            w: 1.0,
                        }),
                    }),
                    size: Some(Vector3 { x: d, y: d, z: d }),
                    color: Some(Color { r, g, b, a }),
                }
            })
            .collect();
        let want = SceneUpdate {
            deletions: vec![],
            entities: vec![SceneEntity {
                timestamp: Some(Timestamp::new(12, 345_678_901)),
                frame_id: "world".into(),
                id: "particles".into(),
                spheres,
                ..Default::default()
            }],
        };
        assert_eq!(got, want);
        // Below the range is the map's first colour, above it the last, in between the level.
        let hex = |c: [u8; 3]| c.map(|v| f64::from(v) / 255.0);
        assert_eq!(enc.colour(290.0)[..3], hex(VIRIDIS[0]));
        assert_eq!(enc.colour(1e9)[..3], hex(VIRIDIS[4]));
        assert_eq!(enc.colour(350.0)[..3], viridis(128.0 / 255.0));
    }

    /// Rotation: with orientations the spheres' poses carry them in full, and the message
    /// decodes as Foxglove's own types do.
    #[test]
    fn turned_spheres_decode_with_their_orientation() {
        use prost::Message as _;
        let pos = [[0.0, 0.0, 0.0], [0.1, -0.2, 0.3]];
        let half = std::f64::consts::FRAC_1_SQRT_2;
        let quat = [
            [0.0, half, 0.0, half],
            [0.1, 0.2, -0.3, 0.927_361_849_549_570_3],
        ];
        let enc = SceneEncoder::new(&[0.01, 0.02], 300.0, 400.0);
        let mut buf = Vec::new();
        enc.encode(&pos, &quat, &[300.0, 350.0], 7, &mut buf);
        let got = SceneUpdate::decode(buf.as_slice()).unwrap();
        let spheres = &got.entities[0].spheres;
        assert_eq!(spheres.len(), 2);
        for (s, (q, p)) in spheres.iter().zip(quat.iter().zip(&pos)) {
            let pose = s.pose.as_ref().unwrap();
            let o = pose.orientation.as_ref().unwrap();
            assert_eq!([o.x, o.y, o.z, o.w], *q);
            let x = pose.position.as_ref().unwrap();
            assert_eq!([x.x, x.y, x.z], *p);
        }
        assert_eq!(spheres[1].size.as_ref().unwrap().x, 0.04);
    }

    #[test]
    fn varint_lengths() {
        for v in [0u64, 1, 127, 128, 16_383, 16_384, 999_999_999, u64::MAX] {
            let mut b = Vec::new();
            put_varint(&mut b, v);
            assert_eq!(varint_len(v), b.len(), "{v}");
        }
    }

    #[test]
    fn schema_is_foxgloves_scene_update() {
        let (name, encoding, data) = scene_update_schema();
        assert_eq!(name, "foxglove.SceneUpdate");
        assert_eq!(encoding, "protobuf");
        use prost::Message as _;
        let set = prost_types::FileDescriptorSet::decode(data.as_slice()).unwrap();
        assert!(set
            .file
            .iter()
            .any(|f| f.name() == "foxglove/SpherePrimitive.proto"));
    }
}
