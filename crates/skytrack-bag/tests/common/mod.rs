//! One sample of every message type skytrack writes, with values that exercise every field
//! (negative ints, non-integral floats exactly representable in f32 where the field is f32,
//! empty and non-empty strings and arrays).
#![allow(dead_code)]
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test/example stops with its message

use serde_json::Value;
use skytrack_bag::{BagWriter, RawMessage};
use skytrack_msgs::RosMessage;
use skytrack_msgs::apriltag_msgs::{AprilTagDetection, AprilTagDetectionArray, Point as TagPoint};
use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use skytrack_msgs::geometry_msgs::{
    Point, Pose, PoseWithCovariance, PoseWithCovarianceStamped, Quaternion, Transform,
    TransformStamped, Vector3,
};
use skytrack_msgs::sensor_msgs::{CameraInfo, CompressedImage, Image, RegionOfInterest};
use skytrack_msgs::std_msgs::Header;
use skytrack_msgs::tf2_msgs::TFMessage;

#[derive(Debug, Clone, PartialEq)]
pub enum Sample {
    Image(Image),
    CompressedImage(CompressedImage),
    CameraInfo(CameraInfo),
    Tf(TFMessage),
    Pose(PoseWithCovarianceStamped),
    Tags(AprilTagDetectionArray),
    Diagnostics(DiagnosticArray),
}

macro_rules! each {
    ($self:expr, $m:ident => $body:expr) => {
        match $self {
            Sample::Image($m) => $body,
            Sample::CompressedImage($m) => $body,
            Sample::CameraInfo($m) => $body,
            Sample::Tf($m) => $body,
            Sample::Pose($m) => $body,
            Sample::Tags($m) => $body,
            Sample::Diagnostics($m) => $body,
        }
    };
}

fn type_name_of<T: RosMessage>(_: &T) -> &'static str {
    T::TYPE_NAME
}

impl Sample {
    pub fn type_name(&self) -> &'static str {
        each!(self, m => type_name_of(m))
    }
    pub fn json(&self) -> Value {
        each!(self, m => serde_json::to_value(m).expect("to json"))
    }
    pub fn cdr(&self) -> Vec<u8> {
        each!(self, m => skytrack_msgs::encode(m).expect("encode"))
    }
    pub fn write(&self, w: &mut BagWriter, topic: &str, t: u64) {
        each!(self, m => w.write(topic, t, m).expect("write"))
    }
    /// Decodes `raw` as this sample's type and compares every field.
    pub fn matches(&self, raw: &RawMessage) -> bool {
        match self {
            Sample::Image(m) => raw.decode::<Image>().is_ok_and(|d| &d == m),
            Sample::CompressedImage(m) => raw.decode::<CompressedImage>().is_ok_and(|d| &d == m),
            Sample::CameraInfo(m) => raw.decode::<CameraInfo>().is_ok_and(|d| &d == m),
            Sample::Tf(m) => raw.decode::<TFMessage>().is_ok_and(|d| &d == m),
            Sample::Pose(m) => raw
                .decode::<PoseWithCovarianceStamped>()
                .is_ok_and(|d| &d == m),
            Sample::Tags(m) => raw
                .decode::<AprilTagDetectionArray>()
                .is_ok_and(|d| &d == m),
            Sample::Diagnostics(m) => raw.decode::<DiagnosticArray>().is_ok_and(|d| &d == m),
        }
    }
}

fn header(i: u64, frame: &str) -> Header {
    Header {
        stamp: Time {
            sec: 1_700_000_000 + i as i32,
            nanosec: 123_456_789 + i as u32,
        },
        frame_id: frame.into(),
    }
}

