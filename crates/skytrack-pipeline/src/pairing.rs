//! Pairing an image with the CameraInfo of its stamp, the one rule every live input follows.
//!
//! A camera driver publishes an image and its CameraInfo with the same stamp, on two topics that
//! DDS delivers in any order. An image is held until the CameraInfo of its stamp has arrived, or
//! until a wait is over; then it goes on with the newest calibration and a (rate-limited)
//! warning. `skytrack run` queues several images this way, a split node keeps only the newest;
//! both decide with [`CalibrationPairing`].

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use skytrack_msgs::builtin_interfaces::Time;
use tracing::warn;

use crate::throttle::{Throttle, more_note};

/// CameraInfo stamps remembered for pairing (a few seconds at camera rate).
const RECENT_INFOS: usize = 64;

/// Whether an image may go on now, and how.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pairing {
    /// Its CameraInfo is here (or the camera has a fixed calibration file).
    Paired,
    /// Its wait is over without its CameraInfo: it goes with the newest one, if any.
    Unpaired,
    /// Keep waiting.
    Wait,
}

/// The CameraInfo stamps seen on one camera's info topic and the waiting rule.
pub struct CalibrationPairing {
    info_topic: String,
    fixed_calibration: bool,
    wait: Duration,
    info_stamps: VecDeque<Time>,
    unpaired_log: Throttle,
}

impl CalibrationPairing {
    /// `fixed_calibration`: the config names a calibration file, so no image ever waits.
    pub fn new(info_topic: &str, fixed_calibration: bool, wait: Duration) -> Self {
        Self {
            info_topic: info_topic.to_owned(),
            fixed_calibration,
            wait,
            info_stamps: VecDeque::new(),
            unpaired_log: Throttle::default(),
        }
    }

    /// How long an image waits for its CameraInfo.
    pub fn wait(&self) -> Duration {
        self.wait
    }

    /// A CameraInfo of this stamp arrived.
    pub fn info_arrived(&mut self, stamp: Time) {
        if self.info_stamps.len() == RECENT_INFOS {
            self.info_stamps.pop_front();
        }
        self.info_stamps.push_back(stamp);
    }

    /// The image stamped `stamp`, waiting until `deadline`, at `now`.
    pub fn decide(&self, stamp: Time, deadline: Instant, now: Instant) -> Pairing {
        if self.fixed_calibration || self.info_stamps.contains(&stamp) {
            Pairing::Paired
        } else if now < deadline {
            Pairing::Wait
        } else {
            Pairing::Unpaired
        }
    }

    /// Says (at most every few seconds) that the image on `topic` at `stamp` went on without the
    /// CameraInfo of its stamp.
    pub fn warn_unpaired(&mut self, topic: &str, stamp: Time) {
        let Some(more) = self.unpaired_log.ready() else {
            return;
        };
        match self.info_stamps.back() {
            Some(newest) => warn!(
                "image on {topic} at {} s has no CameraInfo on {} with the same stamp within {} ms; using the newest CameraInfo ({} s){}",
                stamp,
                self.info_topic,
                self.wait.as_millis(),
                *newest,
                more_note(more)
            ),
            None => warn!(
                "image on {topic} at {} s: no CameraInfo received on {} yet, so it cannot be processed{}",
                stamp,
                self.info_topic,
                more_note(more)
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_image_waits_for_its_camera_info_until_its_deadline() {
        let mut p =
            CalibrationPairing::new("/camera/camera_info", false, Duration::from_millis(50));
        let now = Instant::now();
        let deadline = now + p.wait();
        let stamp = Time::from_nanos(7);
        assert_eq!(p.decide(stamp, deadline, now), Pairing::Wait);
        assert_eq!(p.decide(stamp, deadline, deadline), Pairing::Unpaired);
        p.info_arrived(Time::from_nanos(6));
        assert_eq!(p.decide(stamp, deadline, now), Pairing::Wait);
        p.info_arrived(stamp);
        assert_eq!(p.decide(stamp, deadline, now), Pairing::Paired);
    }

    #[test]
    fn a_fixed_calibration_never_waits_and_old_stamps_are_forgotten() {
        let now = Instant::now();
        let fixed = CalibrationPairing::new("/i", true, Duration::from_secs(1));
        assert_eq!(
            fixed.decide(Time::from_nanos(1), now + Duration::from_secs(1), now),
            Pairing::Paired
        );
        let mut p = CalibrationPairing::new("/i", false, Duration::from_secs(1));
        for ns in 0..=RECENT_INFOS as u64 {
            p.info_arrived(Time::from_nanos(ns));
        }
        let later = now + Duration::from_secs(1);
        assert_eq!(p.decide(Time::from_nanos(0), later, now), Pairing::Wait);
        assert_eq!(p.decide(Time::from_nanos(1), later, now), Pairing::Paired);
    }
}
