//! `skytrack play`: a bag's messages onto DDS at recorded speed (times `rate`), like
//! `ros2 bag play`. Payloads go out byte for byte as recorded, so any message type plays,
//! including ones skytrack has no struct for.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use ros2_client::Context;
use ros2_client::dds::rustdds::{
    DomainParticipant, Publisher, QosPolicies, RepresentationIdentifier, bytes::Bytes, no_key,
};
use skytrack_bag::{BagReader, TopicInfo};
use tracing::{info, warn};

use crate::env::DdsEnv;
use crate::{RosError, TF_STATIC_TOPIC, message_type_name, qos};

/// How [`play`] plays a bag.
#[derive(Debug, Clone)]
pub struct PlayOptions {
    /// Speed factor: 2.0 plays twice as fast as recorded.
    pub rate: f64,
    /// Wait before the first message, so that readers discover the new writers first.
    pub delay: Duration,
    /// Play again from the start when the bag ends.
    pub repeat: bool,
    /// Only these topics (all when empty).
    pub topics: Vec<String>,
}

impl Default for PlayOptions {
    fn default() -> Self {
        Self {
            rate: 1.0,
            delay: Duration::from_secs(1),
            repeat: false,
            topics: Vec::new(),
        }
    }
}

/// What [`play`] sent.
#[derive(Debug, Clone, Default)]
pub struct PlaySummary {
    /// Messages written, over every topic and repetition.
    pub messages: u64,
    /// Messages written per topic name.
    pub per_topic: BTreeMap<String, u64>,
    /// Wall time from the end of the start delay to the end of the acknowledgment wait, s.
    pub seconds: f64,
    /// Largest lag behind the schedule, seconds.
    pub max_lag: f64,
}

/// How long the end of play waits for reliable readers to acknowledge.
const ACK_WAIT: Duration = Duration::from_secs(5);

/// A recorded payload without its 4-byte encapsulation header.
struct RawPayload(Bytes);

/// Hands the recorded bytes to RustDDS as they are.
struct RawCdrLe;

impl no_key::SerializerAdapter<RawPayload> for RawCdrLe {
    type Error = std::convert::Infallible;
    fn output_encoding() -> RepresentationIdentifier {
        RepresentationIdentifier::CDR_LE
    }
    fn to_bytes(value: &RawPayload) -> Result<Bytes, Self::Error> {
        Ok(value.0.clone())
    }
}

/// CDR_LE encapsulation as rosbag2 stores it: `00 01`, then two option bytes.
fn strip_encapsulation(data: &[u8]) -> Option<&[u8]> {
    match data {
        [0x00, 0x01, _, _, rest @ ..] => Some(rest),
        _ => None,
    }
}

/// A DDS writer of recorded payloads, as they are.
type RawWriter = no_key::DataWriter<RawPayload, RawCdrLe>;

/// The writers of every played topic, by topic name, with the DDS entities that must outlive
/// them (fields drop in order: writers first, the context last).
struct Writers {
    by_topic: BTreeMap<String, RawWriter>,
    _publisher: Publisher,
    _participant: DomainParticipant,
    _context: Context,
}

/// Plays `bag` until it ends (or forever with `repeat`), or until `stop` is set.
pub fn play(
    bag: &Path,
    env: &DdsEnv,
    options: &PlayOptions,
    stop: &AtomicBool,
) -> Result<PlaySummary, RosError> {
    if !(options.rate.is_finite() && options.rate > 0.0) {
        return Err(RosError::Rate(options.rate));
    }
    let path = bag.display().to_string();
    let bag_err = |source| RosError::Bag {
        path: path.clone(),
        source,
    };
    let reader = BagReader::open(bag).map_err(bag_err)?;
    let topics = played_topics(&reader, options, &path);
    let writers = create_writers(env, &topics)?;
    info!(
        "playing {} topics of {path} at rate {} on domain {}{}",
        writers.by_topic.len(),
        options.rate,
        env.domain_id,
        if env.localhost_only {
            " (localhost only)"
        } else {
            ""
        }
    );
    sleep_unless_stopped(options.delay, stop);

    let started = Instant::now();
    let mut summary = PlaySummary::default();
    let filter: Vec<&str> = writers.by_topic.keys().map(String::as_str).collect();
    loop {
        play_once(
            &reader,
            &filter,
            &writers.by_topic,
            options,
            stop,
            &path,
            &mut summary,
        )?;
        if !options.repeat || stop.load(Ordering::Relaxed) {
            break;
        }
    }
    wait_for_acknowledgments(&writers.by_topic);
    summary.seconds = started.elapsed().as_secs_f64();
    Ok(summary)
}

/// The bag's topics that `options` asks for; a wanted topic the bag lacks is only warned about,
/// so one misspelt name does not stop the others playing.
fn played_topics(reader: &BagReader, options: &PlayOptions, path: &str) -> Vec<TopicInfo> {
    let topics: Vec<_> = reader
        .topics()
        .into_iter()
        .filter(|t| options.topics.is_empty() || options.topics.contains(&t.name))
        .collect();
    for wanted in &options.topics {
        if !topics.iter().any(|t| &t.name == wanted) {
            warn!(
                "topic {wanted} is not in {path}; its topics: {}",
                names(reader)
            );
        }
    }
    topics
}

