//! Optional per-robot smoothing: a constant-velocity Kalman filter per translation axis and per
//! axis of a small rotation, fed with the measurement's own variances.
//!
//! Causal by construction: the estimate at an image's stamp uses that image and earlier ones
//! only, so nothing waits for the future; the price is some lag under acceleration, which is why
//! it is off by default (ground truth must not lag). Axes are filtered independently with the
//! diagonal of the measurement covariance (the cross terms are small for a camera looking down,
//! and a 2-state filter per axis is easy to check).

use std::collections::HashMap;

use nalgebra::{Isometry3, Matrix2, Matrix6, Translation3, UnitQuaternion, Vector2, Vector3};
use skytrack_config::SmoothingConfig;

/// One axis: position and velocity with their 2x2 covariance.
#[derive(Debug, Clone)]
struct Axis {
    x: Vector2<f64>,
    p: Matrix2<f64>,
}

impl Axis {
    fn new(value: f64, variance: f64) -> Self {
        Self {
            x: Vector2::new(value, 0.0),
            // Velocity unknown at the start: a loose prior (10 m/s or rad/s, 1 sigma).
            p: Matrix2::new(variance, 0.0, 0.0, 100.0),
        }
    }

    fn predict(&mut self, dt: f64, accel_sigma: f64) {
        let f = Matrix2::new(1.0, dt, 0.0, 1.0);
        let q = accel_sigma * accel_sigma;
        let qm = Matrix2::new(
            dt.powi(4) / 4.0 * q,
            dt.powi(3) / 2.0 * q,
            dt.powi(3) / 2.0 * q,
            dt * dt * q,
        );
        self.x = f * self.x;
        self.p = f * self.p * f.transpose() + qm;
    }

    fn update(&mut self, z: f64, variance: f64) {
        let s = self.p[(0, 0)] + variance.max(1e-12);
        let k = Vector2::new(self.p[(0, 0)] / s, self.p[(1, 0)] / s);
        self.x += k * (z - self.x[0]);
        let i_kh = Matrix2::new(1.0 - k[0], 0.0, -k[1], 1.0);
        self.p = i_kh * self.p;
    }
}

#[derive(Debug, Clone)]
struct Track {
    last_ns: u64,
    translation: [Axis; 3],
    /// Rotation estimate; the axes hold the small-angle offset from it (0 after each step) and
    /// the angular velocity.
    rotation: UnitQuaternion<f64>,
    angles: [Axis; 3],
}

/// The filters of every robot, by name.
#[derive(Debug, Clone)]
pub struct Smoother {
    config: SmoothingConfig,
    tracks: HashMap<String, Track>,
}

impl Smoother {
    /// No robot tracked yet; each robot's filter starts at its first measurement.
    pub fn new(config: &SmoothingConfig) -> Self {
        Self {
            config: config.clone(),
            tracks: HashMap::new(),
        }
    }

