//! Conversions from and to sensor_msgs/CameraInfo and ROS camera_calibration YAML files.

use std::path::Path;

use nalgebra::{Matrix3, Matrix3x4};
use serde::Deserialize;
use skytrack_msgs::sensor_msgs::{CameraInfo, RegionOfInterest};
use skytrack_msgs::std_msgs::Header;

use crate::{CameraError, CameraModel, Distortion};

/// Field names of one source format, so errors name the field the user actually wrote.
struct Names {
    width: &'static str,
    height: &'static str,
    k: &'static str,
    model: &'static str,
    d: &'static str,
    r: &'static str,
    p: &'static str,
}

const INFO_NAMES: Names = Names {
    width: "width",
    height: "height",
    k: "k",
    model: "distortion_model",
    d: "d",
    r: "r",
    p: "p",
};
const YAML_NAMES: Names = Names {
    width: "image_width",
    height: "image_height",
    k: "camera_matrix",
    model: "distortion_model",
    d: "distortion_coefficients",
    r: "rectification_matrix",
    p: "projection_matrix",
};

/// Everything a calibration says, before validation.
struct RawCalibration<'a> {
    width: u32,
    height: u32,
    k: [f64; 9],
    model: &'a str,
    d: &'a [f64],
    r: [f64; 9],
    p: [f64; 12],
    binning_x: u32,
    binning_y: u32,
    roi: RegionOfInterest,
}

fn invalid(origin: &str, field: &str, reason: impl Into<String>) -> CameraError {
    CameraError::InvalidField {
        origin: origin.to_owned(),
        field: field.to_owned(),
        reason: reason.into(),
    }
}

fn build(
    raw: &RawCalibration<'_>,
    origin: &str,
    names: &Names,
) -> Result<CameraModel, CameraError> {
    check_size_and_finite(raw, origin, names)?;
    let k = intrinsics_from(raw, origin, names)?;
    let distortion = distortion_from(raw.model, raw.d, origin, names)?;
    let r = rectification_from(raw, origin, names)?;
    let p = projection_from(raw, &k, origin, names)?;
    let mut geometry = ImageGeometry {
        width: raw.width,
        height: raw.height,
        k,
        p,
    };
    geometry.crop_to_roi(raw.roi, origin)?;
    geometry.bin(raw.binning_x, raw.binning_y, origin)?;
    let ImageGeometry {
        width,
        height,
        k,
        p,
    } = geometry;
    Ok(CameraModel::with_rectification(
        width, height, k, distortion, r, p,
    ))
}

/// A zero size or a NaN anywhere would only surface later as a meaningless projection.
fn check_size_and_finite(
    raw: &RawCalibration<'_>,
    origin: &str,
    names: &Names,
) -> Result<(), CameraError> {
    if raw.width == 0 {
        return Err(invalid(origin, names.width, "must be positive, got 0"));
    }
    if raw.height == 0 {
        return Err(invalid(origin, names.height, "must be positive, got 0"));
    }
    for (field, values) in [
        (names.k, &raw.k[..]),
        (names.d, raw.d),
        (names.r, &raw.r[..]),
        (names.p, &raw.p[..]),
    ] {
        if let Some(bad) = values.iter().find(|v| !v.is_finite()) {
            return Err(invalid(
                origin,
                field,
                format!("holds a non-finite value {bad}"),
            ));
        }
    }
    Ok(())
}

/// K, refused unless it is a calibrated upper-triangular camera matrix (an all-zero K is what an
/// uncalibrated driver publishes).
fn intrinsics_from(
    raw: &RawCalibration<'_>,
    origin: &str,
    names: &Names,
) -> Result<Matrix3<f64>, CameraError> {
    if raw.k.iter().all(|v| *v == 0.0) {
        return Err(invalid(
            origin,
            names.k,
            "is all zero: the camera is not calibrated",
        ));
    }
    let k = Matrix3::from_row_slice(&raw.k);
    if !(k[(0, 0)] > 0.0 && k[(1, 1)] > 0.0) {
        return Err(invalid(
            origin,
            names.k,
            format!(
                "focal lengths must be positive, got fx {} fy {}",
                k[(0, 0)],
                k[(1, 1)]
            ),
        ));
    }
    if k[(1, 0)] != 0.0 || k[(2, 0)] != 0.0 || k[(2, 1)] != 0.0 || k[(2, 2)] != 1.0 {
        return Err(invalid(
            origin,
            names.k,
            format!("must be [fx s cx; 0 fy cy; 0 0 1], got {:?}", raw.k),
        ));
    }
    Ok(k)
}