/// One writer per played topic, all created before the first message so that readers can
/// discover them during the delay.
fn create_writers(env: &DdsEnv, topics: &[TopicInfo]) -> Result<Writers, RosError> {
    let context = env.context()?;
    let participant = context.domain_participant();
    let publisher = participant
        .create_publisher(&QosPolicies::from(&qos::default_profile()))
        .map_err(|e| RosError::Participant {
            domain_id: env.domain_id,
            reason: format!("{e:?}"),
        })?;
    let mut writers = BTreeMap::new();
    for t in topics {
        let profile = if t.name == TF_STATIC_TOPIC {
            // Several static broadcasters may have been recorded; keep them all for late joiners.
            qos::tf_static_profile().history(ros2_client::qos::History::KeepLast { depth: 100 })
        } else {
            qos::default_profile()
        };
        let endpoint_err = |reason: String| RosError::Endpoint {
            what: "writer",
            topic: t.name.clone(),
            type_name: t.type_name.clone(),
            reason,
        };
        let type_name = message_type_name(&t.name, &t.type_name)?;
        let dds_name = format!("rt/{}", t.name.trim_start_matches('/'));
        let topic = context
            .create_topic(dds_name, type_name, &profile)
            .map_err(|e| endpoint_err(format!("{e:?}")))?;
        let writer = publisher
            .create_datawriter_no_key::<RawPayload, RawCdrLe>(
                &topic,
                Some(QosPolicies::from(&profile)),
            )
            .map_err(|e| endpoint_err(format!("{e:?}")))?;
        writers.insert(t.name.clone(), writer);
    }
    Ok(Writers {
        by_topic: writers,
        _publisher: publisher,
        _participant: participant,
        _context: context,
    })
}

/// One pass over the bag, each message at its recorded offset from the first (divided by the
/// rate); a message already late goes out at once and counts toward `max_lag`.
fn play_once(
    reader: &BagReader,
    filter: &[&str],
    writers: &BTreeMap<String, RawWriter>,
    options: &PlayOptions,
    stop: &AtomicBool,
    path: &str,
    summary: &mut PlaySummary,
) -> Result<(), RosError> {
    let bag_err = |source| RosError::Bag {
        path: path.to_owned(),
        source,
    };
    let round_start = Instant::now();
    let mut first_log_time = None;
    for m in reader.messages(Some(filter)).map_err(bag_err)? {
        if stop.load(Ordering::Relaxed) {
            break;
        }
        let m = m.map_err(bag_err)?;
        let t0 = *first_log_time.get_or_insert(m.log_time);
        let offset = Duration::from_nanos(m.log_time.saturating_sub(t0)).div_f64(options.rate);
        let due = round_start + offset;
        let now = Instant::now();
        if due > now {
            sleep_unless_stopped(due - now, stop);
        } else {
            summary.max_lag = summary.max_lag.max((now - due).as_secs_f64());
        }
        let Some(writer) = writers.get(&m.topic) else {
            continue;
        };
        let payload = strip_encapsulation(&m.data).ok_or_else(|| RosError::Encapsulation {
            path: path.to_owned(),
            topic: m.topic.clone(),
            log_time: m.log_time,
            header: m.data.iter().take(4).copied().collect(),
        })?;
        writer
            .write(RawPayload(Bytes::copy_from_slice(payload)), None)
            .map_err(|e| RosError::Publish {
                topic: m.topic.clone(),
                reason: e.to_string(),
            })?;
        summary.messages += 1;
        *summary.per_topic.entry(m.topic).or_default() += 1;
    }
    Ok(())
}

/// Reliable readers may still be repairing the last samples: keep the writers until they
/// acknowledged, within a bound.
fn wait_for_acknowledgments(writers: &BTreeMap<String, RawWriter>) {
    let deadline = Instant::now() + ACK_WAIT;
    for (topic, writer) in writers {
        let left = deadline.saturating_duration_since(Instant::now());
        if !matches!(writer.wait_for_acknowledgments(left), Ok(true)) {
            warn!(
                "not every reader acknowledged the last messages on {topic} within {} s",
                ACK_WAIT.as_secs()
            );
        }
    }
}

fn names(reader: &BagReader) -> String {
    reader
        .topics()
        .iter()
        .map(|t| t.name.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

fn sleep_unless_stopped(d: Duration, stop: &AtomicBool) {
    let end = Instant::now() + d;
    loop {
        let now = Instant::now();
        if now >= end || stop.load(Ordering::Relaxed) {
            return;
        }
        std::thread::sleep((end - now).min(Duration::from_millis(50)));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_little_endian_cdr_is_stripped() {
        assert_eq!(
            strip_encapsulation(&[0, 1, 0, 0, 7, 8]),
            Some(&[7u8, 8][..])
        );
        assert_eq!(strip_encapsulation(&[0, 1, 0, 0]), Some(&[][..]));
        assert_eq!(strip_encapsulation(&[0, 0, 0, 0, 7]), None);
        assert_eq!(strip_encapsulation(&[0, 1]), None);
        assert_eq!(strip_encapsulation(&[]), None);
    }

    #[test]
    fn bad_rates_are_refused_before_anything_starts() {
        let stop = AtomicBool::new(false);
        for rate in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let o = PlayOptions {
                rate,
                ..Default::default()
            };
            let e = play(Path::new("/nonexistent"), &DdsEnv::default(), &o, &stop)
                .unwrap_err()
                .to_string();
            assert!(e.contains("rate"), "{e}");
        }
    }

    #[test]
    fn a_missing_bag_is_named() {
        let stop = AtomicBool::new(false);
        let e = play(
            Path::new("/nonexistent/bag"),
            &DdsEnv::default(),
            &PlayOptions::default(),
            &stop,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("/nonexistent/bag"), "{e}");
    }
}
