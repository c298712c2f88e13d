//! The 10-robot sequence of the tag speed benchmark, rendered once and cached as PGM.

use std::path::{Path, PathBuf};

use nalgebra::Isometry3;
use skytrack_image::Image8;
use skytrack_synth::Scene;
use skytrack_tags::{RobotConfig, TagsConfig};
use tracing::info;

use crate::BenchError;

/// 2 s of play at the scene's 20 frames/s.
pub const TAGS10_FRAMES: u32 = 40;

const ROBOTS: usize = 10;

/// The `match` scene (robots walking at up to 1 m/s, motion blur, sensor noise, balls) at the
/// first seed that puts 10 robots on the field, so the sequence is the same on every machine.
pub fn tags10_scene(frames: u32) -> Result<(u64, Scene), BenchError> {
    for seed in 0..200u64 {
        let scene = skytrack_synth::build_scene("match", seed, Some(frames))?;
        if scene.robots.len() == ROBOTS {
            return Ok((seed, scene));
        }
    }
    Err(BenchError::Scene {
        scene: "match".into(),
        reason: format!("no seed in 0..200 gives {ROBOTS} robots"),
    })
}

/// A rendered sequence: the scene (for ground truth) and its gray frames.
pub struct Sequence {
    /// The `match` scene seed found by [`tags10_scene`]; also part of the cache folder name.
    pub seed: u64,
    /// The scene the frames were rendered from: robot trajectories and camera for the truth.
    pub scene: Scene,
    /// One 8-bit gray image per frame of camera 0, with the scene's motion blur and effects
    /// (defocus, sensor noise, ...) applied.
    pub frames: Vec<Image8>,
    /// Where the PGM files are (the Python reference reads them).
    pub dir: PathBuf,
}

impl Sequence {
    /// Loads the cached frames, rendering (and caching) those that are missing.
    pub fn tags10(frames: u32, cache_root: &Path) -> Result<Self, BenchError> {
        let (seed, scene) = tags10_scene(frames)?;
        let dir = cache_root.join(format!("match-seed{seed}-{frames}f"));
        std::fs::create_dir_all(&dir).map_err(|source| BenchError::Io {
            path: dir.clone(),
            source,
        })?;
        let cam = scene.cameras.first().ok_or_else(|| BenchError::Scene {
            scene: scene.name.clone(),
            reason: "has no camera".into(),
        })?;
        let (w, h) = (cam.model.width(), cam.model.height());
        let mut images = Vec::with_capacity(frames as usize);
        for f in 0..frames {
            let path = dir.join(format!("frame_{f:03}.pgm"));
            let image = match read_pgm(&path, w, h) {
                Ok(img) => img,
                Err(_) => {
                    info!(frame = f, path = %path.display(), "rendering");
                    let mut render = skytrack_synth::render_frame(&scene, 0, f)?;
                    // The seed `skytrack synth` uses for camera 0, so bag and cache agree.
                    let noise_seed = seed.wrapping_mul(0x9E37_79B9).wrapping_add(f as u64 * 131);
                    let bgr = scene.effects.apply(
                        render.width,
                        render.height,
                        &mut render.rgb,
                        noise_seed,
                    )?;
                    let gray = skytrack_image::to_gray(&bgr);
                    write_pgm(&path, &gray)?;
                    gray
                }
            };
            images.push(image);
        }
        Ok(Self {
            seed,
            scene,
            frames: images,
            dir,
        })
    }

    /// The tag config the stage runs with on this scene (family and size of the scene's tags).
    pub fn tags_config(&self) -> TagsConfig {
        TagsConfig {
            family: self.scene.family,
            size: self.scene.default_tag_size,
            ..Default::default()
        }
    }

    /// One configured robot per scene robot, as `skytrack synth` writes the config.
    pub fn robots(&self) -> Vec<RobotConfig> {
        self.scene
            .robots
            .iter()
            .map(|r| RobotConfig::single(&r.name, r.tag_id, Some(r.tag_size), r.tag_from_robot))
            .collect()
    }

    /// Pose of camera 0 in the field frame (identity if the scene had no camera).
    pub fn field_from_camera(&self) -> Isometry3<f64> {
        self.scene
            .cameras
            .first()
            .map_or_else(Isometry3::identity, |c| c.field_from_camera)
    }

    /// Exact `camera_from_tag` of tag `id` at frame `frame` (mid-exposure), if a robot wears it.
    pub fn camera_from_tag_truth(&self, frame: u32, id: u32) -> Option<Isometry3<f64>> {
        let t = self.scene.frame_time(frame);
        let robot = self.scene.robots.iter().find(|r| r.tag_id == id)?;
        Some(self.field_from_camera().inverse() * robot.field_from_tag.at(t))
    }
}

/// Writes a one-channel image as binary PGM (P5).
pub fn write_pgm(path: &Path, image: &Image8) -> Result<(), BenchError> {
    let mut bytes = format!("P5\n{} {}\n255\n", image.width(), image.height()).into_bytes();
    for row in image.rows() {
        bytes.extend_from_slice(&row[..image.width() as usize]);
    }
    std::fs::write(path, bytes).map_err(|source| BenchError::Io {
        path: path.to_owned(),
        source,
    })
}

/// Reads a binary PGM written by [`write_pgm`] and checks its size.
pub fn read_pgm(path: &Path, width: u32, height: u32) -> Result<Image8, BenchError> {
    let bytes = std::fs::read(path).map_err(|source| BenchError::Io {
        path: path.to_owned(),
        source,
    })?;
    let bad = |reason: &str| BenchError::Pgm {
        path: path.to_owned(),
        width,
        height,
        reason: reason.to_owned(),
    };
    let header = format!("P5\n{width} {height}\n255\n");
    let pixels = bytes
        .strip_prefix(header.as_bytes())
        .ok_or_else(|| bad("header differs"))?;
    if pixels.len() != width as usize * height as usize {
        return Err(bad(&format!("{} pixel bytes", pixels.len())));
    }
    Ok(Image8::from_vec(width, height, 1, pixels.to_vec())?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pgm_round_trip_and_size_check() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.pgm");
        let img = Image8::from_vec(5, 3, 1, (0..15).collect()).unwrap();
        write_pgm(&path, &img).unwrap();
        assert_eq!(read_pgm(&path, 5, 3).unwrap(), img);
        let err = read_pgm(&path, 4, 3).unwrap_err().to_string();
        assert!(err.contains("a.pgm") && err.contains("header"), "{err}");
        std::fs::write(&path, b"P5\n5 3\n255\n\x01\x02").unwrap();
        assert!(
            read_pgm(&path, 5, 3)
                .unwrap_err()
                .to_string()
                .contains("2 pixel bytes")
        );
    }

    #[test]
    fn scene_has_ten_robots_with_distinct_tags() {
        let (_, scene) = tags10_scene(2).unwrap();
        let mut ids: Vec<u32> = scene.robots.iter().map(|r| r.tag_id).collect();
        ids.sort_unstable();
        ids.dedup();
        assert_eq!(ids.len(), ROBOTS);
    }
}
