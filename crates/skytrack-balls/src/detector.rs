//! The ONNX ball detector: its contract (`ball.json` next to the model), pre-processing of a
//! BGR image region, and decoding of the stride-4 head (peak picking, box NMS, count limit).

use std::path::{Path, PathBuf};

use ort::session::Session;
use ort::session::builder::GraphOptimizationLevel;
use ort::value::Tensor;
use serde::Deserialize;
use skytrack_image::Image8;

use crate::BallError;

/// What the training script declares about the exported graph (`models/ball.json`).
#[derive(Debug, Clone, Deserialize, PartialEq)]
pub struct ModelContract {
    /// Contract version; must be [`CONTRACT_FORMAT`].
    pub format: String,
    /// Class names the model was trained on (`["ball"]`); not checked.
    pub classes: Vec<String>,
    /// The graph's input tensor.
    pub input: InputContract,
    /// The graph's output head.
    pub output: OutputContract,
}

/// The network's input as the contract declares it.
#[derive(Debug, Clone, Deserialize, PartialEq)]
pub struct InputContract {
    /// Name of the graph's input tensor; must match the graph.
    pub name: String,
    /// Tensor layout; only `NCHW` is supported.
    pub layout: String,
    /// Channel order; only `BGR` is supported.
    pub channel_order: String,
    /// Factor from 8-bit pixel values to the network's input (1/255 for the bundled model).
    pub scale: f32,
    /// Input width and height must be multiples of this (the image is zero-padded up to it);
    /// itself a multiple of the output stride.
    pub multiple: u32,
}

/// The network's output head as the contract declares it.
#[derive(Debug, Clone, Deserialize, PartialEq)]
pub struct OutputContract {
    /// Name of the graph's output tensor; must match the graph.
    pub name: String,
    /// Input pixels per head cell (4 for BallNet); > 0.
    pub stride: u32,
    /// The head's channels in order; must be `score, centre_x_cell, centre_y_cell, width_px,
    /// height_px`.
    pub channels: Vec<String>,
}

/// The only contract version this crate reads (`format` of `ball.json`).
pub const CONTRACT_FORMAT: &str = "skytrack-ball-detector/1";
const CHANNELS: [&str; 5] = [
    "score",
    "centre_x_cell",
    "centre_y_cell",
    "width_px",
    "height_px",
];

impl ModelContract {
    /// Reads a `ball.json` and checks that this crate can run a model that follows it.
    pub fn load(path: &Path) -> Result<Self, BallError> {
        let text = std::fs::read_to_string(path).map_err(|source| BallError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let contract: ModelContract =
            serde_json::from_str(&text).map_err(|e| BallError::Contract {
                path: path.to_path_buf(),
                message: e.to_string(),
            })?;
        let bad = |message: String| BallError::Contract {
            path: path.to_path_buf(),
            message,
        };
        if contract.format != CONTRACT_FORMAT {
            return Err(bad(format!(
                "format {:?}, expected {CONTRACT_FORMAT:?}",
                contract.format
            )));
        }
        if contract.input.layout != "NCHW" || contract.input.channel_order != "BGR" {
            return Err(bad(format!(
                "input layout {} / channel order {}: only NCHW BGR is supported",
                contract.input.layout, contract.input.channel_order
            )));
        }
        if contract.output.channels != CHANNELS {
            return Err(bad(format!(
                "output channels {:?}, expected {CHANNELS:?}",
                contract.output.channels
            )));
        }
        if contract.output.stride == 0
            || contract.input.multiple == 0
            || !contract
                .input
                .multiple
                .is_multiple_of(contract.output.stride)
        {
            return Err(bad(format!(
                "stride {} and input multiple {} must be positive, the multiple a multiple of the stride",
                contract.output.stride, contract.input.multiple
            )));
        }
        Ok(contract)
    }
}

/// `ball.onnx` -> `ball.json`.
pub fn contract_path(model: &Path) -> PathBuf {
    model.with_extension("json")
}

/// One detected ball in image pixels (pixel centres at integers).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// The network's score at the peak, 0..1.
    pub score: f32,
    /// Box centre x, px.
    pub cx: f64,
    /// Box centre y, px.
    pub cy: f64,
    /// Box width, px.
    pub width: f64,
    /// Box height, px.
    pub height: f64,
}

