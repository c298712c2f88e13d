//! Ray-primitive intersections in the field frame (f64 throughout: the tag corners' ground truth
//! must not be blurred by rounding).

use std::sync::Arc;

use nalgebra::{Isometry3, UnitQuaternion, Vector3};

use crate::scene::BallPattern;

pub(crate) type V3 = Vector3<f64>;

/// Texture of a planar square.
#[derive(Debug, Clone)]
pub(crate) enum QuadTexture {
    /// `n x n` cells, row 0 at the local +y edge (the top), 0 = black, 255 = white.
    Cells { n: u32, cells: Arc<Vec<u8>> },
}

/// One object of the scene at one instant.
#[derive(Debug, Clone)]
pub(crate) enum Shape {
    /// A square in the local z = 0 plane of `pose`, `half` metres from centre to edge.
    Quad {
        pose: Isometry3<f64>,
        half: f64,
        texture: QuadTexture,
    },
    Disc {
        pose: Isometry3<f64>,
        radius: f64,
        colour: [f32; 3],
    },
    Sphere {
        centre: V3,
        radius: f64,
        rotation: UnitQuaternion<f64>,
        pattern: BallPattern,
    },
    /// Vertical cylinder standing on the ground.
    Cylinder {
        base: V3,
        radius: f64,
        top: f64,
        colour: [f32; 3],
    },
}

/// Where a ray hit a shape, with what is needed to shade it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Hit {
    pub t: f64,
    /// Local coordinates (planar shapes) or the hit point (others).
    pub local: V3,
    pub normal: V3,
    /// Whether the ray hit the side the normal points to (a tag's printed face).
    pub front: bool,
}

impl Shape {
    /// Bounding sphere (centre, radius), for culling.
    pub fn bounds(&self) -> (V3, f64) {
        match self {
            Shape::Quad { pose, half, .. } => {
                (pose.translation.vector, half * std::f64::consts::SQRT_2)
            }
            Shape::Disc { pose, radius, .. } => (pose.translation.vector, *radius),
            Shape::Sphere { centre, radius, .. } => (*centre, *radius),
            Shape::Cylinder {
                base, radius, top, ..
            } => {
                let c = base + V3::new(0.0, 0.0, top / 2.0);
                (c, (radius * radius + top * top / 4.0).sqrt())
            }
        }
    }

    pub fn intersect(&self, o: &V3, d: &V3) -> Option<Hit> {
        match self {
            Shape::Quad { pose, half, .. } => {
                let (t, local) = plane_hit(pose, o, d)?;
                (local.x.abs() <= *half && local.y.abs() <= *half)
                    .then(|| planar(t, local, pose, d))
            }
            Shape::Disc { pose, radius, .. } => {
                let (t, local) = plane_hit(pose, o, d)?;
                (local.x * local.x + local.y * local.y <= radius * radius)
                    .then(|| planar(t, local, pose, d))
            }
            Shape::Sphere { centre, radius, .. } => {
                let oc = o - centre;
                let b = oc.dot(d);
                let c = oc.norm_squared() - radius * radius;
                let disc = b * b - c;
                if disc < 0.0 {
                    return None;
                }
                let t = -b - disc.sqrt();
                if t <= 1e-9 {
                    return None;
                }
                let p = o + d * t;
                Some(Hit {
                    t,
                    local: p,
                    normal: (p - centre) / *radius,
                    front: true,
                })
            }
            Shape::Cylinder {
                base, radius, top, ..
            } => cylinder_hit(base, *radius, *top, o, d),
        }
    }
}

fn planar(t: f64, local: V3, pose: &Isometry3<f64>, d: &V3) -> Hit {
    let normal = pose.rotation * V3::z();
    Hit {
        t,
        local,
        normal,
        front: d.dot(&normal) < 0.0,
    }
}

/// Intersection with the local z = 0 plane of `pose`, from either side.
fn plane_hit(pose: &Isometry3<f64>, o: &V3, d: &V3) -> Option<(f64, V3)> {
    let n = pose.rotation * V3::z();
    let denom = d.dot(&n);
    if denom.abs() < 1e-12 {
        return None;
    }
    let t = (pose.translation.vector - o).dot(&n) / denom;
    if t <= 1e-9 {
        return None;
    }
    let p = o + d * t;
    let local = pose.inverse_transform_point(&p.into()).coords;
    Some((t, local))
}