/// (topic, log time, message): two of each type, interleaved in log-time order.
pub fn samples() -> Vec<(&'static str, u64, Sample)> {
    let mut out = Vec::new();
    for i in 0..2u64 {
        let t = 1_700_000_000_000_000_000 + i * 100_000_000;
        out.push((
            "/camera/image_raw",
            t,
            Sample::Image(Image {
                header: header(i, "ceiling_camera_optical"),
                height: 3,
                width: 4,
                encoding: "bgr8".into(),
                is_bigendian: 0,
                step: 12,
                data: (0..36).map(|b| (b * 7 + i as usize) as u8).collect(),
            }),
        ));
        out.push((
            "/camera/image_raw/compressed",
            t + 1,
            Sample::CompressedImage(CompressedImage {
                header: header(i, "ceiling_camera_optical"),
                format: "jpeg".into(),
                data: vec![0xff, 0xd8, 0xff, i as u8, 0xd9],
            }),
        ));
        out.push((
            "/camera/camera_info",
            t + 2,
            Sample::CameraInfo(CameraInfo {
                header: header(i, "ceiling_camera_optical"),
                height: 1536,
                width: 2048,
                distortion_model: if i == 0 {
                    "plumb_bob".into()
                } else {
                    "rational_polynomial".into()
                },
                d: if i == 0 {
                    vec![-0.25, 0.125, 1e-3, -2e-4, 0.0]
                } else {
                    vec![0.1, -0.2, 0.0, 0.0, 0.3, 0.01, 0.02, -0.03]
                },
                k: [1000.5, 0.0, 1024.25, 0.0, 1001.75, 768.125, 0.0, 0.0, 1.0],
                r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                p: [
                    1000.5, 0.0, 1024.25, -3.5, 0.0, 1001.75, 768.125, 0.0, 0.0, 0.0, 1.0, 0.0,
                ],
                binning_x: 1,
                binning_y: 2,
                roi: RegionOfInterest {
                    x_offset: 3,
                    y_offset: 4,
                    height: 5,
                    width: 6,
                    do_rectify: i == 1,
                },
            }),
        ));
        out.push((
            "/tf",
            t + 3,
            Sample::Tf(TFMessage {
                transforms: (0..=i)
                    .map(|k| TransformStamped {
                        header: header(i, "field"),
                        child_frame_id: format!("robot_{k}"),
                        transform: Transform {
                            translation: Vector3 {
                                x: -1.5 + k as f64,
                                y: 2.25,
                                z: 0.1,
                            },
                            rotation: Quaternion {
                                x: 0.0,
                                y: 0.0,
                                z: 0.6,
                                w: 0.8,
                            },
                        },
                    })
                    .collect(),
            }),
        ));
        out.push((
            "/tf_static",
            t + 4,
            Sample::Tf(TFMessage {
                transforms: vec![TransformStamped {
                    header: header(0, "field"),
                    child_frame_id: "ceiling_camera_optical".into(),
                    transform: Transform {
                        translation: Vector3 {
                            x: 0.0,
                            y: 0.0,
                            z: 3.0,
                        },
                        rotation: Quaternion {
                            x: 1.0,
                            y: 0.0,
                            z: 0.0,
                            w: 0.0,
                        },
                    },
                }],
            }),
        ));
        let mut covariance = [0.0; 36];
        for (k, c) in covariance.iter_mut().enumerate() {
            *c = k as f64 * 0.5 - 3.0;
        }
        out.push((
            "/balls",
            t + 5,
            Sample::Pose(PoseWithCovarianceStamped {
                header: header(i, "field"),
                pose: PoseWithCovariance {
                    pose: Pose {
                        position: Point {
                            x: 1.0,
                            y: -2.0,
                            z: 0.07,
                        },
                        orientation: Quaternion::default(),
                    },
                    covariance,
                },
            }),
        ));
        out.push((
            "/detections",
            t + 6,
            Sample::Tags(AprilTagDetectionArray {
                header: header(i, "ceiling_camera_optical"),
                detections: (0..i + 1)
                    .map(|k| AprilTagDetection {
                        family: "25h9".into(),
                        id: k as i32 + 5,
                        hamming: -(k as i32),
                        goodness: 0.5,
                        decision_margin: 87.25,
                        centre: TagPoint {
                            x: 100.5,
                            y: 200.25,
                        },
                        corners: [
                            TagPoint { x: 90.0, y: 190.0 },
                            TagPoint { x: 110.0, y: 190.0 },
                            TagPoint { x: 110.0, y: 210.5 },
                            TagPoint { x: 90.0, y: 210.5 },
                        ],
                        homography: [1.0, 0.1, 100.5, -0.1, 1.0, 200.25, 0.0, 0.0, 1.0],
                    })
                    .collect(),
            }),
        ));
        out.push((
            "/diagnostics",
            t + 7,
            Sample::Diagnostics(DiagnosticArray {
                header: header(i, ""),
                status: vec![DiagnosticStatus {
                    level: DiagnosticStatus::LEVEL_WARN,
                    name: "skytrack: tags".into(),
                    message: "ok".into(),
                    hardware_id: "cam0".into(),
                    values: vec![
                        KeyValue {
                            key: "fps".into(),
                            value: "60".into(),
                        },
                        KeyValue {
                            key: "empty".into(),
                            value: String::new(),
                        },
                    ],
                }],
            }),
        ));
    }
    out
}

pub fn write_samples(path: &std::path::Path, options: skytrack_bag::WriterOptions) {
    let mut w = BagWriter::create(path, options).expect("create bag");
    for (topic, t, m) in samples() {
        m.write(&mut w, topic, t);
    }
    w.finish().expect("finish bag");
}
