//! The scene attachment: the run's scene as TOML, streamed into the file (building the whole
//! document with `Scene::to_toml_string` takes a few KB per particle, too much for 10⁶
//! particles).

use super::chain;
use super::writer::Writer;
use crate::scene::Scene;
use std::io::Write;

/// Name of the scene attachment.
pub const SCENE_ATTACHMENT: &str = "scene.toml";

/// Writes `scene` as the attachment [`SCENE_ATTACHMENT`] (`application/toml`): counted first,
/// since an attachment's record starts with its length, then streamed.
pub(super) fn write_scene_attachment<W: Write>(
    w: &mut Writer<W>,
    scene: &Scene,
) -> std::io::Result<()> {
    let head = scene_toml_head(scene);
    let len = {
        let mut count = CountingSink(0);
        write_scene_toml_with(scene, &head, &mut count).expect("counting cannot fail");
        count.0
    };
    w.start_attachment(
        len,
        mcap::records::AttachmentHeader {
            log_time: 0,
            create_time: 0,
            name: SCENE_ATTACHMENT.into(),
            media_type: "application/toml".into(),
        },
    )?;
    {
        let mut sink = AttachmentSink {
            w: &mut *w,
            buf: Vec::with_capacity(1 << 16),
            err: None,
        };
        let r = write_scene_toml_with(scene, &head, &mut sink).and_then(|()| sink.flush_buf());
        if let Some(e) = sink.err.take() {
            return Err(e);
        }
        r?;
    }
    w.finish_attachment()
}

/// Counts bytes.
struct CountingSink(u64);
impl Write for CountingSink {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.0 += b.len() as u64;
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// Buffers bytes into an open attachment.
struct AttachmentSink<'a, W: Write> {
    w: &'a mut Writer<W>,
    buf: Vec<u8>,
    err: Option<std::io::Error>,
}
impl<W: Write> AttachmentSink<'_, W> {
    fn flush_buf(&mut self) -> std::io::Result<()> {
        if self.buf.is_empty() {
            return Ok(());
        }
        let r = self.w.put_attachment_bytes(&self.buf);
        self.buf.clear();
        r.map_err(|e| {
            let msg = chain(&e);
            self.err = Some(e);
            std::io::Error::other(msg)
        })
    }
}
impl<W: Write> Write for AttachmentSink<'_, W> {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.buf.extend_from_slice(b);
        if self.buf.len() >= 1 << 16 {
            self.flush_buf()?;
        }
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.flush_buf()
    }
}

/// The whole scene TOML, as the attachment holds it.
#[cfg(test)]
fn write_scene_toml(scene: &Scene, out: &mut dyn Write) -> std::io::Result<()> {
    write_scene_toml_with(scene, &scene_toml_head(scene), out)
}

/// The part of the scene TOML before the particles (settings, materials, walls), through
/// [`Scene::to_toml_string`] of the scene without its particles.
fn scene_toml_head(scene: &Scene) -> String {
    let mut head = scene.clone();
    head.position.clear();
    head.velocity.clear();
    head.radius.clear();
    head.material.clear();
    head.temperature.clear();
    let text = head.to_toml_string();
    let mut out = String::with_capacity(text.len());
    for line in text.lines().filter(|l| l.trim() != "particles = []") {
        out.push_str(line);
        out.push('\n');
    }
    out
}

/// Writes `scene` as TOML that [`Scene::from_toml_str`] reads back to an equal scene: `head`
/// (from [`scene_toml_head`], built once although the attachment is written twice, to count
/// its bytes and into the file), then one `[[particles]]` table per particle, streamed
/// (floats in Rust's shortest round-trip form).
fn write_scene_toml_with(scene: &Scene, head: &str, out: &mut dyn Write) -> std::io::Result<()> {
    out.write_all(head.as_bytes())?;
    // A JSON string is a TOML basic string.
    let names: Vec<String> = scene
        .materials()
        .iter()
        .map(|m| serde_json::to_string(&m.name).expect("a string serialises"))
        .collect();
    let v3 = |v: &nalgebra::Vector3<f64>| format!("[{:?}, {:?}, {:?}]", v.x, v.y, v.z);
    for i in 0..scene.len() {
        write!(
            out,
            "\n[[particles]]\nposition = {}\nvelocity = {}\nradius = {:?}\nmaterial = {}\ntemperature = {:?}\n",
            v3(&scene.position[i]),
            v3(&scene.velocity[i]),
            scene.radius[i],
            names[scene.material[i] as usize],
            scene.temperature[i],
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streamed_scene_toml_reads_back_equal() {
        let mut s = Scene::paper();
        s.add_wall([0.0, 0.0, -1.0], [0.0, 0.5, 2.0]).unwrap();
        let mut odd = crate::Material::steel_4340();
        odd.name = "my \"odd\" steel\\1".into();
        odd.density = 1.0 / 3.0;
        s.add_particle(
            [1e-9, -0.0, 1e20],
            [1.0 / 7.0, 0.0, -3.5e-300],
            0.1,
            &odd,
            301.0,
        )
        .unwrap();
        s.allow_initial_overlap = true;
        s.run.dt = None;
        let mut out = Vec::new();
        write_scene_toml(&s, &mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        assert_eq!(Scene::from_toml_str(&text).unwrap(), s, "{text}");
    }
}
