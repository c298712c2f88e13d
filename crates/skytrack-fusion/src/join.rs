//! Joining the cameras' observations by stamp, and the merge of one moment.

use std::collections::VecDeque;

use skytrack_config::FusionConfig;
use tracing::warn;

use crate::balls::BallNumbers;
use crate::merge::merge_poses;
use crate::smoothing::Smoother;
use crate::{CameraObservations, FieldState, FusedPose, FusionError, PoseInput};

/// Observations waiting for their moment to be complete, per camera, beyond which the oldest
/// moment is published without the missing cameras (bounded memory whatever a camera does).
const MAX_PENDING_PER_CAMERA: usize = 64;

/// Joins per-camera observations into moments and merges them (see the crate docs).
///
/// A moment starts at the oldest waiting stamp t and takes from each camera its first waiting
/// observation with a stamp within [t, t + tolerance]. It is published when every camera has
/// contributed, has moved past t + tolerance (each camera's stamps only grow), has finished, or,
/// when a camera timeout is set (live), lags more than the timeout behind the newest stamp.
/// Moments come out in stamp order; an observation older than a published moment is late and
/// dropped (counted in [`Fusion::late_dropped`]).
pub struct Fusion {
    cameras: usize,
    tolerance_ns: u64,
    timeout_ns: Option<u64>,
    pending: VecDeque<CameraObservations>,
    latest: Vec<Option<u64>>,
    /// The oldest stamp any camera has reported: a camera not heard from yet lags from here,
    /// not from stamp 0 (which would time it out at once with wall-clock stamps).
    first_stamp: Option<u64>,
    finished: Vec<bool>,
    /// The newest stamp of a published moment.
    horizon: Option<u64>,
    late: u64,
    balls: BallNumbers,
    smoother: Option<Smoother>,
}

impl Fusion {
    /// Fusion of `cameras` cameras (indices `0..cameras`, the config's camera order), with the
    /// live camera timeout `config.camera_timeout_s` set; smoothing only if `config` enables it.
    pub fn new(config: &FusionConfig, cameras: usize) -> Self {
        Self {
            cameras,
            tolerance_ns: (config.join_tolerance_s * 1e9).round() as u64,
            timeout_ns: Some((config.camera_timeout_s * 1e9).round() as u64),
            pending: VecDeque::new(),
            latest: vec![None; cameras],
            first_stamp: None,
            finished: vec![false; cameras],
            horizon: None,
            late: 0,
            balls: BallNumbers::new(config.ball_gate_m, config.ball_keep_s),
            smoother: config
                .smoothing
                .enabled
                .then(|| Smoother::new(&config.smoothing)),
        }
    }

    /// `None` waits for every camera however long it takes (replay: deterministic output);
    /// the default is `fusion.camera_timeout_s`.
    pub fn set_camera_timeout(&mut self, timeout: Option<std::time::Duration>) {
        self.timeout_ns = timeout.map(|d| d.as_nanos().min(u128::from(u64::MAX)) as u64);
    }

    /// The number of cameras given to [`Fusion::new`].
    pub fn camera_count(&self) -> usize {
        self.cameras
    }

    /// Observations that came after their moment was published, and were dropped.
    pub fn late_dropped(&self) -> u64 {
        self.late
    }

    /// Observations waiting for their moment.
    pub fn pending(&self) -> usize {
        self.pending.len()
    }

    /// Takes one camera's observations of one image; returns the moments now complete.
    pub fn push(&mut self, obs: CameraObservations) -> Result<Vec<FieldState>, FusionError> {
        if obs.camera >= self.cameras {
            return Err(FusionError::UnknownCamera {
                camera: obs.camera,
                cameras: self.cameras,
            });
        }
        let stamp = obs.stamp.as_nanos();
        // One camera needs no join, so its frames pass in whatever order they come.
        if let Some(previous) = self.latest[obs.camera]
            && stamp < previous
            && self.cameras > 1
        {
            return Err(FusionError::OutOfOrder {
                camera: obs.camera,
                stamp_ns: stamp,
                previous_ns: previous,
            });
        }
        self.latest[obs.camera] = Some(stamp);
        self.note_stamp(stamp);
        if self.horizon.is_some_and(|h| stamp <= h) && self.cameras > 1 {
            self.late += 1;
            warn!(
                camera = obs.camera,
                stamp = obs.stamp.as_secs_f64(),
                "observations arrived after their moment was published; dropped"
            );
            return Ok(Vec::new());
        }
        let at = self
            .pending
            .iter()
            .position(|p| (p.stamp.as_nanos(), p.camera) > (stamp, obs.camera))
            .unwrap_or(self.pending.len());
        self.pending.insert(at, obs);
        Ok(self.drain(false))
    }

