use nalgebra::{Isometry3, Translation3, UnitQuaternion};

/// A pose over time: fixed, or keyframes interpolated linearly in translation and by slerp in
/// rotation (keyframes are dense, a few ms apart, so the interpolation error is far below a mm).
#[derive(Debug, Clone, PartialEq)]
pub enum Trajectory {
    /// The same pose at every time.
    Fixed(Isometry3<f64>),
    /// `(t, pose)` with `t` in seconds since frame 0, ascending; held before the first and
    /// after the last.
    Keyframes(Vec<(f64, Isometry3<f64>)>),
}

impl Trajectory {
    /// The pose at `t` (s since frame 0); identity for an empty keyframe list.
    pub fn at(&self, t: f64) -> Isometry3<f64> {
        match self {
            Trajectory::Fixed(p) => *p,
            Trajectory::Keyframes(keys) => {
                let Some(first) = keys.first() else {
                    return Isometry3::identity();
                };
                if t <= first.0 {
                    return first.1;
                }
                let i = keys.partition_point(|(kt, _)| *kt <= t);
                if i >= keys.len() {
                    return keys[keys.len() - 1].1;
                }
                let (t0, p0) = keys[i - 1];
                let (t1, p1) = keys[i];
                let s = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
                let tr = p0.translation.vector.lerp(&p1.translation.vector, s);
                let rot = p0.rotation.slerp(&p1.rotation, s);
                Isometry3::from_parts(Translation3::from(tr), rot)
            }
        }
    }

    /// Whether any two consecutive keyframes differ; a moving object needs motion blur.
    pub fn is_moving(&self) -> bool {
        match self {
            Trajectory::Fixed(_) => false,
            Trajectory::Keyframes(k) => k.windows(2).any(|w| w[0].1 != w[1].1),
        }
    }

    /// Largest distance the origin moves between `t0` and `t1` (from the keyframes inside).
    pub fn sweep(&self, t0: f64, t1: f64) -> f64 {
        let a = self.at(t0).translation.vector;
        let mut max: f64 = 0.0;
        let steps = 8;
        for k in 1..=steps {
            let t = t0 + (t1 - t0) * k as f64 / steps as f64;
            max = max.max((self.at(t).translation.vector - a).norm());
        }
        max
    }
}

/// Rotation about the field z axis.
pub fn yaw(angle: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&nalgebra::Vector3::z_axis(), angle)
}
