//! The pixel loop: one ray per pixel corner decides where supersampling is needed, then every
//! pixel is shaded with 1 sample (uniform), N x N samples (an edge) or sub-frames x 2 x 2 samples
//! (something moving during the exposure).

use std::collections::HashMap;
use std::sync::Arc;

use nalgebra::{Point2, Vector3};
use rayon::prelude::*;

use skytrack_tags::FamilyBitmap;

use crate::SynthError;
use crate::raycast::{Hit, QuadTexture, Shape, V3, ground_hit};
use crate::scene::{BallPattern, DecoyKind, Scene, SceneCamera};

/// Samples per axis in a pixel that straddles an edge.
const EDGE_SAMPLES: usize = 6;
/// Culling tiles, in pixels.
const TILE: usize = 32;

/// One rendered camera image before sensor effects: linear RGB, row-major.
#[derive(Debug, Clone)]
pub struct FrameRender {
    /// Image width (px), the camera model's.
    pub width: u32,
    /// Image height (px).
    pub height: u32,
    /// Linear radiance, three floats (R, G, B) per pixel; 1.0 becomes level 255 at gain 1.
    pub rgb: Vec<f32>,
    /// One entry per robot, free tag and ball of the scene, in that order, seen or not.
    pub visibility: Vec<ObjectVisibility>,
}

/// How much of an object the camera saw: pixels whose centre ray hit it, and pixels whose ray
/// would have hit it had nothing been in front.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ObjectVisibility {
    /// The object's output frame name: robot name, `tag<digits>:<id>` or `ball_<n>`.
    pub frame_name: String,
    /// Pixels whose centre ray hits its front face first (for a robot: its tag's face).
    pub visible_pixels: u32,
    /// Pixels whose centre ray meets its front face, whatever is in front of it.
    pub unoccluded_pixels: u32,
}

impl ObjectVisibility {
    /// `visible_pixels / unoccluded_pixels`; 0 when no pixel's ray meets it.
    pub fn visible_fraction(&self) -> f64 {
        if self.unoccluded_pixels == 0 {
            0.0
        } else {
            self.visible_pixels as f64 / self.unoccluded_pixels as f64
        }
    }
}

/// Per-camera rays through every pixel corner, in `field`, computed once per scene.
pub struct CameraRays {
    width: usize,
    height: usize,
    origin: V3,
    corners: Vec<[f32; 3]>,
}

impl CameraRays {
    pub fn new(camera: &SceneCamera) -> Result<Self, SynthError> {
        let width = camera.model.width() as usize;
        let height = camera.model.height() as usize;
        let rotation = camera.field_from_camera.rotation;
        let rows: Result<Vec<Vec<[f32; 3]>>, SynthError> = (0..=height)
            .into_par_iter()
            .map(|gy| {
                (0..=width)
                    .map(|gx| {
                        let (x, y) = (gx as f64 - 0.5, gy as f64 - 0.5);
                        let ray = camera.model.unproject(&Point2::new(x, y)).map_err(|e| {
                            SynthError::Unproject {
                                camera: camera.name.clone(),
                                x,
                                y,
                                message: e.to_string(),
                            }
                        })?;
                        let d = rotation * ray;
                        Ok([d.x as f32, d.y as f32, d.z as f32])
                    })
                    .collect()
            })
            .collect();
        Ok(Self {
            width,
            height,
            origin: camera.field_from_camera.translation.vector,
            corners: rows?.concat(),
        })
    }

    fn corner(&self, gx: usize, gy: usize) -> V3 {
        let c = self.corners[gy * (self.width + 1) + gx];
        V3::new(c[0] as f64, c[1] as f64, c[2] as f64)
    }