/// R, the identity when left unset; anything else must be a rotation.
fn rectification_from(
    raw: &RawCalibration<'_>,
    origin: &str,
    names: &Names,
) -> Result<Matrix3<f64>, CameraError> {
    if raw.r.iter().all(|v| *v == 0.0) {
        // some drivers leave R unset; for a single camera it is the identity
        tracing::warn!("{origin}: {} is all zero; taking the identity", names.r);
        return Ok(Matrix3::identity());
    }
    let r = Matrix3::from_row_slice(&raw.r);
    let orthogonality = (r * r.transpose() - Matrix3::identity()).abs().max();
    if orthogonality > 1e-6 || (r.determinant() - 1.0).abs() > 1e-6 {
        return Err(invalid(
            origin,
            names.r,
            format!("is not a rotation matrix: {:?}", raw.r),
        ));
    }
    Ok(r)
}

/// P, or `[K | 0]` when left unset.
fn projection_from(
    raw: &RawCalibration<'_>,
    k: &Matrix3<f64>,
    origin: &str,
    names: &Names,
) -> Result<Matrix3x4<f64>, CameraError> {
    if raw.p.iter().all(|v| *v == 0.0) {
        let mut p = Matrix3x4::zeros();
        p.fixed_view_mut::<3, 3>(0, 0).copy_from(k);
        return Ok(p);
    }
    let p = Matrix3x4::from_row_slice(&raw.p);
    if !(p[(0, 0)] > 0.0 && p[(1, 1)] > 0.0)
        || p[(2, 0)] != 0.0
        || p[(2, 1)] != 0.0
        || p[(2, 2)] != 1.0
    {
        return Err(invalid(
            origin,
            names.p,
            format!(
                "must be [fx' s cx' Tx; 0 fy' cy' Ty; 0 0 1 0] with positive focal lengths, got {:?}",
                raw.p
            ),
        ));
    }
    Ok(p)
}

/// The image size with K and P: region of interest and binning change them together.
struct ImageGeometry {
    width: u32,
    height: u32,
    k: Matrix3<f64>,
    p: Matrix3x4<f64>,
}

impl ImageGeometry {
    /// Crops to the region of interest, in full-resolution (unbinned) pixels; all zero means the
    /// full image.
    fn crop_to_roi(&mut self, roi: RegionOfInterest, origin: &str) -> Result<(), CameraError> {
        let roi_set = roi.x_offset != 0 || roi.y_offset != 0 || roi.width != 0 || roi.height != 0;
        if !roi_set {
            return Ok(());
        }
        if roi.width == 0 || roi.height == 0 {
            return Err(invalid(
                origin,
                "roi",
                format!(
                    "width and height must both be set, got {}x{}",
                    roi.width, roi.height
                ),
            ));
        }
        let (width, height) = (self.width, self.height);
        let x_end = u64::from(roi.x_offset) + u64::from(roi.width);
        let y_end = u64::from(roi.y_offset) + u64::from(roi.height);
        if x_end > u64::from(width) || y_end > u64::from(height) {
            return Err(invalid(
                origin,
                "roi",
                format!(
                    "{}x{} at ({}, {}) exceeds the {width}x{height} image",
                    roi.width, roi.height, roi.x_offset, roi.y_offset
                ),
            ));
        }
        for m in [&mut self.k as &mut dyn ShiftPrincipalPoint, &mut self.p] {
            m.shift(f64::from(roi.x_offset), f64::from(roi.y_offset));
        }
        self.width = roi.width;
        self.height = roi.height;
        Ok(())
    }

