//! The camera model against OpenCV (Python `opencv-python-headless`, through
//! `tests/python/camera_opencv.py`): projectPoints, undistortPoints, initUndistortRectifyMap and
//! getOptimalNewCameraMatrix, on a dense grid over the whole image, for each distortion model.
//! Agreement is asserted within 4.6e-5 px, 1.5x README's 3.05e-5 px (the equidistant
//! initUndistortRectifyMap, whose map OpenCV keeps in float32; every other difference is below
//! 1.2e-7 px), so that twice README's number fails; the worst difference is printed.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test/example stops with its message

use std::fmt::Write as _;

use nalgebra::{Matrix3, Point2, Vector3};
use skytrack_camera::{CameraModel, Distortion};

const TOLERANCE_PX: f64 = 4.6e-5;

/// Minimal `.npy` I/O (little-endian f64 / f32, C order), enough to trade arrays with numpy.
mod npy {
    use std::path::Path;

    pub fn write_f64(path: &Path, rows: usize, cols: usize, data: &[f64]) {
        assert_eq!(rows * cols, data.len());
        let mut header =
            format!("{{'descr': '<f8', 'fortran_order': False, 'shape': ({rows}, {cols}), }}");
        while (10 + header.len() + 1) % 64 != 0 {
            header.push(' ');
        }
        header.push('\n');
        let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
        bytes.extend_from_slice(
            &u16::try_from(header.len())
                .expect("short header")
                .to_le_bytes(),
        );
        bytes.extend_from_slice(header.as_bytes());
        for v in data {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        std::fs::write(path, bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    }

    /// Values as f64, whatever of `<f8` / `<f4` the file holds, and the shape.
    pub fn read(path: &Path) -> (Vec<usize>, Vec<f64>) {
        let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert_eq!(&bytes[..6], b"\x93NUMPY", "{} is not .npy", path.display());
        let (len, start) = match bytes[6] {
            1 => (usize::from(u16::from_le_bytes([bytes[8], bytes[9]])), 10),
            _ => (
                u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
                12,
            ),
        };
        let header = std::str::from_utf8(&bytes[start..start + len]).expect("ascii header");
        assert!(header.contains("'fortran_order': False"), "{header}");
        let shape_text = header
            .split("'shape': (")
            .nth(1)
            .and_then(|s| s.split(')').next())
            .expect("shape");
        let shape: Vec<usize> = shape_text
            .split(',')
            .filter_map(|s| s.trim().parse().ok())
            .collect();
        let body = &bytes[start + len..];
        let values = if header.contains("'<f8'") {
            body.chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
                .collect()
        } else if header.contains("'<f4'") {
            body.chunks_exact(4)
                .map(|c| f64::from(f32::from_le_bytes(c.try_into().expect("4 bytes"))))
                .collect()
        } else {
            panic!("{}: unsupported dtype in {header}", path.display())
        };
        (shape, values)
    }
}

fn json_list(values: &[f64]) -> String {
    let items: Vec<String> = values.iter().map(|v| format!("{v:?}")).collect();
    format!("[{}]", items.join(", "))
}

fn k_entries(k: &Matrix3<f64>) -> Vec<f64> {
    (0..3)
        .flat_map(|r| (0..3).map(move |c| k[(r, c)]))
        .collect()
}

fn thesis() -> CameraModel {
    let k = Matrix3::new(1160.57, 0.0, 1053.60, 0.0, 1161.45, 754.44, 0.0, 0.0, 1.0);
    CameraModel::new(
        2048,
        1536,
        k,
        Distortion::PlumbBob([-0.255462, 0.051890, 0.001081, 0.002213, 0.0]),
    )
}

/// A wide lens calibrated with OpenCV's CALIB_RATIONAL_MODEL: large k1 and k4 that nearly
/// cancel, as such calibrations come out.
fn rational() -> CameraModel {
    let k = Matrix3::new(1034.2, 0.0, 1019.8, 0.0, 1035.1, 771.3, 0.0, 0.0, 1.0);
    CameraModel::new(
        2048,
        1536,
        k,
        Distortion::RationalPolynomial([1.8, 0.55, 0.0008, -0.0011, 0.012, 2.05, 1.05, 0.09]),
    )
}

/// A ceiling fisheye (about 160 degrees across the diagonal).
fn fisheye() -> CameraModel {
    let k = Matrix3::new(930.4, 0.0, 1027.5, 0.0, 930.9, 765.2, 0.0, 0.0, 1.0);
    CameraModel::new(
        2048,
        1536,
        k,
        Distortion::Equidistant([-0.0132, 0.0213, -0.0121, 0.0031]),
    )
}

/// Pixels every `step` over the whole image, the last row and column included.
fn grid(model: &CameraModel, step: u32) -> Vec<Point2<f64>> {
    let axis = |n: u32| {
        let mut v: Vec<f64> = (0..n).step_by(step as usize).map(f64::from).collect();
        v.push(f64::from(n - 1));
        v.dedup();
        v
    };
    let (xs, ys) = (axis(model.width()), axis(model.height()));
    ys.iter()
        .flat_map(|y| xs.iter().map(move |x| Point2::new(*x, *y)))
        .collect()
}

fn check_against_opencv(name: &str, model: &CameraModel) {
    let dir = tempfile::tempdir().expect("temp dir");
    let work = dir.path();
    let (fx, fy, _, _) = model.intrinsics();

    // undistortPoints over the whole image
    let pixels = grid(model, 8);
    let flat: Vec<f64> = pixels.iter().flat_map(|p| [p.x, p.y]).collect();
    npy::write_f64(&work.join("pixels.npy"), pixels.len(), 2, &flat);

    // projectPoints on 3-D points through every grid pixel, at several depths
    let mut points = Vec::new();
    for (i, p) in pixels.iter().enumerate() {
        let ray = model.unproject(p).unwrap_or_else(|e| panic!("{name}: {e}"));
        points.push(ray * (0.5 + (i % 7) as f64));
    }
    let flat: Vec<f64> = points.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    npy::write_f64(&work.join("points3d.npy"), points.len(), 3, &flat);

    let rect0 = model.rectified(0.0);
    let rect1 = model.rectified(1.0);
    let mut params = String::new();
    write!(
        params,
        r#"{{"model": "{}", "width": {}, "height": {}, "k": {}, "d": {}, "new_k": {{"0": {}, "1": {}}}}}"#,
        model.distortion().ros_name(),
        model.width(),
        model.height(),
        json_list(&k_entries(model.k())),
        json_list(&model.distortion().coefficients()),
        json_list(&k_entries(rect0.k())),
        json_list(&k_entries(rect1.k())),
    )
    .expect("string");
    let stdout = skytrack_pypeer::run_stdout(
        "camera_opencv.py",
        &[work.to_str().expect("utf-8 temp path"), &params],
    );
    assert!(stdout.starts_with("ok"), "{stdout}");

    // projectPoints
    let (shape, projected) = npy::read(&work.join("projected.npy"));
    assert_eq!(shape, vec![points.len(), 2]);
    let mut worst_project: f64 = 0.0;
    for (i, point) in points.iter().enumerate() {
        let ours = model
            .project(point)
            .unwrap_or_else(|| panic!("{name}: {point} does not project"));
        let theirs = Point2::new(projected[2 * i], projected[2 * i + 1]);
        worst_project = worst_project.max((ours - theirs).norm());
    }

    // undistortPoints (normalized coordinates, compared in pixels)
    let (shape, undistorted) = npy::read(&work.join("undistorted.npy"));
    assert_eq!(shape, vec![pixels.len(), 2]);
    let mut worst_undistort: f64 = 0.0;
    for (i, p) in pixels.iter().enumerate() {
        let ours = model
            .undistort_to_normalized(p)
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let (dx, dy) = (
            (ours.x - undistorted[2 * i]) * fx,
            (ours.y - undistorted[2 * i + 1]) * fy,
        );
        worst_undistort = worst_undistort.max(dx.hypot(dy));
    }

    // initUndistortRectifyMap, every pixel of the rectified image
    let mut worst_map: f64 = 0.0;
    for (alpha, rectified) in [("0", &rect0), ("1", &rect1)] {
        let ours = model.rectify_map(rectified);
        let (shape_x, map_x) = npy::read(&work.join(format!("map_{alpha}_x.npy")));
        let (_, map_y) = npy::read(&work.join(format!("map_{alpha}_y.npy")));
        assert_eq!(
            shape_x,
            vec![model.height() as usize, model.width() as usize]
        );
        let mut compared = 0usize;
        for i in 0..map_x.len() {
            let (ox, oy) = (f64::from(ours.map_x[i]), f64::from(ours.map_y[i]));
            if !(ox.is_finite() && oy.is_finite()) {
                continue;
            }
            compared += 1;
            worst_map = worst_map.max((ox - map_x[i]).hypot(oy - map_y[i]));
        }
        // every rectified pixel must have a source for these lenses (none look past 90 degrees)
        assert_eq!(
            compared,
            map_x.len(),
            "{name} alpha {alpha}: only {compared} of {} map entries valid",
            map_x.len()
        );
    }

    // getOptimalNewCameraMatrix
    let (_, converged) = npy::read(&work.join("newk_converged.npy"));
    let opencv = if model.distortion().ros_name() == "equidistant" {
        None
    } else {
        Some(npy::read(&work.join("newk_opencv.npy")).1)
    };
    let mut worst_newk: f64 = 0.0;
    let mut worst_vs_opencv_default: f64 = 0.0;
    for (row, rectified) in [rect0.clone(), rect1.clone()].iter().enumerate() {
        let (nfx, nfy, ncx, ncy) = rectified.intrinsics();
        let ours = [nfx, nfy, ncx, ncy];
        for c in 0..4 {
            worst_newk = worst_newk.max((ours[c] - converged[row * 4 + c]).abs());
            if let Some(opencv) = &opencv {
                worst_vs_opencv_default =
                    worst_vs_opencv_default.max((ours[c] - opencv[row * 4 + c]).abs());
            }
        }
    }

    let versus_default = match opencv {
        Some(_) => format!("{worst_vs_opencv_default:.3} px"),
        None => "n/a, OpenCV has none for fisheye".to_owned(),
    };
    println!(
        "{name}: max |ours - OpenCV| projectPoints {worst_project:.2e} px, undistortPoints {worst_undistort:.2e} px, \
         initUndistortRectifyMap {worst_map:.2e} px, optimal new K {worst_newk:.2e} px \
         (vs cv2.getOptimalNewCameraMatrix with its fixed 5 iterations: {versus_default})"
    );
    assert!(
        worst_project < TOLERANCE_PX,
        "{name}: projectPoints differs by {worst_project} px"
    );
    assert!(
        worst_undistort < TOLERANCE_PX,
        "{name}: undistortPoints differs by {worst_undistort} px"
    );
    // CV_32FC1 maps hold ~1.2e-4 px of rounding at x = 2048
    assert!(
        worst_map < TOLERANCE_PX,
        "{name}: initUndistortRectifyMap differs by {worst_map} px"
    );
    assert!(
        worst_newk < TOLERANCE_PX,
        "{name}: optimal new camera matrix differs by {worst_newk} px"
    );
}

#[test]
fn plumb_bob_thesis_camera_matches_opencv() {
    check_against_opencv("plumb_bob (thesis camera)", &thesis());
}

#[test]
fn rational_polynomial_matches_opencv() {
    check_against_opencv("rational_polynomial", &rational());
}

#[test]
fn equidistant_matches_opencv_fisheye() {
    check_against_opencv("equidistant", &fisheye());
}

/// The default `cv2.undistortPoints` (5 iterations) is what the tests must NOT compare
/// against: show that our converged answer is the exact inverse of projectPoints where
/// OpenCV's default is not.
#[test]
fn converged_undistortion_inverts_projection_exactly() {
    let model = thesis();
    let corner = Point2::new(0.0, 0.0);
    let n = model.undistort_to_normalized(&corner).expect("converges");
    let back = model
        .project(&Vector3::new(n.x, n.y, 1.0))
        .expect("visible");
    assert!((back - corner).norm() < 1e-9, "{back}");
}
