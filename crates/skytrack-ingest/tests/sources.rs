//! The file and bag sources on data written here: order, stamps, calibration, bad input.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test/example stops with its message

use std::path::Path;
use std::time::{Duration, SystemTime};

use skytrack_bag::{BagWriter, WriterOptions};
use skytrack_camera::{CameraModel, Distortion};
use skytrack_ingest::{
    BagSource, BagSourceOptions, FileStamps, FrameSource, ImageFiles, ImageFilesOptions,
    ImageMessage, Next, SourceFrame,
};
use skytrack_msgs::builtin_interfaces::Time;
use skytrack_msgs::sensor_msgs::{CameraInfo, Image};
use skytrack_msgs::std_msgs::Header;

fn model(w: u32, h: u32) -> CameraModel {
    let k = nalgebra::Matrix3::new(
        500.0,
        0.0,
        w as f64 / 2.0,
        0.0,
        500.0,
        h as f64 / 2.0,
        0.0,
        0.0,
        1.0,
    );
    CameraModel::new(w, h, k, Distortion::PlumbBob([-0.1, 0.01, 0.0, 0.0, 0.0]))
}

fn all(src: &mut dyn FrameSource) -> Vec<SourceFrame> {
    let mut out = Vec::new();
    loop {
        match src.next_frame().expect("source reads") {
            Next::Frame(f) => out.push(*f),
            Next::Waiting => panic!("a recording never waits"),
            Next::End => return out,
        }
    }
}

fn options(pattern: String, calibration: &Path, stamps: FileStamps) -> ImageFilesOptions {
    ImageFilesOptions {
        pattern,
        calibration: calibration.to_path_buf(),
        stamps,
        frame_id: "cam_optical".into(),
        topic: "/camera/image_raw".into(),
    }
}

#[test]
fn a_folder_plays_sorted_with_rate_stamps_and_its_calibration() {
    let dir = tempfile::tempdir().unwrap();
    let calib = dir.path().join("camera.yaml");
    std::fs::write(&calib, model(8, 6).to_calibration_yaml("cam")).unwrap();
    let frames = dir.path().join("frames");
    std::fs::create_dir(&frames).unwrap();
    // Written out of order, in three formats; a text file and a corrupt png are not frames.
    image::GrayImage::from_pixel(8, 6, image::Luma([2]))
        .save(frames.join("f002.pgm"))
        .unwrap();
    image::RgbImage::from_pixel(8, 6, image::Rgb([10, 20, 30]))
        .save(frames.join("f000.png"))
        .unwrap();
    image::GrayImage::from_pixel(8, 6, image::Luma([1]))
        .save(frames.join("f001.jpg"))
        .unwrap();
    std::fs::write(frames.join("f001b.png"), b"not a png").unwrap();
    std::fs::write(frames.join("notes.txt"), b"x").unwrap();

    let start = Time {
        sec: 1_700_000_000,
        nanosec: 0,
    };
    let mut src = ImageFiles::open(options(
        frames.display().to_string(),
        &calib,
        FileStamps::Rate { hz: 4.0, start },
    ))
    .unwrap();
    assert_eq!(src.files().len(), 4, "{:?}", src.files());
    let got = all(&mut src);
    assert_eq!(src.skipped(), 1, "the corrupt png is skipped");
    assert_eq!(got.len(), 3);
    // Sorted by name; the skipped file keeps its slot on the timeline.
    let stamps: Vec<u64> = got.iter().map(|f| f.image.stamp().as_nanos()).collect();
    let s0 = start.as_nanos();
    assert_eq!(stamps, vec![s0, s0 + 250_000_000, s0 + 750_000_000]);
    let ImageMessage::Raw(first) = &got[0].image else {
        panic!("raw")
    };
    assert_eq!(first.encoding, "bgr8");
    assert_eq!(&first.data[..3], &[30, 20, 10]);
    let ImageMessage::Raw(last) = &got[2].image else {
        panic!("raw")
    };
    assert_eq!((last.encoding.as_str(), last.data[0]), ("mono8", 2));
    for f in &got {
        let info = f.camera_info.as_ref().expect("calibration on every frame");
        assert_eq!(info.header.stamp, f.image.stamp());
        assert_eq!(info.header.frame_id, "cam_optical");
        let back = CameraModel::from_camera_info(info).unwrap();
        assert_eq!(back, model(8, 6));
        assert_eq!(
            f.timeline,
            Some(Duration::from_nanos(f.image.stamp().as_nanos()))
        );
    }
}

