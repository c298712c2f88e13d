//! Our family tables against OpenCV's aruco AprilTag dictionaries (an independent copy).

use skytrack_tags::FamilyBitmap;
use std::io::Write;

use skytrack_tags::TagFamily;

#[test]
fn bitmaps_agree_with_opencv_aruco_for_every_id() {
    for family in [TagFamily::Tag16h5, TagFamily::Tag25h9, TagFamily::Tag36h11] {
        let mut file = tempfile::NamedTempFile::new().unwrap();
        for id in 0..family.code_count() {
            let b = family.bitmap(id).unwrap();
            let cells: Vec<String> = b.cells.iter().map(|c| c.to_string()).collect();
            writeln!(file, "{id} {}", cells.join(" ")).unwrap();
        }
        file.flush().unwrap();
        let path = file.path().to_str().unwrap();
        let out = skytrack_pypeer::run_stdout("tags_bitmaps.py", &[family.name(), path]);
        assert_eq!(
            out.trim(),
            format!("ok {}", family.code_count()),
            "{family}"
        );
    }
}
