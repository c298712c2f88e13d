//! CDR encode and decode of the two messages every run moves most: a full thesis frame
//! (`sensor_msgs/Image`, 2048x1536 bgr8, 9 MiB) and a `/tf` message (`tf2_msgs/TFMessage`
//! with 12 transforms: a match's robots and balls). Encoding reuses its buffer, as the bag
//! writer does.
//!
//! cargo bench -p skytrack-msgs --bench cdr

use divan::Bencher;
use divan::counter::BytesCount;
use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::geometry_msgs::{Quaternion, Transform, TransformStamped, Vector3};
use skytrack_msgs::sensor_msgs::Image;
use skytrack_msgs::std_msgs::Header;
use skytrack_msgs::tf2_msgs::TFMessage;
use skytrack_msgs::{RosMessage, decode, encode, encode_into};

fn main() {
    divan::main();
}

fn image() -> Image {
    let (width, height) = (2048u32, 1536u32);
    Image {
        header: Header {
            stamp: Time::from_nanos(1_700_000_000_123_456_789),
            frame_id: "camera_0".into(),
        },
        height,
        width,
        encoding: "bgr8".into(),
        is_bigendian: 0,
        step: width * 3,
        data: (0..width as usize * height as usize * 3)
            .map(|i| (i % 251) as u8)
            .collect(),
    }
}

fn tf() -> TFMessage {
    TFMessage {
        transforms: (0..12)
            .map(|i| TransformStamped {
                header: Header {
                    stamp: Time::from_nanos(1_700_000_000_000_000_000 + i),
                    frame_id: "field".into(),
                },
                child_frame_id: format!("robot_{i}"),
                transform: Transform {
                    translation: Vector3 {
                        x: i as f64 * 0.5,
                        y: -1.25,
                        z: 0.4,
                    },
                    rotation: Quaternion {
                        x: 0.0,
                        y: 0.0,
                        z: 0.382_683_4,
                        w: 0.923_879_5,
                    },
                },
            })
            .collect(),
    }
}

fn bench_encode<T: RosMessage>(bencher: Bencher, message: &T) {
    let mut out = Vec::new();
    bencher
        .counter(BytesCount::new(encoded_len(message)))
        .bench_local(|| encode_into(divan::black_box(message), &mut out));
}

fn bench_decode<T: RosMessage>(bencher: Bencher, message: &T) {
    let bytes = match encode(message) {
        Ok(bytes) => bytes,
        Err(e) => panic!("bench set-up failed: {e}"),
    };
    bencher
        .counter(BytesCount::new(bytes.len()))
        .bench_local(|| decode::<T>(divan::black_box(&bytes)));
}

fn encoded_len<T: RosMessage>(message: &T) -> usize {
    encode(message).map_or(0, |b| b.len())
}

#[divan::bench(sample_count = 30)]
fn image_encode(bencher: Bencher) {
    bench_encode(bencher, &image());
}

#[divan::bench(sample_count = 30)]
fn image_decode(bencher: Bencher) {
    bench_decode(bencher, &image());
}

#[divan::bench]
fn tf_encode(bencher: Bencher) {
    bench_encode(bencher, &tf());
}

#[divan::bench]
fn tf_decode(bencher: Bencher) {
    bench_decode(bencher, &tf());
}
