use proptest::prelude::*;

use crate::apriltag_msgs::{AprilTagDetection, AprilTagDetectionArray, Point as TagPoint};
use crate::builtin_interfaces::Time;
use crate::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use crate::geometry_msgs::*;
use crate::sensor_msgs::*;
use crate::std_msgs::Header;
use crate::tf2_msgs::TFMessage;
use crate::{RosMessage, decode, encode};

fn time() -> impl Strategy<Value = Time> {
    (any::<i32>(), any::<u32>()).prop_map(|(sec, nanosec)| Time { sec, nanosec })
}
fn header() -> impl Strategy<Value = Header> {
    (time(), ".{0,12}").prop_map(|(stamp, frame_id)| Header { stamp, frame_id })
}
fn f() -> impl Strategy<Value = f64> {
    -1e6f64..1e6
}
fn vec3() -> impl Strategy<Value = Vector3> {
    (f(), f(), f()).prop_map(|(x, y, z)| Vector3 { x, y, z })
}
fn point() -> impl Strategy<Value = Point> {
    (f(), f(), f()).prop_map(|(x, y, z)| Point { x, y, z })
}
fn quat() -> impl Strategy<Value = Quaternion> {
    (f(), f(), f(), f()).prop_map(|(x, y, z, w)| Quaternion { x, y, z, w })
}
fn transform_stamped() -> impl Strategy<Value = TransformStamped> {
    (header(), ".{0,10}", vec3(), quat()).prop_map(
        |(header, child_frame_id, translation, rotation)| TransformStamped {
            header,
            child_frame_id,
            transform: Transform {
                translation,
                rotation,
            },
        },
    )
}
fn pose_cov() -> impl Strategy<Value = PoseWithCovariance> {
    (point(), quat(), proptest::collection::vec(f(), 36)).prop_map(|(position, orientation, c)| {
        let mut covariance = [0.0; 36];
        covariance.copy_from_slice(&c);
        PoseWithCovariance {
            pose: Pose {
                position,
                orientation,
            },
            covariance,
        }
    })
}
fn image() -> impl Strategy<Value = Image> {
    (
        header(),
        any::<u32>(),
        any::<u32>(),
        "[a-z0-9_]{0,12}",
        any::<u8>(),
        any::<u32>(),
        proptest::collection::vec(any::<u8>(), 0..64),
    )
        .prop_map(
            |(header, height, width, encoding, is_bigendian, step, data)| Image {
                header,
                height,
                width,
                encoding,
                is_bigendian,
                step,
                data,
            },
        )
}
fn camera_info() -> impl Strategy<Value = CameraInfo> {
    (
        header(),
        any::<(u32, u32)>(),
        "[a-z_]{0,20}",
        proptest::collection::vec(f(), 0..9),
        proptest::collection::vec(f(), 30),
        any::<(u32, u32, u32, u32, u32, u32, bool)>(),
    )
        .prop_map(
            |(header, (height, width), distortion_model, d, m, (bx, by, xo, yo, h, w, rect))| {
                let mut k = [0.0; 9];
                let mut r = [0.0; 9];
                let mut p = [0.0; 12];
                k.copy_from_slice(&m[0..9]);
                r.copy_from_slice(&m[9..18]);
                p.copy_from_slice(&m[18..30]);
                CameraInfo {
                    header,
                    height,
                    width,
                    distortion_model,
                    d,
                    k,
                    r,
                    p,
                    binning_x: bx,
                    binning_y: by,
                    roi: RegionOfInterest {
                        x_offset: xo,
                        y_offset: yo,
                        height: h,
                        width: w,
                        do_rectify: rect,
                    },
                }
            },
        )
}
fn detection() -> impl Strategy<Value = AprilTagDetection> {
    (
        "tag[0-9]{2}h[0-9]{1,2}",
        any::<i32>(),
        any::<i32>(),
        -1e3f32..1e3,
        -1e3f32..1e3,
        proptest::collection::vec(f(), 19),
    )
        .prop_map(|(family, id, hamming, goodness, decision_margin, v)| {
            let pt = |i: usize| TagPoint {
                x: v[i],
                y: v[i + 1],
            };
            let mut homography = [0.0; 9];
            homography.copy_from_slice(&v[10..19]);
            AprilTagDetection {
                family,
                id,
                hamming,
                goodness,
                decision_margin,
                centre: pt(0),
                corners: [pt(2), pt(4), pt(6), pt(8)],
                homography,
            }
        })
}
fn diag() -> impl Strategy<Value = DiagnosticArray> {
    let kv = ("[a-z]{0,6}", ".{0,6}").prop_map(|(key, value)| KeyValue { key, value });
    let status = (
        0u8..4,
        ".{0,8}",
        ".{0,8}",
        ".{0,8}",
        proptest::collection::vec(kv, 0..4),
    )
        .prop_map(
            |(level, name, message, hardware_id, values)| DiagnosticStatus {
                level,
                name,
                message,
                hardware_id,
                values,
            },
        );
    (header(), proptest::collection::vec(status, 0..4))
        .prop_map(|(header, status)| DiagnosticArray { header, status })
}

fn round_trip<T: RosMessage + PartialEq + std::fmt::Debug>(value: &T) {
    let bytes = encode(value).expect("encode");
    assert_eq!(&bytes[..4], &crate::ENCAPSULATION_CDR_LE);
    let back: T = decode(&bytes).expect("decode");
    assert_eq!(&back, value);
}