impl Detection {
    /// Intersection over union of the two boxes, 0..1 (0 when both are empty).
    pub fn iou(&self, other: &Detection) -> f64 {
        let ix = ((self.cx + self.width / 2.0).min(other.cx + other.width / 2.0)
            - (self.cx - self.width / 2.0).max(other.cx - other.width / 2.0))
        .max(0.0);
        let iy = ((self.cy + self.height / 2.0).min(other.cy + other.height / 2.0)
            - (self.cy - self.height / 2.0).max(other.cy - other.height / 2.0))
        .max(0.0);
        let inter = ix * iy;
        let union = self.width * self.height + other.width * other.height - inter;
        if union > 0.0 { inter / union } else { 0.0 }
    }
}

/// A rectangle of the source image to run the network on, and the integer factor it is
/// shrunk by first (1 = full resolution).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Region {
    /// Left column in the source image, px.
    pub x: u32,
    /// Top row in the source image, px.
    pub y: u32,
    /// Width in source pixels.
    pub width: u32,
    /// Height in source pixels.
    pub height: u32,
    /// Area-averaging factor applied before the network (0 is taken as 1).
    pub shrink: u32,
}

impl Region {
    /// The whole image, shrunk by `shrink` (at least 1).
    pub fn whole(image: &Image8, shrink: u32) -> Self {
        Region {
            x: 0,
            y: 0,
            width: image.width(),
            height: image.height(),
            shrink: shrink.max(1),
        }
    }

    /// A `side` x `side` square centred on (cx, cy), moved inside the image.
    pub fn around(image: &Image8, cx: f64, cy: f64, side: u32) -> Self {
        let w = side.min(image.width());
        let h = side.min(image.height());
        let place = |c: f64, len: u32, max: u32| -> u32 {
            let start = (c - len as f64 / 2.0).round();
            start.clamp(0.0, (max - len) as f64) as u32
        };
        Region {
            x: place(cx, w, image.width()),
            y: place(cy, h, image.height()),
            width: w,
            height: h,
            shrink: 1,
        }
    }
}

/// Decoding thresholds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DecodeOptions {
    /// Head peaks below this score (0..1) are ignored; default 0.3.
    pub score_threshold: f32,
    /// A box overlapping a more confident kept one by this IoU or more is dropped; default 0.3.
    pub nms_iou: f64,
    /// At most this many boxes are kept, the most confident; default 16.
    pub max_detections: usize,
}

impl Default for DecodeOptions {
    fn default() -> Self {
        Self {
            score_threshold: 0.3,
            nms_iou: 0.3,
            max_detections: 16,
        }
    }
}

/// One ONNX Runtime session of the ball model, with the contract it was checked against and a
/// reused input buffer. [`crate::BallStage`] holds two: the caller's and its worker thread's.
pub struct BallDetector {
    session: Session,
    contract: ModelContract,
    model_path: PathBuf,
    input: Vec<f32>,
}

impl BallDetector {
    /// Loads the model and its contract, and checks the graph's names and ranks against it.
    pub fn load(model: &Path, threads: usize) -> Result<Self, BallError> {
        let (env, _) = crate::onnx_runtime::ensure_runtime()?;
        let contract = ModelContract::load(&contract_path(model))?;
        let ort_err = |e: ort::Error| BallError::Model {
            path: model.to_path_buf(),
            message: e.to_string(),
        };
        if !model.is_file() {
            return Err(BallError::Model {
                path: model.to_path_buf(),
                message: "no such file".into(),
            });
        }
        let session = Session::builder(&env)
            .map_err(ort_err)?
            .with_optimization_level(GraphOptimizationLevel::Level3)
            .map_err(|e| ort_err(e.into()))?
            .with_intra_threads(threads.max(1))
            .map_err(|e| ort_err(e.into()))?
            .commit_from_file(model)
            .map_err(ort_err)?;
        let detector = Self {
            session,
            contract,
            model_path: model.to_path_buf(),
            input: Vec::new(),
        };
        detector.check_graph()?;
        Ok(detector)
    }

