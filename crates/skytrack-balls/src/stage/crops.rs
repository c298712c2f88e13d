//! The per-frame crops: full-resolution regions around every place a ball is expected (tracks,
//! proposals, lost balls), and a second crop for a box its crop cut.

use nalgebra::Point2;
use skytrack_image::Image8;

use super::BallStage;
use crate::BallError;
use crate::detector::{DecodeOptions, Detection, Region};

/// How far (px) a box must stay inside a crop's edge to count as whole in it.
const EDGE: f64 = 2.0;

impl BallStage {
    /// The centres this frame's crops search: `centres` (tracks and proposals, whose boxes get
    /// the tracks' lower threshold), then the weak proposals and the lost balls (crops only).
    pub(super) fn searched_centres(
        &mut self,
        frame: u64,
        centres: &[Point2<f64>],
    ) -> Vec<Point2<f64>> {
        // Weak proposals get crops, not the tracks' lower threshold.
        let weak = std::mem::take(&mut self.weak);
        // Lost balls get crops too, on the same terms as weak proposals.
        let lost = self.lost_centres(frame);
        centres.iter().chain(&weak).chain(&lost).copied().collect()
    }

    /// Full-resolution crops around `centres`. A box cut by its crop's edge (not the image's) is
    /// left to a crop that holds it whole; when no crop does (a fast ball far from where its
    /// track predicted it), a second crop is centred on it. Returns the boxes and the number of
    /// crops run.
    pub(super) fn search_crops(
        &mut self,
        image: &Image8,
        centres: &[Point2<f64>],
        options: &DecodeOptions,
    ) -> Result<(Vec<Detection>, usize), BallError> {
        let side = self.config.crop_size;
        let mut regions: Vec<Region> = Vec::new();
        for c in centres {
            add_crop(&mut regions, image, c, side);
        }
        let mut detections = Vec::new();
        let mut cut = Vec::new();
        for region in &regions {
            for d in self.detector.detect(image, *region, options)? {
                if holds(image, region, &d) {
                    detections.push(d);
                } else {
                    cut.push(d);
                }
            }
        }
        let extra = second_crops(image, &regions, &cut, self.config.max_balls, side);
        for region in &extra {
            for d in self.detector.detect(image, *region, options)? {
                if holds(image, region, &d) {
                    detections.push(d);
                }
            }
        }
        Ok((detections, regions.len() + extra.len()))
    }
}

/// Adds a `side` crop around `c`, unless `c` is well inside an existing crop (a ball there
/// needs no second one).
fn add_crop(regions: &mut Vec<Region>, image: &Image8, c: &Point2<f64>, side: u32) {
    let inner = side as f64 / 4.0;
    let covered = regions.iter().any(|q| {
        c.x >= q.x as f64 + inner
            && c.y >= q.y as f64 + inner
            && c.x <= (q.x + q.width) as f64 - inner
            && c.y <= (q.y + q.height) as f64 - inner
    });
    if !covered {
        regions.push(Region::around(image, c.x, c.y, side));
    }
}

/// Whether `region` holds the box whole: at least [`EDGE`] px inside each of its sides that is
/// not the image's own edge.
fn holds(image: &Image8, region: &Region, d: &Detection) -> bool {
    let (w, h) = (image.width(), image.height());
    let inside = |lo: u32, len: u32, c: f64, half: f64, max: u32| {
        (lo == 0 || c - half >= lo as f64 - 0.5 + EDGE)
            && (lo + len == max || c + half <= (lo + len) as f64 - 0.5 - EDGE)
    };
    inside(region.x, region.width, d.cx, d.width / 2.0, w)
        && inside(region.y, region.height, d.cy, d.height / 2.0, h)
}

/// Crops centred on the cut boxes (at most `max_balls` of them) that no crop, first or second,
/// holds whole.
fn second_crops(
    image: &Image8,
    regions: &[Region],
    cut: &[Detection],
    max_balls: usize,
    side: u32,
) -> Vec<Region> {
    let mut extra: Vec<Region> = Vec::new();
    for d in cut.iter().take(max_balls) {
        let whole = regions.iter().chain(&extra).any(|q| {
            let half = (d.width.max(d.height) / 2.0).max(1.0);
            d.cx - half >= q.x as f64 + EDGE
                && d.cy - half >= q.y as f64 + EDGE
                && d.cx + half <= (q.x + q.width) as f64 - 1.0 - EDGE
                && d.cy + half <= (q.y + q.height) as f64 - 1.0 - EDGE
        });
        if !whole {
            extra.push(Region::around(image, d.cx, d.cy, side));
        }
    }
    extra
}
