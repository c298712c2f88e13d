//! Bit-exactness against `cv2.remap` (INTER_LINEAR, BORDER_CONSTANT 0, `convertMaps`
//! fixed-point maps) on maps that exercise every path of the kernels: interior blocks, source
//! borders, NaN and far-away entries, odd widths, the bottom right source pixel, and a
//! lens-like map; gray and BGR, serial and parallel. Runs `tests/python/remap_opencv_peer.py`.

use skytrack_camera::RectifyMap;
use skytrack_undistort::RemapTable;

#[path = "support/splitmix.rs"]
mod splitmix;
use splitmix::Rng;

struct Case {
    name: String,
    map: RectifyMap,
    src_width: u32,
    src_height: u32,
    channels: usize,
    src: Vec<u8>,
}

fn cases() -> Vec<Case> {
    let mut rng = Rng(0x0CF2_E3A9);
    let mut cases = Vec::new();
    for i in 0..60 {
        let channels = if i % 2 == 0 { 1 } else { 3 };
        let (sw, sh) = (2 + rng.below(60) as u32, 2 + rng.below(40) as u32);
        let (w, h) = (1 + rng.below(70) as u32, 1 + rng.below(20) as u32);
        let margin = rng.float(0.0, 3.0);
        let lens = i % 3 == 0;
        let (mut map_x, mut map_y) = (Vec::new(), Vec::new());
        for y in 0..h {
            for x in 0..w {
                let (mx, my) = if lens {
                    // smooth barrel-like map over the whole source, a little beyond its edges
                    let (u, v) = (
                        x as f32 / w.max(2) as f32 * 2.0 - 1.0,
                        y as f32 / h.max(2) as f32 * 2.0 - 1.0,
                    );
                    let s = 1.0 - 0.15 * (u * u + v * v);
                    (
                        (sw as f32 - 1.0) * (0.5 + 0.55 * u * s),
                        (sh as f32 - 1.0) * (0.5 + 0.55 * v * s),
                    )
                } else {
                    let value = |rng: &mut Rng, size: u32| match rng.below(30) {
                        0 => f32::NAN,
                        1 => 1e9,
                        2 => -1e9,
                        3 => rng.below(u64::from(size)) as f32,
                        // the bottom right source pixel, whose loads end at the buffer's end
                        4 => size as f32 - 1.5 + rng.float(0.0, 0.49),
                        _ => rng.float(-margin, size as f32 - 1.0 + margin),
                    };
                    (value(&mut rng, sw), value(&mut rng, sh))
                };
                map_x.push(mx);
                map_y.push(my);
            }
        }
        let src = (0..(sw * sh) as usize * channels)
            .map(|_| rng.next() as u8)
            .collect();
        cases.push(Case {
            name: format!("case{i}"),
            map: RectifyMap {
                width: w,
                height: h,
                map_x,
                map_y,
            },
            src_width: sw,
            src_height: sh,
            channels,
            src,
        });
    }
    cases
}

fn f32_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|f| f.to_le_bytes()).collect()
}

#[test]
fn remap_equals_opencv_bit_for_bit() {
    let dir = tempfile::tempdir().expect("temp dir");
    let cases = cases();
    let mut list = String::new();
    for case in &cases {
        let m = &case.map;
        list += &format!(
            "{} {} {} {} {} {}\n",
            case.name, m.width, m.height, case.src_width, case.src_height, case.channels
        );
        for (suffix, bytes) in [
            ("map_x.f32", f32_bytes(&m.map_x)),
            ("map_y.f32", f32_bytes(&m.map_y)),
            ("src.u8", case.src.clone()),
        ] {
            let path = dir.path().join(format!("{}.{suffix}", case.name));
            std::fs::write(&path, bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        }
    }
    std::fs::write(dir.path().join("cases.txt"), list).expect("cases.txt");
    let reply = skytrack_pypeer::run_stdout(
        "remap_opencv_peer.py",
        &[dir.path().to_str().expect("UTF-8 temp path")],
    );
    assert_eq!(reply.trim(), format!("ok {}", cases.len()), "peer reply");

    for case in &cases {
        let m = &case.map;
        let c = case.channels;
        let path = dir.path().join(format!("{}.out.u8", case.name));
        let opencv = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let table = RemapTable::from_map(m, case.src_width, case.src_height)
            .unwrap_or_else(|e| panic!("{}: {e}", case.name));
        let stride = m.width as usize * c;
        let mut serial = vec![0xA5u8; stride * m.height as usize];
        let mut parallel = serial.clone();
        table
            .remap(
                &case.src,
                case.src_width as usize * c,
                c,
                &mut serial,
                stride,
            )
            .unwrap_or_else(|e| panic!("{}: {e}", case.name));
        table
            .remap_parallel(
                &case.src,
                case.src_width as usize * c,
                c,
                &mut parallel,
                stride,
            )
            .unwrap_or_else(|e| panic!("{}: {e}", case.name));
        assert_eq!(opencv.len(), serial.len(), "{}: output size", case.name);
        for (label, ours) in [("serial", &serial), ("parallel", &parallel)] {
            if let Some(i) = (0..ours.len()).find(|&i| ours[i] != opencv[i]) {
                let p = i / c;
                panic!(
                    "{} ({c} channels, source {}x{}, {} kernel, {label}): pixel ({}, {}) map \
                     ({}, {}) channel {}: ours {} vs OpenCV {}",
                    case.name,
                    case.src_width,
                    case.src_height,
                    skytrack_undistort::kernel_name(),
                    p % m.width as usize,
                    p / m.width as usize,
                    m.map_x[p],
                    m.map_y[p],
                    i % c,
                    ours[i],
                    opencv[i]
                );
            }
        }
    }
}
