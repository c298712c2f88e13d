//! The ball detector's tile renderer, shared by `examples/ball_tiles.rs` (training and held-out
//! sets) and `tests/heldout_ap.rs` (the CI guard of README's held-out AP), so that the test
//! scores exactly the tiles the benchmark reports.

use std::f64::consts::PI;
use std::io::Write;
use std::path::Path;

use nalgebra::{Isometry3, Matrix3, Point2, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skytrack_balls::silhouette_box;
use skytrack_camera::{CameraModel, Distortion};
use skytrack_image::{CompressedFormat, Image8, encode_compressed};
use skytrack_synth::{
    Ball, BallPattern, Decoy, DecoyKind, FieldSpec, Robot, Scene, SceneCamera, SensorEffects,
    Trajectory,
};
use skytrack_tags::family::TagFamily;

/// Renders `count` tiles of `size` px (each rendered at `shrink` x its side and area-averaged
/// down) into `out` with their `labels.jsonl`; tile `i` depends only on `seed` and `i`, so the
/// first N tiles of a set are the same whatever its `count`.
pub fn render_tiles(
    out: &Path,
    count: u32,
    seed: u64,
    size: u32,
    shrink: u32,
) -> Result<(), Box<dyn std::error::Error>> {
    if shrink == 0 {
        return Err("SHRINK must be at least 1".into());
    }
    std::fs::create_dir_all(out)?;
    let mut labels = std::fs::File::create(out.join("labels.jsonl"))?;
    let start = std::time::Instant::now();
    for i in 0..count {
        let mut rng =
            ChaCha8Rng::seed_from_u64(seed.wrapping_mul(1_000_003).wrapping_add(i as u64));
        // The whole-frame pass sees frames at the camera's own resolution (scale about 1).
        let scales = if shrink > 1 { (0.8, 1.15) } else { (0.2, 1.15) };
        let (scene, window) = random_scene(&mut rng, size * shrink, scales)?;
        let mut render = skytrack_synth::render_frame(&scene, 0, 0)?;
        let full =
            scene
                .effects
                .apply(render.width, render.height, &mut render.rgb, rng.random())?;
        let image = area_shrink(&full, shrink)?;
        let name = format!("tile_{i:06}.png");
        std::fs::write(
            out.join(&name),
            encode_compressed(&image, CompressedFormat::Png)?.data,
        )?;
        let cam = &scene.cameras[0];
        let mut boxes = Vec::new();
        for ball in &scene.balls {
            let centre = ball.field_from_ball.at(0.0).translation.vector;
            let centre_in_camera = cam
                .field_from_camera
                .inverse_transform_vector(&(centre - cam.field_from_camera.translation.vector));
            let Some(b) = silhouette_box(&cam.model, &centre_in_camera, ball.radius) else {
                continue;
            };
            let vis = render
                .visibility
                .iter()
                .find(|v| v.frame_name == format!("ball_{}", ball.number));
            let (visible, unoccluded) = vis
                .map(|v| (v.visible_fraction(), v.unoccluded_pixels as f64))
                .unwrap_or((0.0, 0.0));
            let area = PI * (b[2] - b[0]) * (b[3] - b[1]) / 4.0;
            let inside = (unoccluded / area.max(1.0)).min(1.0);
            if inside <= 0.0 {
                continue;
            }
            // Pixel centres at integers: full-resolution x maps to (x + 0.5) / shrink - 0.5.
            let s = shrink as f64;
            let b = b.map(|v| (v + 0.5) / s - 0.5);
            boxes.push(format!(
                "[{:.3},{:.3},{:.3},{:.3},{:.3},{:.3}]",
                b[0], b[1], b[2], b[3], visible, inside
            ));
        }
        writeln!(
            labels,
            "{{\"file\":\"{name}\",\"window\":[{},{},{:.4}],\"boxes\":[{}]}}",
            window.0,
            window.1,
            window.2,
            boxes.join(",")
        )?;
        if (i + 1) % 500 == 0 {
            eprintln!("{} tiles in {:.1} s", i + 1, start.elapsed().as_secs_f64());
        }
    }
    Ok(())
}

/// Area-averages by `shrink` (rounded to the nearest byte), as the stage's whole-frame pass does.
fn area_shrink(image: &Image8, shrink: u32) -> Result<Image8, Box<dyn std::error::Error>> {
    if shrink == 1 {
        return Ok(image.clone());
    }
    let c = image.channels() as usize;
    let s = shrink as usize;
    let (w, h) = (image.width() / shrink, image.height() / shrink);
    let mut data = Vec::with_capacity(w as usize * h as usize * c);
    for y in 0..h as usize {
        for x in 0..w as usize {
            for ch in 0..c {
                let mut acc = 0u32;
                for dy in 0..s {
                    let row = image.row((y * s + dy) as u32);
                    for dx in 0..s {
                        acc += row[(x * s + dx) * c + ch] as u32;
                    }
                }
                data.push(((acc as f64) / (s * s) as f64).round() as u8);
            }
        }
    }
    Ok(Image8::from_vec(w, h, c as u8, data)?)
}

fn thesis_k() -> (Matrix3<f64>, Distortion) {
    (
        Matrix3::new(1160.57, 0.0, 1053.60, 0.0, 1161.45, 754.44, 0.0, 0.0, 1.0),
        Distortion::PlumbBob([-0.255462, 0.051890, 0.001081, 0.002213, 0.0]),
    )
}

/// A tile's window: its origin (x, y) in the scaled full image, and the scale.
type Window = (u32, u32, f64);

/// A random scene whose single camera sees a `size` x `size` window; returns the window.
fn random_scene(
    rng: &mut ChaCha8Rng,
    size: u32,
    scales: (f64, f64),
) -> Result<(Scene, Window), Box<dyn std::error::Error>> {
    let (k, distortion) = thesis_k();
    // Log-uniform scale: a 7 cm ball at 3.3 m spans about 51 px at scale 1.
    let scale = (rng.random_range(scales.0.ln()..scales.1.ln())).exp();
    let full_w = (2048.0 * scale) as u32;
    let full_h = (1536.0 * scale) as u32;
    let x0 = rng.random_range(0..=full_w.saturating_sub(size));
    let y0 = rng.random_range(0..=full_h.saturating_sub(size));
    let mut kk = k;
    kk[(0, 0)] *= scale;
    kk[(1, 1)] *= scale;
    kk[(0, 2)] = kk[(0, 2)] * scale - x0 as f64;
    kk[(1, 2)] = kk[(1, 2)] * scale - y0 as f64;
    let model = CameraModel::new(size, size, kk, distortion);
    let height = rng.random_range(2.6..4.2);
    let tilt = UnitQuaternion::from_euler_angles(
        rng.random_range(-0.06..0.06),
        rng.random_range(-0.06..0.06),
        rng.random_range(-PI..PI),
    );
    let down = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(0.0, 1.0, 0.0, 0.0));
    let field = if rng.random_bool(0.5) {
        FieldSpec::thesis()
    } else {
        FieldSpec::robocup()
    };
    // Aim the window at a random field spot, often a line crossing or the centre circle.
    let (hl, hw) = (field.length / 2.0, field.width / 2.0);
    let target = match rng.random_range(0..4) {
        0 => Vector3::new(
            [-hl, 0.0, hl][rng.random_range(0..3)],
            [
                -hw,
                hw,
                -field.goal_area_width / 2.0,
                field.goal_area_width / 2.0,
            ][rng.random_range(0..4)],
            0.0,
        ),
        1 => {
            let a: f64 = rng.random_range(-PI..PI);
            Vector3::new(a.cos(), a.sin(), 0.0) * field.centre_circle_radius
        }
        _ => Vector3::new(rng.random_range(-hl..hl), rng.random_range(-hw..hw), 0.0),
    } + Vector3::new(
        rng.random_range(-0.2..0.2),
        rng.random_range(-0.2..0.2),
        0.0,
    );
    let rotation = tilt * down;
    // Place the camera so the window's centre ray hits the target.
    let centre_px = Point2::new(size as f64 / 2.0 - 0.5, size as f64 / 2.0 - 0.5);
    let ray = rotation * model.unproject(&centre_px)?;
    let camera_pos = target - ray * (height / -ray.z);
    let field_from_camera = Isometry3::from_parts(Translation3::from(camera_pos), rotation);
    // Field points at the window's corners bound where objects go.
    let ground = |px: f64, py: f64| -> Option<Vector3<f64>> {
        let d = rotation * model.unproject(&Point2::new(px, py)).ok()?;
        (d.z < 0.0).then(|| camera_pos + d * (camera_pos.z / -d.z))
    };
    let s = size as f64;
    let corners: Vec<Vector3<f64>> = [(0.0, 0.0), (s, 0.0), (0.0, s), (s, s)]
        .iter()
        .filter_map(|&(x, y)| ground(x - 0.5, y - 0.5))
        .collect();
    let (mut lo, mut hi) = (Vector3::repeat(f64::MAX), Vector3::repeat(f64::MIN));
    for c in &corners {
        lo = lo.inf(c);
        hi = hi.sup(c);
    }
    let margin = 0.05;
    let random_spot = |rng: &mut ChaCha8Rng| {
        Vector3::new(
            rng.random_range(lo.x - margin..hi.x + margin),
            rng.random_range(lo.y - margin..hi.y + margin),
            0.0,
        )
    };
    let ball_radius = rng.random_range(0.06..0.095);
    let fps = 30.0;
    let mut effects = SensorEffects::realistic();
    effects.exposure_s = if rng.random_bool(0.5) {
        rng.random_range(0.0..0.015)
    } else {
        0.0
    };
    effects.subframes = 8;
    effects.gain = rng.random_range(0.6..1.4);
    effects.vignetting = rng.random_range(0.0..0.3);
    effects.gradient = [rng.random_range(-0.15..0.15), rng.random_range(-0.15..0.15)];
    effects.defocus_sigma_px = rng.random_range(0.0..1.2);
    effects.read_noise = rng.random_range(0.0..4.0);
    effects.shot_noise_gain = rng.random_range(0.0..0.2);
    effects.bayer_round_trip = rng.random_bool(0.3);
    effects.jpeg_quality = rng.random_bool(0.2).then(|| rng.random_range(60..95));

    let ball_free = rng.random_bool(0.3);
    let n_balls = if ball_free {
        0
    } else {
        [1, 1, 1, 2, 2, 3][rng.random_range(0..6)]
    };
    let patterns = [
        BallPattern::Orange,
        BallPattern::WhiteBlack,
        BallPattern::Yellow,
        BallPattern::Pink,
    ];
    let mut balls = Vec::new();
    for n in 0..n_balls {
        let p = random_spot(rng) + Vector3::new(0.0, 0.0, ball_radius);
        let speed = if rng.random_bool(0.5) {
            rng.random_range(0.0..5.0)
        } else {
            0.0
        };
        let a: f64 = rng.random_range(-PI..PI);
        let v = Vector3::new(a.cos(), a.sin(), 0.0) * speed;
        let spin = UnitQuaternion::from_euler_angles(
            rng.random_range(-PI..PI),
            rng.random_range(-PI..PI),
            rng.random_range(-PI..PI),
        );
        let dt = 0.01;
        let axis = nalgebra::Unit::new_normalize(Vector3::z().cross(&v) + Vector3::x() * 1e-9);
        let roll = |t: f64| UnitQuaternion::from_axis_angle(&axis, speed * t / ball_radius) * spin;
        balls.push(Ball {
            number: n,
            radius: ball_radius,
            pattern: patterns[rng.random_range(0..4)],
            field_from_ball: Trajectory::Keyframes(vec![
                (
                    -dt,
                    Isometry3::from_parts(Translation3::from(p - v * dt), roll(-dt)),
                ),
                (
                    dt,
                    Isometry3::from_parts(Translation3::from(p + v * dt), roll(dt)),
                ),
            ]),
        });
    }
    // Robots near the balls (bodies occlude them, feet are confusers).
    let family = TagFamily::Tag25h9;
    let n_robots = rng.random_range(0..=3);
    let mut robots = Vec::new();
    for i in 0..n_robots {
        let base = if let Some(b) = balls.get(i % balls.len().max(1))
            && rng.random_bool(0.6)
        {
            let c = b.field_from_ball.at(0.0).translation.vector;
            let a: f64 = rng.random_range(-PI..PI);
            Vector3::new(c.x, c.y, 0.0)
                + Vector3::new(a.cos(), a.sin(), 0.0) * rng.random_range(0.1..0.3)
        } else {
            random_spot(rng)
        };
        let h = rng.random_range(0.45..0.7);
        let pose = Isometry3::from_parts(
            Translation3::new(base.x, base.y, h),
            UnitQuaternion::from_euler_angles(
                rng.random_range(-0.08..0.08),
                rng.random_range(-0.08..0.08),
                rng.random_range(-PI..PI),
            ),
        );
        robots.push(Robot {
            name: format!("robot_{i}"),
            tag_id: i as u32,
            tag_size: 0.1369,
            field_from_tag: Trajectory::Fixed(pose),
            tag_from_robot: Isometry3::identity(),
            body_radius: rng.random_range(0.06..0.13),
            body_top_below_tag: 0.12,
        });
    }
    // Confusers: flat discs of ball colours and sizes, white stickers, bright spots.
    let mut decoys = Vec::new();
    let n_decoys = if ball_free {
        rng.random_range(1..=4)
    } else {
        rng.random_range(0..=2)
    };
    for _ in 0..n_decoys {
        let colour = match rng.random_range(0..6) {
            0 => [0.95f32, 0.35, 0.04],
            1 => [0.9, 0.85, 0.1],
            2 => [0.95, 0.35, 0.65],
            3 => [0.9, 0.9, 0.9],
            4 => [1.0, 1.0, 1.0],
            _ => [
                rng.random_range(0.0..1.0),
                rng.random_range(0.0..1.0),
                rng.random_range(0.0..1.0),
            ],
        };
        let p = random_spot(rng);
        decoys.push(Decoy {
            kind: DecoyKind::Disc {
                radius: ball_radius * rng.random_range(0.4..1.3),
                colour,
            },
            field_from_decoy: Isometry3::from_parts(
                Translation3::new(p.x, p.y, 0.001),
                UnitQuaternion::identity(),
            ),
        });
    }
    let light = Vector3::new(
        rng.random_range(-0.6..0.6),
        rng.random_range(-0.6..0.6),
        1.0,
    );
    let scene = Scene {
        name: "tiles".into(),
        cameras: vec![SceneCamera {
            name: "tile".into(),
            image_topic: "/camera/image_raw".into(),
            info_topic: "/camera/camera_info".into(),
            frame_id: "tile_optical".into(),
            model,
            field_from_camera,
        }],
        field,
        family,
        default_tag_size: 0.1369,
        fps,
        frames: 1,
        start_time_ns: 0,
        robots,
        tags: Vec::new(),
        balls,
        ball_radius,
        decoys,
        effects,
        light_direction: light,
    };
    Ok((scene, (x0, y0, scale)))
}