    /// Bins: binned pixel j averages raw pixels b*j .. b*j+b-1, so its centre is at raw
    /// b*j + (b-1)/2. (image_geometry leaves out the (b-1)/2, a quarter pixel off at 2x2.)
    fn bin(&mut self, binning_x: u32, binning_y: u32, origin: &str) -> Result<(), CameraError> {
        let (width, height) = (self.width, self.height);
        let bx = binning_x.max(1);
        let by = binning_y.max(1);
        if bx > width {
            return Err(invalid(
                origin,
                "binning_x",
                format!("{bx} exceeds the image width {width}"),
            ));
        }
        if by > height {
            return Err(invalid(
                origin,
                "binning_y",
                format!("{by} exceeds the image height {height}"),
            ));
        }
        if bx > 1 || by > 1 {
            let (bxf, byf) = (f64::from(bx), f64::from(by));
            for m in [&mut self.k as &mut dyn ShiftPrincipalPoint, &mut self.p] {
                m.shift((bxf - 1.0) / 2.0, (byf - 1.0) / 2.0);
                m.scale(1.0 / bxf, 1.0 / byf);
            }
            self.width /= bx;
            self.height /= by;
        }
        Ok(())
    }
}

/// K and P change the same way under ROI and binning.
trait ShiftPrincipalPoint {
    fn shift(&mut self, dx: f64, dy: f64);
    fn scale(&mut self, sx: f64, sy: f64);
}

impl ShiftPrincipalPoint for Matrix3<f64> {
    fn shift(&mut self, dx: f64, dy: f64) {
        self[(0, 2)] -= dx;
        self[(1, 2)] -= dy;
    }
    fn scale(&mut self, sx: f64, sy: f64) {
        for c in 0..3 {
            self[(0, c)] *= sx;
            self[(1, c)] *= sy;
        }
    }
}

impl ShiftPrincipalPoint for Matrix3x4<f64> {
    fn shift(&mut self, dx: f64, dy: f64) {
        // P = K' [R | t]: shifting the principal point adds -d * (third row) to the first rows
        for c in 0..4 {
            self[(0, c)] -= dx * self[(2, c)];
            self[(1, c)] -= dy * self[(2, c)];
        }
    }
    fn scale(&mut self, sx: f64, sy: f64) {
        for c in 0..4 {
            self[(0, c)] *= sx;
            self[(1, c)] *= sy;
        }
    }
}

fn distortion_from(
    model: &str,
    d: &[f64],
    origin: &str,
    names: &Names,
) -> Result<Distortion, CameraError> {
    let count = |expected: &str| {
        invalid(
            origin,
            names.d,
            format!("{model} needs {expected} coefficients, got {}", d.len()),
        )
    };
    let distortion = match model {
        "plumb_bob" => match *d {
            [] => Distortion::None,
            [k1, k2, p1, p2] => Distortion::PlumbBob([k1, k2, p1, p2, 0.0]),
            [k1, k2, p1, p2, k3] => Distortion::PlumbBob([k1, k2, p1, p2, k3]),
            _ => return Err(count("4 or 5")),
        },
        "rational_polynomial" => match *d {
            [k1, k2, p1, p2, k3, k4, k5, k6] => {
                Distortion::RationalPolynomial([k1, k2, p1, p2, k3, k4, k5, k6])
            }
            _ => return Err(count("8")),
        },
        "equidistant" | "fisheye" => match *d {
            [k1, k2, k3, k4] => Distortion::Equidistant([k1, k2, k3, k4]),
            _ => return Err(count("4")),
        },
        "" | "none" if d.iter().all(|c| *c == 0.0) => Distortion::None,
        other => {
            return Err(invalid(
                origin,
                names.model,
                format!(
                    "unsupported distortion model {other:?} (expected plumb_bob, rational_polynomial or equidistant)"
                ),
            ));
        }
    };
    // all-zero polynomial coefficients are the ideal pinhole (not so for equidistant)
    Ok(
        if distortion.is_distorted() || matches!(distortion, Distortion::Equidistant(_)) {
            distortion
        } else {
            Distortion::None
        },
    )
}

impl CameraModel {
    /// The model of the images a CameraInfo describes, with binning and ROI applied to K and P
    /// (so pixels of the binned / cropped image map directly). Errors name the offending field.
    pub fn from_camera_info(info: &CameraInfo) -> Result<Self, CameraError> {
        let raw = RawCalibration {
            width: info.width,
            height: info.height,
            k: info.k,
            model: &info.distortion_model,
            d: &info.d,
            r: info.r,
            p: info.p,
            binning_x: info.binning_x,
            binning_y: info.binning_y,
            roi: info.roi,
        };
        build(&raw, "CameraInfo", &INFO_NAMES)
    }

