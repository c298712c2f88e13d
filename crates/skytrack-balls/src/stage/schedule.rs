//! The schedule of whole-frame passes: when a pass starts on the worker thread and in which
//! frame its proposals are used, as [`FullFrameTiming`] says (fixed lag in replay, when ready
//! live).

use std::time::Instant;

use nalgebra::Point2;
use skytrack_image::Image8;

use super::{BallStage, FullFrameTiming, StageTimings};
use crate::BallError;

impl BallStage {
    /// Starts this frame's whole-frame pass when one is due, and adds to `centres` the new balls
    /// of the pass whose proposals this frame uses.
    pub(super) fn run_full_frame_schedule(
        &mut self,
        frame: u64,
        image: &Image8,
        centres: &mut Vec<Point2<f64>>,
        timings: &mut StageTimings,
    ) -> Result<(), BallError> {
        match self.config.full_frame_timing {
            FullFrameTiming::WhenReady => self.schedule_when_ready(frame, image, centres, timings),
            FullFrameTiming::FixedLag => {
                self.use_due_pass(frame, centres, timings)?;
                self.start_fixed_lag_pass(frame, image, centres, timings)
            }
        }
    }

    /// Live: a finished pass is used at once; a new one starts when none is in flight and an
    /// interval has passed since the last. Only the first frame waits (for its own pass).
    fn schedule_when_ready(
        &mut self,
        frame: u64,
        image: &Image8,
        centres: &mut Vec<Point2<f64>>,
        timings: &mut StageTimings,
    ) -> Result<(), BallError> {
        if self.pending.is_some()
            && let Some(result) = self.worker.poll()?
        {
            self.pending = None;
            self.use_full_frame(result, centres, timings)?;
        }
        let due = self
            .last_submitted
            .is_none_or(|f| frame - f >= self.config.interval());
        if due && self.pending.is_none() {
            self.worker.submit(frame, image)?;
            self.last_submitted = Some(frame);
            if frame == 0 {
                self.consume_full_frame(frame, centres, timings)?;
            } else {
                self.pending = Some((frame, frame));
            }
        }
        Ok(())
    }

    /// Replay: the pass in flight is used in exactly the frame it is due at, waited for if
    /// needed.
    fn use_due_pass(
        &mut self,
        frame: u64,
        centres: &mut Vec<Point2<f64>>,
        timings: &mut StageTimings,
    ) -> Result<(), BallError> {
        if let Some((started, due)) = self.pending
            && due == frame
        {
            self.pending = None;
            self.consume_full_frame(started, centres, timings)?;
        }
        Ok(())
    }

    /// Replay: every interval a pass starts, due `lag` frames later (at once on the first frame,
    /// which has nothing else to go on, and with a lag of 0).
    fn start_fixed_lag_pass(
        &mut self,
        frame: u64,
        image: &Image8,
        centres: &mut Vec<Point2<f64>>,
        timings: &mut StageTimings,
    ) -> Result<(), BallError> {
        if frame.is_multiple_of(self.config.interval()) && self.pending.is_none() {
            self.worker.submit(frame, image)?;
            // The first frame has nothing else to go on.
            let lag = if frame == 0 { 0 } else { self.config.lag() };
            if lag == 0 {
                self.consume_full_frame(frame, centres, timings)?;
            } else {
                self.pending = Some((frame, frame + lag));
            }
        }
        Ok(())
    }

    /// Waits for the pass started at `started` and turns its detections into crop centres for
    /// the current frame: balls already found in that frame are left to their tracks, new ones
    /// are followed through the kept frames since then.
    fn consume_full_frame(
        &mut self,
        started: u64,
        centres: &mut Vec<Point2<f64>>,
        timings: &mut StageTimings,
    ) -> Result<(), BallError> {
        let t = Instant::now();
        let result = self.worker.wait(started)?;
        timings.full_frame_wait_ms += t.elapsed().as_secs_f64() * 1e3;
        self.use_full_frame(result, centres, timings)
    }
}
