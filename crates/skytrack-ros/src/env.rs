//! The ROS 2 environment variables that pick the DDS domain and the network a participant uses.
//! `ros2-client` reads none of them, so every participant of skytrack is made here.

use std::net::{IpAddr, Ipv4Addr};

use ros2_client::Context;
use ros2_client::dds::rustdds::DomainParticipantBuilder;
use tracing::info;

use crate::RosError;

/// Highest domain id whose RTPS ports (7400 + 250 * id + offsets) still fit in 16 bits; ROS 2
/// documents the same bound for Linux.
pub const MAX_DOMAIN_ID: u16 = 232;

/// Where a participant talks: the domain, and whether only loopback.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DdsEnv {
    /// `ROS_DOMAIN_ID`, 0 to [`MAX_DOMAIN_ID`]; 0 when unset.
    pub domain_id: u16,
    /// Participants use 127.0.0.1 only (`ROS_LOCALHOST_ONLY=1` or
    /// `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`).
    pub localhost_only: bool,
}

impl DdsEnv {
    /// From the process environment (`ROS_DOMAIN_ID`, `ROS_LOCALHOST_ONLY`,
    /// `ROS_AUTOMATIC_DISCOVERY_RANGE`).
    pub fn from_env() -> Result<Self, RosError> {
        let var = |name| std::env::var(name).ok();
        Self::from_vars(
            var("ROS_DOMAIN_ID").as_deref(),
            var("ROS_LOCALHOST_ONLY").as_deref(),
            var("ROS_AUTOMATIC_DISCOVERY_RANGE").as_deref(),
        )
    }

    /// As ROS 2 reads them: unset or empty means the default; `ROS_LOCALHOST_ONLY=1` (Humble and
    /// earlier) or `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST` (Jazzy on) restrict to loopback.
    pub fn from_vars(
        domain_id: Option<&str>,
        localhost_only: Option<&str>,
        discovery_range: Option<&str>,
    ) -> Result<Self, RosError> {
        let domain_id = match domain_id.map(str::trim).filter(|s| !s.is_empty()) {
            None => 0,
            Some(s) => {
                let id: u16 = s.parse().map_err(|_| RosError::Env {
                    name: "ROS_DOMAIN_ID",
                    value: s.to_string(),
                    reason: format!("not an integer from 0 to {MAX_DOMAIN_ID}"),
                })?;
                if id > MAX_DOMAIN_ID {
                    return Err(RosError::Env {
                        name: "ROS_DOMAIN_ID",
                        value: s.to_string(),
                        reason: format!("above {MAX_DOMAIN_ID}: its RTPS ports would not fit"),
                    });
                }
                id
            }
        };
        let localhost_flag = match localhost_only.map(str::trim).filter(|s| !s.is_empty()) {
            None | Some("0") => false,
            Some("1") => true,
            Some(other) => {
                return Err(RosError::Env {
                    name: "ROS_LOCALHOST_ONLY",
                    value: other.to_string(),
                    reason: "expected 0 or 1".into(),
                });
            }
        };
        let range_localhost = match discovery_range.map(str::trim).filter(|s| !s.is_empty()) {
            None => false,
            Some(s) if s.eq_ignore_ascii_case("LOCALHOST") => true,
            Some(s)
                if s.eq_ignore_ascii_case("SUBNET") || s.eq_ignore_ascii_case("SYSTEM_DEFAULT") =>
            {
                false
            }
            Some(s) if s.eq_ignore_ascii_case("OFF") => {
                return Err(RosError::Env {
                    name: "ROS_AUTOMATIC_DISCOVERY_RANGE",
                    value: s.to_string(),
                    reason: "OFF (no discovery) is not supported by skytrack".into(),
                });
            }
            Some(s) => {
                return Err(RosError::Env {
                    name: "ROS_AUTOMATIC_DISCOVERY_RANGE",
                    value: s.to_string(),
                    reason: "expected LOCALHOST, SUBNET or SYSTEM_DEFAULT".into(),
                });
            }
        };
        Ok(Self {
            domain_id,
            localhost_only: localhost_flag || range_localhost,
        })
    }

    /// The addresses the participant may use; `None` means every interface.
    pub fn only_networks(&self) -> Option<Vec<IpAddr>> {
        self.localhost_only
            .then(|| vec![IpAddr::V4(Ipv4Addr::LOCALHOST)])
    }

    /// A `ros2-client` context on this domain, restricted to loopback when asked.
    pub fn context(&self) -> Result<Context, RosError> {
        let mut builder = DomainParticipantBuilder::new(self.domain_id);
        if let Some(nets) = self.only_networks() {
            builder = builder.with_only_networks(nets);
        }
        let participant = builder.build().map_err(|e| RosError::Participant {
            domain_id: self.domain_id,
            reason: format!("{e:?}"),
        })?;
        info!(
            domain_id = self.domain_id,
            localhost_only = self.localhost_only,
            "DDS participant created"
        );
        Context::from_domain_participant(participant).map_err(|e| RosError::Participant {
            domain_id: self.domain_id,
            reason: format!("{e:?}"),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_when_unset_or_empty() {
        let d = DdsEnv::from_vars(None, None, None).unwrap();
        assert_eq!(d, DdsEnv::default());
        let d = DdsEnv::from_vars(Some(""), Some(" "), Some("")).unwrap();
        assert_eq!(d, DdsEnv::default());
        assert_eq!(d.only_networks(), None);
    }

    #[test]
    fn reads_domain_and_localhost() {
        let d = DdsEnv::from_vars(Some("42"), Some("1"), None).unwrap();
        assert_eq!(d.domain_id, 42);
        assert!(d.localhost_only);
        assert_eq!(
            d.only_networks(),
            Some(vec![IpAddr::V4(Ipv4Addr::LOCALHOST)])
        );
        let d = DdsEnv::from_vars(Some("7"), Some("0"), Some("localhost")).unwrap();
        assert!(d.localhost_only);
        let d = DdsEnv::from_vars(None, None, Some("SUBNET")).unwrap();
        assert!(!d.localhost_only);
        let d = DdsEnv::from_vars(Some(" 232 "), None, None).unwrap();
        assert_eq!(d.domain_id, 232);
    }

    #[test]
    fn bad_values_name_the_variable_and_value() {
        for (vars, name, value) in [
            ((Some("x1"), None, None), "ROS_DOMAIN_ID", "x1"),
            ((Some("233"), None, None), "ROS_DOMAIN_ID", "233"),
            ((Some("-1"), None, None), "ROS_DOMAIN_ID", "-1"),
            ((None, Some("yes"), None), "ROS_LOCALHOST_ONLY", "yes"),
            (
                (None, None, Some("OFF")),
                "ROS_AUTOMATIC_DISCOVERY_RANGE",
                "OFF",
            ),
            (
                (None, None, Some("LAN")),
                "ROS_AUTOMATIC_DISCOVERY_RANGE",
                "LAN",
            ),
        ] {
            let e = DdsEnv::from_vars(vars.0, vars.1, vars.2)
                .unwrap_err()
                .to_string();
            assert!(e.contains(name) && e.contains(value), "{e}");
        }
    }
}
