//! Ball tracks: a constant-velocity Kalman filter per ball on the field plane, a Mahalanobis
//! gate, a few tolerated misses, and numbers that stay with a ball while it is tracked. Each
//! track also keeps its last measurements for a smoothed position ([`Track::smoothed`]): a
//! ball at rest is then placed by the mean of many frames, not by one frame's scatter.

use std::collections::VecDeque;

use nalgebra::{Matrix2, Matrix2x4, Matrix4, Vector2, Vector4};

/// Squared Mahalanobis distance (2 dof, p = 0.001) past which a measurement breaks with the
/// track's recent ones (a kick, a bounce) and the window starts again from it.
const WINDOW_GATE_CHI2: f64 = 13.8;
/// Squared significance (2 dof, p = 0.01) from which the window's fitted velocity is taken as
/// real: the ball moves and is not averaged.
const MOVING_CHI2: f64 = 9.21;

/// Tuning of the [`Tracker`]; the defaults are those the ball benchmarks were measured with.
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
    /// Measurements kept per track for [`Track::smoothed`]; 1 reports each frame's own.
    pub smoothing_window: usize,
    /// How long a dropped track's still window is kept for a ball found again at its place, ns.
    pub still_memory_ns: u64,
}

impl Default for TrackerOptions {
    fn default() -> Self {
        Self {
            max_missed: 6,
            gate_chi2: 16.0,
            gate_min_m: 0.25,
            accel_sigma: 8.0,
            smoothing_window: 36,
            still_memory_ns: 2_000_000_000,
        }
    }
}

/// One tracked ball: a constant-velocity Kalman filter on the field plane.
#[derive(Debug, Clone)]
pub struct Track {
    /// The `n` of `ball_<n>`; never reused within a tracker.
    pub number: u32,
    /// x, y (m), vx, vy (m/s) in `field`.
    pub state: Vector4<f64>,
    /// Covariance of `state` (m^2, m^2/s, m^2/s^2).
    pub covariance: Matrix4<f64>,
    /// Stamp the state is predicted to, ns.
    pub stamp_ns: u64,
    /// Measurements the track has taken, the first included.
    pub hits: u32,
    /// Consecutive updates without a measurement; 0 after a hit.
    pub missed: u32,
    /// The outline measurements since the last break (stamp, position, covariance), newest
    /// last.
    recent: Window,
    /// The last measurement of any kind.
    latest: Option<(Vector2<f64>, Matrix2<f64>)>,
}

/// A track's recent outline measurements: stamp, position, covariance; newest last.
type Window = VecDeque<(u64, Vector2<f64>, Matrix2<f64>)>;

/// Whether a measurement fits a window's mean (and the mean's covariance).
fn fits(m: &Measurement, mean: &Vector2<f64>, cov: &Matrix2<f64>) -> bool {
    let y = m.position - mean;
    (m.covariance + cov)
        .try_inverse()
        .is_some_and(|inv| (y.transpose() * inv * y)[0] <= WINDOW_GATE_CHI2)
}

/// The weighted mean of a window's measurements and its covariance, while a line fitted in
/// time shows no significant velocity; `None` for fewer than three or a moving ball.
fn still_mean(recent: &Window) -> Option<(Vector2<f64>, Matrix2<f64>)> {
    // Two frames say nothing yet of whether the ball moves.
    if recent.len() < 3 {
        return None;
    }
    let &(t_last, ..) = recent.back()?;
    // Scalar weights (the inverse of each measurement's mean variance) keep the fit per axis.
    let weight = |r: &Matrix2<f64>| 1.0 / (0.5 * r.trace()).max(1e-12);
    let time = |t: u64| (t as f64 - t_last as f64) * 1e-9;
    let (mut w_sum, mut t_mean, mut z_mean) = (0.0, 0.0, Vector2::zeros());
    let mut r_mean = Matrix2::zeros();
    for (t, z, r) in recent {
        let w = weight(r);
        w_sum += w;
        t_mean += w * time(*t);
        z_mean += w * z;
        r_mean += w * r;
    }
    t_mean /= w_sum;
    z_mean /= w_sum;
    // Covariance of the weighted mean, shaped like the measurements' own.
    r_mean /= w_sum;
    let mean_cov = r_mean * (1.0 / (w_sum * (0.5 * r_mean.trace()).max(1e-12)));
    let (mut s_tt, mut s_tz) = (0.0, Vector2::zeros());
    for (t, z, r) in recent {
        let (w, dt) = (weight(r), time(*t) - t_mean);
        s_tt += w * dt * dt;
        s_tz += w * dt * (z - z_mean);
    }
    if s_tt <= 0.0 {
        return Some((z_mean, mean_cov));
    }
    let velocity = s_tz / s_tt;
    // Velocity covariance relative to the mean's: (1 / s_tt) against (1 / w_sum).
    let velocity_cov = mean_cov * (w_sum / s_tt);
    let moving = velocity_cov
        .try_inverse()
        .is_some_and(|inv| (velocity.transpose() * inv * velocity)[0] > MOVING_CHI2);
    // A moving ball is placed by its newest frame alone: a line through a window of a ball
    // that slows down (rolling friction, ~0.4 m/s^2) would lag it by centimetres.
    (!moving).then_some((z_mean, mean_cov))
}

