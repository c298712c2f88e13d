//! Whole-frame proposals: a pass's boxes are `lag` frames old when they arrive, so a new ball is
//! followed through the frames kept since the pass's frame (full-resolution crops) to where it
//! is now, and becomes a crop centre of the current frame.

use nalgebra::{Point2, Vector2};
use skytrack_image::Image8;

use super::placing::PlacedBox;
use super::worker::FullFrameResult;
use super::{BallStage, FullFrameTiming, StageTimings};
use crate::BallError;
use crate::detector::Region;

/// A frame kept for following newly proposed balls: image, stamp and the centres of the balls
/// found in it.
pub(super) struct KeptFrame {
    pub(super) frame: u64,
    pub(super) image: Image8,
    pub(super) found: Vec<Point2<f64>>,
}

impl BallStage {
    /// Follows the new balls a finished whole-frame pass proposes into the current frame.
    pub(super) fn use_full_frame(
        &mut self,
        result: FullFrameResult,
        centres: &mut Vec<Point2<f64>>,
        timings: &mut StageTimings,
    ) -> Result<(), BallError> {
        let started = result.frame;
        timings.full_frame_ms = Some(result.ms);
        let detections = result.detections?;
        let margin = self.config.crop_size as f64 / 4.0;
        let then = self.kept.iter().find(|k| k.frame == started);
        let known: Vec<Point2<f64>> = then.map(|k| k.found.clone()).unwrap_or_default();
        // A proposal that looks flat in its own frame is a disc: not worth following.
        let flat: Vec<bool> = detections
            .iter()
            .map(|d| then.is_some_and(|k| self.looks_flat(&k.image, d)))
            .collect();
        for (d, flat) in detections.into_iter().zip(flat) {
            let p = Point2::new(d.cx, d.cy);
            if flat || known.iter().any(|c| (c - p).norm() <= margin) {
                continue;
            }
            let Some(now) = self.follow(started, p, timings)? else {
                continue;
            };
            if centres
                .iter()
                .chain(&self.weak)
                .all(|c| (c - now).norm() > margin)
            {
                if d.score < self.config.score_threshold {
                    self.weak.push(now);
                } else {
                    centres.push(now);
                }
            }
        }
        Ok(())
    }

    /// Follows a ball seen at `p` in frame `from` through the kept frames after it (crops around
    /// the position predicted from the last two finds) and predicts it into the current frame;
    /// `None` when it is lost on the way.
    fn follow(
        &mut self,
        from: u64,
        p: Point2<f64>,
        timings: &mut StageTimings,
    ) -> Result<Option<Point2<f64>>, BallError> {
        let options = self.config.crop_decode_options();
        let side = self.config.crop_size;
        let (mut pos, mut vel) = (p, Vector2::zeros());
        let mut missed = 0u32;
        for k in self.kept.iter().filter(|k| k.frame > from) {
            let predicted = pos + vel;
            let region = Region::around(&k.image, predicted.x, predicted.y, side);
            timings.catch_up_crops += 1;
            let found = self.detector.detect(&k.image, region, &options)?;
            let nearest = found
                .iter()
                .map(|d| Point2::new(d.cx, d.cy))
                .min_by(|a, b| (a - predicted).norm().total_cmp(&(b - predicted).norm()));
            match nearest {
                Some(q) if (q - predicted).norm() <= side as f64 / 2.0 => {
                    vel = (q - pos) / (missed + 1) as f64;
                    pos = q;
                    missed = 0;
                }
                _ => {
                    missed += 1;
                    if missed > 2 {
                        return Ok(None);
                    }
                    pos = predicted;
                }
            }
        }
        Ok(Some(pos + vel))
    }

    /// Keeps this frame for following balls a later whole-frame pass proposes (all placed boxes,
    /// tracked or not: a proposal near one of them is a ball the crops already see), and drops
    /// the frames no pass can need any more.
    pub(super) fn keep_frame(&mut self, frame: u64, image: &Image8, placed: &[PlacedBox]) {
        let max_kept = self.config.max_kept();
        if max_kept == 0 {
            return;
        }
        self.kept.push_back(KeptFrame {
            frame,
            image: image.clone(),
            found: placed
                .iter()
                .map(|b| Point2::new(b.detection.cx, b.detection.cy))
                .collect(),
        });
        // With WhenReady, frames from before the pass in flight are never followed again.
        let before_pass = |k: &KeptFrame, pending: Option<(u64, u64)>| match pending {
            Some((started, _)) => k.frame < started,
            None => true,
        };
        let live = self.config.full_frame_timing == FullFrameTiming::WhenReady;
        while self.kept.len() > max_kept
            || (live
                && self
                    .kept
                    .front()
                    .is_some_and(|k| before_pass(k, self.pending)))
        {
            self.kept.pop_front();
        }
    }
}