#[test]
fn a_glob_with_mtime_stamps() {
    let dir = tempfile::tempdir().unwrap();
    let calib = dir.path().join("camera.yaml");
    std::fs::write(&calib, model(4, 4).to_calibration_yaml("cam")).unwrap();
    let base = SystemTime::UNIX_EPOCH + Duration::from_secs(1_600_000_000);
    for (i, name) in ["b.png", "a.png", "c.jpg"].iter().enumerate() {
        let p = dir.path().join(name);
        image::GrayImage::new(4, 4).save(&p).unwrap();
        let f = std::fs::File::options().write(true).open(&p).unwrap();
        f.set_modified(base + Duration::from_millis(100 * i as u64))
            .unwrap();
    }
    let pattern = format!("{}/*.png", dir.path().display());
    let mut src = ImageFiles::open(options(pattern, &calib, FileStamps::Mtime)).unwrap();
    let got = all(&mut src);
    // Only the pngs, sorted by name: a.png (mtime +100 ms), b.png (+0).
    let stamps: Vec<u64> = got.iter().map(|f| f.image.stamp().as_nanos()).collect();
    assert_eq!(
        stamps,
        vec![1_600_000_000_100_000_000, 1_600_000_000_000_000_000]
    );
}

#[test]
fn no_files_or_a_bad_calibration_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let calib = dir.path().join("camera.yaml");
    std::fs::write(&calib, model(4, 4).to_calibration_yaml("cam")).unwrap();
    let pattern = format!("{}/*.png", dir.path().display());
    let e = ImageFiles::open(options(pattern.clone(), &calib, FileStamps::Mtime))
        .err()
        .expect("no files")
        .to_string();
    assert!(e.contains(&pattern) && e.contains("no image files"), "{e}");
    let e = ImageFiles::open(options(
        dir.path().display().to_string(),
        &calib,
        FileStamps::Mtime,
    ))
    .err()
    .expect("empty folder")
    .to_string();
    assert!(e.contains("a folder") && e.contains("png"), "{e}");
    image::GrayImage::new(4, 4)
        .save(dir.path().join("a.png"))
        .unwrap();
    let missing = dir.path().join("nope.yaml");
    let e = ImageFiles::open(options(pattern.clone(), &missing, FileStamps::Mtime))
        .err()
        .expect("no calibration")
        .to_string();
    assert!(e.contains("nope.yaml"), "{e}");
    let e = ImageFiles::open(options(
        pattern,
        &calib,
        FileStamps::Rate {
            hz: 0.0,
            start: Time::default(),
        },
    ))
    .err()
    .expect("bad rate")
    .to_string();
    assert!(e.contains("rate 0"), "{e}");
}

fn image(stamp: u64, value: u8) -> Image {
    Image {
        header: Header {
            stamp: Time::from_nanos(stamp),
            frame_id: "cam".into(),
        },
        height: 2,
        width: 2,
        encoding: "mono8".into(),
        is_bigendian: 0,
        step: 2,
        data: vec![value; 4],
    }
}

fn info(stamp: u64, fx: f64) -> CameraInfo {
    let k = nalgebra::Matrix3::new(fx, 0.0, 1.0, 0.0, fx, 1.0, 0.0, 0.0, 1.0);
    CameraModel::new(2, 2, k, Distortion::None).to_camera_info(Header {
        stamp: Time::from_nanos(stamp),
        frame_id: "cam".into(),
    })
}

#[test]
fn a_bag_pairs_images_with_the_camera_info_of_their_stamp() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bag");
    let mut w = BagWriter::create(&path, WriterOptions::default()).unwrap();
    // Frame 1 comes before any CameraInfo; frame 3's CameraInfo has another stamp (the newest
    // one applies); a ground-truth topic is not a frame.
    w.write("/camera/image_raw", 10, &image(1_000, 1)).unwrap();
    w.write("/camera/camera_info", 20, &info(2_000, 100.0))
        .unwrap();
    w.write("/camera/image_raw", 21, &image(2_000, 2)).unwrap();
    w.write("/camera/camera_info", 30, &info(2_500, 200.0))
        .unwrap();
    w.write("/camera/image_raw", 31, &image(3_000, 3)).unwrap();
    w.write(
        "/ground_truth/tf",
        32,
        &skytrack_msgs::tf2_msgs::TFMessage::default(),
    )
    .unwrap();
    w.finish().unwrap();
    let mut src = BagSource::open(BagSourceOptions {
        path: path.clone(),
        image_topic: "/camera/image_raw".into(),
        info_topic: "/camera/camera_info".into(),
    })
    .unwrap();
    assert!(src.describe().contains(&path.display().to_string()));
    let got = all(&mut src);
    assert_eq!(got.len(), 3);
    assert_eq!(got[0].camera_info, None);
    assert_eq!(got[1].camera_info.as_ref().map(|i| i.k[0]), Some(100.0));
    assert_eq!(got[2].camera_info.as_ref().map(|i| i.k[0]), Some(200.0));
    let timeline: Vec<_> = got.iter().map(|f| f.timeline).collect();
    assert_eq!(
        timeline,
        vec![
            Some(Duration::from_nanos(10)),
            Some(Duration::from_nanos(21)),
            Some(Duration::from_nanos(31))
        ]
    );
    assert!(got.iter().all(|f| f.topic == "/camera/image_raw"));

    let e = BagSource::open(BagSourceOptions {
        path: path.clone(),
        image_topic: "/other/image".into(),
        info_topic: "/camera/camera_info".into(),
    })
    .err()
    .expect("no images there")
    .to_string();
    assert!(
        e.contains("/other/image")
            && e.contains("/other/image/compressed")
            && e.contains("/ground_truth/tf"),
        "{e}"
    );
}
