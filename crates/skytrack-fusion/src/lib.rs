//! Fusion: one job, turning per-camera observations into the state skytrack publishes.
//!
//! Each camera's chain (decode, undistort, tags, balls) produces, per image, a
//! [`CameraObservations`]: the image's stamp, robot and tag poses in `field` with their 6x6
//! covariances, and ball reports with the ball stage's per-camera track number. [`Fusion`] joins
//! the observations of all cameras by stamp (within `fusion.join_tolerance_s`), merges what
//! several cameras saw ([`merge`]: covariance-weighted mean on the pose manifold, balls within a
//! gate), numbers balls at the fusion level so `ball_<n>` stays with a ball from one camera's view
//! into the next ([`balls`]), optionally smooths robots with a causal constant-velocity filter
//! ([`smoothing`], off by default), and returns a [`FieldState`] per moment, which converts to
//! the contract's `/tf` and `/balls` ([`FieldState::to_tf_message`], [`FieldState::ball_array`]).
//!
//! With one camera the output is exactly the camera's: same poses, same order, same ball numbers.
//!
//! ```
//! use skytrack_fusion::{CameraObservations, Fusion};
//! use skytrack_msgs::builtin_interfaces::Time;
//! let mut fusion = Fusion::new(&skytrack_config::FusionConfig::default(), 2);
//! fusion.set_camera_timeout(None); // replay: wait for every camera
//! let left = CameraObservations::empty(0, Time::from_nanos(50_000_000));
//! let right = CameraObservations::empty(1, Time::from_nanos(50_000_000));
//! assert!(fusion.push(left).unwrap().is_empty()); // waits for camera 1
//! let states = fusion.push(right).unwrap();
//! assert_eq!(states.len(), 1);
//! assert_eq!(states[0].cameras, vec![0, 1]);
//! ```
//!
//! Hand-written rather than taken from a crate: the joins and merges are a few dozen lines each
//! over nalgebra, and no maintained Rust crate does stamp-joined multi-camera fusion of this kind
//! (ROS's `message_filters` ApproximateTime is the closest idea, and is C++/Python).

#![warn(missing_docs)]

pub mod balls;
mod join;
pub mod merge;
mod observations;
pub mod smoothing;

pub use join::Fusion;
pub use observations::{
    BallInput, CameraObservations, FieldState, FusedBall, FusedPose, PoseInput,
    field_covariance_from_camera,
};

/// Why [`Fusion::push`] refused a camera's observations (nothing was taken in).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FusionError {
    /// The observations' camera index is not below the camera count given to [`Fusion::new`].
    #[error("observations of camera {camera}, but fusion was set up for {cameras} cameras")]
    UnknownCamera {
        /// The observations' camera index.
        camera: usize,
        /// The number of cameras fusion was created for.
        cameras: usize,
    },
    /// With more than one camera, a camera sent an image stamped before its previous one (the
    /// join needs each camera's stamps to grow; one camera alone may go back).
    #[error(
        "camera {camera}: stamp {stamp_ns} ns is older than its previous one ({previous_ns} ns); each camera's observations must come in stamp order"
    )]
    OutOfOrder {
        /// The camera index.
        camera: usize,
        /// The refused observations' stamp, ns.
        stamp_ns: u64,
        /// The camera's newest stamp taken so far, ns.
        previous_ns: u64,
    },
}
