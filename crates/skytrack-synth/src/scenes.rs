//! The named scenes: what each one measures is described in docs/SYNTHETIC.md.

use std::f64::consts::{FRAC_PI_2, PI};

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skytrack_camera::{CameraModel, Distortion};
use skytrack_tags::family::{FamilyBitmap, TagBitmap, TagFamily};

use crate::SynthError;
use crate::effects::SensorEffects;
use crate::motion::{Trajectory, yaw};
use crate::scene::*;

/// The names [`build_scene`] knows.
pub const SCENE_NAMES: &[&str] = &[
    "thesis",
    "grid",
    "tilt",
    "match",
    "decoys",
    "fullfield",
    "balls_rest",
    "balls_discs",
];

/// Keyframe spacing of generated motion.
const MOTION_DT: f64 = 0.005;

/// The thesis camera (Basler, 2048x1536) with its published calibration.
pub fn thesis_camera() -> CameraModel {
    let k = Matrix3::new(1160.57, 0.0, 1053.60, 0.0, 1161.45, 754.44, 0.0, 0.0, 1.0);
    CameraModel::new(
        2048,
        1536,
        k,
        Distortion::PlumbBob([-0.255462, 0.051890, 0.001081, 0.002213, 0.0]),
    )
}

/// A camera looking straight down from `height` above (x, y): image right = field +x,
/// image down = field -y (the contract example's rotation, quaternion [1, 0, 0, 0]).
/// The ball patterns scenes cycle through, so every pattern the model knows is in every scene
/// with enough balls.
const BALL_PATTERNS: [BallPattern; 4] = [
    BallPattern::WhiteBlack,
    BallPattern::Orange,
    BallPattern::Yellow,
    BallPattern::Pink,
];

fn looking_down(x: f64, y: f64, height: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(x, y, height),
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(0.0, 1.0, 0.0, 0.0)),
    )
}

fn camera(
    name: &str,
    prefix: &str,
    model: CameraModel,
    field_from_camera: Isometry3<f64>,
) -> SceneCamera {
    SceneCamera {
        name: name.into(),
        image_topic: format!("{prefix}/image_raw"),
        info_topic: format!("{prefix}/camera_info"),
        frame_id: format!("{name}_optical"),
        model,
        field_from_camera,
    }
}

/// A tag lying face up, its top toward field +x rotated by `heading`.
fn face_up(heading: f64) -> UnitQuaternion<f64> {
    yaw(heading - FRAC_PI_2)
}

/// `tag_from_robot` for a tag mounted face up on a head `height` above the robot's ground origin,
/// its top toward the robot's front (+x).
fn head_mount(height: f64) -> Isometry3<f64> {
    let robot_from_tag =
        Isometry3::from_parts(Translation3::new(0.0, 0.0, height), yaw(-FRAC_PI_2));
    robot_from_tag.inverse()
}

fn base_scene(name: &str, frames: u32) -> Scene {
    Scene {
        name: name.into(),
        cameras: vec![camera(
            "ceiling_camera",
            "/camera",
            thesis_camera(),
            looking_down(0.0, 0.0, 3.37),
        )],
        field: FieldSpec::thesis(),
        family: TagFamily::Tag25h9,
        default_tag_size: 0.1369,
        fps: 20.0,
        frames,
        start_time_ns: 1_700_000_000_000_000_000,
        robots: Vec::new(),
        tags: Vec::new(),
        balls: Vec::new(),
        ball_radius: 0.0725,
        decoys: Vec::new(),
        effects: SensorEffects::realistic(),
        light_direction: Vector3::new(0.25, 0.15, 1.0),
    }
}

/// Builds a named scene; `frames` overrides its natural length.
pub fn build_scene(name: &str, seed: u64, frames: Option<u32>) -> Result<Scene, SynthError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let scene = match name {
        "thesis" => thesis_scene(&mut rng, frames.unwrap_or(40)),
        "grid" => grid_scene(frames.unwrap_or(15)),
        "tilt" => tilt_scene(frames.unwrap_or(29)),
        "match" => match_scene(&mut rng, frames.unwrap_or(200)),
        "decoys" => decoys_scene(&mut rng, frames.unwrap_or(10))?,
        "fullfield" => fullfield_scene(&mut rng, frames.unwrap_or(40)),
        "balls_rest" => balls_rest_scene(&mut rng, frames.unwrap_or(30)),
        "balls_discs" => balls_discs_scene(&mut rng, frames.unwrap_or(30)),
        other => {
            return Err(SynthError::UnknownScene {
                name: other.into(),
                known: SCENE_NAMES.join(", "),
            });
        }
    };
    Ok(scene)
}

