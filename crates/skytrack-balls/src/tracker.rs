//! Ball tracks: a constant-velocity Kalman filter per ball on the field plane, a Mahalanobis
//! gate, a few tolerated misses, and numbers that stay with a ball while it is tracked.

use nalgebra::{Matrix2, Matrix2x4, Matrix4, Vector2, Vector4};

#[derive(Debug, Clone, PartialEq)]
pub struct TrackerOptions {
    /// Consecutive frames without a measurement after which a track is dropped.
    pub max_missed: u32,
    /// Mahalanobis gate (squared, 2 dof).
    pub gate_chi2: f64,
    /// Gate floor in metres (bounces and kicks break the constant-velocity model).
    pub gate_min_m: f64,
    /// White acceleration noise, m/s^2.
    pub accel_sigma: f64,
}

impl Default for TrackerOptions {
    fn default() -> Self {
        Self {
            max_missed: 6,
            gate_chi2: 16.0,
            gate_min_m: 0.25,
            accel_sigma: 8.0,
        }
    }
}

#[derive(Debug, Clone)]
pub struct Track {
    pub number: u32,
    /// x, y, vx, vy in `field`.
    pub state: Vector4<f64>,
    pub covariance: Matrix4<f64>,
    pub stamp_ns: u64,
    pub hits: u32,
    pub missed: u32,
}

impl Track {
    pub fn position(&self) -> Vector2<f64> {
        Vector2::new(self.state[0], self.state[1])
    }

    pub fn velocity(&self) -> Vector2<f64> {
        Vector2::new(self.state[2], self.state[3])
    }

    fn predict(&mut self, stamp_ns: u64, accel_sigma: f64) {
        let dt = stamp_ns.saturating_sub(self.stamp_ns) as f64 * 1e-9;
        if dt <= 0.0 {
            return;
        }
        let mut f = Matrix4::identity();
        f[(0, 2)] = dt;
        f[(1, 3)] = dt;
        let q = accel_sigma * accel_sigma;
        let (dt2, dt3, dt4) = (dt * dt, dt * dt * dt, dt * dt * dt * dt);
        let mut qm = Matrix4::zeros();
        for (p, v) in [(0, 2), (1, 3)] {
            qm[(p, p)] = dt4 / 4.0 * q;
            qm[(p, v)] = dt3 / 2.0 * q;
            qm[(v, p)] = dt3 / 2.0 * q;
            qm[(v, v)] = dt2 * q;
        }
        self.state = f * self.state;
        self.covariance = f * self.covariance * f.transpose() + qm;
        self.stamp_ns = stamp_ns;
    }

    /// Squared Mahalanobis distance of a measurement, and the innovation covariance inverse.
    fn distance(&self, z: &Vector2<f64>, r: &Matrix2<f64>) -> Option<(f64, Matrix2<f64>)> {
        let h = Matrix2x4::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0);
        let s = h * self.covariance * h.transpose() + r;
        let s_inv = s.try_inverse()?;
        let y = z - self.position();
        Some(((y.transpose() * s_inv * y)[0], s_inv))
    }

    fn update(&mut self, z: &Vector2<f64>, r: &Matrix2<f64>) {
        let h = Matrix2x4::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0);
        let Some((_, s_inv)) = self.distance(z, r) else {
            return;
        };
        let k = self.covariance * h.transpose() * s_inv;
        self.state += k * (z - self.position());
        self.covariance = (Matrix4::identity() - k * h) * self.covariance;
        self.hits += 1;
        self.missed = 0;
    }
}

/// One measurement handed to the tracker: field position (x, y), its covariance, a score.
#[derive(Debug, Clone, Copy)]
pub struct Measurement {
    pub position: Vector2<f64>,
    pub covariance: Matrix2<f64>,
    pub score: f32,
}

#[derive(Debug, Default)]
pub struct Tracker {
    pub options: TrackerOptions,
    tracks: Vec<Track>,
    /// The tracks the last `update` dropped for misses.
    dropped: Vec<Track>,
    next_number: u32,
}

impl Tracker {
    pub fn new(options: TrackerOptions) -> Self {
        Self {
            options,
            tracks: Vec::new(),
            dropped: Vec::new(),
            next_number: 0,
        }
    }

    pub fn tracks(&self) -> &[Track] {
        &self.tracks
    }

    /// The tracks the last [`Tracker::update`] dropped after `max_missed` misses, as they were
    /// then (predicted to that update's stamp).
    pub fn dropped(&self) -> &[Track] {
        &self.dropped
    }

    /// Moves every track to `stamp_ns`.
    pub fn predict(&mut self, stamp_ns: u64) {
        let a = self.options.accel_sigma;
        for t in &mut self.tracks {
            t.predict(stamp_ns, a);
        }
    }