fn cylinder_hit(base: &V3, r: f64, top: f64, o: &V3, d: &V3) -> Option<Hit> {
    let mut best: Option<Hit> = None;
    // Side: solve |(o + t d - base)_xy| = r.
    let ox = o.x - base.x;
    let oy = o.y - base.y;
    let a = d.x * d.x + d.y * d.y;
    if a > 1e-15 {
        let b = ox * d.x + oy * d.y;
        let c = ox * ox + oy * oy - r * r;
        let disc = b * b - a * c;
        if disc >= 0.0 {
            let t = (-b - disc.sqrt()) / a;
            let z = o.z + d.z * t;
            if t > 1e-9 && (0.0..=top).contains(&z) {
                let p = o + d * t;
                let normal = V3::new(p.x - base.x, p.y - base.y, 0.0) / r;
                best = Some(Hit {
                    t,
                    local: p,
                    normal,
                    front: true,
                });
            }
        }
    }
    // Top cap.
    if d.z.abs() > 1e-15 {
        let t = (top - o.z) / d.z;
        if t > 1e-9 && best.is_none_or(|h| t < h.t) {
            let p = o + d * t;
            if (p.x - base.x).powi(2) + (p.y - base.y).powi(2) <= r * r {
                best = Some(Hit {
                    t,
                    local: p,
                    normal: V3::z(),
                    front: true,
                });
            }
        }
    }
    best
}

/// Ray against the ground plane z = 0 (seen from above).
pub(crate) fn ground_hit(o: &V3, d: &V3) -> Option<f64> {
    if d.z >= -1e-12 {
        return None;
    }
    let t = -o.z / d.z;
    (t > 0.0).then_some(t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sphere_silhouette_is_exact() {
        let s = Shape::Sphere {
            centre: V3::new(0.0, 0.0, 0.0),
            radius: 1.0,
            rotation: UnitQuaternion::identity(),
            pattern: BallPattern::Orange,
        };
        let o = V3::new(0.0, 0.0, 10.0);
        // A ray grazing at distance slightly below and above the radius.
        for (offset, hit) in [(0.999_999, true), (1.000_001, false)] {
            let target = V3::new(offset, 0.0, 0.0);
            let d = (target - o).normalize();
            // Distance of the line from the centre:
            let dist = (o - (o.dot(&d)) * d).norm();
            assert_eq!(s.intersect(&o, &d).is_some(), dist < 1.0, "{offset} {hit}");
        }
    }

    #[test]
    fn quad_local_coordinates() {
        let pose = Isometry3::translation(1.0, 2.0, 0.5);
        let q = Shape::Quad {
            pose,
            half: 0.1,
            texture: QuadTexture::Cells {
                n: 1,
                cells: Arc::new(vec![0]),
            },
        };
        let o = V3::new(1.05, 2.02, 3.0);
        let h = q.intersect(&o, &-V3::z()).unwrap();
        assert!((h.t - 2.5).abs() < 1e-12);
        assert!((h.local - V3::new(0.05, 0.02, 0.0)).norm() < 1e-12);
        assert!(q.intersect(&V3::new(1.2, 2.0, 3.0), &-V3::z()).is_none());
    }

    #[test]
    fn cylinder_side_and_cap() {
        let c = Shape::Cylinder {
            base: V3::zeros(),
            radius: 0.1,
            top: 0.5,
            colour: [0.0; 3],
        };
        let cap = c.intersect(&V3::new(0.0, 0.0, 2.0), &-V3::z()).unwrap();
        assert!((cap.t - 1.5).abs() < 1e-12);
        let side = c.intersect(&V3::new(-1.0, 0.0, 0.25), &V3::x()).unwrap();
        assert!((side.t - 0.9).abs() < 1e-12);
        assert!(c.intersect(&V3::new(-1.0, 0.0, 0.6), &V3::x()).is_none());
    }
}