fn thesis_scene(rng: &mut ChaCha8Rng, n: u32) -> Scene {
    let mut s = base_scene("thesis", n);
    s.robots = walking_robots(rng, &s, 4, 0.5, n);
    s.balls = rolling_balls(rng, &s, 1, 1.5, n);
    s
}

/// The thesis' position experiment: one tag at the 15 points of a 5 x 3 grid, one per frame,
/// for accuracy across the image.
fn grid_scene(n: u32) -> Scene {
    let mut s = base_scene("grid", n);
    s.effects = SensorEffects::clean();
    let mut keys = Vec::new();
    for f in 0..n {
        let i = f % 15;
        let (gx, gy) = ((i % 5) as f64, (i / 5) as f64);
        let pose = Isometry3::from_parts(
            Translation3::new(-2.2 + 1.1 * gx, 1.4 - 1.4 * gy, 0.6),
            face_up(0.3 * i as f64),
        );
        hold_during_frame(&s, f, pose, &mut keys);
    }
    s.tags = vec![FreeTag {
        id: 0,
        size: s.default_tag_size,
        field_from_tag: Trajectory::Keyframes(keys),
    }];
    s
}

/// The thesis' orientation experiment: a tag at the centre and one near the field corner,
/// tilted away from the camera 0-70 degrees in 2.5-degree steps, one step per frame.
fn tilt_scene(n: u32) -> Scene {
    let mut s = base_scene("tilt", n);
    s.effects = SensorEffects::clean();
    let sites = [Vector3::new(0.0, 0.0, 0.6), Vector3::new(2.2, 1.5, 0.6)];
    s.tags = sites
        .iter()
        .enumerate()
        .map(|(id, site)| FreeTag {
            id: id as u32,
            size: s.default_tag_size,
            field_from_tag: Trajectory::Keyframes(tilting_away(&s, site, n)),
        })
        .collect();
    s
}

/// Keyframes of a tag at `site` tilting away from the camera (for the centre site, toward +x).
fn tilting_away(s: &Scene, site: &Vector3<f64>, n: u32) -> Vec<(f64, Isometry3<f64>)> {
    let away = Vector3::new(site.x, site.y, 0.0)
        .try_normalize(1e-9)
        .unwrap_or(Vector3::x());
    let axis = nalgebra::Unit::new_normalize(Vector3::z().cross(&away));
    let mut keys = Vec::new();
    for f in 0..n {
        let angle = (2.5 * (f % 29) as f64).to_radians();
        let pose = Isometry3::from_parts(
            Translation3::from(*site),
            UnitQuaternion::from_axis_angle(&axis, angle) * face_up(0.0),
        );
        hold_during_frame(s, f, pose, &mut keys);
    }
    keys
}

/// Keyframes that hold `pose` from a quarter frame before frame `f`'s stamp to a quarter
/// after, so the tag stands still during the exposure and jumps between frames.
fn hold_during_frame(
    s: &Scene,
    f: u32,
    pose: Isometry3<f64>,
    keys: &mut Vec<(f64, Isometry3<f64>)>,
) {
    let t = s.frame_time(f);
    keys.push((t - 0.25 / s.fps, pose));
    keys.push((t + 0.25 / s.fps, pose));
}

fn match_scene(rng: &mut ChaCha8Rng, n: u32) -> Scene {
    let mut s = base_scene("match", n);
    let robots = rng.random_range(6..=10);
    s.robots = walking_robots(rng, &s, robots, 1.0, n);
    let balls = rng.random_range(1..=3);
    s.balls = rolling_balls(rng, &s, balls, 4.0, n);
    s
}

fn decoys_scene(rng: &mut ChaCha8Rng, n: u32) -> Result<Scene, SynthError> {
    let mut s = base_scene("decoys", n);
    s.family = TagFamily::Tag16h5;
    s.robots = walking_robots(rng, &s, 4, 0.3, n);
    s.decoys = decoys(rng, &s)?;
    Ok(s)
}

/// A RoboCup field seen by two cameras with overlapping views: multi-camera work.
fn fullfield_scene(rng: &mut ChaCha8Rng, n: u32) -> Scene {
    let mut s = base_scene("fullfield", n);
    s.field = FieldSpec::robocup();
    s.cameras = vec![
        camera(
            "ceiling_camera_left",
            "/camera_left",
            thesis_camera(),
            looking_down(-2.25, 0.0, 4.0),
        ),
        camera(
            "ceiling_camera_right",
            "/camera_right",
            thesis_camera(),
            looking_down(2.25, 0.0, 4.0),
        ),
    ];
    s.robots = walking_robots(rng, &s, 8, 1.0, n);
    s.balls = rolling_balls(rng, &s, 2, 3.0, n);
    s
}