    /// Ray through (px + sx - 0.5, py + sy - 0.5): bilinear between the pixel's corner rays (the
    /// lens maps are smooth; the error inside one pixel is far below 1e-4 px).
    fn ray(&self, px: usize, py: usize, sx: f64, sy: f64) -> V3 {
        let a = self.corner(px, py);
        let b = self.corner(px + 1, py);
        let c = self.corner(px, py + 1);
        let d = self.corner(px + 1, py + 1);
        let top = a * (1.0 - sx) + b * sx;
        let bottom = c * (1.0 - sx) + d * sx;
        (top * (1.0 - sy) + bottom * sy).normalize()
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Role {
    /// Counted for visibility under this name index.
    Tracked(usize),
    Body,
    Decoy,
}

#[derive(Debug, Clone)]
pub(crate) struct Instance {
    pub shape: Shape,
    pub role: Role,
}

/// Bitmaps of the tags a scene uses, built once.
pub struct TagTextures {
    by_id: HashMap<u32, (Arc<Vec<u8>>, u32, u32)>,
}

impl TagTextures {
    pub fn new(scene: &Scene) -> Result<Self, SynthError> {
        let mut by_id = HashMap::new();
        let ids = scene
            .robots
            .iter()
            .map(|r| r.tag_id)
            .chain(scene.tags.iter().map(|t| t.id));
        for id in ids {
            if let std::collections::hash_map::Entry::Vacant(e) = by_id.entry(id) {
                let b = scene.family.bitmap(id)?;
                e.insert((Arc::new(b.cells), b.total_width, b.width_at_border));
            }
        }
        Ok(Self { by_id })
    }

    fn quad(&self, id: u32, size: f64, pose: nalgebra::Isometry3<f64>) -> Option<Shape> {
        let (cells, total, border) = self.by_id.get(&id)?;
        let cell = size / *border as f64;
        Some(Shape::Quad {
            pose,
            half: cell * *total as f64 / 2.0,
            texture: QuadTexture::Cells {
                n: *total,
                cells: cells.clone(),
            },
        })
    }
}

/// The names visibility is reported under, in `Role::Tracked` index order.
pub(crate) fn tracked_names(scene: &Scene) -> Vec<String> {
    let mut names: Vec<String> = scene.robots.iter().map(|r| r.name.clone()).collect();
    names.extend(scene.tags.iter().map(|t| scene.tag_frame(t.id)));
    names.extend(scene.balls.iter().map(|b| format!("ball_{}", b.number)));
    names
}

/// Every object of the scene at time `t`, in a fixed order (sub-frames line up index by index).
pub(crate) fn instances(scene: &Scene, textures: &TagTextures, t: f64) -> Vec<Instance> {
    let mut out = Vec::new();
    let mut tracked = 0;
    for robot in &scene.robots {
        let pose = robot.field_from_tag.at(t);
        if let Some(shape) = textures.quad(robot.tag_id, robot.tag_size, pose) {
            out.push(Instance {
                shape,
                role: Role::Tracked(tracked),
            });
        }
        let c = pose.translation.vector;
        out.push(Instance {
            shape: Shape::Cylinder {
                base: V3::new(c.x, c.y, 0.0),
                radius: robot.body_radius,
                top: (c.z - robot.body_top_below_tag).max(0.0),
                colour: [0.12, 0.12, 0.14],
            },
            role: Role::Body,
        });
        tracked += 1;
    }
    for tag in &scene.tags {
        if let Some(shape) = textures.quad(tag.id, tag.size, tag.field_from_tag.at(t)) {
            out.push(Instance {
                shape,
                role: Role::Tracked(tracked),
            });
        }
        tracked += 1;
    }
    for ball in &scene.balls {
        let pose = ball.field_from_ball.at(t);
        out.push(Instance {
            shape: Shape::Sphere {
                centre: pose.translation.vector,
                radius: ball.radius,
                rotation: pose.rotation,
                pattern: ball.pattern,
            },
            role: Role::Tracked(tracked),
        });
        tracked += 1;
    }
    for decoy in &scene.decoys {
        let shape = match &decoy.kind {
            DecoyKind::Cells { n, cells, size } => Shape::Quad {
                pose: decoy.field_from_decoy,
                half: size / 2.0,
                texture: QuadTexture::Cells {
                    n: *n,
                    cells: Arc::new(cells.clone()),
                },
            },
            DecoyKind::FakeTag { bitmap, size } => {
                let cell = size / bitmap.width_at_border as f64;
                Shape::Quad {
                    pose: decoy.field_from_decoy,
                    half: cell * bitmap.total_width as f64 / 2.0,
                    texture: QuadTexture::Cells {
                        n: bitmap.total_width,
                        cells: Arc::new(bitmap.cells.clone()),
                    },
                }
            }
            DecoyKind::Disc { radius, colour } => Shape::Disc {
                pose: decoy.field_from_decoy,
                radius: *radius,
                colour: *colour,
            },
        };
        out.push(Instance {
            shape,
            role: Role::Decoy,
        });
    }
    out
}

struct Shader<'a> {
    scene: &'a Scene,
    light: V3,
    /// Objects that can cast shadows (everything raised off the ground).
    casters: Vec<usize>,
}

const AMBIENT: f32 = 0.5;

impl<'a> Shader<'a> {
    /// Decoys lie on the floor, so only the other objects of `mid` can cast shadows.
    fn new(scene: &'a Scene, mid: &[Instance]) -> Self {
        let light = scene.light_direction.normalize();
        let casters = mid
            .iter()
            .enumerate()
            .filter(|(_, o)| o.role != Role::Decoy)
            .map(|(i, _)| i)
            .collect();
        Shader {
            scene,
            light,
            casters,
        }
    }