impl Track {
    /// Filtered x, y in `field`, m.
    pub fn position(&self) -> Vector2<f64> {
        Vector2::new(self.state[0], self.state[1])
    }

    /// Filtered velocity in `field`, m/s.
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

    /// The track's position and its covariance: the mean of its recent outline measurements
    /// while the ball stays put, else the newest measurement alone.
    pub fn smoothed(&self) -> Option<(Vector2<f64>, Matrix2<f64>)> {
        still_mean(&self.recent).or(self.latest)
    }

    /// Keeps an outline measurement for the window, breaking the window first when the
    /// measurement does not fit it. A box-centre measurement (`outline` false) never joins:
    /// with its looser covariance a slowly rolling ball would look still and its mean lag;
    /// it only breaks a still window it does not fit.
    fn remember(&mut self, m: &Measurement, window: usize) {
        let (z, r) = (&m.position, &m.covariance);
        self.latest = Some((*z, *r));
        let fits = |mean: Vector2<f64>, cov: Matrix2<f64>| fits(m, &mean, &cov);
        let still = still_mean(&self.recent);
        if !m.outline {
            if still.is_some_and(|(mean, cov)| !fits(mean, cov)) {
                self.recent.clear();
            }
            return;
        }
        // Against the window's mean when it has one, else against the filter's prediction
        // (which knows the ball's speed from earlier frames).
        let consistent = match still {
            Some((mean, cov)) => fits(mean, cov),
            None => self
                .distance(z, r)
                .is_some_and(|(d2, _)| d2 <= WINDOW_GATE_CHI2),
        };
        if !consistent {
            self.recent.clear();
        }
        self.recent.push_back((self.stamp_ns, *z, *r));
        while self.recent.len() > window.max(1) {
            self.recent.pop_front();
        }
        // A ball that rolled to a stop: its rolling frames leave the window, so the still part
        // is averaged from the frames it has been still, not a whole window later.
        while self.recent.len() >= 3 && still_mean(&self.recent).is_none() {
            self.recent.pop_front();
        }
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
    /// Ball centre x, y in `field`, m.
    pub position: Vector2<f64>,
    /// Covariance of `position`, m^2.
    pub covariance: Matrix2<f64>,
    /// Detector score, 0..1; unmatched measurements start tracks in descending score.
    pub score: f32,
    /// Placed from the ball's fitted outline (tight), not from the detector's box centre.
    pub outline: bool,
}

/// Every ball track of one camera, and the numbering of new ones.
#[derive(Debug, Default)]
pub struct Tracker {
    /// The tuning the tracker runs with.
    pub options: TrackerOptions,
    tracks: Vec<Track>,
    /// The tracks the last `update` dropped for misses.
    dropped: Vec<Track>,
    /// Windows of still balls whose tracks were dropped (hidden under a robot), until the stamp
    /// they are forgotten at: a ball found again where one lay, and fitting it, starts with it.
    stills: Vec<(u64, Window)>,
    next_number: u32,
}

impl Tracker {
    /// No tracks yet; the first ball is number 0.
    pub fn new(options: TrackerOptions) -> Self {
        Self {
            options,
            tracks: Vec::new(),
            dropped: Vec::new(),
            stills: Vec::new(),
            next_number: 0,
        }
    }

    /// The live tracks, oldest first.
    pub fn tracks(&self) -> &[Track] {
        &self.tracks
    }