fn balls_rest_scene(rng: &mut ChaCha8Rng, n: u32) -> Scene {
    let mut s = base_scene("balls_rest", n);
    s.robots = walking_robots(rng, &s, 4, 0.5, n);
    s.balls = resting_balls(rng, &s, 4);
    s
}

fn balls_discs_scene(rng: &mut ChaCha8Rng, n: u32) -> Scene {
    let mut s = base_scene("balls_discs", n);
    s.robots = walking_robots(rng, &s, 3, 0.5, n);
    s.balls = rolling_balls(rng, &s, 2, 2.0, n);
    s.decoys = ball_discs(rng, &s, n);
    s
}

fn duration(scene: &Scene, frames: u32) -> f64 {
    frames as f64 / scene.fps + 0.1
}

/// Robots that walk with smooth random steering, keep off each other and inside the field.
fn walking_robots(
    rng: &mut ChaCha8Rng,
    scene: &Scene,
    count: usize,
    max_speed: f64,
    frames: u32,
) -> Vec<Robot> {
    let (hl, hw) = (
        scene.field.length / 2.0 - 0.3,
        scene.field.width / 2.0 - 0.3,
    );
    let steps = (duration(scene, frames) / MOTION_DT).ceil() as usize + 1;
    struct State {
        x: f64,
        y: f64,
        heading: f64,
        speed: f64,
        turn: f64,
        height: f64,
        wobble: [f64; 4],
    }
    let mut states: Vec<State> = Vec::new();
    while states.len() < count {
        let (x, y) = (rng.random_range(-hl..hl), rng.random_range(-hw..hw));
        if states.iter().all(|s| (s.x - x).hypot(s.y - y) > 0.6) || states.len() > 200 {
            states.push(State {
                x,
                y,
                heading: rng.random_range(-PI..PI),
                speed: rng.random_range(0.3..=1.0) * max_speed,
                turn: 0.0,
                height: rng.random_range(0.5..0.7),
                wobble: [
                    rng.random_range(0.02..0.08),
                    rng.random_range(0.02..0.08),
                    rng.random_range(1.0..3.0),
                    rng.random_range(0.0..PI),
                ],
            });
        } else if states.len() + 1 == count && states.len() > 200 {
            break;
        }
    }
    let mut keys: Vec<Vec<(f64, Isometry3<f64>)>> = vec![Vec::with_capacity(steps); states.len()];
    for step in 0..steps {
        let t = step as f64 * MOTION_DT;
        for i in 0..states.len() {
            let s = &states[i];
            let [amp_r, amp_p, freq, phase] = s.wobble;
            let wobble = UnitQuaternion::from_euler_angles(
                amp_r * (freq * t + phase).sin(),
                amp_p * (1.3 * freq * t).cos(),
                0.0,
            );
            let field_from_base =
                Isometry3::from_parts(Translation3::new(s.x, s.y, 0.0), yaw(s.heading));
            let base_from_tag = Isometry3::from_parts(
                Translation3::new(0.0, 0.0, s.height),
                wobble * yaw(-FRAC_PI_2),
            );
            keys[i].push((t, field_from_base * base_from_tag));
        }
        // Steering: random turn rate, away from walls and from each other.
        let snapshot: Vec<(f64, f64)> = states.iter().map(|s| (s.x, s.y)).collect();
        for (i, s) in states.iter_mut().enumerate() {
            s.turn = 0.98 * s.turn + 0.25 * rng.random_range(-1.0..1.0);
            let mut desired = Vector3::new(s.heading.cos(), s.heading.sin(), 0.0);
            if s.x.abs() > hl - 0.3 || s.y.abs() > hw - 0.3 {
                desired += Vector3::new(-s.x, -s.y, 0.0).normalize() * 2.0;
            }
            for (j, &(ox, oy)) in snapshot.iter().enumerate() {
                let d = (s.x - ox).hypot(s.y - oy);
                if j != i && d < 0.6 && d > 1e-6 {
                    desired += Vector3::new(s.x - ox, s.y - oy, 0.0) / d * 2.0;
                }
            }
            let target = desired.y.atan2(desired.x);
            let mut diff = target - s.heading;
            diff = (diff + PI).rem_euclid(2.0 * PI) - PI;
            s.heading += (s.turn + 2.0 * diff) * MOTION_DT;
            s.x = (s.x + s.speed * s.heading.cos() * MOTION_DT).clamp(-hl, hl);
            s.y = (s.y + s.speed * s.heading.sin() * MOTION_DT).clamp(-hw, hw);
        }
    }
    states
        .iter()
        .zip(keys)
        .enumerate()
        .map(|(i, (s, keys))| Robot {
            name: format!("robot_{}", i + 1),
            tag_id: i as u32,
            tag_size: scene.default_tag_size,
            field_from_tag: Trajectory::Keyframes(keys),
            tag_from_robot: head_mount(s.height),
            body_radius: 0.11,
            body_top_below_tag: 0.12,
        })
        .collect()
}