    fn lambert(&self, normal: &V3) -> f32 {
        AMBIENT + (1.0 - AMBIENT) * normal.dot(&self.light).abs().min(1.0) as f32
    }

    fn ground(&self, objs: &[Instance], p: &V3) -> ([f32; 3], u64) {
        let f = &self.scene.field;
        let (x, y) = (p.x, p.y);
        let hw = f.line_width / 2.0;
        let (hl, hwid) = (f.length / 2.0, f.width / 2.0);
        let inside = x.abs() <= hl + hw && y.abs() <= hwid + hw;
        let (mut colour, key) = if !inside {
            ([0.34f32, 0.32, 0.30], 3)
        } else {
            let on_line = (x.abs() - hl).abs() <= hw
                || (y.abs() - hwid).abs() <= hw
                || x.abs() <= hw
                || ((x * x + y * y).sqrt() - f.centre_circle_radius).abs() <= hw
                || ((x.abs() - (hl - f.goal_area_depth)).abs() <= hw
                    && y.abs() <= f.goal_area_width / 2.0 + hw)
                || ((y.abs() - f.goal_area_width / 2.0).abs() <= hw
                    && x.abs() >= hl - f.goal_area_depth - hw
                    && x.abs() <= hl);
            if on_line {
                ([0.9f32, 0.9, 0.9], 2)
            } else {
                let n = carpet_noise(x, y);
                ([0.10 * n, 0.42 * n, 0.12 * n], 1)
            }
        };
        let lit = if self.shadowed(objs, p) { AMBIENT } else { 1.0 };
        for c in &mut colour {
            *c *= lit;
        }
        (colour, key)
    }

    fn shadowed(&self, objs: &[Instance], p: &V3) -> bool {
        let o = p + self.light * 1e-6;
        self.casters
            .iter()
            .any(|&i| objs[i].shape.intersect(&o, &self.light).is_some())
    }

