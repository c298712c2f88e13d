//! QoS of skytrack's readers and writers, and the check that tells a user why a camera's
//! publisher never matches (DDS drops an incompatible pair silently).

use std::collections::HashSet;
use std::str::FromStr;
use std::time::Duration;

use ros2_client::QosProfile;
use ros2_client::dds::rustdds::{self, QosPolicies};
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use tracing::warn;

/// QoS of the image and camera_info readers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum InputQos {
    /// `rclcpp::SensorDataQoS`: best effort, volatile, keep last 5. Matches both best-effort and
    /// reliable publishers, so it is the default.
    #[default]
    SensorData,
    /// Reliable, volatile, keep last 10: only reliable publishers match; a best-effort camera
    /// is then reported as incompatible.
    Reliable,
}

impl FromStr for InputQos {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "sensor-data" | "sensor_data" | "best-effort" => Ok(Self::SensorData),
            "reliable" => Ok(Self::Reliable),
            other => Err(format!(
                "unknown input QoS {other:?}: expected sensor-data or reliable"
            )),
        }
    }
}

impl std::fmt::Display for InputQos {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::SensorData => "sensor-data",
            Self::Reliable => "reliable",
        })
    }
}

impl InputQos {
    /// The reader profile (reliability, durability, history depth) of this choice.
    pub fn profile(self) -> QosProfile {
        match self {
            Self::SensorData => QosProfile::subscription_default()
                .reliability(Reliability::BestEffort)
                .durability(Durability::Volatile)
                .history(History::KeepLast { depth: 5 }),
            Self::Reliable => QosProfile::subscription_default()
                .reliability_reliable(WhenFull::DEFAULT)
                .durability(Durability::Volatile)
                .history(History::KeepLast { depth: 10 }),
        }
    }
}

/// `/tf`: as tf2's broadcaster (reliable, volatile, keep last 100).
pub fn tf_profile() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::Wait(Duration::from_millis(20)))
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 100 })
}

/// `/tf_static`: as tf2's static broadcaster (reliable, transient local, keep last 1), so a
/// late subscriber still gets the camera's pose.
pub fn tf_static_profile() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::Wait(Duration::from_millis(100)))
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1 })
}

/// `/detections`, `/diagnostics` and played-back topics: the ROS default (reliable, volatile,
/// keep last 10). A writer must not stall the node on a slow reader, so it waits at most 20 ms.
pub fn default_profile() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::Wait(Duration::from_millis(20)))
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 10 })
}

/// Why an offered (writer) QoS cannot serve a requested (reader) one, in words, or `None`.
pub fn incompatibility(offered: &QosPolicies, requested: &QosPolicies) -> Option<String> {
    let policy = offered.compliance_failure_wrt(requested)?;
    let describe = |q: &QosPolicies| match policy {
        rustdds::qos::QosPolicyId::Reliability => match q.reliability() {
            Some(rustdds::policy::Reliability::BestEffort) => "BEST_EFFORT".to_string(),
            Some(rustdds::policy::Reliability::Reliable { .. }) => "RELIABLE".to_string(),
            None => "default".to_string(),
        },
        rustdds::qos::QosPolicyId::Durability => match q.durability() {
            Some(d) => format!("{d:?}"),
            None => "default".to_string(),
        },
        _ => String::new(),
    };
    let (o, r) = (describe(offered), describe(requested));
    Some(if o.is_empty() {
        format!("{policy:?} policy")
    } else {
        format!("{policy:?}: publisher offers {o}, skytrack requests {r}")
    })
}

/// Warns once per remote writer whose QoS cannot match one of our readers.
#[derive(Default)]
pub struct QosWatch {
    readers: Vec<(String, QosPolicies)>,
    warned: HashSet<rustdds::GUID>,
}

impl QosWatch {
    /// `topic` is the ROS name; the DDS name is `rt` + it.
    pub fn watch(&mut self, topic: &str, requested: &QosProfile) {
        self.readers
            .push((format!("rt{topic}"), QosPolicies::from(requested)));
    }

    /// Compares the writers discovered so far; returns how many new incompatible ones it warned about.
    pub fn check(&mut self, participant: &rustdds::DomainParticipant) -> usize {
        let mut new = 0;
        for w in participant.discovered_writers() {
            let data = &w.publication_topic_data;
            let Some((_, requested)) = self.readers.iter().find(|(t, _)| *t == data.topic_name)
            else {
                continue;
            };
            if self.warned.contains(&data.key) {
                continue;
            }
            if let Some(why) = incompatibility(&data.qos(), requested) {
                self.warned.insert(data.key);
                new += 1;
                warn!(
                    "a publisher on {} ({}) has incompatible QoS and will never be received: {why}; {}",
                    data.topic_name.trim_start_matches("rt"),
                    data.type_name,
                    hint(&why)
                );
            }
        }
        new
    }
}

fn hint(why: &str) -> &'static str {
    if why.starts_with("Reliability") {
        "start skytrack with --qos sensor-data (the default) to accept best-effort publishers"
    } else if why.starts_with("Durability") {
        "the publisher is volatile but the reader asks for transient-local"
    } else {
        "make the publisher's QoS match"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_prints() {
        assert_eq!("sensor-data".parse::<InputQos>(), Ok(InputQos::SensorData));
        assert_eq!("reliable".parse::<InputQos>(), Ok(InputQos::Reliable));
        assert!("fast".parse::<InputQos>().unwrap_err().contains("fast"));
        assert_eq!(InputQos::Reliable.to_string(), "reliable");
    }

    #[test]
    fn reliable_reader_refuses_best_effort_camera_sensor_data_takes_both() {
        let camera: QosPolicies =
            (&QosProfile::subscription_default().reliability(Reliability::BestEffort)).into();
        let reliable_camera: QosPolicies = (&default_profile()).into();
        let reliable: QosPolicies = (&InputQos::Reliable.profile()).into();
        let sensor: QosPolicies = (&InputQos::SensorData.profile()).into();
        let why = incompatibility(&camera, &reliable).expect("must be incompatible");
        assert!(
            why.contains("BEST_EFFORT") && why.contains("RELIABLE"),
            "{why}"
        );
        assert_eq!(incompatibility(&camera, &sensor), None);
        assert_eq!(incompatibility(&reliable_camera, &sensor), None);
        assert_eq!(incompatibility(&reliable_camera, &reliable), None);
    }

    #[test]
    fn tf_static_serves_transient_local_readers() {
        let offered: QosPolicies = (&tf_static_profile()).into();
        let late_reader: QosPolicies = (&tf_static_profile()).into();
        assert_eq!(incompatibility(&offered, &late_reader), None);
        let volatile: QosPolicies = (&tf_profile()).into();
        assert!(incompatibility(&volatile, &late_reader).is_some());
    }
}