    /// A CameraInfo describing this model exactly (no binning, full-image ROI).
    pub fn to_camera_info(&self, header: Header) -> CameraInfo {
        let mut k = [0.0; 9];
        let mut r = [0.0; 9];
        let mut p = [0.0; 12];
        for row in 0..3 {
            for col in 0..3 {
                k[row * 3 + col] = self.k()[(row, col)];
                r[row * 3 + col] = self.r()[(row, col)];
            }
            for col in 0..4 {
                p[row * 4 + col] = self.p()[(row, col)];
            }
        }
        CameraInfo {
            header,
            height: self.height(),
            width: self.width(),
            distortion_model: self.distortion().ros_name().to_owned(),
            d: self.distortion().coefficients(),
            k,
            r,
            p,
            binning_x: 0,
            binning_y: 0,
            roi: RegionOfInterest::default(),
        }
    }

    /// Parses a ROS camera_calibration YAML file's text; `origin` (the file name) prefixes
    /// every error. Unknown keys are an error, so a misspelt key does not go unnoticed.
    pub fn from_calibration_yaml(text: &str, origin: &str) -> Result<Self, CameraError> {
        let file: CalibrationYaml = serde_yaml::from_str(text).map_err(|e| CameraError::Yaml {
            origin: origin.to_owned(),
            message: e.to_string(),
        })?;
        let k = file.camera_matrix.fixed::<9>(origin, YAML_NAMES.k, 3, 3)?;
        let d = match &file.distortion_coefficients {
            Some(m) => m.vector(origin, YAML_NAMES.d)?,
            None => Vec::new(),
        };
        let r = match &file.rectification_matrix {
            Some(m) => m.fixed::<9>(origin, YAML_NAMES.r, 3, 3)?,
            None => [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        };
        let p = match &file.projection_matrix {
            Some(m) => m.fixed::<12>(origin, YAML_NAMES.p, 3, 4)?,
            None => [0.0; 12],
        };
        let model =
            file.distortion_model
                .as_deref()
                .unwrap_or(if d.is_empty() { "" } else { "plumb_bob" });
        let raw = RawCalibration {
            width: file.image_width,
            height: file.image_height,
            k,
            model,
            d: &d,
            r,
            p,
            binning_x: 0,
            binning_y: 0,
            roi: RegionOfInterest::default(),
        };
        build(&raw, origin, &YAML_NAMES)
    }

    /// Reads and parses a ROS camera_calibration YAML file.
    pub fn load_calibration_file(path: &Path) -> Result<Self, CameraError> {
        let text = std::fs::read_to_string(path).map_err(|source| CameraError::Io {
            path: path.to_owned(),
            source,
        })?;
        Self::from_calibration_yaml(&text, &path.display().to_string())
    }

    /// The model as a ROS camera_calibration YAML file (the layout `camera_calibration_parsers`
    /// writes); numbers are printed so they parse back bit for bit.
    pub fn to_calibration_yaml(&self, camera_name: &str) -> String {
        let row_major = |m: &dyn Fn(usize, usize) -> f64, rows: usize, cols: usize| {
            let mut v = Vec::with_capacity(rows * cols);
            for r in 0..rows {
                for c in 0..cols {
                    v.push(format!("{:?}", m(r, c)));
                }
            }
            v.join(", ")
        };
        let d = self.distortion().coefficients();
        let d_text: Vec<String> = d.iter().map(|c| format!("{c:?}")).collect();
        format!(
            "image_width: {}\nimage_height: {}\ncamera_name: {}\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [{}]\n\
             distortion_model: {}\ndistortion_coefficients:\n  rows: 1\n  cols: {}\n  data: [{}]\n\
             rectification_matrix:\n  rows: 3\n  cols: 3\n  data: [{}]\nprojection_matrix:\n  rows: 3\n  cols: 4\n  data: [{}]\n",
            self.width(),
            self.height(),
            yaml_string(camera_name),
            row_major(&|r, c| self.k()[(r, c)], 3, 3),
            self.distortion().ros_name(),
            d.len(),
            d_text.join(", "),
            row_major(&|r, c| self.r()[(r, c)], 3, 3),
            row_major(&|r, c| self.p()[(r, c)], 3, 4),
        )
    }
}

/// A YAML scalar for an arbitrary name: plain when safe, double-quoted otherwise.
fn yaml_string(s: &str) -> String {
    let plain = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '/');
    if plain
        && s.parse::<f64>().is_err()
        && !matches!(s, "true" | "false" | "null" | "yes" | "no" | "on" | "off")
    {
        s.to_owned()
    } else {
        format!("{s:?}")
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CalibrationYaml {
    image_width: u32,
    image_height: u32,
    #[serde(default)]
    #[allow(dead_code)]
    camera_name: Option<String>,
    camera_matrix: YamlMatrix,
    #[serde(default)]
    distortion_model: Option<String>,
    #[serde(default)]
    distortion_coefficients: Option<YamlMatrix>,
    #[serde(default)]
    rectification_matrix: Option<YamlMatrix>,
    #[serde(default)]
    projection_matrix: Option<YamlMatrix>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct YamlMatrix {
    rows: usize,
    cols: usize,
    data: Vec<f64>,
}

impl YamlMatrix {
    fn vector(&self, origin: &str, field: &str) -> Result<Vec<f64>, CameraError> {
        if self.rows * self.cols != self.data.len() {
            return Err(invalid(
                origin,
                field,
                format!(
                    "rows x cols is {}x{} but data holds {} values",
                    self.rows,
                    self.cols,
                    self.data.len()
                ),
            ));
        }
        Ok(self.data.clone())
    }

    fn fixed<const N: usize>(
        &self,
        origin: &str,
        field: &str,
        rows: usize,
        cols: usize,
    ) -> Result<[f64; N], CameraError> {
        if self.rows != rows || self.cols != cols {
            return Err(invalid(
                origin,
                field,
                format!("must be {rows}x{cols}, got {}x{}", self.rows, self.cols),
            ));
        }
        let v = self.vector(origin, field)?;
        v.try_into().map_err(|v: Vec<f64>| {
            invalid(
                origin,
                field,
                format!("must hold {N} values, got {}", v.len()),
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point2, Vector3};

    const THESIS_YAML: &str = "image_width: 2048
image_height: 1536
camera_name: ceiling
camera_matrix:
  rows: 3
  cols: 3
  data: [1160.57, 0, 1053.60, 0, 1161.45, 754.44, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.255462, 0.051890, 0.001081, 0.002213, 0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [900.1, 0, 1040.2, 0, 0, 950.3, 760.4, 0, 0, 0, 1, 0]
";

    fn info() -> CameraInfo {
        CameraInfo {
            header: Header::default(),
            height: 1536,
            width: 2048,
            distortion_model: "rational_polynomial".into(),
            d: vec![1.8, 0.55, 0.0008, -0.0011, 0.012, 2.05, 1.05, 0.09],
            k: [1160.57, 0.0, 1053.60, 0.0, 1161.45, 754.44, 0.0, 0.0, 1.0],
            r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            p: [
                1100.0, 0.0, 1020.0, 0.0, 0.0, 1100.0, 760.0, 0.0, 0.0, 0.0, 1.0, 0.0,
            ],
            ..Default::default()
        }
    }

    #[test]
    fn yaml_parses_and_round_trips() {
        let model = CameraModel::from_calibration_yaml(THESIS_YAML, "ceiling.yaml").expect("valid");
        assert_eq!(model.width(), 2048);
        assert_eq!(
            model.distortion(),
            &Distortion::PlumbBob([-0.255462, 0.051890, 0.001081, 0.002213, 0.0])
        );
        assert_eq!(model.p()[(1, 2)], 760.4);
        let text = model.to_calibration_yaml("ceiling");
        let back =
            CameraModel::from_calibration_yaml(&text, "written.yaml").expect("own output parses");
        assert_eq!(back, model);
        let fisheye = CameraModel::new(
            1280,
            960,
            *model.k(),
            Distortion::Equidistant([-0.013, 0.021, -0.012, 0.003]),
        );
        let back = CameraModel::from_calibration_yaml(
            &fisheye.to_calibration_yaml("a name: with colon"),
            "f.yaml",
        )
        .expect("parses");
        assert_eq!(back, fisheye);
    }

    #[test]
    fn camera_info_round_trips() {
        let model = CameraModel::from_camera_info(&info()).expect("valid");
        let header = Header {
            frame_id: "ceiling_camera_optical".into(),
            ..Default::default()
        };
        let out = model.to_camera_info(header.clone());
        assert_eq!(out.header, header);
        assert_eq!(
            CameraModel::from_camera_info(&out).expect("own output"),
            model
        );
        let none = CameraModel::new(640, 480, *model.k(), Distortion::None);
        assert_eq!(
            CameraModel::from_camera_info(&none.to_camera_info(Header::default())).expect("valid"),
            none
        );
        // and through CDR
        let bytes = skytrack_msgs::encode(&out).expect("encodes");
        let decoded: CameraInfo = skytrack_msgs::decode(&bytes).expect("decodes");
        assert_eq!(
            CameraModel::from_camera_info(&decoded).expect("valid"),
            model
        );
    }

    #[test]
    fn errors_name_the_field() {
        type Mutation = Box<dyn Fn(&mut CameraInfo)>;
        let cases: Vec<(Mutation, &str)> = vec![
            (Box::new(|i| i.d.truncate(5)), "field d"),
            (
                Box::new(|i| i.distortion_model = "kannala".into()),
                "field distortion_model",
            ),
            (Box::new(|i| i.k[0] = -1.0), "field k"),
            (Box::new(|i| i.k = [0.0; 9]), "not calibrated"),
            (Box::new(|i| i.r[1] = 0.5), "field r"),
            (Box::new(|i| i.p[10] = 0.0), "field p"),
            (Box::new(|i| i.width = 0), "field width"),
            (Box::new(|i| i.d[0] = f64::NAN), "field d"),
            (
                Box::new(|i| {
                    i.roi = RegionOfInterest {
                        x_offset: 2000,
                        y_offset: 0,
                        width: 100,
                        height: 100,
                        do_rectify: false,
                    }
                }),
                "field roi",
            ),
            (Box::new(|i| i.binning_x = 4096), "field binning_x"),
        ];
        for (mutate, expected) in cases {
            let mut i = info();
            mutate(&mut i);
            let err = CameraModel::from_camera_info(&i).expect_err("invalid");
            assert!(
                err.to_string().contains(expected),
                "{err} should mention {expected}"
            );
            assert!(err.to_string().starts_with("CameraInfo"), "{err}");
        }
        let bad = THESIS_YAML.replace("cols: 5", "cols: 4");
        let err = CameraModel::from_calibration_yaml(&bad, "ceiling.yaml").expect_err("mismatch");
        assert!(
            err.to_string().contains("ceiling.yaml")
                && err.to_string().contains("distortion_coefficients"),
            "{err}"
        );
        let bad = THESIS_YAML.replace("camera_name", "camera_nam");
        let err =
            CameraModel::from_calibration_yaml(&bad, "ceiling.yaml").expect_err("unknown key");
        assert!(err.to_string().contains("camera_nam"), "{err}");
        let err = CameraModel::load_calibration_file(Path::new("/nonexistent/cal.yaml"))
            .expect_err("missing");
        assert!(err.to_string().contains("/nonexistent/cal.yaml"), "{err}");
    }

    #[test]
    fn binning_and_roi_map_pixels_of_the_small_image() {
        let full = CameraModel::from_camera_info(&info()).expect("valid");
        let mut i = info();
        i.binning_x = 2;
        i.binning_y = 2;
        i.roi = RegionOfInterest {
            x_offset: 100,
            y_offset: 50,
            width: 1600,
            height: 1200,
            do_rectify: false,
        };
        let small = CameraModel::from_camera_info(&i).expect("valid");
        assert_eq!((small.width(), small.height()), (800, 600));
        let point = Vector3::new(0.2, -0.1, 2.0);
        let full_pixel = full.project(&point).expect("visible");
        let small_pixel = small.project(&point).expect("visible");
        // small pixel j covers full pixels 100 + 2j and 100 + 2j + 1
        let expected = Point2::new(
            (full_pixel.x - 100.0 - 0.5) / 2.0,
            (full_pixel.y - 50.0 - 0.5) / 2.0,
        );
        assert!(
            (small_pixel - expected).norm() < 1e-9,
            "{small_pixel} vs {expected}"
        );
    }
}