    /// `camera` had an image at `stamp` that produced nothing (undecodable, no calibration):
    /// no moment waits for it at that stamp; returns the moments now complete.
    pub fn skip(
        &mut self,
        camera: usize,
        stamp: skytrack_msgs::builtin_interfaces::Time,
    ) -> Vec<FieldState> {
        let ns = stamp.as_nanos();
        if let Some(latest) = self.latest.get_mut(camera) {
            *latest = Some(latest.map_or(ns, |l| l.max(ns)));
        }
        self.note_stamp(ns);
        self.drain(false)
    }

    fn note_stamp(&mut self, ns: u64) {
        self.first_stamp = Some(self.first_stamp.map_or(ns, |f| f.min(ns)));
    }

    /// No more observations from `camera` (its stream ended); returns the moments now complete.
    pub fn finish_camera(&mut self, camera: usize) -> Vec<FieldState> {
        if let Some(f) = self.finished.get_mut(camera) {
            *f = true;
        }
        self.drain(false)
    }

    /// Publishes everything still waiting (end of input).
    pub fn flush(&mut self) -> Vec<FieldState> {
        self.drain(true)
    }

    fn drain(&mut self, all: bool) -> Vec<FieldState> {
        let mut out = Vec::new();
        while let Some(first) = self.pending.front() {
            let anchor = first.stamp.as_nanos();
            let end = anchor.saturating_add(self.tolerance_ns);
            let mut members: Vec<usize> = Vec::new();
            let mut have = vec![false; self.cameras];
            for (i, p) in self.pending.iter().enumerate() {
                if p.stamp.as_nanos() > end {
                    break;
                }
                if !have[p.camera] {
                    have[p.camera] = true;
                    members.push(i);
                }
            }
            let newest = self
                .latest
                .iter()
                .flatten()
                .max()
                .copied()
                .unwrap_or(anchor);
            let overfull = self.pending.len() > MAX_PENDING_PER_CAMERA * self.cameras;
            let complete = all
                || overfull
                || (0..self.cameras).all(|c| {
                    have[c]
                        || self.finished[c]
                        || self.latest[c].is_some_and(|l| l > end)
                        || self.timeout_ns.is_some_and(|t| {
                            let since = self.latest[c].or(self.first_stamp).unwrap_or(anchor);
                            newest.saturating_sub(since) > t
                        })
                });
            if !complete {
                break;
            }
            if overfull {
                warn!(
                    pending = self.pending.len(),
                    "fusion: too many observations waiting for a camera; publishing without it"
                );
            }
            let mut group = Vec::with_capacity(members.len());
            for &i in members.iter().rev() {
                if let Some(p) = self.pending.remove(i) {
                    group.push(p);
                }
            }
            group.sort_by_key(|g| g.camera);
            let horizon = group
                .iter()
                .map(|g| g.stamp.as_nanos())
                .max()
                .unwrap_or(anchor);
            self.horizon = Some(self.horizon.map_or(horizon, |h| h.max(horizon)));
            out.push(self.fuse(&group));
        }
        out
    }

    /// Merges the observations of one moment (at most one per camera, any order) into the
    /// state; for callers that join by themselves (the split fusion node). Ball numbers and
    /// smoothing carry over between calls, so moments must come in stamp order.
    pub fn fuse(&mut self, group: &[CameraObservations]) -> FieldState {
        let mut group: Vec<&CameraObservations> = group.iter().collect();
        group.sort_by_key(|g| g.camera);
        let stamp = group
            .iter()
            .map(|g| g.stamp)
            .min_by_key(|s| s.as_nanos())
            .unwrap_or_default();
        let robots = merge_all(&group, |g| &g.robots);
        let robots = match &mut self.smoother {
            None => robots,
            Some(smoother) => robots
                .into_iter()
                .map(|mut r| {
                    let (pose, cov) = smoother.update(
                        &r.child,
                        r.stamp.as_nanos(),
                        &r.field_from_child,
                        &r.covariance,
                    );
                    r.field_from_child = pose;
                    r.covariance = cov;
                    r.smoothed = true;
                    r
                })
                .collect(),
        };
        let tags = merge_all(&group, |g| &g.tags);
        let seen: Vec<_> = group
            .iter()
            .flat_map(|g| g.balls.iter().map(move |b| (g.camera, b)))
            .collect();
        let balls = self.balls.update(stamp, &seen);
        FieldState {
            stamp,
            cameras: group.iter().map(|g| g.camera).collect(),
            robots,
            tags,
            balls,
        }
    }
}

