//! Any bytes as a bare .mcap file: open, info, and read every message (decoding the ones whose
//! type we know) must return errors, never panic, and stay within the chunk-size limit.
#![no_main]

use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;
use skytrack_bag::{BagReader, ReaderOptions};
use skytrack_msgs::sensor_msgs::{CameraInfo, Image};
use skytrack_msgs::tf2_msgs::TFMessage;

fn scratch() -> &'static std::path::PathBuf {
    static PATH: OnceLock<std::path::PathBuf> = OnceLock::new();
    PATH.get_or_init(|| {
        let dir = if std::path::Path::new("/dev/shm").is_dir() { "/dev/shm".into() } else { std::env::temp_dir() };
        dir.join(format!("skytrack-fuzz-{}.mcap", std::process::id()))
    })
}

fuzz_target!(|data: &[u8]| {
    let path = scratch();
    if std::fs::write(path, data).is_err() {
        return;
    }
    let options = ReaderOptions { max_chunk_bytes: 8 << 20, ..Default::default() };
    let Ok(bag) = BagReader::open_with(path, options) else { return };
    let _ = bag.topics();
    if let Ok(info) = bag.info() {
        let _ = info.to_string();
    }
    let Ok(iter) = bag.messages(None) else { return };
    for msg in iter.take(10_000) {
        let Ok(msg) = msg else { continue };
        match msg.type_name.as_str() {
            "sensor_msgs/msg/Image" => drop(msg.decode::<Image>()),
            "sensor_msgs/msg/CameraInfo" => drop(msg.decode::<CameraInfo>()),
            "tf2_msgs/msg/TFMessage" => drop(msg.decode::<TFMessage>()),
            _ => {}
        }
    }
});