/// Balls rolling with friction, bouncing off the field's edges, spinning as they roll.
fn rolling_balls(
    rng: &mut ChaCha8Rng,
    scene: &Scene,
    count: usize,
    max_speed: f64,
    frames: u32,
) -> Vec<Ball> {
    let r = scene.ball_radius;
    let (hl, hw) = (scene.field.length / 2.0 - r, scene.field.width / 2.0 - r);
    let steps = (duration(scene, frames) / MOTION_DT).ceil() as usize + 1;
    (0..count)
        .map(|n| {
            let mut p = Vector3::new(
                rng.random_range(-hl * 0.8..hl * 0.8),
                rng.random_range(-hw * 0.8..hw * 0.8),
                r,
            );
            let angle: f64 = rng.random_range(-PI..PI);
            let speed = rng.random_range(0.5..=1.0) * max_speed;
            let mut v = Vector3::new(angle.cos(), angle.sin(), 0.0) * speed;
            let mut rot = UnitQuaternion::identity();
            let mut keys = Vec::with_capacity(steps);
            for step in 0..steps {
                keys.push((
                    step as f64 * MOTION_DT,
                    Isometry3::from_parts(Translation3::from(p), rot),
                ));
                let s = v.norm();
                if s > 1e-9 {
                    let axis = nalgebra::Unit::new_normalize(Vector3::z().cross(&v));
                    rot = UnitQuaternion::from_axis_angle(&axis, s * MOTION_DT / r) * rot;
                    v *= ((s - 0.4 * MOTION_DT).max(0.0)) / s;
                }
                p += v * MOTION_DT;
                if p.x.abs() > hl {
                    p.x = p.x.clamp(-hl, hl);
                    v.x = -v.x;
                }
                if p.y.abs() > hw {
                    p.y = p.y.clamp(-hw, hw);
                    v.y = -v.y;
                }
            }
            Ball {
                number: n as u32,
                radius: r,
                pattern: BALL_PATTERNS[n % BALL_PATTERNS.len()],
                field_from_ball: Trajectory::Keyframes(keys),
            }
        })
        .collect()
}

/// Balls lying still (the "at rest" accuracy figure), one of each pattern, spread over the
/// field from the image centre to near its edge, each turned at random.
fn resting_balls(rng: &mut ChaCha8Rng, scene: &Scene, count: usize) -> Vec<Ball> {
    let r = scene.ball_radius;
    let (hl, hw) = (scene.field.length / 2.0 - r, scene.field.width / 2.0 - r);
    (0..count)
        .map(|n| {
            // Ring n of count: from near the centre outward, at a random angle.
            let reach = (n as f64 + 0.5) / count as f64;
            let angle: f64 = rng.random_range(-PI..PI);
            let p = Vector3::new(
                (reach * hl * 0.9 * angle.cos()).clamp(-hl, hl),
                (reach * hw * 0.9 * angle.sin()).clamp(-hw, hw),
                r,
            );
            let spin = UnitQuaternion::from_euler_angles(
                rng.random_range(-PI..PI),
                rng.random_range(-PI..PI),
                rng.random_range(-PI..PI),
            );
            Ball {
                number: n as u32,
                radius: r,
                pattern: BALL_PATTERNS[n % BALL_PATTERNS.len()],
                field_from_ball: Trajectory::Fixed(Isometry3::from_parts(
                    Translation3::from(p),
                    spin,
                )),
            }
        })
        .collect()
}

