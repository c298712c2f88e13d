//! Lost balls: where a dropped track's ball was last thought to be, searched by a crop for
//! [`BallStageConfig::lost_search_frames`](super::BallStageConfig::lost_search_frames) frames so
//! that a ball hidden under a robot is found again the frame it re-emerges.

use nalgebra::{Point2, Vector2, Vector3};

use super::BallStage;

/// Where a dropped track's ball was last thought to be.
pub(super) struct LostBall {
    position: Vector2<f64>,
    /// The first frame it is no longer searched in.
    until: u64,
}

impl BallStage {
    /// Forgets the lost balls whose search is over; the image places of the rest.
    pub(super) fn lost_centres(&mut self, frame: u64) -> Vec<Point2<f64>> {
        self.lost.retain(|l| frame < l.until);
        let r = self.config.radius;
        self.lost
            .iter()
            .filter_map(|l| self.project_field(&Vector3::new(l.position.x, l.position.y, r)))
            .collect()
    }

    /// Remembers the tracks the tracker's last update dropped, and forgets the lost balls a
    /// track is near again (found, or never lost).
    pub(super) fn remember_dropped(&mut self, frame: u64) {
        if self.config.lost_search_frames == 0 {
            self.lost.clear();
            return;
        }
        let until = frame + 1 + u64::from(self.config.lost_search_frames);
        self.lost
            .extend(self.tracker.dropped().iter().map(|t| LostBall {
                position: t.position(),
                until,
            }));
        let tracks = self.tracker.tracks();
        // Within a ball's travel of two frames at 4 m/s or a few radii: the same ball.
        let same = (6.0 * self.config.radius).max(0.25);
        self.lost.retain(|l| {
            !tracks
                .iter()
                .any(|t| (t.position() - l.position).norm() <= same)
        });
        // The newest ones, at most as many as balls are reported.
        let excess = self.lost.len().saturating_sub(self.config.max_balls);
        self.lost.drain(..excess);
    }
}