    /// The filtered pose and covariance (diagonal) at `stamp_ns` after this measurement. A track
    /// unseen for `reset_after_s`, or a stamp that goes back, restarts from the measurement.
    pub fn update(
        &mut self,
        name: &str,
        stamp_ns: u64,
        pose: &Isometry3<f64>,
        covariance: &Matrix6<f64>,
    ) -> (Isometry3<f64>, Matrix6<f64>) {
        let reset_ns = (self.config.reset_after_s * 1e9) as u64;
        let fresh = || Track {
            last_ns: stamp_ns,
            translation: [0, 1, 2]
                .map(|i| Axis::new(pose.translation.vector[i], covariance[(i, i)])),
            rotation: pose.rotation,
            angles: [3, 4, 5].map(|i| Axis::new(0.0, covariance[(i, i)])),
        };
        let track = match self.tracks.get_mut(name) {
            Some(t) if stamp_ns > t.last_ns && stamp_ns - t.last_ns <= reset_ns => t,
            _ => {
                self.tracks.insert(name.to_owned(), fresh());
                return (*pose, *covariance);
            }
        };
        let dt = (stamp_ns - track.last_ns) as f64 * 1e-9;
        track.last_ns = stamp_ns;
        for (i, axis) in track.translation.iter_mut().enumerate() {
            axis.predict(dt, self.config.acceleration_sigma);
            axis.update(pose.translation.vector[i], covariance[(i, i)]);
        }
        // Rotation: predict with the angular velocity, measure the offset from the prediction.
        let omega = Vector3::new(
            track.angles[0].x[1],
            track.angles[1].x[1],
            track.angles[2].x[1],
        );
        let predicted = UnitQuaternion::from_scaled_axis(omega * dt) * track.rotation;
        let offset = (pose.rotation * predicted.inverse()).scaled_axis();
        for (i, axis) in track.angles.iter_mut().enumerate() {
            // The offset is measured from the prediction, so the state's angle starts at 0 and
            // only its velocity and covariance carry over.
            axis.x[0] = 0.0;
            let dt_only = Matrix2::new(1.0, dt, 0.0, 1.0);
            let q = self.config.angular_acceleration_sigma.powi(2);
            axis.p = dt_only * axis.p * dt_only.transpose()
                + Matrix2::new(
                    dt.powi(4) / 4.0 * q,
                    dt.powi(3) / 2.0 * q,
                    dt.powi(3) / 2.0 * q,
                    dt * dt * q,
                );
            axis.update(offset[i], covariance[(i + 3, i + 3)]);
        }
        let correction = Vector3::new(
            track.angles[0].x[0],
            track.angles[1].x[0],
            track.angles[2].x[0],
        );
        track.rotation = UnitQuaternion::from_scaled_axis(correction) * predicted;
        for axis in &mut track.angles {
            axis.x[0] = 0.0;
        }
        let t = Vector3::new(
            track.translation[0].x[0],
            track.translation[1].x[0],
            track.translation[2].x[0],
        );
        let mut cov = Matrix6::zeros();
        for i in 0..3 {
            cov[(i, i)] = track.translation[i].p[(0, 0)];
            cov[(i + 3, i + 3)] = track.angles[i].p[(0, 0)];
        }
        (
            Isometry3::from_parts(Translation3::from(t), track.rotation),
            cov,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_like::Lcg;

    /// A tiny deterministic noise source, so the test needs no extra crates.
    mod rand_like {
        pub struct Lcg(pub u64);
        impl Lcg {
            /// Roughly normal (sum of 12 uniforms - 6).
            pub fn normal(&mut self) -> f64 {
                let mut s = 0.0;
                for _ in 0..12 {
                    self.0 = self
                        .0
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    s += (self.0 >> 11) as f64 / (1u64 << 53) as f64;
                }
                s - 6.0
            }
        }
    }

    #[test]
    fn smooths_noise_without_lagging_a_constant_velocity_robot() {
        let sigma = 0.005;
        let mut cov = Matrix6::zeros();
        for i in 0..3 {
            cov[(i, i)] = sigma * sigma;
            cov[(i + 3, i + 3)] = 0.01 * 0.01;
        }
        // A robot that barely accelerates: the filter may trust its velocity.
        let mut smoother = Smoother::new(&SmoothingConfig {
            enabled: true,
            acceleration_sigma: 0.5,
            angular_acceleration_sigma: 1.0,
            ..Default::default()
        });
        let mut noise = Lcg(7);
        let (mut raw_err, mut smooth_err, mut bias, mut yaw_err) = (0.0, 0.0, 0.0, 0.0f64);
        let n = 200;
        for k in 0..n {
            let t = k as f64 * 0.05;
            let truth_x = 1.0 * t; // 1 m/s
            let truth_yaw = 0.5 * t;
            let measured = Isometry3::from_parts(
                Translation3::new(
                    truth_x + sigma * noise.normal(),
                    0.2 + sigma * noise.normal(),
                    0.5,
                ),
                UnitQuaternion::from_axis_angle(
                    &Vector3::z_axis(),
                    truth_yaw + 0.01 * noise.normal(),
                ),
            );
            let (pose, out_cov) = smoother.update("r", k * 50_000_000, &measured, &cov);
            if k >= 20 {
                raw_err += (measured.translation.x - truth_x).powi(2);
                smooth_err += (pose.translation.x - truth_x).powi(2);
                bias += pose.translation.x - truth_x;
                let truth = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), truth_yaw);
                yaw_err = yaw_err.max(pose.rotation.angle_to(&truth));
                assert!(out_cov[(0, 0)] < sigma * sigma);
            }
        }
        let m = (n - 20) as f64;
        let (raw_rms, smooth_rms, bias) = ((raw_err / m).sqrt(), (smooth_err / m).sqrt(), bias / m);
        assert!(
            smooth_rms < 0.8 * raw_rms,
            "smoothed {smooth_rms} vs raw {raw_rms}"
        );
        assert!(bias.abs() < 0.002, "lag: mean error {bias} m at 1 m/s");
        assert!(yaw_err < 0.03, "yaw error {yaw_err} rad");
    }

    #[test]
    fn first_and_stale_measurements_pass_through() {
        let mut smoother = Smoother::new(&SmoothingConfig::default());
        let pose = Isometry3::translation(1.0, 2.0, 3.0);
        let cov = Matrix6::identity() * 1e-4;
        assert_eq!(smoother.update("r", 0, &pose, &cov), (pose, cov));
        let later = Isometry3::translation(5.0, 2.0, 3.0);
        // 2 s later (reset_after_s 0.5): a restart, not a 4 m/s jump.
        assert_eq!(
            smoother.update("r", 2_000_000_000, &later, &cov),
            (later, cov)
        );
        // A stamp going back restarts too.
        assert_eq!(
            smoother.update("r", 1_000_000_000, &pose, &cov),
            (pose, cov)
        );
    }
}