/// Flat discs and round stickers in the balls' colours, 0.5 to 1.2 ball radii, placed along the
/// balls' paths (within half a metre of where a ball passes) and elsewhere: none may be reported.
fn ball_discs(rng: &mut ChaCha8Rng, scene: &Scene, frames: u32) -> Vec<Decoy> {
    let (hl, hw) = (
        scene.field.length / 2.0 - 0.2,
        scene.field.width / 2.0 - 0.2,
    );
    let colours = [
        [0.95f32, 0.35, 0.04],
        [0.9, 0.85, 0.1],
        [0.95, 0.35, 0.65],
        [0.9, 0.9, 0.9],
    ];
    let end = duration(scene, frames);
    (0..12)
        .map(|i| {
            let (x, y) = match scene.balls.get(i % 3) {
                // Next to a ball's path at a random time.
                Some(b) if i < 8 => {
                    let p = b.field_from_ball.at(rng.random_range(0.0..end)).translation;
                    let a: f64 = rng.random_range(-PI..PI);
                    let d = rng.random_range(0.2..0.5);
                    (
                        (p.x + d * a.cos()).clamp(-hl, hl),
                        (p.y + d * a.sin()).clamp(-hw, hw),
                    )
                }
                _ => (rng.random_range(-hl..hl), rng.random_range(-hw..hw)),
            };
            Decoy {
                kind: DecoyKind::Disc {
                    radius: scene.ball_radius * rng.random_range(0.5..1.2),
                    colour: colours[i % 4],
                },
                field_from_decoy: Isometry3::from_parts(
                    Translation3::new(x, y, 0.001),
                    yaw(rng.random_range(-PI..PI)),
                ),
            }
        })
        .collect()
}

/// High-contrast patterns that must not be reported: random cell squares, tag look-alikes at
/// Hamming distance >= 4 from every code in every rotation, and ball-sized flat discs.
fn decoys(rng: &mut ChaCha8Rng, scene: &Scene) -> Result<Vec<Decoy>, SynthError> {
    let (hl, hw) = (
        scene.field.length / 2.0 - 0.2,
        scene.field.width / 2.0 - 0.2,
    );
    let family = scene.family;
    let reference: Vec<TagBitmap> = (0..family.code_count())
        .map(|id| family.bitmap(id))
        .collect::<Result<_, _>>()?;
    let mut out = Vec::new();
    let place = |rng: &mut ChaCha8Rng| {
        Isometry3::from_parts(
            Translation3::new(rng.random_range(-hl..hl), rng.random_range(-hw..hw), 0.001),
            yaw(rng.random_range(-PI..PI)),
        )
    };
    for _ in 0..12 {
        let n = rng.random_range(4..=8u32);
        let cells = (0..n * n)
            .map(|_| if rng.random_bool(0.5) { 255 } else { 0 })
            .collect();
        out.push(Decoy {
            kind: DecoyKind::Cells {
                n,
                cells,
                size: rng.random_range(0.1..0.25),
            },
            field_from_decoy: place(rng),
        });
    }
    let template = &reference[0];
    let mut fakes = 0;
    let mut tries = 0;
    while fakes < 10 && tries < 10_000 {
        tries += 1;
        let mut fake = template.clone();
        let tw = fake.total_width as usize;
        let b = (fake.total_width - fake.width_at_border) as usize / 2 + 1;
        for y in b..tw - b {
            for x in b..tw - b {
                fake.cells[y * tw + x] = if rng.random_bool(0.5) { 255 } else { 0 };
            }
        }
        let far = reference
            .iter()
            .all(|r| (0..4).all(|k| hamming(&rotate(&fake.cells, tw, k), &r.cells) >= 4));
        if far {
            out.push(Decoy {
                kind: DecoyKind::FakeTag {
                    bitmap: fake,
                    size: scene.default_tag_size,
                },
                field_from_decoy: place(rng),
            });
            fakes += 1;
        }
    }
    let colours = [
        [0.95f32, 0.35, 0.04],
        [0.9, 0.85, 0.1],
        [0.95, 0.35, 0.65],
        [0.9, 0.9, 0.9],
    ];
    for i in 0..8 {
        out.push(Decoy {
            kind: DecoyKind::Disc {
                radius: scene.ball_radius,
                colour: colours[i % 4],
            },
            field_from_decoy: place(rng),
        });
    }
    Ok(out)
}

fn rotate(cells: &[u8], n: usize, quarter_turns: usize) -> Vec<u8> {
    let mut out = cells.to_vec();
    for _ in 0..quarter_turns {
        let src = out.clone();
        for y in 0..n {
            for x in 0..n {
                out[x * n + (n - 1 - y)] = src[y * n + x];
            }
        }
    }
    out
}

fn hamming(a: &[u8], b: &[u8]) -> usize {
    a.iter()
        .zip(b)
        .filter(|(a, b)| (**a >= 128) != (**b >= 128))
        .count()
}