    fn object(&self, inst: &Instance, hit: &Hit) -> ([f32; 3], u64) {
        match &inst.shape {
            Shape::Quad {
                half,
                texture: QuadTexture::Cells { n, cells },
                ..
            } if hit.front => {
                let cell = 2.0 * half / *n as f64;
                let col =
                    (((hit.local.x + half) / cell).floor() as i64).clamp(0, *n as i64 - 1) as usize;
                let row =
                    (((half - hit.local.y) / cell).floor() as i64).clamp(0, *n as i64 - 1) as usize;
                let v = cells.get(row * *n as usize + col).copied().unwrap_or(255);
                let albedo = if v >= 128 { 0.88 } else { 0.05 };
                let s = albedo * self.lambert(&hit.normal);
                ([s, s, s], if v >= 128 { 1 } else { 2 })
            }
            Shape::Quad { .. } => {
                // The back of a tag plate: plain grey, no pattern.
                let s = 0.3 * self.lambert(&hit.normal);
                ([s, s, s], 3)
            }
            Shape::Disc { colour, .. } => {
                let s = self.lambert(&hit.normal);
                ([colour[0] * s, colour[1] * s, colour[2] * s], 1)
            }
            Shape::Cylinder { colour, .. } => {
                let s = self.lambert(&hit.normal);
                ([colour[0] * s, colour[1] * s, colour[2] * s], 1)
            }
            Shape::Sphere {
                rotation, pattern, ..
            } => {
                let local = rotation.inverse() * hit.normal;
                let (albedo, region) = ball_albedo(*pattern, &local);
                let diffuse = self.lambert(&hit.normal);
                let half = (self.light + V3::z()).normalize();
                let spec = (hit.normal.dot(&half).max(0.0) as f32).powi(40) * 0.25;
                (
                    [
                        albedo[0] * diffuse + spec,
                        albedo[1] * diffuse + spec,
                        albedo[2] * diffuse + spec,
                    ],
                    region,
                )
            }
        }
    }

