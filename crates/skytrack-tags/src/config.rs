//! The tag stage's view of the robots: which tags each carries and where (`robot_from_tag`).
//!
//! The schema (`tags:`, `robots:`) is `skytrack-config`'s; this is what the stage computes with.

use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};
use skytrack_config::{Config, PoseConfig};

/// One tag on a robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotTagConfig {
    /// Tag id in `tags.family`; worn by one robot only.
    pub id: u32,
    /// Overrides `tags.size`.
    #[serde(default)]
    pub size: Option<f64>,
    /// Pose of the tag in the robot frame (identity when omitted).
    #[serde(default)]
    pub robot_from_tag: PoseConfig,
}

/// A robot and the tags it carries (e.g. a two-tag hat or a cube).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// Unique robot name; [`crate::RobotObservation::name`] and the robot's TF child frame.
    pub name: String,
    /// At least one; the robot's pose is solved jointly from every one of them seen.
    pub tags: Vec<RobotTagConfig>,
}

impl RobotConfig {
    /// The contract's single-tag robot: `{name, tag_id, size, tag_to_robot}`, where
    /// `tag_to_robot` holds `tag_from_robot`, the robot frame's pose in the tag frame.
    pub fn single(
        name: &str,
        tag_id: u32,
        size: Option<f64>,
        tag_from_robot: Isometry3<f64>,
    ) -> Self {
        let robot_from_tag = tag_from_robot.inverse();
        let q = robot_from_tag.rotation.into_inner();
        let t = robot_from_tag.translation.vector;
        Self {
            name: name.to_owned(),
            tags: vec![RobotTagConfig {
                id: tag_id,
                size,
                robot_from_tag: PoseConfig {
                    translation: [t.x, t.y, t.z],
                    rotation: [q.i, q.j, q.k, q.w],
                },
            }],
        }
    }
}

impl RobotConfig {
    /// The stage's view of one configured robot: the config holds `tag_from_robot`, the stage
    /// wants its inverse.
    pub fn from_config(robot: &skytrack_config::RobotConfig) -> Self {
        let tags = robot
            .tag_list()
            .into_iter()
            .map(|(id, size, tag_from_robot)| RobotTagConfig {
                id,
                size,
                robot_from_tag: PoseConfig::from_isometry(&tag_from_robot.isometry().inverse()),
            })
            .collect();
        Self {
            name: robot.name.clone(),
            tags,
        }
    }
}

/// Every configured robot as the tag stage takes them.
pub fn stage_robots(config: &Config) -> Vec<RobotConfig> {
    config.robots.iter().map(RobotConfig::from_config).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn robot_with_two_tags_parses() {
        let y = "name: r1\ntags:\n  - {id: 3}\n  - {id: 4, size: 0.1, robot_from_tag: {translation: [-0.05, 0, 0], rotation: [0, 0, 1, 0]}}\n";
        let r: RobotConfig = serde_yaml::from_str(y).unwrap();
        assert_eq!(r.tags.len(), 2);
        let p = r.tags[1]
            .robot_from_tag
            .to_isometry("robots[0].tags[1].robot_from_tag")
            .unwrap();
        assert!((p.rotation.angle() - std::f64::consts::PI).abs() < 1e-12);
        let bad = PoseConfig {
            translation: [0.0; 3],
            rotation: [0.0; 4],
        };
        assert!(
            bad.to_isometry("x.robot_from_tag")
                .unwrap_err()
                .to_string()
                .contains("x.robot_from_tag")
        );
    }

    #[test]
    fn configured_tag_from_robot_becomes_the_stages_robot_from_tag() {
        let text = r#"
field: {length: 9.0, width: 6.0}
camera:
  pose_in_field: {translation: [0.0, 0.0, 3.0], rotation: [1.0, 0.0, 0.0, 0.0]}
tags: {family: tag25h9, size: 0.176}
robots:
  - {name: robot_1, tag_id: 0}
  - {name: robot_2, tag_id: 5, size: 0.16, tag_to_robot: {translation: [0.0, 0.0, -0.05], rotation: [0.0, 0.0, 0.0, 1.0]}}
  - name: hat
    tags:
      - {id: 3, tag_from_robot: {translation: [0.0, 0.0, -0.5], rotation: [0.0, 0.0, 0.0, 1.0]}}
      - {id: 4, size: 0.08}
"#;
        let config = Config::from_yaml(text, "robots.yaml").unwrap();
        let stage = stage_robots(&config);
        // tag_from_robot (0, 0, -0.05) means robot_from_tag (0, 0, 0.05).
        assert!((stage[1].tags[0].robot_from_tag.translation[2] - 0.05).abs() < 1e-12);
        assert_eq!(stage[1].tags[0].size, Some(0.16));
        assert_eq!(stage[2].tags.len(), 2);
        assert!((stage[2].tags[0].robot_from_tag.translation[2] - 0.5).abs() < 1e-12);
        assert_eq!(stage[2].tags[1].size, Some(0.08));
    }
}