proptest! {
    #[test] fn time_round_trips(v in time()) { round_trip(&v) }
    #[test] fn header_round_trips(v in header()) { round_trip(&v) }
    #[test] fn vector3_round_trips(v in vec3()) { round_trip(&v) }
    #[test] fn point_round_trips(v in point()) { round_trip(&v) }
    #[test] fn quaternion_round_trips(v in quat()) { round_trip(&v) }
    #[test] fn pose_round_trips(p in point(), q in quat()) { round_trip(&Pose { position: p, orientation: q }) }
    #[test] fn transform_round_trips(t in vec3(), q in quat()) { round_trip(&Transform { translation: t, rotation: q }) }
    #[test] fn transform_stamped_round_trips(v in transform_stamped()) { round_trip(&v) }
    #[test] fn pose_with_covariance_round_trips(v in pose_cov()) { round_trip(&v) }
    #[test] fn pose_with_covariance_stamped_round_trips(h in header(), p in pose_cov()) {
        round_trip(&PoseWithCovarianceStamped { header: h, pose: p })
    }
    #[test] fn image_round_trips(v in image()) { round_trip(&v) }
    #[test] fn compressed_image_round_trips(h in header(), format in ".{0,10}", data in proptest::collection::vec(any::<u8>(), 0..64)) {
        round_trip(&CompressedImage { header: h, format, data })
    }
    #[test] fn camera_info_round_trips(v in camera_info()) { round_trip(&v) }
    #[test] fn tf_message_round_trips(v in proptest::collection::vec(transform_stamped(), 0..5)) {
        round_trip(&TFMessage { transforms: v })
    }
    #[test] fn apriltag_detection_array_round_trips(h in header(), d in proptest::collection::vec(detection(), 0..4)) {
        round_trip(&AprilTagDetectionArray { header: h, detections: d })
    }
    #[test] fn diagnostic_array_round_trips(v in diag()) { round_trip(&v) }
    #[test] fn ball_array_round_trips(h in header(), b in proptest::collection::vec((point(), -1f32..1.0), 0..5)) {
        use crate::soccer_vision_3d_msgs::{Ball, BallArray, Confidence};
        let balls = b.into_iter().map(|(center, confidence)| Ball { center, confidence: Confidence { confidence } }).collect();
        round_trip(&BallArray { header: h, balls })
    }

    /// Arbitrary bytes never panic the decoder; they decode or give an error.
    #[test] fn garbage_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..256)) {
        let _ = decode::<Image>(&bytes);
        let _ = decode::<CameraInfo>(&bytes);
        let _ = decode::<TFMessage>(&bytes);
        let _ = decode::<DiagnosticArray>(&bytes);
    }
}

/// Layout fixed by hand from the CDR rules: header, 4-byte string length with NUL, u32 alignment,
/// byte block for `data`.
#[test]
fn image_layout_matches_cdr_rules() {
    let img = Image {
        header: Header {
            stamp: Time { sec: 1, nanosec: 2 },
            frame_id: "cam".into(),
        },
        height: 1,
        width: 2,
        encoding: "mono8".into(),
        is_bigendian: 0,
        step: 2,
        data: vec![7, 9],
    };
    let bytes = encode(&img).unwrap();
    let expected: Vec<u8> = [
        &[0u8, 1, 0, 0][..],
        &1i32.to_le_bytes(),
        &2u32.to_le_bytes(),
        &4u32.to_le_bytes(),
        b"cam\0",
        &1u32.to_le_bytes(),
        &2u32.to_le_bytes(),
        &6u32.to_le_bytes(),
        b"mono8\0",
        &[0],
        &[0],
        &2u32.to_le_bytes(),
        &2u32.to_le_bytes(),
        &[7, 9],
    ]
    .concat();
    assert_eq!(bytes, expected);
}

#[test]
fn schema_text_concatenates_dependencies_like_rosbag2() {
    let text = TFMessage::schema_text();
    assert!(text.starts_with("geometry_msgs/TransformStamped[] transforms\n"));
    for name in [
        "geometry_msgs/TransformStamped",
        "std_msgs/Header",
        "builtin_interfaces/Time",
        "geometry_msgs/Transform",
        "geometry_msgs/Vector3",
        "geometry_msgs/Quaternion",
    ] {
        let line = format!("\nMSG: {name}\n");
        assert_eq!(text.matches(&line).count(), 1, "{name} once in\n{text}");
    }
    assert_eq!(text.matches(crate::definition::SEPARATOR).count(), 6);
}

#[test]
fn truncated_and_bad_headers_are_errors() {
    assert!(decode::<Image>(&[]).is_err());
    assert!(decode::<Image>(&[0, 1]).is_err());
    let err = decode::<Image>(&[0x07, 0x07, 0, 0, 1])
        .unwrap_err()
        .to_string();
    assert!(err.contains("sensor_msgs/msg/Image"), "{err}");
    let mut bytes = encode(&Image {
        data: vec![1; 100],
        ..Default::default()
    })
    .unwrap();
    bytes.truncate(bytes.len() - 10);
    assert!(decode::<Image>(&bytes).is_err());
}

#[test]
fn big_endian_messages_decode() {
    let mut bytes = vec![0u8, 0, 0, 0];
    bytes.extend_from_slice(&5i32.to_be_bytes());
    bytes.extend_from_slice(&6u32.to_be_bytes());
    let t: Time = decode(&bytes).unwrap();
    assert_eq!(t, Time { sec: 5, nanosec: 6 });
}