    /// Colour and region key of one ray.
    fn trace(
        &self,
        objs: &[Instance],
        candidates: &[u16],
        o: &V3,
        d: &V3,
    ) -> ([f32; 3], u64, Option<(usize, bool)>) {
        let mut best: Option<(usize, Hit)> = None;
        for &i in candidates {
            let i = i as usize;
            if let Some(h) = objs[i].shape.intersect(o, d)
                && best.as_ref().is_none_or(|(_, b)| h.t < b.t)
            {
                best = Some((i, h));
            }
        }
        let ground_t = ground_hit(o, d);
        match (best, ground_t) {
            (Some((i, h)), g) if g.is_none_or(|g| h.t < g) => {
                let (c, region) = self.object(&objs[i], &h);
                (c, ((i as u64 + 1) << 8) | region, Some((i, h.front)))
            }
            (_, Some(g)) => {
                let (c, region) = self.ground(objs, &(o + d * g));
                (c, region, None)
            }
            _ => ([0.0; 3], 0, None),
        }
    }
}

fn carpet_noise(x: f64, y: f64) -> f32 {
    let (ix, iy) = ((x / 0.004).floor() as i64, (y / 0.004).floor() as i64);
    let mut h = (ix as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (iy as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
    h ^= h >> 31;
    h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h ^= h >> 29;
    0.94 + 0.12 * ((h & 0xffff) as f32 / 65535.0)
}

/// The 12 pentagon centres of a football: the icosahedron's vertices.
fn pentagon_centres() -> [V3; 12] {
    let p = (1.0 + 5f64.sqrt()) / 2.0;
    let v = [
        (0.0, 1.0, p),
        (0.0, -1.0, p),
        (0.0, 1.0, -p),
        (0.0, -1.0, -p),
        (1.0, p, 0.0),
        (-1.0, p, 0.0),
        (1.0, -p, 0.0),
        (-1.0, -p, 0.0),
        (p, 0.0, 1.0),
        (-p, 0.0, 1.0),
        (p, 0.0, -1.0),
        (-p, 0.0, -1.0),
    ];
    v.map(|(x, y, z)| V3::new(x, y, z).normalize())
}

fn ball_albedo(pattern: BallPattern, n: &V3) -> ([f32; 3], u64) {
    match pattern {
        BallPattern::Orange => ([0.95, 0.35, 0.04], 1),
        BallPattern::Yellow => ([0.9, 0.85, 0.1], 1),
        BallPattern::Pink => ([0.95, 0.35, 0.65], 1),
        BallPattern::WhiteBlack => {
            let near = pentagon_centres()
                .iter()
                .map(|c| c.dot(n))
                .fold(f64::MIN, f64::max);
            // Pentagons of about 0.33 rad angular radius, as on a truncated icosahedron.
            if near > 0.33f64.cos() {
                ([0.05, 0.05, 0.05], 2)
            } else {
                ([0.9, 0.9, 0.9], 1)
            }
        }
    }
}

/// Per-tile candidate lists: objects whose bounding cone overlaps the tile's.
fn tile_candidates(
    rays: &CameraRays,
    objs_per_subframe: &[Vec<Instance>],
) -> (usize, Vec<Vec<u16>>) {
    let tiles_x = rays.width.div_ceil(TILE);
    let tiles_y = rays.height.div_ceil(TILE);
    // Union over sub-frames of each object's bounds: centre of the middle one, radius grown by the sweep.
    let mid = &objs_per_subframe[objs_per_subframe.len() / 2];
    let bounds: Vec<(V3, f64)> = (0..mid.len())
        .map(|i| {
            let (c, r) = mid[i].shape.bounds();
            let sweep = objs_per_subframe
                .iter()
                .map(|objs| (objs[i].shape.bounds().0 - c).norm())
                .fold(0.0, f64::max);
            (c, r + sweep + 1e-3)
        })
        .collect();
    let lists = (0..tiles_x * tiles_y)
        .into_par_iter()
        .map(|t| {
            let (tx, ty) = (t % tiles_x, t / tiles_x);
            let (x0, y0) = (tx * TILE, ty * TILE);
            let (x1, y1) = ((x0 + TILE).min(rays.width), (y0 + TILE).min(rays.height));
            let centre = rays.corner((x0 + x1) / 2, (y0 + y1) / 2).normalize();
            let half_angle = [(x0, y0), (x1, y0), (x0, y1), (x1, y1)]
                .iter()
                .map(|&(x, y)| centre.angle(&rays.corner(x, y)))
                .fold(0.0, f64::max);
            bounds
                .iter()
                .enumerate()
                .filter(|(_, (c, r))| {
                    let to = c - rays.origin;
                    let dist = to.norm();
                    if dist <= *r {
                        return true;
                    }
                    centre.angle(&to) <= half_angle + (r / dist).asin() + 1e-6
                })
                .map(|(i, _)| i as u16)
                .collect()
        })
        .collect();
    (tiles_x, lists)
}

/// Renders one camera's view at frame time `t` (mid-exposure).
pub fn render_frame(scene: &Scene, camera: usize, frame: u32) -> Result<FrameRender, SynthError> {
    let cam = scene.cameras.get(camera).ok_or_else(|| SynthError::Scene {
        scene: scene.name.clone(),
        message: format!("no camera {camera}"),
    })?;
    let rays = CameraRays::new(cam)?;
    let textures = TagTextures::new(scene)?;
    Ok(render_with(scene, &rays, &textures, frame))
}

pub(crate) fn render_with(
    scene: &Scene,
    rays: &CameraRays,
    textures: &TagTextures,
    frame: u32,
) -> FrameRender {
    let objs_per_subframe = instances_during_exposure(scene, textures, scene.frame_time(frame));
    let mid = &objs_per_subframe[objs_per_subframe.len() / 2];
    let (tiles_x, tiles) = tile_candidates(rays, &objs_per_subframe);
    let exposure = Exposure {
        rays,
        shader: Shader::new(scene, mid),
        objs_per_subframe: &objs_per_subframe,
        mid,
        moving: moving_objects(&objs_per_subframe),
        tiles_x,
        tiles,
    };
    let corner_keys = exposure.corner_keys();
    let names = tracked_names(scene);
    let (w, h) = (rays.width, rays.height);
    let mut rgb = vec![0f32; w * h * 3];
    let counts: Vec<(u32, u32)> = rgb
        .par_chunks_mut(w * 3)
        .enumerate()
        .map(|(py, row)| exposure.shade_row(py, row, &corner_keys, names.len()))
        .reduce(|| vec![(0, 0); names.len()], add_counts);
    FrameRender {
        width: w as u32,
        height: h as u32,
        rgb,
        visibility: visibility_of(names, counts),
    }
}

/// The scene at each sub-frame time of the exposure (one sub-frame without motion blur), so
/// moving objects can be averaged over their sweep.
fn instances_during_exposure(scene: &Scene, textures: &TagTextures, t: f64) -> Vec<Vec<Instance>> {
    let effects = &scene.effects;
    let subframes = if effects.exposure_s > 0.0 {
        effects.subframes.max(1)
    } else {
        1
    };
    (0..subframes)
        .map(|k| {
            let offset = if subframes == 1 {
                0.0
            } else {
                ((k as f64 + 0.5) / subframes as f64 - 0.5) * effects.exposure_s
            };
            instances(scene, textures, t + offset)
        })
        .collect()
}

/// Which objects move during the exposure: only pixels near those need the costly sub-frame
/// samples.
fn moving_objects(objs_per_subframe: &[Vec<Instance>]) -> Vec<bool> {
    let mid = &objs_per_subframe[objs_per_subframe.len() / 2];
    (0..mid.len())
        .map(|i| {
            objs_per_subframe
                .iter()
                .any(|objs| (objs[i].shape.bounds().0 - mid[i].shape.bounds().0).norm() > 1e-7)
        })
        .collect()
}

/// Per-object (visible, unoccluded) pixel counts of two image parts, summed.
fn add_counts(mut a: Vec<(u32, u32)>, b: Vec<(u32, u32)>) -> Vec<(u32, u32)> {
    a.iter_mut().zip(b).for_each(|(a, b)| {
        a.0 += b.0;
        a.1 += b.1;
    });
    a
}

/// `counts` are in the order of `names` ([`tracked_names`]), as `Role::Tracked` numbers them.
fn visibility_of(names: Vec<String>, counts: Vec<(u32, u32)>) -> Vec<ObjectVisibility> {
    names
        .into_iter()
        .zip(counts)
        .map(
            |(frame_name, (visible_pixels, unoccluded_pixels))| ObjectVisibility {
                frame_name,
                visible_pixels,
                unoccluded_pixels,
            },
        )
        .collect()
}

/// One frame's exposure as the pixel loop sees it: shared read-only by the row workers.
struct Exposure<'a> {
    rays: &'a CameraRays,
    shader: Shader<'a>,
    objs_per_subframe: &'a [Vec<Instance>],
    /// The objects at mid-exposure, the frame's stamp.
    mid: &'a [Instance],
    moving: Vec<bool>,
    tiles_x: usize,
    tiles: Vec<Vec<u16>>,
}

impl Exposure<'_> {
    fn tile_of(&self, x: usize, y: usize) -> &[u16] {
        &self.tiles[(y / TILE) * self.tiles_x + x / TILE]
    }

    /// Region keys at every pixel corner, at mid-exposure: a pixel whose four corners agree
    /// needs only one sample.
    fn corner_keys(&self) -> Vec<u64> {
        let (w, h) = (self.rays.width, self.rays.height);
        let o = self.rays.origin;
        (0..=h)
            .into_par_iter()
            .flat_map_iter(|gy| {
                (0..=w).map(move |gx| {
                    let d = self.rays.corner(gx, gy).normalize();
                    let cands = self.tile_of(gx.min(w - 1), gy.min(h - 1));
                    self.shader.trace(self.mid, cands, &o, &d).1
                })
            })
            .collect()
    }

    /// Shades image row `py` into `row` and returns its per-object visibility counts.
    fn shade_row(
        &self,
        py: usize,
        row: &mut [f32],
        corner_keys: &[u64],
        objects: usize,
    ) -> Vec<(u32, u32)> {
        let w = self.rays.width;
        let mut counts = vec![(0u32, 0u32); objects];
        for px in 0..w {
            let cands = self.tile_of(px, py);
            let centre = self.rays.ray(px, py, 0.5, 0.5);
            let k = |gx: usize, gy: usize| corner_keys[gy * (w + 1) + gx];
            let uniform = k(px, py) == k(px + 1, py)
                && k(px, py) == k(px, py + 1)
                && k(px, py) == k(px + 1, py + 1);
            let (colour, hit) = if self.in_motion(cands, &centre) {
                self.motion_blurred(px, py, cands, &centre)
            } else if uniform {
                let (c, _, hit) = self
                    .shader
                    .trace(self.mid, cands, &self.rays.origin, &centre);
                (c, hit)
            } else {
                self.edge_supersampled(px, py, cands, &centre)
            };
            row[px * 3..px * 3 + 3].copy_from_slice(&colour);
            self.count_visibility(&mut counts, hit, cands, &centre);
        }
        counts
    }

    /// Whether the pixel's centre ray passes near something that moves during the exposure.
    fn in_motion(&self, cands: &[u16], centre: &V3) -> bool {
        let o = self.rays.origin;
        cands.iter().any(|&i| {
            let i = i as usize;
            self.moving[i] && {
                let (c, r) = self.mid[i].shape.bounds();
                let sweep = self
                    .objs_per_subframe
                    .iter()
                    .map(|objs| (objs[i].shape.bounds().0 - c).norm())
                    .fold(0.0, f64::max);
                ray_near_sphere(&o, centre, &c, r + sweep + 0.01)
            }
        })
    }

    /// 2 x 2 samples in every sub-frame: the blur of a moving object.
    fn motion_blurred(
        &self,
        px: usize,
        py: usize,
        cands: &[u16],
        centre: &V3,
    ) -> ([f32; 3], Option<(usize, bool)>) {
        let o = self.rays.origin;
        let mut acc = [0f32; 3];
        let mut n = 0;
        for objs in self.objs_per_subframe {
            for (sx, sy) in [(0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.75, 0.75)] {
                let c = self
                    .shader
                    .trace(objs, cands, &o, &self.rays.ray(px, py, sx, sy))
                    .0;
                acc.iter_mut().zip(c).for_each(|(a, c)| *a += c);
                n += 1;
            }
        }
        let hit = self.shader.trace(self.mid, cands, &o, centre).2;
        (acc.map(|a| a / n as f32), hit)
    }

    /// N x N samples at mid-exposure: an antialiased edge.
    fn edge_supersampled(
        &self,
        px: usize,
        py: usize,
        cands: &[u16],
        centre: &V3,
    ) -> ([f32; 3], Option<(usize, bool)>) {
        let o = self.rays.origin;
        let mut acc = [0f32; 3];
        for sy in 0..EDGE_SAMPLES {
            for sx in 0..EDGE_SAMPLES {
                let s = |i: usize| (i as f64 + 0.5) / EDGE_SAMPLES as f64;
                let c = self
                    .shader
                    .trace(self.mid, cands, &o, &self.rays.ray(px, py, s(sx), s(sy)))
                    .0;
                acc.iter_mut().zip(c).for_each(|(a, c)| *a += c);
            }
        }
        let hit = self.shader.trace(self.mid, cands, &o, centre).2;
        (acc.map(|a| a / (EDGE_SAMPLES * EDGE_SAMPLES) as f32), hit)
    }

    /// Counts the pixel for the tracked object its centre ray sees, and for every tracked
    /// object that ray would see were nothing in front.
    fn count_visibility(
        &self,
        counts: &mut [(u32, u32)],
        hit: Option<(usize, bool)>,
        cands: &[u16],
        centre: &V3,
    ) {
        let mid = self.mid;
        // Only a tag's printed face counts as seeing it.
        if let Some((i, true)) = hit
            && let Role::Tracked(n) = mid[i].role
        {
            counts[n].0 += 1;
        }
        for &i in cands {
            if let Role::Tracked(n) = mid[i as usize].role
                && mid[i as usize]
                    .shape
                    .intersect(&self.rays.origin, centre)
                    .is_some_and(|h| h.front)
            {
                counts[n].1 += 1;
            }
        }
    }
}

fn ray_near_sphere(o: &V3, d: &Vector3<f64>, c: &V3, r: f64) -> bool {
    let oc = c - o;
    let along = oc.dot(d);
    along > 0.0 && (oc - d * along).norm_squared() <= r * r
}
