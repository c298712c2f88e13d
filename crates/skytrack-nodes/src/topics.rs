//! The topic names of one camera's chain, all derived from its configured topics and name.

use skytrack_config::CameraConfig;

use crate::NodesError;

/// Every topic one camera's split stages use.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CameraTopics {
    /// The camera's name: the `<camera>` of `/skytrack/<camera>/...` and of node names.
    pub camera: String,
    /// The raw image topic (the config's `image_topic`).
    pub image: String,
    /// `<image>/compressed`, read as well as `image`.
    pub compressed: String,
    /// The raw CameraInfo topic (the config's `info_topic`).
    pub info: String,
    /// Rectified mono8 image of the undistort node (remap mode).
    pub image_rect: String,
    /// The rectified model's CameraInfo: zero distortion, `K = P = K'`.
    pub info_rect: String,
    /// `/skytrack/<camera>/tag_observations`: the tags node's output, fusion's input.
    pub tag_observations: String,
    /// `/skytrack/<camera>/ball_observations`: the balls node's output, fusion's input.
    pub ball_observations: String,
}

/// The namespace of a topic: `/camera` for `/camera/image_raw`, empty for `/image_raw`.
fn namespace(topic: &str) -> &str {
    let t = topic.trim_end_matches('/');
    match t.rfind('/') {
        Some(i) => &t[..i],
        None => "",
    }
}

/// A camera's default name from its image topic: the namespace without the leading slash, e.g.
/// `camera` for `/camera/image_raw` and `ceiling/left` for `/ceiling/left/image_raw`; `camera`
/// when the topic has no namespace.
pub fn camera_name_from_topic(image_topic: &str) -> String {
    let ns = namespace(image_topic).trim_start_matches('/');
    if ns.is_empty() {
        "camera".into()
    } else {
        ns.into()
    }
}

fn check_name(name: &str) -> Result<(), NodesError> {
    let bad = |reason: &str| NodesError::CameraName {
        name: name.into(),
        reason: reason.into(),
    };
    if name.is_empty() {
        return Err(bad("empty"));
    }
    if name.starts_with('/') || name.ends_with('/') || name.contains("//") {
        return Err(bad("no leading, trailing or doubled '/'"));
    }
    if !name
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '/')
    {
        return Err(bad(
            "only letters, digits, '_' and '/' may appear in a topic",
        ));
    }
    if name
        .split('/')
        .any(|part| part.starts_with(|c: char| c.is_ascii_digit()))
    {
        return Err(bad("a topic name part must not start with a digit"));
    }
    Ok(())
}

impl CameraTopics {
    /// The topics of `camera`, named `name` (default: [`camera_name_from_topic`]).
    pub fn new(camera: &CameraConfig, name: Option<&str>) -> Result<Self, NodesError> {
        let name = name
            .map(str::to_owned)
            .unwrap_or_else(|| camera_name_from_topic(&camera.image_topic));
        check_name(&name)?;
        let image = camera.image_topic.clone();
        let ns = namespace(&image).to_owned();
        Ok(Self {
            compressed: skytrack_msgs::frames::topics::compressed(&image),
            info: camera.info_topic.clone(),
            image_rect: format!("{ns}/image_rect"),
            info_rect: format!("{ns}/camera_info_rect"),
            tag_observations: format!("/skytrack/{name}/tag_observations"),
            ball_observations: format!("/skytrack/{name}/ball_observations"),
            image,
            camera: name,
        })
    }

    /// `skytrack_<stage>_<camera>`, with `/` of the camera name as `_`.
    pub fn node_name(&self, stage: &str) -> String {
        format!("skytrack_{stage}_{}", self.camera.replace('/', "_"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera(image: &str, info: &str) -> CameraConfig {
        let yaml = format!(
            "field: {{length: 9.0, width: 6.0}}\ncamera:\n  image_topic: {image}\n  info_topic: {info}\n  pose_in_field: {{translation: [0, 0, 3], rotation: [1, 0, 0, 0]}}\ntags: {{family: tag36h11, size: 0.1}}\n"
        );
        skytrack_config::Config::from_yaml(&yaml, "test")
            .expect("config")
            .camera
    }

    #[test]
    fn topics_follow_the_camera_namespace() {
        let t = CameraTopics::new(&camera("/camera/image_raw", "/camera/camera_info"), None)
            .expect("topics");
        assert_eq!(t.camera, "camera");
        assert_eq!(t.compressed, "/camera/image_raw/compressed");
        assert_eq!(t.image_rect, "/camera/image_rect");
        assert_eq!(t.info_rect, "/camera/camera_info_rect");
        assert_eq!(t.tag_observations, "/skytrack/camera/tag_observations");
        assert_eq!(t.ball_observations, "/skytrack/camera/ball_observations");
        assert_eq!(t.node_name("tags"), "skytrack_tags_camera");

        let t =
            CameraTopics::new(&camera("/ceiling/left/image_raw", "/x/info"), None).expect("topics");
        assert_eq!(t.camera, "ceiling/left");
        assert_eq!(t.image_rect, "/ceiling/left/image_rect");
        assert_eq!(t.node_name("balls"), "skytrack_balls_ceiling_left");

        let t =
            CameraTopics::new(&camera("/image_raw", "/camera_info"), Some("top")).expect("topics");
        assert_eq!(t.image_rect, "/image_rect");
        assert_eq!(t.tag_observations, "/skytrack/top/tag_observations");
    }

    #[test]
    fn bad_camera_names_are_refused_by_name() {
        let cam = camera("/camera/image_raw", "/camera/camera_info");
        for bad in ["", "/a", "a/", "a//b", "a-b", "1cam", "a b"] {
            let e = CameraTopics::new(&cam, Some(bad)).unwrap_err().to_string();
            assert!(e.contains(&format!("{bad:?}")), "{e}");
        }
    }
}
