//! Scores a trajectory estimate against a ground truth: `skytrack compare`.
//!
//! APE and RPE follow evo's definitions (pose relations, statistics, Umeyama alignment, its
//! nearest-stamp association) so numbers agree with evo to rounding; around them what robot
//! soccer needs and evo lacks: the truth interpolated at the estimate's stamps with gaps
//! respected, SE(2) alignment, a time offset estimated from the data, flips about the field
//! centre counted apart, and thresholds for CI. Sources are TUM files, pose topics of rosbag2
//! bags and frame pairs resolved through a bag's /tf and /tf_static (plus fixed transforms given
//! by hand), read without ROS. Balls (skytrack's /balls against a robot's ball estimates) are
//! scored by [`balls`].
//!
//! evo is GPL; nothing here is taken from its code, only from its documented behaviour and the
//! published definitions (Umeyama 1991; Sturm et al. 2012 for ATE/RPE).

#![warn(missing_docs)]

pub mod align;
pub mod associate;
pub mod balls;
pub mod compare;
/// [`CompareError`], what stops a comparison.
pub mod error;
pub mod html_report;
pub mod metrics;
pub mod nees;
pub mod offset;
pub mod source;
pub mod stats;
pub mod tf_tree;
pub mod trajectory;
pub mod tum;

pub use align::{AlignMode, Alignment};
pub use associate::{Association, interpolate_at};
pub use balls::{BallOptions, BallReport, BallScores, score_balls};
pub use compare::{
    Errors, FailIf, FlipOptions, Flips, Metric, Options, Report, RpeOptions, compare, format_table,
};
pub use error::CompareError;
pub use html_report::{write_ball_report, write_report};
pub use metrics::{DeltaUnit, PoseRelation};
pub use nees::Nees;
pub use offset::{AlignmentFit, OffsetEstimate, estimate_offset, estimate_offset_aligned};
pub use source::Source;
pub use stats::Stats;
pub use tf_tree::{FixedTf, TfChain, TfTree};
pub use trajectory::Trajectory;