    fn check_graph(&self) -> Result<(), BallError> {
        let bad = |message: String| BallError::Model {
            path: self.model_path.clone(),
            message,
        };
        let inputs = self.session.inputs();
        let outputs = self.session.outputs();
        let [input] = inputs else {
            return Err(bad(format!("{} inputs, expected 1", inputs.len())));
        };
        let [output] = outputs else {
            return Err(bad(format!("{} outputs, expected 1", outputs.len())));
        };
        if input.name() != self.contract.input.name || output.name() != self.contract.output.name {
            return Err(bad(format!(
                "graph names {} -> {}, contract says {} -> {}",
                input.name(),
                output.name(),
                self.contract.input.name,
                self.contract.output.name
            )));
        }
        let shape = |o: &ort::value::Outlet| -> Vec<i64> {
            o.dtype()
                .tensor_shape()
                .map(|s| s.to_vec())
                .unwrap_or_default()
        };
        let (ins, outs) = (shape(input), shape(output));
        let channels = self.contract.output.channels.len() as i64;
        // Batch and channels fixed, height and width dynamic (-1).
        if ins != [1, 3, -1, -1] || outs != [1, channels, -1, -1] {
            return Err(bad(format!(
                "graph shapes {ins:?} -> {outs:?}, expected [1, 3, -1, -1] -> [1, {channels}, -1, -1]"
            )));
        }
        Ok(())
    }

    /// The model's contract, as loaded and checked.
    pub fn contract(&self) -> &ModelContract {
        &self.contract
    }

    /// Runs the network on one region and returns detections in source-image pixels.
    pub fn detect(
        &mut self,
        image: &Image8,
        region: Region,
        options: &DecodeOptions,
    ) -> Result<Vec<Detection>, BallError> {
        if image.channels() != 3 {
            return Err(BallError::Input(format!(
                "ball detector needs a 3-channel BGR image, got {} channels",
                image.channels()
            )));
        }
        if region.width == 0
            || region.height == 0
            || region.x + region.width > image.width()
            || region.y + region.height > image.height()
        {
            return Err(BallError::Input(format!(
                "region {region:?} outside the {}x{} image",
                image.width(),
                image.height()
            )));
        }
        let s = region.shrink.max(1);
        let (w, h) = (region.width / s, region.height / s);
        let m = self.contract.input.multiple;
        let (pw, ph) = (w.div_ceil(m) * m, h.div_ceil(m) * m);
        fill_input(
            &mut self.input,
            image,
            region,
            (pw, ph),
            self.contract.input.scale,
        );
        let input = std::mem::take(&mut self.input).into_boxed_slice();
        let stride = self.contract.output.stride;
        let (gh, gw) = (ph / stride, pw / stride);
        // Only peaks whose centre lies in the unpadded part count.
        let valid = ((w as f64) - 0.5, (h as f64) - 0.5);
        let dets = self.run_head(input, pw, ph, |head| {
            decode(head, gw as usize, gh as usize, stride, options, valid)
        })?;
        let sf = s as f64;
        // A shrunk pixel (i, j) covers source pixels s*i .. s*i+s-1: centre at s*i + (s-1)/2.
        Ok(dets
            .into_iter()
            .map(|d| Detection {
                cx: region.x as f64 + d.cx * sf + (sf - 1.0) / 2.0,
                cy: region.y as f64 + d.cy * sf + (sf - 1.0) / 2.0,
                width: d.width * sf,
                height: d.height * sf,
                score: d.score,
            })
            .collect())
    }

    /// Runs the network on a ready `[1, 3, height, width]` input tensor (sides multiples of the
    /// contract's `multiple`) and returns the raw `[1, 5, height/4, width/4]` head, for checking
    /// this runtime against another one on the very same tensor.
    pub fn run_tensor(
        &mut self,
        input: &[f32],
        width: u32,
        height: u32,
    ) -> Result<Vec<f32>, BallError> {
        let m = self.contract.input.multiple;
        if width == 0
            || height == 0
            || !width.is_multiple_of(m)
            || !height.is_multiple_of(m)
            || input.len() != 3 * (width * height) as usize
        {
            return Err(BallError::Input(format!(
                "input tensor of {} values for {width}x{height}: need 3 * width * height values, sides positive multiples of {m}",
                input.len()
            )));
        }
        self.run_head(
            input.to_vec().into_boxed_slice(),
            width,
            height,
            <[f32]>::to_vec,
        )
    }

