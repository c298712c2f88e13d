//! Property tests: no input makes the decoders panic, and encode -> decode round trips are exact
//! where the format is lossless.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test/example stops with its message

use proptest::prelude::*;
use skytrack_image::{
    BayerPattern, CompressedFormat, EncodeOptions, Image8, SUPPORTED_ENCODINGS, Target,
    decode_compressed, decode_image, encode_compressed, encode_image, encode_image_with,
};
use skytrack_msgs::sensor_msgs::{CompressedImage, Image};

fn image(channels: u8, max: u32) -> impl Strategy<Value = Image8> {
    (1..=max, 1..=max).prop_flat_map(move |(w, h)| {
        proptest::collection::vec(any::<u8>(), (w * h * channels as u32) as usize)
            .prop_map(move |data| Image8::from_vec(w, h, channels, data).expect("sized to fit"))
    })
}

fn encoding() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => proptest::sample::select(SUPPORTED_ENCODINGS).prop_map(str::to_owned),
        1 => "[a-z0-9_]{0,12}",
    ]
}

fn target() -> impl Strategy<Value = Target> {
    prop_oneof![Just(Target::Gray), Just(Target::Bgr)]
}

/// Any message: sizes, steps and data lengths that mostly do not fit together.
fn any_message() -> impl Strategy<Value = Image> {
    (
        encoding(),
        0u32..24,
        0u32..24,
        0u32..120,
        any::<u8>(),
        prop_oneof![Just(None), (0usize..3000).prop_map(Some)],
    )
        .prop_map(|(encoding, width, height, step, is_bigendian, len)| {
            // Half of the time the data length is what the step and height ask for.
            let len = len.unwrap_or(step as usize * height as usize);
            let data = (0..len).map(|i| (i * 31 % 251) as u8).collect();
            Image {
                width,
                height,
                encoding,
                is_bigendian,
                step,
                data,
                ..Default::default()
            }
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn decode_never_panics(msg in any_message(), target in target()) {
        if let Ok(img) = decode_image(&msg, "/prop", target) {
            prop_assert_eq!((img.width(), img.height()), (msg.width, msg.height));
            prop_assert_eq!(img.channels(), if target == Target::Gray { 1 } else { 3 });
            prop_assert_eq!(img.rows().map(<[u8]>::len).sum::<usize>(), (msg.width * msg.height * img.channels() as u32) as usize);
        }
    }

    #[test]
    fn errors_name_the_topic(msg in any_message(), target in target()) {
        if let Err(e) = decode_image(&msg, "/camera/image_raw", target) {
            prop_assert!(e.to_string().contains("/camera/image_raw"), "{}", e);
        }
    }

    #[test]
    fn compressed_garbage_never_panics(data in proptest::collection::vec(any::<u8>(), 0..300), format in "[a-z; ]{0,20}", target in target(), sig in 0u8..3) {
        let mut data = data;
        // Give some of them a real signature so the decoders get past it.
        match sig {
            1 => data.splice(0..0, [0xff, 0xd8, 0xff]).for_each(drop),
            2 => data.splice(0..0, *b"\x89PNG\r\n\x1a\n").for_each(drop),
            _ => {}
        }
        let _ = decode_compressed(&CompressedImage { format, data, ..Default::default() }, "/prop/compressed", target);
    }

    #[test]
    fn truncated_compressed_never_panics(img in image(3, 24), cut in 0.0f64..1.0, png in any::<bool>()) {
        let fmt = if png { CompressedFormat::Png } else { CompressedFormat::Jpeg { quality: 80 } };
        let mut msg = encode_compressed(&img, fmt).unwrap();
        msg.data.truncate((msg.data.len() as f64 * cut) as usize);
        let _ = decode_compressed(&msg, "/prop/compressed", Target::Bgr);
    }

    #[test]
    fn colour_encodings_round_trip_exactly(img in image(3, 20), enc in proptest::sample::select(&["bgr8", "rgb8", "bgra8", "rgba8", "8UC3"][..]), padding in 0u32..9) {
        let msg = encode_image_with(&img, enc, EncodeOptions { row_padding: padding, ..Default::default() }).unwrap();
        prop_assert_eq!(msg.step as usize, img.row_bytes() / 3 * if enc.ends_with("a8") { 4 } else { 3 } + padding as usize);
        prop_assert_eq!(decode_image(&msg, "/prop", Target::Bgr).unwrap(), img.clone());
        prop_assert_eq!(decode_image(&msg, "/prop", Target::Gray).unwrap(), skytrack_image::to_gray(&img));
    }

    #[test]
    fn gray_encodings_round_trip_exactly(img in image(1, 20), enc in proptest::sample::select(&["mono8", "mono16", "8UC1", "16UC1"][..]), big_endian in any::<bool>(), padding in 0u32..9) {
        let msg = encode_image_with(&img, enc, EncodeOptions { big_endian, row_padding: padding }).unwrap();
        prop_assert_eq!(decode_image(&msg, "/prop", Target::Gray).unwrap(), img.clone());
        prop_assert_eq!(decode_image(&msg, "/prop", Target::Bgr).unwrap(), skytrack_image::to_bgr(&img));
    }

    #[test]
    fn bayer_keeps_the_sampled_values(img in image(3, 20), p in proptest::sample::select(&[BayerPattern::Rggb, BayerPattern::Bggr, BayerPattern::Gbrg, BayerPattern::Grbg][..]), padding in 0u32..5) {
        let msg = encode_image_with(&img, p.encoding(), EncodeOptions { row_padding: padding, ..Default::default() }).unwrap();
        let bgr = decode_image(&msg, "/prop", Target::Bgr).unwrap();
        let (w, h) = (img.width(), img.height());
        // The border rows and columns repeat their inner neighbours (as OpenCV's), except in
        // images too small to have an interior.
        let inner = |n: u32| if n >= 3 { 1..n - 1 } else { 0..n };
        for y in inner(h) {
            for x in inner(w) {
                let c = p.channel_at(x as usize, y as usize);
                prop_assert_eq!(bgr.pixel(x, y)[c], img.pixel(x, y)[c], "{:?} at ({}, {})", p, x, y);
            }
        }
        // Padding does not change the result.
        let packed = decode_image(&encode_image(&img, p.encoding()).unwrap(), "/prop", Target::Gray).unwrap();
        prop_assert_eq!(decode_image(&msg, "/prop", Target::Gray).unwrap(), packed);
    }

    #[test]
    fn yuv_round_trips_gray_within_a_level(img in image(1, 16), enc in proptest::sample::select(&["yuv422", "yuv422_yuy2", "uyvy", "yuyv"][..]), padding in 0u32..5) {
        // 4:2:2 keeps Y per pixel and quantizes to video range: gray survives within one level.
        let even = Image8::from_vec(img.width() * 2, img.height(), 1, img.rows().flat_map(|r| r.iter().flat_map(|&g| [g, g])).collect()).unwrap();
        let msg = encode_image_with(&even, enc, EncodeOptions { row_padding: padding, ..Default::default() }).unwrap();
        for target in [Target::Gray, Target::Bgr] {
            let back = skytrack_image::to_gray(&decode_image(&msg, "/prop", target).unwrap());
            for (a, b) in back.data().iter().zip(even.data()) {
                prop_assert!(a.abs_diff(*b) <= 1, "{} {:?}: {} vs {}", enc, target, a, b);
            }
        }
    }

    #[test]
    fn png_round_trips_exactly(img in prop_oneof![image(3, 24), image(1, 24)]) {
        let msg = encode_compressed(&img, CompressedFormat::Png).unwrap();
        let target = if img.channels() == 1 { Target::Gray } else { Target::Bgr };
        prop_assert_eq!(decode_compressed(&msg, "/prop/compressed", target).unwrap(), img);
    }

    #[test]
    fn jpeg_keeps_the_size(img in image(3, 24), quality in 1u8..=100) {
        let msg = encode_compressed(&img, CompressedFormat::Jpeg { quality }).unwrap();
        prop_assert!(msg.format.contains("jpeg"));
        let back = decode_compressed(&msg, "/prop/compressed", Target::Gray).unwrap();
        prop_assert_eq!((back.width(), back.height(), back.channels()), (img.width(), img.height(), 1));
    }
}

#[test]
fn odd_width_yuv_is_an_error_not_a_panic() {
    let msg = Image {
        width: 3,
        height: 2,
        encoding: "yuv422".into(),
        step: 6,
        data: vec![0; 12],
        ..Default::default()
    };
    let e = decode_image(&msg, "/cam", Target::Bgr)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("/cam") && e.contains("yuv422") && e.contains('3'),
        "{e}"
    );
}

#[test]
fn size_errors_name_the_numbers() {
    let msg = Image {
        width: 4,
        height: 3,
        encoding: "bgr8".into(),
        step: 12,
        data: vec![0; 35],
        ..Default::default()
    };
    let e = decode_image(&msg, "/cam", Target::Bgr)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("/cam") && e.contains("bgr8") && e.contains("36") && e.contains("35"),
        "{e}"
    );
    let msg = Image {
        width: 4,
        height: 3,
        encoding: "rgba8".into(),
        step: 12,
        data: vec![0; 36],
        ..Default::default()
    };
    let e = decode_image(&msg, "/cam", Target::Bgr)
        .unwrap_err()
        .to_string();
    assert!(e.contains("step 12") && e.contains("16 bytes"), "{e}");
    let msg = Image {
        width: 4,
        height: 3,
        encoding: "bayer_xyz8".into(),
        step: 4,
        data: vec![0; 12],
        ..Default::default()
    };
    let e = decode_image(&msg, "/cam", Target::Bgr)
        .unwrap_err()
        .to_string();
    assert!(e.contains("bayer_xyz8") && e.contains("/cam"), "{e}");
}

