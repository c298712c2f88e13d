/// One `.msg` definition, as it appears after a `MSG:` line in a rosbag2 schema.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MessageDefinition {
    /// Full ROS 2 name, e.g. `std_msgs/msg/Header`.
    pub type_name: &'static str,
    /// The `.msg` text of this type alone (its `RosMessage::DEFINITION`).
    pub text: &'static str,
}

impl MessageDefinition {
    /// The `pkg/Type` form rosbag2 uses on `MSG:` lines (`std_msgs/msg/Header` -> `std_msgs/Header`).
    pub fn short_name(&self) -> String {
        self.type_name.replacen("/msg/", "/", 1)
    }
}

/// The separator rosbag2 puts between concatenated definitions (80 `=`).
pub const SEPARATOR: &str =
    "================================================================================";

/// Concatenates a top-level definition with its dependencies the way rosbag2 does:
/// each dependency follows a line of 80 `=` and a `MSG: pkg/Type` line.
pub fn full_definition(top: &str, dependencies: &[MessageDefinition]) -> String {
    let mut out = String::from(top.trim_end());
    out.push('\n');
    for dep in crate::dedup(dependencies.to_vec()) {
        out.push_str(SEPARATOR);
        out.push_str("\nMSG: ");
        out.push_str(&dep.short_name());
        out.push('\n');
        out.push_str(dep.text.trim_end());
        out.push('\n');
    }
    out
}
