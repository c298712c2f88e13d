//! Writes small valid bags and CDR messages as seed inputs for the fuzz targets.
//! Usage: cargo run -p skytrack-bag --example fuzz_seeds -- <corpus dir>
//! (creates `<dir>/bag_reader/*` and `<dir>/cdr_decode/*`).

use std::path::PathBuf;

use skytrack_bag::{BagWriter, Compression, WriterOptions};
use skytrack_msgs::geometry_msgs::TransformStamped;
use skytrack_msgs::sensor_msgs::{CameraInfo, Image};
use skytrack_msgs::tf2_msgs::TFMessage;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = PathBuf::from(
        std::env::args()
            .nth(1)
            .ok_or("usage: fuzz_seeds <corpus dir>")?,
    );
    let bags = root.join("bag_reader");
    let cdr = root.join("cdr_decode");
    std::fs::create_dir_all(&bags)?;
    std::fs::create_dir_all(&cdr)?;
    let image = Image {
        height: 2,
        width: 2,
        encoding: "mono8".into(),
        step: 2,
        data: vec![1, 2, 3, 4],
        ..Default::default()
    };
    let info = CameraInfo {
        height: 2,
        width: 2,
        distortion_model: "plumb_bob".into(),
        d: vec![0.1; 5],
        ..Default::default()
    };
    let tf = TFMessage {
        transforms: vec![TransformStamped {
            child_frame_id: "robot_1".into(),
            ..Default::default()
        }],
    };
    for (name, compression) in [
        ("zstd", Compression::Zstd),
        ("lz4", Compression::Lz4),
        ("none", Compression::None),
    ] {
        let path = bags.join(format!("{name}.mcap"));
        let mut w = BagWriter::create(
            &path,
            WriterOptions {
                compression,
                chunk_size: 200,
                ..Default::default()
            },
        )?;
        for t in 0..3 {
            w.write("/camera/image_raw", t * 10, &image)?;
            w.write("/camera/camera_info", t * 10 + 1, &info)?;
            w.write("/tf", t * 10 + 2, &tf)?;
        }
        w.finish()?;
    }
    for (selector, bytes) in [
        (0u8, skytrack_msgs::encode(&image)?),
        (1, skytrack_msgs::encode(&info)?),
        (2, skytrack_msgs::encode(&tf)?),
    ] {
        let mut seed = vec![selector];
        seed.extend_from_slice(&bytes);
        std::fs::write(cdr.join(format!("seed_{selector}")), seed)?;
    }
    println!("seeds written to {}", root.display());
    Ok(())
}