    /// The live track of ball `number`, if it is still tracked.
    pub fn track(&self, number: u32) -> Option<&Track> {
        self.tracks.iter().find(|t| t.number == number)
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
            let window = self.options.smoothing_window;
            let track = &mut self.tracks[ti];
            track.remember(m, window);
            track.update(&m.position, &m.covariance);
            assigned[mi] = Some(track.number);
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
        let forget_at = stamp_ns.saturating_add(self.options.still_memory_ns);
        self.stills.retain(|(until, _)| *until > stamp_ns);
        self.stills.extend(
            self.dropped
                .iter()
                .filter(|t| still_mean(&t.recent).is_some())
                .map(|t| (forget_at, t.recent.clone())),
        );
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
            // A still ball found again where a dropped track's still ball lay, and fitting it,
            // is that ball: it keeps the mean (a ball re-emerging from under a robot is half
            // hidden for a few frames, and its box centre is off by millimetres).
            let adopted = self
                .stills
                .iter()
                .position(|(_, w)| still_mean(w).is_some_and(|(mean, cov)| fits(m, &mean, &cov)))
                .map(|i| self.stills.swap_remove(i).1)
                .unwrap_or_default();
            let mut track = Track {
                number,
                state: Vector4::new(m.position.x, m.position.y, 0.0, 0.0),
                covariance,
                stamp_ns,
                hits: 1,
                missed: 0,
                recent: adopted,
                latest: None,
            };
            track.remember(m, self.options.smoothing_window);
            self.tracks.push(track);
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
            outline: true,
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

    /// Gaussian noise from a fixed xorshift sequence (Box-Muller).
    struct Noise(u64);
    impl Noise {
        fn uniform(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
        fn gauss(&mut self, sigma: f64) -> f64 {
            let (u, v) = (self.uniform().max(1e-300), self.uniform());
            sigma * (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        }
    }

    /// Mean distance of the smoothed and of the raw positions from the truth in frames
    /// `from..to` of `frames`, for a ball at `truth(t)` measured with 1.5 mm noise.
    fn smoothing_errors(
        frames: u64,
        from: u64,
        to: u64,
        truth: impl Fn(f64) -> Vector2<f64>,
    ) -> (f64, f64) {
        let mut tracker = Tracker::new(TrackerOptions::default());
        let mut noise = Noise(0x9e37_79b9_7f4a_7c15);
        let dt = 1_000_000_000 / 36;
        let (mut smoothed, mut raw, mut n) = (0.0, 0.0, 0.0);
        for f in 0..frames {
            let t = f * dt;
            let p = truth(t as f64 * 1e-9);
            let mut m = meas(p.x + noise.gauss(1.5e-3), p.y + noise.gauss(1.5e-3));
            m.covariance = Matrix2::identity() * 1.5e-3 * 1.5e-3;
            let ids = tracker.update(t, &[m], 4);
            let track = tracker.track(ids[0].expect("tracked")).expect("track");
            let (xy, _) = track.smoothed().expect("smoothed");
            if (from..to).contains(&f) {
                smoothed += (xy - p).norm();
                raw += (m.position - p).norm();
                n += 1.0;
            }
        }
        (smoothed / n, raw / n)
    }

    #[test]
    fn a_ball_at_rest_is_placed_by_the_mean_of_its_frames() {
        let (smoothed, raw) = smoothing_errors(200, 36, 200, |_| Vector2::new(0.5, -1.0));
        // 36 frames: the mean's error is a sixth of one frame's (within the noise of 164 draws).
        assert!(raw > 1.5e-3 && smoothed < raw / 4.0, "{smoothed} vs {raw}");
    }

    #[test]
    fn a_rolling_ball_is_not_held_back_by_its_window() {
        // 0.5 m/s: 14 mm a frame, a mean of 36 frames would lag by a quarter of a metre.
        let (smoothed, raw) = smoothing_errors(200, 36, 200, |t| Vector2::new(-1.0 + 0.5 * t, 0.2));
        assert!(smoothed <= raw * 1.02, "{smoothed} vs {raw}");
        // Slowing at 1 m/s^2 from 1 m/s to a stop at t = 1 s (frame 36): no lag while it rolls,
        // the mean once it has been still a while.
        let slowing = |t: f64| Vector2::new(t.min(1.0) - 0.5 * t.min(1.0).powi(2), 0.0);
        let (smoothed, raw) = smoothing_errors(200, 0, 30, slowing);
        assert!(smoothed <= raw * 1.02, "{smoothed} vs {raw}");
        let (smoothed, raw) = smoothing_errors(200, 90, 200, slowing);
        assert!(smoothed < raw / 3.0, "{smoothed} vs {raw}");
    }

    #[test]
    fn a_ball_that_rolls_to_a_stop_is_averaged_from_when_it_stops() {
        // Slowing at 1 m/s^2 from 1 m/s, still from t = 1 s (frame 36): well within a window's
        // length after that, its rolling frames no longer hold the mean back or off.
        let slowing = |t: f64| Vector2::new(t.min(1.0) - 0.5 * t.min(1.0).powi(2), 0.0);
        let (smoothed, raw) = smoothing_errors(200, 50, 72, slowing);
        assert!(smoothed < raw / 2.0, "{smoothed} vs {raw}");
    }

    #[test]
    fn a_still_ball_found_again_after_hiding_keeps_its_mean() {
        let dt = 1_000_000_000 / 36;
        let mut tracker = Tracker::new(TrackerOptions::default());
        let mut noise = Noise(7);
        // Still at (0.5, -1.0) for 40 frames (1.5 mm noise), then hidden for 10 (the track is
        // dropped after 6), then seen half hidden: box centres 4 mm off, with their loose
        // covariance.
        for f in 0..40u64 {
            let mut m = meas(0.5 + noise.gauss(1.5e-3), -1.0 + noise.gauss(1.5e-3));
            m.covariance = Matrix2::identity() * 1.5e-3 * 1.5e-3;
            tracker.update(f * dt, &[m], 4);
        }
        for f in 40..50u64 {
            tracker.update(f * dt, &[], 4);
        }
        assert!(tracker.tracks().is_empty());
        let mut m = meas(0.504, -1.0);
        m.covariance = Matrix2::identity() * 3.6e-3 * 3.6e-3;
        m.outline = false;
        let ids = tracker.update(50 * dt, &[m], 4);
        let track = tracker.track(ids[0].unwrap()).unwrap();
        let (xy, _) = track.smoothed().unwrap();
        assert!((xy - Vector2::new(0.5, -1.0)).norm() < 1e-3, "{xy}");
        // Found again 10 cm away: another ball (or this one moved), nothing adopted.
        let mut tracker = Tracker::new(TrackerOptions::default());
        for f in 0..40u64 {
            tracker.update(f * dt, &[meas(0.5, -1.0)], 4);
        }
        for f in 40..50u64 {
            tracker.update(f * dt, &[], 4);
        }
        m.position = Vector2::new(0.6, -1.0);
        let ids = tracker.update(50 * dt, &[m], 4);
        let (xy, _) = tracker.track(ids[0].unwrap()).unwrap().smoothed().unwrap();
        assert_eq!(xy, Vector2::new(0.6, -1.0));
    }

    #[test]
    fn box_centre_measurements_are_never_averaged() {
        // 0.2 m/s (5.6 mm a frame) measured by box centres whose stated 3.6 mm covariance
        // hides that motion from the window's test: the newest measurement is reported.
        let mut tracker = Tracker::new(TrackerOptions::default());
        let dt = 1_000_000_000 / 36;
        for f in 0..40u64 {
            let x = 0.2 * (f * dt) as f64 * 1e-9;
            let mut m = meas(x, 0.0);
            m.covariance = Matrix2::identity() * 3.6e-3 * 3.6e-3;
            m.outline = false;
            let ids = tracker.update(f * dt, &[m], 4);
            let (xy, _) = tracker.track(ids[0].unwrap()).unwrap().smoothed().unwrap();
            assert!((xy.x - x).abs() < 1e-9, "frame {f}: {} for {x}", xy.x);
        }
    }

    #[test]
    fn a_kick_breaks_the_window_at_once() {
        let mut tracker = Tracker::new(TrackerOptions::default());
        let dt = 1_000_000_000 / 36;
        for f in 0..40u64 {
            // At rest for 30 frames, then kicked to 4 m/s along x.
            let x = if f < 30 {
                0.0
            } else {
                4.0 * (f - 29) as f64 / 36.0
            };
            let ids = tracker.update(f * dt, &[meas(x, 0.0)], 4);
            let (xy, _) = tracker.track(ids[0].unwrap()).unwrap().smoothed().unwrap();
            assert!((xy.x - x).abs() < 1e-3, "frame {f}: {} for {x}", xy.x);
        }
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