/// Merges poses of the same child across the group, in order of first appearance (camera order,
/// then each camera's own order), so one camera's output keeps its order.
fn merge_all(
    group: &[&CameraObservations],
    poses: impl Fn(&CameraObservations) -> &Vec<PoseInput>,
) -> Vec<FusedPose> {
    let mut names: Vec<&str> = Vec::new();
    for g in group {
        for p in poses(g) {
            if !names.contains(&p.child.as_str()) {
                names.push(&p.child);
            }
        }
    }
    names
        .into_iter()
        .filter_map(|name| {
            let seen: Vec<(&CameraObservations, &PoseInput)> = group
                .iter()
                .filter_map(|g| poses(g).iter().find(|p| p.child == name).map(|p| (*g, p)))
                .collect();
            let inputs: Vec<&PoseInput> = seen.iter().map(|(_, p)| *p).collect();
            let (pose, covariance, best) = merge_poses(&inputs)?;
            Some(FusedPose {
                child: name.to_owned(),
                stamp: seen[best].0.stamp,
                field_from_child: pose,
                covariance,
                cameras: seen.iter().map(|(g, _)| g.camera).collect(),
                smoothed: false,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use std::time::Duration;

    use nalgebra::{Isometry3, Matrix6};
    use skytrack_msgs::builtin_interfaces::Time;

    use super::*;

    fn ms(v: u64) -> Time {
        Time::from_nanos(v * 1_000_000)
    }

    fn robot(camera: usize, at: u64, x: f64) -> CameraObservations {
        let mut o = CameraObservations::empty(camera, ms(at));
        o.robots.push(PoseInput {
            child: "robot_1".into(),
            field_from_child: Isometry3::translation(x, 0.0, 0.5),
            covariance: Matrix6::identity() * 1e-4,
        });
        o
    }

    fn stamps(states: &[FieldState]) -> Vec<(u64, Vec<usize>)> {
        states
            .iter()
            .map(|s| (s.stamp.as_nanos() / 1_000_000, s.cameras.clone()))
            .collect()
    }

    #[test]
    fn one_camera_passes_each_frame_through_at_once() {
        let mut f = Fusion::new(&FusionConfig::default(), 1);
        let out = f.push(robot(0, 0, 1.0)).unwrap();
        assert_eq!(stamps(&out), [(0, vec![0])]);
        assert_eq!(
            out[0].robots[0].field_from_child,
            Isometry3::translation(1.0, 0.0, 0.5)
        );
        assert!(f.push(robot(0, 50, 1.0)).unwrap().len() == 1);
        assert!(f.flush().is_empty());
    }

    #[test]
    fn exact_stamps_of_two_cameras_are_one_moment_and_the_robot_is_merged() {
        let mut f = Fusion::new(&FusionConfig::default(), 2);
        f.set_camera_timeout(None);
        assert!(f.push(robot(1, 0, 1.02)).unwrap().is_empty());
        assert!(
            f.push(robot(1, 50, 1.02)).unwrap().is_empty(),
            "camera 0 not there yet"
        );
        let out = f.push(robot(0, 0, 1.00)).unwrap();
        assert_eq!(stamps(&out), [(0, vec![0, 1])]);
        assert_eq!(out[0].robots.len(), 1);
        assert_eq!(out[0].robots[0].cameras, vec![0, 1]);
        assert!((out[0].robots[0].field_from_child.translation.x - 1.01).abs() < 1e-9);
        let out = f.push(robot(0, 50, 1.00)).unwrap();
        assert_eq!(stamps(&out), [(50, vec![0, 1])]);
        assert_eq!(f.pending(), 0);
    }

    #[test]
    fn tolerance_joins_unsynchronised_cameras_and_separates_otherwise() {
        let cfg = FusionConfig {
            join_tolerance_s: 0.025,
            ..Default::default()
        };
        let mut f = Fusion::new(&cfg, 2);
        f.set_camera_timeout(None);
        let mut out = Vec::new();
        for (c, t) in [(0, 0), (1, 10), (0, 50), (1, 60), (0, 100), (1, 110)] {
            out.extend(f.push(robot(c, t, 1.0)).unwrap());
        }
        out.extend(f.flush());
        assert_eq!(
            stamps(&out),
            [(0, vec![0, 1]), (50, vec![0, 1]), (100, vec![0, 1])]
        );
        // With exact joins the same stream is six one-camera moments, in stamp order.
        let mut f = Fusion::new(&FusionConfig::default(), 2);
        f.set_camera_timeout(None);
        let mut out = Vec::new();
        for (c, t) in [(0, 0), (1, 10), (0, 50), (1, 60), (0, 100), (1, 110)] {
            out.extend(f.push(robot(c, t, 1.0)).unwrap());
        }
        out.extend(f.flush());
        let s: Vec<u64> = stamps(&out).into_iter().map(|(t, _)| t).collect();
        assert_eq!(s, [0, 10, 50, 60, 100, 110]);
    }

    #[test]
    fn a_stalled_camera_does_not_stall_live_output_and_its_late_frames_are_dropped() {
        let cfg = FusionConfig {
            camera_timeout_s: 0.2,
            ..Default::default()
        };
        let mut f = Fusion::new(&cfg, 2);
        let mut out = Vec::new();
        for t in (0..=300).step_by(50) {
            out.extend(f.push(robot(0, t, 1.0)).unwrap());
        }
        // Camera 1 never spoke: after 0.2 s of camera 0 the old moments go out without it.
        assert!(!out.is_empty());
        assert!(out.iter().all(|s| s.cameras == vec![0]));
        let published = out.last().unwrap().stamp.as_nanos() / 1_000_000;
        assert!(f.push(robot(1, published, 1.0)).unwrap().is_empty());
        assert_eq!(f.late_dropped(), 1);
        // Finishing camera 1 releases the rest.
        let rest = f.finish_camera(1);
        assert_eq!(out.len() + rest.len(), 7);
        f.set_camera_timeout(Some(Duration::from_secs(1)));
    }

    #[test]
    fn a_camera_not_heard_from_yet_is_waited_for_up_to_the_timeout_with_wall_clock_stamps() {
        let cfg = FusionConfig {
            camera_timeout_s: 0.2,
            ..Default::default()
        };
        let mut f = Fusion::new(&cfg, 2);
        // Stamps like a live camera's (seconds since 1970), not near zero.
        let base = 1_765_000_000_000u64;
        assert!(f.push(robot(0, base, 1.0)).unwrap().is_empty());
        assert!(f.push(robot(0, base + 50, 1.0)).unwrap().is_empty());
        // Camera 1 speaks 50 ms of stamps later, inside the timeout: the first moment has both.
        let out = f.push(robot(1, base, 1.0)).unwrap();
        assert_eq!(stamps(&out).first().map(|s| s.1.clone()), Some(vec![0, 1]));
        assert_eq!(f.late_dropped(), 0);
    }

    #[test]
    fn a_skipped_image_releases_the_moment_waiting_for_it() {
        let mut f = Fusion::new(&FusionConfig::default(), 2);
        f.set_camera_timeout(None);
        assert!(f.push(robot(0, 0, 1.0)).unwrap().is_empty());
        let out = f.skip(1, ms(0));
        assert!(out.is_empty(), "camera 1 may still send another image at 0");
        let out = f.skip(1, ms(50));
        assert_eq!(stamps(&out), [(0, vec![0])]);
    }

    #[test]
    fn errors_name_the_camera_and_stamps() {
        let mut f = Fusion::new(&FusionConfig::default(), 2);
        let e = f.push(robot(3, 0, 1.0)).unwrap_err().to_string();
        assert!(e.contains("camera 3") && e.contains("2 cameras"), "{e}");
        f.push(robot(0, 50, 1.0)).unwrap();
        let e = f.push(robot(0, 10, 1.0)).unwrap_err().to_string();
        assert!(e.contains("10000000") && e.contains("50000000"), "{e}");
        // One camera: no join, so no order to keep.
        let mut one = Fusion::new(&FusionConfig::default(), 1);
        one.push(robot(0, 50, 1.0)).unwrap();
        assert_eq!(one.push(robot(0, 10, 1.0)).unwrap().len(), 1);
    }

    #[test]
    fn smoothing_is_off_by_default_and_marks_its_output() {
        let mut f = Fusion::new(&FusionConfig::default(), 1);
        let out = f.push(robot(0, 0, 1.0)).unwrap();
        assert!(!out[0].robots[0].smoothed);
        let mut cfg = FusionConfig::default();
        cfg.smoothing.enabled = true;
        let mut f = Fusion::new(&cfg, 1);
        f.push(robot(0, 0, 1.0)).unwrap();
        let out = f.push(robot(0, 50, 1.05)).unwrap();
        assert!(out[0].robots[0].smoothed);
    }
}
