//! The threaded runtime against the sequential `FrameProcessor` on the bundled bag, and its
//! behaviour under failure and overload.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test/example stops with its message

use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use skytrack_bag::BagReader;
use skytrack_config::Config;
use skytrack_msgs::sensor_msgs::{CameraInfo, CompressedImage};
use skytrack_pipeline::{
    EntryPolicy, FrameProcessor, ImageMessage, PipelineError, Runtime, RuntimeOptions,
    RuntimeOutput, SinkEvent,
};

fn bag() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../bags/thesis_short")
}

fn config() -> Config {
    Config::load(&bag().join("config.yaml")).unwrap()
}

/// The bag's CameraInfo and Image messages in log order.
enum Msg {
    Info(Box<CameraInfo>),
    Image(CompressedImage),
}

fn messages(config: &Config) -> Vec<Msg> {
    let reader = BagReader::open(bag()).unwrap();
    let compressed = format!("{}/compressed", config.camera.image_topic);
    let topics = [compressed.as_str(), config.camera.info_topic.as_str()];
    reader
        .messages(Some(&topics))
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            if m.topic == config.camera.info_topic {
                Msg::Info(Box::new(m.decode::<CameraInfo>().unwrap()))
            } else {
                Msg::Image(m.decode::<CompressedImage>().unwrap())
            }
        })
        .collect()
}

fn run_runtime(config: &Config, msgs: &[Msg], policy: EntryPolicy) -> Vec<RuntimeOutput> {
    let outputs = Arc::new(Mutex::new(Vec::new()));
    let sink_outputs = outputs.clone();
    let runtime = Runtime::start(config, RuntimeOptions::new(policy), move |e: SinkEvent| {
        match e {
            SinkEvent::Output(o) => sink_outputs.lock().unwrap().push(*o),
            SinkEvent::Skipped(s) => panic!("skipped {s:?}"),
        }
        Ok(())
    })
    .unwrap();
    push_all(&runtime, msgs);
    let (_, stats) = runtime.finish().unwrap();
    assert_eq!(stats.drops(), 0);
    outputs.lock().unwrap().drain(..).collect()
}

#[test]
fn runtime_results_are_the_frame_processors_in_both_tag_modes() {
    for tracking in [false, true] {
        let mut config = config();
        config.tags.tracking.enabled = tracking;
        let msgs = messages(&config);
        let compressed_topic = format!("{}/compressed", config.camera.image_topic);
        let mut processor = FrameProcessor::new(&config).unwrap();
        let mut expected = Vec::new();
        for m in &msgs {
            match m {
                Msg::Info(i) => processor.push_camera_info(i),
                Msg::Image(i) => expected.push(
                    processor
                        .process(&compressed_topic, &ImageMessage::Compressed(i.clone()))
                        .unwrap()
                        .unwrap(),
                ),
            }
        }
        let got = run_runtime(&config, &msgs, EntryPolicy::Block);
        assert_eq!(got.len(), expected.len(), "tracking {tracking}");
        assert!(expected.len() >= 8);
        for (k, (g, e)) in got.iter().zip(&expected).enumerate() {
            let c = &g.cameras[0];
            assert_eq!(c.tags, e.tags, "tracking {tracking}, frame {k}: tag stage");
            assert_eq!(
                c.balls, e.balls,
                "tracking {tracking}, frame {k}: ball stage"
            );
            assert_eq!(c.detections, e.detections, "frame {k}: /detections");
            assert_eq!(g.tf, e.tf, "tracking {tracking}, frame {k}: /tf");
            assert_eq!(g.ball_array, e.ball_array, "frame {k}: /balls");
            assert!(!e.tags.robots.is_empty());
        }
    }
}

#[test]
fn a_failing_stage_ends_the_run_with_its_name() {
    let mut config = config();
    config.balls.model = Some(PathBuf::from("/nonexistent/ball.onnx"));
    let msgs = messages(&config);
    let runtime = Runtime::start(
        &config,
        RuntimeOptions::new(EntryPolicy::Block),
        |_: SinkEvent| Ok(()),
    )
    .unwrap();
    let t0 = Instant::now();
    // The producer is never stuck: pushes fail once the stage has failed.
    for (tag, m) in msgs.iter().cycle().take(200).enumerate() {
        let r = match m {
            Msg::Info(i) => runtime.push_camera_info(0, (**i).clone()),
            Msg::Image(i) => runtime.push_image(0, ImageMessage::Compressed(i.clone()), tag as u64),
        };
        if let Err(e) = r {
            assert!(e.to_string().contains("camera/balls"), "{e}");
            break;
        }
    }
    let err = runtime.finish().err().expect("the run must fail");
    let text = err.to_string();
    assert!(
        text.contains("stage camera/balls failed") && text.contains("/nonexistent/ball"),
        "{text}"
    );
    assert!(t0.elapsed() < Duration::from_secs(60));
}

#[test]
fn a_panicking_sink_is_reported_as_the_fusion_stage() {
    let config = config();
    let msgs = messages(&config);
    fn exploding(_: SinkEvent) -> Result<(), PipelineError> {
        panic!("sink exploded")
    }
    let runtime =
        Runtime::start(&config, RuntimeOptions::new(EntryPolicy::Block), exploding).unwrap();
    for (tag, m) in msgs.iter().cycle().take(100).enumerate() {
        let r = match m {
            Msg::Info(i) => runtime.push_camera_info(0, (**i).clone()),
            Msg::Image(i) => runtime.push_image(0, ImageMessage::Compressed(i.clone()), tag as u64),
        };
        if r.is_err() {
            break;
        }
    }
    let err = runtime
        .finish()
        .err()
        .expect("the run must fail")
        .to_string();
    assert!(
        err.contains("stage fusion panicked: sink exploded"),
        "{err}"
    );
}