    /// One session run on a `[1, 3, height, width]` input; `use_head` gets the raw head, checked
    /// to be `[1, channels, height/stride, width/stride]`, without a copy.
    fn run_head<T>(
        &mut self,
        input: Box<[f32]>,
        width: u32,
        height: u32,
        use_head: impl FnOnce(&[f32]) -> T,
    ) -> Result<T, BallError> {
        let tensor = Tensor::from_array(([1usize, 3, height as usize, width as usize], input))
            .map_err(|e| self.model_error(e))?;
        let stride = self.contract.output.stride;
        let channels = self.contract.output.channels.len();
        let (gh, gw) = (height / stride, width / stride);
        let model_path = &self.model_path;
        let output_name = self.contract.output.name.as_str();
        let failed = |message: String| BallError::Model {
            path: model_path.clone(),
            message,
        };
        let outputs = self
            .session
            .run(ort::inputs![self.contract.input.name.as_str() => tensor])
            .map_err(|e| failed(e.to_string()))?;
        let value = outputs
            .get(output_name)
            .ok_or_else(|| failed(format!("no output {output_name}")))?;
        let (shape, data) = value
            .try_extract_tensor::<f32>()
            .map_err(|e| failed(e.to_string()))?;
        if shape.to_vec() != [1, channels as i64, gh as i64, gw as i64]
            || data.len() != channels * (gh * gw) as usize
        {
            return Err(failed(format!(
                "output {output_name} shape {:?} for a {width}x{height} input, expected [1, {channels}, {gh}, {gw}]",
                shape.to_vec()
            )));
        }
        Ok(use_head(data))
    }

    fn model_error(&self, e: ort::Error) -> BallError {
        BallError::Model {
            path: self.model_path.clone(),
            message: e.to_string(),
        }
    }
}

/// BGR bytes -> NCHW f32 scaled, shrunk by area averaging, zero-padded to `padded`.
fn fill_input(buf: &mut Vec<f32>, image: &Image8, region: Region, padded: (u32, u32), scale: f32) {
    let s = region.shrink.max(1) as usize;
    let (w, h) = (region.width as usize / s, region.height as usize / s);
    let (pw, ph) = (padded.0 as usize, padded.1 as usize);
    let plane = pw * ph;
    buf.clear();
    buf.resize(3 * plane, 0.0);
    let norm = scale / (s * s) as f32;
    for y in 0..h {
        for x in 0..w {
            let mut acc = [0u32; 3];
            for dy in 0..s {
                let row = image.row(region.y + (y * s + dy) as u32);
                let start = (region.x as usize + x * s) * 3;
                for px in row[start..start + 3 * s].chunks_exact(3) {
                    acc[0] += px[0] as u32;
                    acc[1] += px[1] as u32;
                    acc[2] += px[2] as u32;
                }
            }
            for c in 0..3 {
                buf[c * plane + y * pw + x] = acc[c] as f32 * norm;
            }
        }
    }
}

/// Head -> detections in the network's input pixels: 3x3 local maxima above the threshold,
/// then box NMS, keeping the most confident first and at most `max_detections`.
pub fn decode(
    head: &[f32],
    gw: usize,
    gh: usize,
    stride: u32,
    options: &DecodeOptions,
    valid: (f64, f64),
) -> Vec<Detection> {
    let plane = gw * gh;
    if head.len() < 5 * plane {
        return Vec::new();
    }
    let score = &head[..plane];
    let st = stride as f64;
    let mut peaks = Vec::new();
    for y in 0..gh {
        for x in 0..gw {
            let v = score[y * gw + x];
            // NaN scores fail this test too.
            if v.is_nan() || v < options.score_threshold {
                continue;
            }
            let mut is_peak = true;
            'n: for dy in -1i64..=1 {
                for dx in -1i64..=1 {
                    let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                    if (dx, dy) == (0, 0) || nx < 0 || ny < 0 || nx >= gw as i64 || ny >= gh as i64
                    {
                        continue;
                    }
                    let n = score[ny as usize * gw + nx as usize];
                    // Ties go to the first in raster order.
                    if n > v || (n == v && (ny, nx) < (y as i64, x as i64)) {
                        is_peak = false;
                        break 'n;
                    }
                }
            }
            if !is_peak {
                continue;
            }
            let i = y * gw + x;
            let d = Detection {
                score: v,
                cx: st * (x as f64 + head[plane + i] as f64),
                cy: st * (y as f64 + head[2 * plane + i] as f64),
                width: head[3 * plane + i] as f64,
                height: head[4 * plane + i] as f64,
            };
            let finite = d.cx.is_finite() && d.cy.is_finite() && d.width > 0.0 && d.height > 0.0;
            if finite && d.cx <= valid.0 && d.cy <= valid.1 {
                peaks.push(d);
            }
        }
    }
    nms(peaks, options.nms_iou, options.max_detections)
}

