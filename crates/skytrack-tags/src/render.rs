//! Exact rendering of a tag into an image through any [`TagCamera`], for tests and benchmarks.
//! Each pixel is the mean of `supersample`^2 rays intersected with the tag plane.

use nalgebra::{Isometry3, Point2, Point3, Vector3};

use crate::{TagBitmap, TagCamera};

/// A tag placed in the scene: its bitmap, its size (edge of the black border square, metres)
/// and `camera_from_tag`.
pub struct PlacedTag<'a> {
    /// The family's bitmap of the tag's id.
    pub bitmap: &'a TagBitmap,
    /// Edge of the black border square, m.
    pub size: f64,
    /// Maps tag-frame points (m) into the camera optical frame.
    pub camera_from_tag: Isometry3<f64>,
}

/// Renders `tags` over a uniform `background` into a packed `width` x `height` gray image.
pub fn render(
    camera: &dyn TagCamera,
    width: usize,
    height: usize,
    background: u8,
    supersample: usize,
    tags: &[PlacedTag<'_>],
) -> Vec<u8> {
    let s = supersample.max(1);
    let tag_from_camera: Vec<Isometry3<f64>> =
        tags.iter().map(|t| t.camera_from_tag.inverse()).collect();
    let mut out = vec![background; width * height];
    for v in 0..height {
        for u in 0..width {
            let mut sum = 0.0;
            for j in 0..s {
                for i in 0..s {
                    let px = Point2::new(
                        u as f64 + (i as f64 + 0.5) / s as f64 - 0.5,
                        v as f64 + (j as f64 + 0.5) / s as f64 - 0.5,
                    );
                    sum += sample(camera, &px, tags, &tag_from_camera, background);
                }
            }
            out[v * width + u] = (sum / (s * s) as f64).round().clamp(0.0, 255.0) as u8;
        }
    }
    out
}

fn sample(
    camera: &dyn TagCamera,
    px: &Point2<f64>,
    tags: &[PlacedTag<'_>],
    tag_from_camera: &[Isometry3<f64>],
    background: u8,
) -> f64 {
    let Some(n) = camera.pixel_to_normalized(px) else {
        return background as f64;
    };
    let ray = Vector3::new(n.x, n.y, 1.0);
    let mut best: Option<(f64, f64)> = None; // (depth, value)
    for (tag, t_from_c) in tags.iter().zip(tag_from_camera) {
        // Ray from the camera origin in the tag frame: o + k d, intersect z = 0.
        let o = t_from_c * Point3::origin();
        let d = t_from_c * ray;
        if d.z.abs() < 1e-15 {
            continue;
        }
        let k = -o.z / d.z;
        if k <= 0.0 {
            continue;
        }
        let hit = o + d * k;
        if let Some(value) = cell_at(tag, hit.x, hit.y)
            && best.is_none_or(|(depth, _)| k < depth)
        {
            best = Some((k, value));
        }
    }
    best.map_or(background as f64, |(_, v)| v)
}

/// Value of the bitmap at tag-frame point (x, y): x right, y up, origin at the centre.
fn cell_at(tag: &PlacedTag<'_>, x: f64, y: f64) -> Option<f64> {
    let b = tag.bitmap;
    let cell = tag.size / b.width_at_border as f64;
    let half = b.total_width as f64 * cell / 2.0;
    let col = ((x + half) / cell).floor();
    let row = ((half - y) / cell).floor();
    if col < 0.0 || row < 0.0 {
        return None;
    }
    b.cell(col as u32, row as u32).map(f64::from)
}

/// Tag-frame corners of a tag of `size`, in the order of [`crate::Detection::corners`].
pub fn tag_corners(size: f64) -> [Point3<f64>; 4] {
    let h = size / 2.0;
    [
        Point3::new(-h, -h, 0.0),
        Point3::new(h, -h, 0.0),
        Point3::new(h, h, 0.0),
        Point3::new(-h, h, 0.0),
    ]
}
