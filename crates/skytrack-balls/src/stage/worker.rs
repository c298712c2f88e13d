//! The whole-frame pass's thread: it owns a second ONNX Runtime session, so a pass, which takes
//! many frame periods, never holds up the caller's per-frame crops.

use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::Instant;

use skytrack_image::Image8;

use crate::BallError;
use crate::detector::{BallDetector, DecodeOptions, Detection, Region};

struct FullFrameJob {
    frame: u64,
    image: Image8,
}

/// One finished pass: the frame it searched, its boxes (or its error) and its time on the worker.
pub(super) struct FullFrameResult {
    pub(super) frame: u64,
    pub(super) detections: Result<Vec<Detection>, BallError>,
    pub(super) ms: f64,
}

/// The whole-frame pass's thread with its own ONNX Runtime session.
pub(super) struct FullFrameWorker {
    jobs: Option<mpsc::Sender<FullFrameJob>>,
    results: mpsc::Receiver<FullFrameResult>,
    handle: Option<JoinHandle<()>>,
}

impl FullFrameWorker {
    pub(super) fn start(
        mut detector: BallDetector,
        shrink: u32,
        options: DecodeOptions,
        background: bool,
    ) -> Result<Self, BallError> {
        let (jobs, job_rx) = mpsc::channel::<FullFrameJob>();
        let (result_tx, results) = mpsc::channel();
        let handle = std::thread::Builder::new()
            .name("balls-full".into())
            .spawn(move || {
                for (k, job) in job_rx.into_iter().enumerate() {
                    // The first pass is waited for (frame 0): it runs at normal priority, or a
                    // busy machine would stall the first frame for seconds.
                    if background && k == 1 {
                        skytrack_priority::lower_this_threads_priority("whole-frame thread");
                    }
                    let t = Instant::now();
                    let region = Region::whole(&job.image, shrink);
                    let detections = detector.detect(&job.image, region, &options);
                    let result = FullFrameResult {
                        frame: job.frame,
                        detections,
                        ms: t.elapsed().as_secs_f64() * 1e3,
                    };
                    if result_tx.send(result).is_err() {
                        break;
                    }
                }
            })
            .map_err(|e| BallError::Runtime(format!("cannot start the whole-frame thread: {e}")))?;
        Ok(Self {
            jobs: Some(jobs),
            results,
            handle: Some(handle),
        })
    }

    pub(super) fn submit(&self, frame: u64, image: &Image8) -> Result<(), BallError> {
        self.jobs
            .as_ref()
            .and_then(|j| {
                j.send(FullFrameJob {
                    frame,
                    image: image.clone(),
                })
                .ok()
            })
            .ok_or_else(|| BallError::Runtime("the whole-frame thread has stopped".into()))
    }

    /// The pass in flight if it is done.
    pub(super) fn poll(&self) -> Result<Option<FullFrameResult>, BallError> {
        match self.results.try_recv() {
            Ok(r) => Ok(Some(r)),
            Err(mpsc::TryRecvError::Empty) => Ok(None),
            Err(mpsc::TryRecvError::Disconnected) => Err(BallError::Runtime(
                "the whole-frame thread has stopped".into(),
            )),
        }
    }

    /// Blocks until the pass started at `frame` is done.
    pub(super) fn wait(&self, frame: u64) -> Result<FullFrameResult, BallError> {
        let result = self
            .results
            .recv()
            .map_err(|_| BallError::Runtime("the whole-frame thread has stopped".into()))?;
        if result.frame != frame {
            return Err(BallError::Runtime(format!(
                "whole-frame pass of frame {} arrived when frame {frame} was due",
                result.frame
            )));
        }
        Ok(result)
    }
}

impl Drop for FullFrameWorker {
    fn drop(&mut self) {
        // Closing the job channel ends the thread's loop.
        self.jobs = None;
        if let Some(h) = self.handle.take()
            && h.join().is_err()
        {
            tracing::error!("the whole-frame thread panicked");
        }
    }
}