/// Every message to camera 0, each image tagged with its index.
fn push_all<S: skytrack_pipeline::Sink + 'static>(runtime: &Runtime<S>, msgs: &[Msg]) {
    for (tag, m) in msgs.iter().enumerate() {
        match m {
            Msg::Info(i) => runtime.push_camera_info(0, (**i).clone()).unwrap(),
            Msg::Image(i) => runtime
                .push_image(0, ImageMessage::Compressed(i.clone()), tag as u64)
                .unwrap(),
        }
    }
}

/// The images among `msgs`, in order.
fn images_of(msgs: &[Msg]) -> Vec<CompressedImage> {
    msgs.iter()
        .filter_map(|m| match m {
            Msg::Image(i) => Some(i.clone()),
            _ => None,
        })
        .collect()
}

#[test]
fn drop_oldest_drops_old_frames_never_the_newest_and_stays_bounded() {
    let mut config = config();
    config.pipeline.queue_depth = 2;
    let msgs = messages(&config);
    let info = msgs
        .iter()
        .find_map(|m| match m {
            Msg::Info(i) => Some((**i).clone()),
            _ => None,
        })
        .unwrap();
    let images = images_of(&msgs);
    let tags = Arc::new(Mutex::new(Vec::new()));
    let sink_tags = tags.clone();
    let runtime = Runtime::start(
        &config,
        RuntimeOptions::new(EntryPolicy::DropOldest),
        move |e: SinkEvent| {
            if let SinkEvent::Output(o) = e {
                sink_tags.lock().unwrap().push(o.cameras[0].tag);
            }
            Ok(())
        },
    )
    .unwrap();
    runtime.push_camera_info(0, info).unwrap();
    let n = 60u64;
    let mut max_depth = 0;
    for k in 0..n {
        // The same frame with new stamps, far faster than it is processed.
        let mut img = images[(k as usize) % images.len()].clone();
        img.header.stamp =
            skytrack_msgs::builtin_interfaces::Time::from_nanos(1_000_000_000 + k * 1_000_000);
        let t0 = Instant::now();
        runtime
            .push_image(0, ImageMessage::Compressed(img), k)
            .unwrap();
        assert!(
            t0.elapsed() < Duration::from_millis(200),
            "DropOldest must not wait"
        );
        let s = runtime.stats();
        for st in &s.stages {
            assert!(st.queue_depth <= st.queue_capacity.max(1) + 1, "{st:?}");
        }
        max_depth = max_depth.max(s.stage("camera/decode").unwrap().queue_depth);
    }
    let (_, stats) = runtime.finish().unwrap();
    let done = tags.lock().unwrap().clone();
    let decode = stats.stage("camera/decode").unwrap();
    assert!(decode.drops > 0, "{stats:?}");
    assert_eq!(
        decode.drops + decode.frames,
        n,
        "every frame is processed or counted dropped"
    );
    assert_eq!(done.last(), Some(&(n - 1)), "the newest frame is processed");
    assert!(done.windows(2).all(|w| w[0] < w[1]), "in order: {done:?}");
    // At most two frames (queue depth 2) and the one CameraInfo, which is never dropped for a
    // frame and waits beside them until the decode thread takes it.
    assert!(max_depth <= 3, "{max_depth}");
    let e2e = stats.stage("end_to_end").unwrap();
    assert_eq!(e2e.frames, done.len() as u64);
    assert!(e2e.latency_total.p50_ms > 0.0);
    let diag = stats.to_diagnostics(Default::default(), "skytrack");
    assert!(
        diag.status
            .iter()
            .any(|s| s.name == "skytrack: camera/tags")
    );
}

#[test]
fn an_image_before_any_calibration_is_skipped_in_order_and_the_rest_processed() {
    let config = config();
    let msgs = messages(&config);
    let first = images_of(&msgs)[0].clone();
    let events = Arc::new(Mutex::new(Vec::new()));
    let sink_events = events.clone();
    let runtime = Runtime::start(
        &config,
        RuntimeOptions::new(EntryPolicy::Block),
        move |e: SinkEvent| {
            sink_events.lock().unwrap().push(match e {
                SinkEvent::Skipped(s) => format!("skipped {}: {}", s.tag, s.reason),
                SinkEvent::Output(o) => format!("output {}", o.cameras[0].tag),
            });
            Ok(())
        },
    )
    .unwrap();
    runtime
        .push_image(0, ImageMessage::Compressed(first), 1000)
        .unwrap();
    push_all(&runtime, &msgs);
    let (_sink, _stats) = runtime.finish().unwrap();
    let events = events.lock().unwrap().clone();
    assert!(
        events[0].starts_with("skipped 1000: no CameraInfo on /camera/camera_info"),
        "{events:?}"
    );
    assert_eq!(events.len(), 1 + 8, "{events:?}");
    assert!(events[1..].iter().all(|e| e.starts_with("output")));
}