#[test]
fn frame_sized_decodes_reuse_buffers_without_stale_pixels() {
    // Large enough for the buffer pool: a recycled buffer must not leak the previous frame.
    let (w, h) = (1024u32, 768u32);
    let white = Image8::filled(w, h, 3, 255).unwrap();
    let black = Image8::filled(w, h, 3, 0).unwrap();
    for enc in ["bayer_rggb8", "yuv422", "rgb8"] {
        let a = decode_image(&encode_image(&white, enc).unwrap(), "/t", Target::Bgr).unwrap();
        drop(a);
        let b = decode_image(&encode_image(&black, enc).unwrap(), "/t", Target::Bgr).unwrap();
        assert!(
            b.data().iter().all(|&v| v == 0),
            "{enc}: stale pixels in a reused buffer"
        );
        let keep = b.clone();
        drop(b);
        let c = decode_image(&encode_image(&white, enc).unwrap(), "/t", Target::Bgr).unwrap();
        // The clone still holds its buffer, so the new frame cannot have taken it.
        assert!(
            keep.data().iter().all(|&v| v == 0),
            "{enc}: shared buffer was reused"
        );
        assert!(c.data().iter().all(|&v| v == 255), "{enc}");
    }
}

proptest! {
    #[test]
    fn owned_decode_equals_borrowed(msg in any_message(), target in target()) {
        let borrowed = decode_image(&msg, "/prop", target).map_err(|e| e.to_string());
        let owned = skytrack_image::decode_image_owned(msg, "/prop", target).map_err(|e| e.to_string());
        prop_assert_eq!(owned, borrowed);
    }
}