    /// Associates measurements (most confident first, nearest gated track), updates, starts
    /// tracks for the rest (at most `max_tracks` in all) and drops stale ones. Returns, per
    /// measurement, the number of the track it now belongs to (`None`: not tracked).
    pub fn update(
        &mut self,
        stamp_ns: u64,
        measurements: &[Measurement],
        max_tracks: usize,
    ) -> Vec<Option<u32>> {
        self.predict(stamp_ns);
        let mut pairs = Vec::new();
        for (mi, m) in measurements.iter().enumerate() {
            for (ti, t) in self.tracks.iter().enumerate() {
                let Some((d2, _)) = t.distance(&m.position, &m.covariance) else {
                    continue;
                };
                let metres = (m.position - t.position()).norm();
                if d2 <= self.options.gate_chi2 || metres <= self.options.gate_min_m {
                    pairs.push((metres, mi, ti));
                }
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut assigned = vec![None; measurements.len()];
        let mut track_used = vec![false; self.tracks.len()];
        for (_, mi, ti) in pairs {
            if assigned[mi].is_some() || track_used[ti] {
                continue;
            }
            track_used[ti] = true;
            let m = &measurements[mi];
            self.tracks[ti].update(&m.position, &m.covariance);
            assigned[mi] = Some(self.tracks[ti].number);
        }
        for (t, used) in self.tracks.iter_mut().zip(&track_used) {
            if !used {
                t.missed += 1;
            }
        }
        let max_missed = self.options.max_missed;
        let (kept, dropped) = std::mem::take(&mut self.tracks)
            .into_iter()
            .partition(|t| t.missed <= max_missed);
        self.tracks = kept;
        self.dropped = dropped;
        let mut order: Vec<usize> = (0..measurements.len())
            .filter(|&i| assigned[i].is_none())
            .collect();
        order.sort_by(|&a, &b| measurements[b].score.total_cmp(&measurements[a].score));
        for mi in order {
            if self.tracks.len() >= max_tracks {
                break;
            }
            let m = &measurements[mi];
            let mut covariance = Matrix4::zeros();
            covariance
                .fixed_view_mut::<2, 2>(0, 0)
                .copy_from(&m.covariance);
            // Unknown velocity: up to a hard kick (about 6 m/s).
            covariance[(2, 2)] = 9.0;
            covariance[(3, 3)] = 9.0;
            let number = self.next_number;
            self.next_number += 1;
            self.tracks.push(Track {
                number,
                state: Vector4::new(m.position.x, m.position.y, 0.0, 0.0),
                covariance,
                stamp_ns,
                hits: 1,
                missed: 0,
            });
            assigned[mi] = Some(number);
        }
        assigned
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meas(x: f64, y: f64) -> Measurement {
        Measurement {
            position: Vector2::new(x, y),
            covariance: Matrix2::identity() * 1e-6,
            score: 0.9,
        }
    }

    #[test]
    fn numbers_stay_with_balls_through_misses_and_tracks_expire() {
        let mut tracker = Tracker::new(TrackerOptions::default());
        let dt = 1_000_000_000 / 36;
        // Two balls, one rolling at 4 m/s along x, one at rest.
        for f in 0..40u64 {
            let t = f * dt;
            let x = -2.0 + 4.0 * t as f64 * 1e-9;
            let mut ms = vec![meas(1.0, 1.0)];
            // The rolling ball is missed on frames 10-13.
            if !(10..14).contains(&f) {
                ms.push(meas(x, 0.0));
            }
            let ids = tracker.update(t, &ms, 4);
            assert_eq!(ids[0], Some(0), "frame {f}");
            if ms.len() == 2 {
                assert_eq!(ids[1], Some(1), "frame {f}");
            }
        }
        assert!((tracker.tracks()[1].velocity().x - 4.0).abs() < 0.1);
        // Nothing more is seen: tracks vanish after max_missed frames, no ghosts.
        let numbers: Vec<u32> = tracker.tracks().iter().map(|t| t.number).collect();
        for f in 40..(40 + 7) {
            tracker.update(f * dt, &[], 4);
            // Dropped in the update that ends them, and reported as dropped only then.
            let dropped: Vec<u32> = tracker.dropped().iter().map(|t| t.number).collect();
            assert_eq!(dropped, if f == 46 { numbers.clone() } else { vec![] });
        }
        assert!(tracker.tracks().is_empty());
        // A ball that reappears gets a new number.
        assert_eq!(tracker.update(50 * dt, &[meas(0.0, 0.0)], 4), vec![Some(2)]);
    }

    #[test]
    fn max_tracks_keeps_the_most_confident() {
        let mut tracker = Tracker::new(TrackerOptions::default());
        let mut ms = vec![meas(0.0, 0.0), meas(1.0, 0.0), meas(2.0, 0.0)];
        ms[0].score = 0.4;
        ms[1].score = 0.9;
        ms[2].score = 0.7;
        let ids = tracker.update(0, &ms, 2);
        assert_eq!(ids, vec![None, Some(0), Some(1)]);
    }
}
