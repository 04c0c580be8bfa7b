//! The `/scene` channel: `foxglove.SceneUpdate` with one `SpherePrimitive` per particle, encoded
//! with the `foxglove` crate's prost types under Foxglove's own schema (its serialized
//! `FileDescriptorSet`), so that Foxglove's 3D panel replays the run.
//!
//! One `SceneEntity` with id `particles` in frame `world` holds every sphere; each update
//! replaces it. Spheres are sized by their diameter and coloured by temperature on
//! [`COLOUR_MAP`] over the logger's temperature range.

use crate::run::Frame;
use foxglove::messages::{
    Color, Pose, Quaternion, SceneEntity, SceneUpdate, SpherePrimitive, Timestamp, Vector3,
};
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

/// Reusable `foxglove.SceneUpdate` builder: the sphere list is allocated once and rewritten in
/// place every frame.
pub struct SceneEncoder {
    update: SceneUpdate,
    t_lo: f64,
    t_span: f64,
}

impl SceneEncoder {
    /// An encoder for particles of the given radii [m], colouring temperatures in
    /// `[t_lo, t_hi]` [K].
    pub fn new(radius: &[f64], t_lo: f64, t_hi: f64) -> SceneEncoder {
        let spheres = radius
            .iter()
            .map(|&r| SpherePrimitive {
                pose: Some(Pose {
                    position: Some(Vector3::default()),
                    orientation: Some(Quaternion {
                        x: 0.0,
                        y: 0.0,
                        z: 0.0,
                        w: 1.0,
                    }),
                }),
                size: Some(Vector3 {
                    x: 2.0 * r,
                    y: 2.0 * r,
                    z: 2.0 * r,
                }),
                color: Some(Color {
                    r: 0.0,
                    g: 0.0,
                    b: 0.0,
                    a: 1.0,
                }),
            })
            .collect();
        SceneEncoder {
            update: SceneUpdate {
                deletions: Vec::new(),
                entities: vec![SceneEntity {
                    timestamp: Some(Timestamp::new(0, 0)),
                    frame_id: "world".into(),
                    id: "particles".into(),
                    spheres,
                    ..Default::default()
                }],
            },
            t_lo,
            t_span: t_hi - t_lo,
        }
    }

    /// Appends the encoding of `frame`'s spheres, stamped with `log_time` [ns], to `buf`.
    pub fn encode(
        &mut self,
        frame: &Frame<'_>,
        temperature: &[f64],
        log_time: u64,
        buf: &mut Vec<u8>,
    ) {
        let e = &mut self.update.entities[0];
        e.timestamp = Some(Timestamp::new(
            (log_time / 1_000_000_000) as u32,
            (log_time % 1_000_000_000) as u32,
        ));
        for (i, s) in e.spheres.iter_mut().enumerate() {
            let p = &frame.state.position[i];
            if let Some(pose) = s.pose.as_mut() {
                pose.position = Some(Vector3 {
                    x: p.x,
                    y: p.y,
                    z: p.z,
                });
            }
            let [r, g, b] = viridis((temperature[i] - self.t_lo) / self.t_span);
            s.color = Some(Color { r, g, b, a: 1.0 });
        }
        buf.reserve(self.update.encoded_len().unwrap_or(0));
        self.update
            .encode(buf)
            .expect("a Vec grows to hold any message");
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
