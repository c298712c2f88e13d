//! Any bytes as CDR of Image, CameraInfo or TFMessage (chosen by the first byte): decoding must
//! return an error, never panic; what decodes must re-encode.
#![no_main]

use libfuzzer_sys::fuzz_target;
use skytrack_msgs::sensor_msgs::{CameraInfo, Image};
use skytrack_msgs::tf2_msgs::TFMessage;

fn check<T: skytrack_msgs::RosMessage>(bytes: &[u8]) {
    if let Ok(msg) = skytrack_msgs::decode::<T>(bytes) {
        let _ = skytrack_msgs::encode(&msg);
    }
}

fuzz_target!(|data: &[u8]| {
    let Some((&selector, cdr)) = data.split_first() else { return };
    match selector % 3 {
        0 => check::<Image>(cdr),
        1 => check::<CameraInfo>(cdr),
        _ => check::<TFMessage>(cdr),
    }
});