#[test]
fn owned_decode_keeps_the_buffer() {
    let img = Image8::filled(5, 3, 3, 9).unwrap();
    let msg = encode_image_with(
        &img,
        "bgr8",
        EncodeOptions {
            row_padding: 3,
            ..Default::default()
        },
    )
    .unwrap();
    let ptr = msg.data.as_ptr();
    let frame = skytrack_image::decode_image_owned(msg, "/t", Target::Bgr).unwrap();
    assert_eq!(frame.data().as_ptr(), ptr);
    assert_eq!((frame.stride(), frame), (18, img));
}

#[test]
fn empty_frames_encode_without_panicking() {
    for (w, h) in [(0, 0), (0, 4), (4, 0)] {
        let img = Image8::from_vec(w, h, 3, vec![]).unwrap();
        for enc in SUPPORTED_ENCODINGS {
            let padded = encode_image_with(
                &img,
                enc,
                EncodeOptions {
                    row_padding: 2,
                    ..Default::default()
                },
            );
            if let Ok(msg) = padded {
                assert!(
                    decode_image(&msg, "/t", Target::Bgr).is_err(),
                    "{enc} {w}x{h} decodes as non-empty"
                );
            }
        }
        for fmt in [
            CompressedFormat::Png,
            CompressedFormat::Jpeg { quality: 75 },
        ] {
            let _ = encode_compressed(&img, fmt);
        }
        assert_eq!(skytrack_image::to_gray(&img).data().len(), 0);
    }
}