/// Greedy NMS, most confident first; keeps at most `max` (the most confident ones).
pub fn nms(mut dets: Vec<Detection>, iou: f64, max: usize) -> Vec<Detection> {
    dets.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut kept: Vec<Detection> = Vec::new();
    for d in dets {
        if kept.len() >= max {
            break;
        }
        if kept.iter().all(|k| k.iou(&d) < iou) {
            kept.push(d);
        }
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::*;

    fn det(score: f32, cx: f64) -> Detection {
        Detection {
            score,
            cx,
            cy: 10.0,
            width: 10.0,
            height: 10.0,
        }
    }

    #[test]
    fn nms_keeps_the_most_confident() {
        let dets = vec![
            det(0.4, 0.0),
            det(0.9, 50.0),
            det(0.8, 52.0),
            det(0.7, 100.0),
        ];
        let kept = nms(dets, 0.3, 2);
        assert_eq!(kept.len(), 2);
        assert_eq!(kept[0].score, 0.9);
        // 0.8 overlaps 0.9 and is suppressed; of the rest, 0.7 beats 0.4.
        assert_eq!(kept[1].score, 0.7);
    }

    #[test]
    fn decode_finds_peak_and_offsets() {
        let (gw, gh) = (8, 6);
        let plane = gw * gh;
        let mut head = vec![0f32; 5 * plane];
        let i = 3 * gw + 5;
        head[i] = 0.9;
        head[i + 1] = 0.5; // neighbour, not a peak
        head[plane + i] = 0.25;
        head[2 * plane + i] = 0.75;
        head[3 * plane + i] = 20.0;
        head[4 * plane + i] = 18.0;
        let d = decode(&head, gw, gh, 4, &DecodeOptions::default(), (1e9, 1e9));
        assert_eq!(d.len(), 1);
        assert_eq!((d[0].cx, d[0].cy), (4.0 * 5.25, 4.0 * 3.75));
        assert_eq!((d[0].width, d[0].height), (20.0, 18.0));
        // A peak in the padding is dropped.
        let d = decode(&head, gw, gh, 4, &DecodeOptions::default(), (10.0, 1e9));
        assert!(d.is_empty());
    }

    #[test]
    fn shrink_averages_and_pads() {
        let data: Vec<u8> = (0..4 * 2 * 3).map(|i| (i * 10) as u8).collect();
        let img = Image8::from_vec(4, 2, 3, data).unwrap();
        let mut buf = Vec::new();
        let region = Region {
            x: 0,
            y: 0,
            width: 4,
            height: 2,
            shrink: 2,
        };
        fill_input(&mut buf, &img, region, (4, 4), 1.0);
        // Blue of output (0, 0): pixels (0,0),(1,0),(0,1),(1,1) -> bytes 0, 30, 120, 150.
        assert_eq!(buf[0], (0.0 + 30.0 + 120.0 + 150.0) / 4.0);
        assert_eq!(buf[2], 0.0, "padding is zero");
        assert_eq!(buf.len(), 3 * 16);
    }

    #[test]
    fn region_around_stays_inside() {
        let img = Image8::filled(100, 80, 3, 0).unwrap();
        let r = Region::around(&img, 95.0, -10.0, 64);
        assert_eq!((r.x, r.y, r.width, r.height), (36, 0, 64, 64));
        let r = Region::around(&img, 50.0, 40.0, 200);
        assert_eq!((r.x, r.y, r.width, r.height), (0, 0, 100, 80));
    }
}
