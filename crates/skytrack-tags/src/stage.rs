//! The tag stage: detection (full frame or tracking windows), acceptance rules, per-tag pose with
//! disambiguation, and joint poses of multi-tag robots.

use std::collections::{BTreeSet, HashMap};

use nalgebra::{Isometry3, Matrix3, Matrix6, Point2, Vector2, Vector3};
use tracing::{debug, warn};

use crate::TagsConfig;
use crate::config::RobotConfig;
use crate::joint::{TagInModel, same_pose, solve_joint};
use crate::pose::{PoseCandidate, ippe_square, refine, reprojection_rms};
use crate::render::tag_corners;
use crate::{
    Detection, GrayView, TagCamera, TagDetectorBackend, TagError, TagFamily, detector_backend,
};

/// Why one of two pose solutions was chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChoiceReason {
    /// Only one distinct solution exists (both starts converged to it, or several tags fixed it).
    Unambiguous,
    /// The reprojection error separated them most.
    Reprojection,
    /// The prior on which way the tag (robot) faces separated them most.
    NormalPrior,
    /// Closeness to the previous pose of the same tag (robot) separated them most.
    PreviousPose,
}

/// Negative log-likelihood terms of one candidate (lower is better).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CostTerms {
    /// `n * rms^2 / (2 sigma^2)` over the n corners, sigma = `tags.corner_sigma_px`.
    pub reprojection: f64,
    /// `angle^2 / (2 sigma^2)` between the pose's z axis and the normal prior's direction; 0
    /// without a prior.
    pub normal_prior: f64,
    /// `angle^2 / (2 sigma^2)` of the rotation from the previous pose, sigma =
    /// `tags.previous_pose_sigma_deg`; 0 without a previous pose.
    pub previous_pose: f64,
}

impl CostTerms {
    /// The sum of the terms; the candidate with the lowest is chosen.
    pub fn total(&self) -> f64 {
        self.reprojection + self.normal_prior + self.previous_pose
    }
}

/// The disambiguation outcome: which candidate, why, and by how much (difference of total costs;
/// about 2 means e^2 = 7 times likelier).
#[derive(Debug, Clone, PartialEq)]
pub struct Choice {
    /// Index of the chosen candidate, into `costs` and the candidates they score.
    pub index: usize,
    /// The cost term that separated the chosen candidate most from the runner-up.
    pub reason: ChoiceReason,
    /// Runner-up's total cost minus the chosen one's; infinite with a single candidate.
    pub margin: f64,
    /// The costs of every candidate, in candidate order.
    pub costs: Vec<CostTerms>,
}

/// One pose solution: the IPPE start, what LM made of it, and its covariance.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// IPPE's closed-form pose and its reprojection error.
    pub ippe: PoseCandidate,
    /// Levenberg-Marquardt's result from that start, through the full camera model.
    pub refined: PoseCandidate,
    /// See [`crate::pose::Refined::covariance`].
    pub covariance: Matrix6<f64>,
}

/// A detected tag with its pose.
#[derive(Debug, Clone, PartialEq)]
pub struct TagObservation {
    /// As [`Detection::family`].
    pub family: TagFamily,
    /// As [`Detection::id`].
    pub id: u32,
    /// As [`Detection::hamming`].
    pub hamming: u32,
    /// As [`Detection::decision_margin`].
    pub decision_margin: f32,
    /// Edge of the black border square the pose was solved with, m: the robot's tag size, or
    /// `tags.size`.
    pub size: f64,
    /// Corners in the image's pixels (OpenCV convention), order as [`Detection::corners`].
    pub corners: [Point2<f64>; 4],
    /// The same corners undistorted to normalized image coordinates.
    pub normalized: [Point2<f64>; 4],
    /// As [`Detection::centre`], px.
    pub centre: Point2<f64>,
    /// As [`Detection::homography`].
    pub homography: Matrix3<f64>,
    /// The two solutions of the planar ambiguity, lower refined error first.
    pub solutions: Vec<Solution>,
    /// Refined error of the best over the second solution (0 when only one exists).
    pub ambiguity_ratio: f64,
    /// Which of `solutions` was taken, and why.
    pub choice: Choice,
    /// The chosen solution's refined pose: tag-frame points (m) into the camera optical frame.
    pub camera_from_tag: Isometry3<f64>,
    /// The chosen solution's covariance (see [`crate::pose::Refined::covariance`]).
    pub covariance: Matrix6<f64>,
    /// The robot this tag belongs to, if any.
    pub robot: Option<String>,
}

/// A robot's pose solved from all visible corners of its tags.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotObservation {
    /// The robot's configured name, its TF child frame.
    pub name: String,
    /// Ids of its tags seen in this frame and used for the pose, in configured order.
    pub tag_ids: Vec<u32>,
    /// The chosen pose: robot-frame points (m) into the camera optical frame.
    pub camera_from_robot: Isometry3<f64>,
    /// RMS reprojection error over every used corner, px.
    pub reprojection_rms_px: f64,
    /// Covariance of `camera_from_robot`, ordered as [`crate::pose::Refined::covariance`].
    pub covariance: Matrix6<f64>,
    /// Distinct local minima found, best fit first.
    pub candidates: Vec<PoseCandidate>,
    /// Which of `candidates` was taken, and why.
    pub choice: Choice,
}

/// Two detections of one id in one frame: the one with the higher decision margin is kept.
#[derive(Debug, Clone, PartialEq)]
pub struct DuplicateReport {
    /// The family of the id seen twice.
    pub family: TagFamily,
    /// The id seen twice.
    pub id: u32,
    /// Decision margin of the detection kept.
    pub kept_decision_margin: f32,
    /// Centre of the detection kept, px.
    pub kept_centre: Point2<f64>,
    /// Decision margin of the detection dropped.
    pub dropped_decision_margin: f32,
    /// Centre of the detection dropped, px (a pixel or more from the kept one).
    pub dropped_centre: Point2<f64>,
}

/// Everything the stage found in one image.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TagFrame {
    /// Every accepted tag with a pose, one per id.
    pub observations: Vec<TagObservation>,
    /// Every robot with at least one tag seen whose joint pose was solved, in configured order.
    pub robots: Vec<RobotObservation>,
    /// Ids found twice at different places; only the higher decision margin was kept.
    pub duplicates: Vec<DuplicateReport>,
    /// Ids rejected because they are not configured (`reject_unconfigured_ids`).
    pub unconfigured: Vec<u32>,
    /// Detections whose pose could not be computed, with the reason.
    pub pose_failures: Vec<(u32, String)>,
    /// Whether the whole frame was scanned (otherwise only tracking windows).
    pub full_scan: bool,
    /// Windows searched (tracking mode): (x, y, width, height) in px.
    pub windows: Vec<(usize, usize, usize, usize)>,
}

struct RobotModel {
    name: String,
    /// (id, size, robot_from_tag)
    tags: Vec<(u32, f64, Isometry3<f64>)>,
}

#[derive(Debug, Clone)]
struct Track {
    corners: [Point2<f64>; 4],
    /// Pixels per frame.
    velocity: Vector2<f64>,
    /// Frames from the one the corners were measured in to the next one processed.
    age: u32,
    /// Added to the window margin: how far a seed from an older frame may have moved since.
    extra_margin: f64,
}

/// Where [`TagStage::process_search`] looks for tags.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Search {
    /// As the tracking config says: windows around tracks, the whole frame every
    /// `full_frame_interval` frames and after a loss (the whole frame always when tracking is off).
    Auto,
    /// The whole frame at the configured decimation.
    FullFrame,
    /// Only windows around the tracks, at full resolution; nothing when there are none. For a
    /// caller that scans the whole frame elsewhere and feeds [`TagStage::seed_tracks`].
    Windows,
}

/// Runs the tag stage on successive frames of one camera, keeping the state that tracking and
/// disambiguation by the previous pose need.
pub struct TagStage {
    detector: Box<dyn TagDetectorBackend>,
    config: TagsConfig,
    robots: Vec<RobotModel>,
    /// id -> (robot index, size)
    owner: HashMap<u32, (usize, f64)>,
    field_from_camera: Isometry3<f64>,
    previous_tag: HashMap<u32, Isometry3<f64>>,
    previous_robot: HashMap<String, Isometry3<f64>>,
    tracks: HashMap<u32, Track>,
    frame: u64,
    force_full_scan: bool,
}

impl TagStage {
    /// Checks `config` and the robots (names unique, ids in the family and worn once, positive
    /// sizes, valid poses) and builds the configured detector; `field_from_camera` turns the
    /// normal prior into the camera frame.
    pub fn new(
        config: TagsConfig,
        robots: &[RobotConfig],
        field_from_camera: Isometry3<f64>,
    ) -> Result<Self, TagError> {
        config.validate()?;
        let count = config.family.code_count();
        let mut models = Vec::new();
        let mut owner = HashMap::new();
        let mut names = BTreeSet::new();
        for (ri, r) in robots.iter().enumerate() {
            let robot_err = |reason: String| TagError::Robot {
                robot: r.name.clone(),
                reason,
            };
            if r.name.is_empty() || !names.insert(r.name.clone()) {
                return Err(robot_err(format!(
                    "robots[{ri}].name must be non-empty and unique"
                )));
            }
            if r.tags.is_empty() {
                return Err(robot_err(format!("robots[{ri}] has no tags")));
            }
            let mut tags = Vec::new();
            for (ti, t) in r.tags.iter().enumerate() {
                if t.id >= count {
                    return Err(robot_err(format!(
                        "robots[{ri}].tags[{ti}].id = {} but {} has ids 0..{count}",
                        t.id, config.family
                    )));
                }
                let size = t.size.unwrap_or(config.size);
                if !(size.is_finite() && size > 0.0) {
                    return Err(robot_err(format!(
                        "robots[{ri}].tags[{ti}].size = {size} must be > 0"
                    )));
                }
                let pose = t
                    .robot_from_tag
                    .to_isometry(&format!("robots[{ri}].tags[{ti}].robot_from_tag"))?;
                if owner.insert(t.id, (ri, size)).is_some() {
                    return Err(robot_err(format!(
                        "robots[{ri}].tags[{ti}].id = {} is already used by a robot",
                        t.id
                    )));
                }
                tags.push((t.id, size, pose));
            }
            models.push(RobotModel {
                name: r.name.clone(),
                tags,
            });
        }
        Ok(Self {
            detector: detector_backend(&config)?,
            config,
            robots: models,
            owner,
            field_from_camera,
            previous_tag: HashMap::new(),
            previous_robot: HashMap::new(),
            tracks: HashMap::new(),
            frame: 0,
            force_full_scan: true,
        })
    }

    /// The `tags:` section the stage runs with.
    pub fn config(&self) -> &TagsConfig {
        &self.config
    }

    /// The camera's pose in the field the stage was built with.
    pub fn field_from_camera(&self) -> &Isometry3<f64> {
        &self.field_from_camera
    }

    /// Forgets tracks and previous poses (after a seek, or a camera change).
    pub fn reset(&mut self) {
        self.previous_tag.clear();
        self.previous_robot.clear();
        self.tracks.clear();
        self.force_full_scan = true;
    }

    /// Processes one frame; `camera` is the model of these pixels (raw or rectified).
    pub fn process(
        &mut self,
        image: &GrayView<'_>,
        camera: &dyn TagCamera,
    ) -> Result<TagFrame, TagError> {
        self.process_search(image, camera, Search::Auto)
    }

    /// Ids with a track (searched in the next frame's windows).
    pub fn tracked_ids(&self) -> impl Iterator<Item = u32> + '_ {
        self.tracks.keys().copied()
    }

    /// Whether the last frame lost a track it searched for (a whole-frame scan should follow).
    pub fn lost_track(&self) -> bool {
        self.force_full_scan
    }

    /// Starts tracks for detections made `age` frames before the next frame (by a scan elsewhere);
    /// ids already tracked keep their fresher track. With no velocity known yet, the window grows
    /// by `window_margin_px` per frame of age, as a tag may have moved that far.
    pub fn seed_tracks(&mut self, detections: &[Detection], age: u32) {
        let extra_margin = self.config.tracking.window_margin_px * f64::from(age);
        let age = age.max(1);
        for d in detections {
            if self.config.reject_unconfigured_ids
                && !self.owner.contains_key(&d.id)
                && !self.config.ids.contains(&d.id)
            {
                continue;
            }
            self.tracks.entry(d.id).or_insert_with(|| Track {
                corners: d.corners,
                velocity: Vector2::zeros(),
                age,
                extra_margin,
            });
        }
    }

    /// [`TagStage::process`] with the search chosen by the caller.
    pub fn process_search(
        &mut self,
        image: &GrayView<'_>,
        camera: &dyn TagCamera,
        search: Search,
    ) -> Result<TagFrame, TagError> {
        let mut frame = TagFrame::default();
        let tracking = &self.config.tracking;
        let full = match search {
            Search::FullFrame => true,
            Search::Windows => false,
            Search::Auto => {
                !tracking.enabled
                    || self.force_full_scan
                    || self.tracks.is_empty()
                    || self
                        .frame
                        .is_multiple_of(u64::from(tracking.full_frame_interval))
            }
        };
        self.frame += 1;
        frame.full_scan = full;
        let mut detections = if full {
            self.detector.detect(image)?
        } else {
            let windows = self.windows(image.width(), image.height());
            let mut all = Vec::new();
            for &(x, y, w, h) in &windows {
                let (view, origin) = image.window(x, y, w, h);
                all.extend(self.detector.detect_window(&view, origin)?);
            }
            frame.windows = windows;
            all
        };
        // Acceptance: configured ids, then one detection per id.
        if self.config.reject_unconfigured_ids {
            detections.retain(|d| {
                let ok = self.owner.contains_key(&d.id) || self.config.ids.contains(&d.id);
                if !ok {
                    frame.unconfigured.push(d.id);
                }
                ok
            });
        }
        let (kept, duplicates) = resolve_duplicates(detections);
        for dup in &duplicates {
            warn!(
                family = %dup.family, id = dup.id, kept_margin = dup.kept_decision_margin,
                dropped_margin = dup.dropped_decision_margin,
                "tag id seen twice in one frame; kept the one with the higher decision margin"
            );
        }
        frame.duplicates = duplicates;

        for mut d in kept {
            if self.config.refine_corners
                && let Some(c) = crate::subpixel::refine_corners(
                    image,
                    camera,
                    &d.corners,
                    &crate::subpixel::EdgeRefine::default(),
                )
            {
                d.corners = c;
            }
            let (size, robot) = match self.owner.get(&d.id) {
                Some(&(ri, size)) => (size, Some(self.robots[ri].name.clone())),
                None => (self.config.size, None),
            };
            match self.tag_pose(&d, size, camera) {
                Ok(mut obs) => {
                    obs.robot = robot;
                    frame.observations.push(obs);
                }
                Err(reason) => {
                    debug!(id = d.id, %reason, "no pose for tag");
                    frame.pose_failures.push((d.id, reason));
                }
            }
        }
        for ri in 0..self.robots.len() {
            if let Some(r) = self.robot_pose(ri, &frame.observations, camera) {
                frame.robots.push(r);
            }
        }
        self.update_state(&frame);
        Ok(frame)
    }

    fn prior_in_camera(&self) -> Option<(Vector3<f64>, f64)> {
        self.config.normal_prior.as_ref().map(|p| {
            let dir = Vector3::from(p.direction_in_field).normalize();
            (
                self.field_from_camera.rotation.inverse() * dir,
                p.sigma_deg.to_radians(),
            )
        })
    }

    fn tag_pose(
        &self,
        d: &Detection,
        size: f64,
        camera: &dyn TagCamera,
    ) -> Result<TagObservation, String> {
        let mut normalized = [Point2::origin(); 4];
        for (n, c) in normalized.iter_mut().zip(&d.corners) {
            *n = camera
                .pixel_to_normalized(c)
                .ok_or_else(|| format!("corner {c:?} cannot be undistorted by the camera model"))?;
        }
        let model = tag_corners(size);
        let starts =
            ippe_square(&normalized, size).ok_or("IPPE found no pose (degenerate quad)")?;
        let sigma = self.config.corner_sigma_px;
        let mut solutions: Vec<Solution> = Vec::new();
        for s in starts {
            let Some(ippe_rms) = reprojection_rms(camera, &model, &d.corners, &s) else {
                continue;
            };
            let Some(r) = refine(camera, &model, &d.corners, &s, sigma) else {
                continue;
            };
            solutions.push(Solution {
                ippe: PoseCandidate {
                    camera_from_tag: s,
                    reprojection_rms_px: ippe_rms,
                },
                refined: PoseCandidate {
                    camera_from_tag: r.camera_from_model,
                    reprojection_rms_px: r.reprojection_rms_px,
                },
                covariance: r.covariance,
            });
        }
        solutions.sort_by(|a, b| {
            a.refined
                .reprojection_rms_px
                .total_cmp(&b.refined.reprojection_rms_px)
        });
        if solutions.len() == 2
            && same_pose(
                &solutions[0].refined.camera_from_tag,
                &solutions[1].refined.camera_from_tag,
            )
        {
            solutions.truncate(1);
        }
        if solutions.is_empty() {
            return Err("no pose solution projects into the camera".into());
        }
        let ambiguity_ratio = match solutions.as_slice() {
            [a, b] if b.refined.reprojection_rms_px > 0.0 => {
                a.refined.reprojection_rms_px / b.refined.reprojection_rms_px
            }
            [_, _] => 1.0,
            _ => 0.0,
        };
        let poses: Vec<(Isometry3<f64>, f64)> = solutions
            .iter()
            .map(|s| (s.refined.camera_from_tag, s.refined.reprojection_rms_px))
            .collect();
        let choice = choose(
            &poses,
            4,
            sigma,
            self.prior_in_camera(),
            self.previous_tag
                .get(&d.id)
                .map(|p| (p, self.config.previous_pose_sigma_deg.to_radians())),
        );
        let chosen = &solutions[choice.index];
        Ok(TagObservation {
            family: d.family,
            id: d.id,
            hamming: d.hamming,
            decision_margin: d.decision_margin,
            size,
            corners: d.corners,
            normalized,
            centre: d.centre,
            homography: d.homography,
            camera_from_tag: chosen.refined.camera_from_tag,
            covariance: chosen.covariance,
            solutions,
            ambiguity_ratio,
            choice,
            robot: None,
        })
    }

    fn robot_pose(
        &self,
        ri: usize,
        obs: &[TagObservation],
        camera: &dyn TagCamera,
    ) -> Option<RobotObservation> {
        let robot = &self.robots[ri];
        let mut tags = Vec::new();
        let mut ids = Vec::new();
        for (id, size, robot_from_tag) in &robot.tags {
            let Some(o) = obs.iter().find(|o| o.id == *id) else {
                continue;
            };
            ids.push(*id);
            tags.push(TagInModel {
                model_from_tag: *robot_from_tag,
                size: *size,
                corners_px: o.corners,
                camera_from_tag_starts: o
                    .solutions
                    .iter()
                    .map(|s| s.refined.camera_from_tag)
                    .collect(),
            });
        }
        if ids.is_empty() {
            return None;
        }
        let sigma = self.config.corner_sigma_px;
        let found = solve_joint(camera, &tags, sigma);
        if found.is_empty() {
            warn!(robot = %robot.name, "joint pose refinement failed");
            return None;
        }
        let corner_count = 4 * tags.len();
        let poses: Vec<(Isometry3<f64>, f64)> = found
            .iter()
            .map(|r| (r.camera_from_model, r.reprojection_rms_px))
            .collect();
        let choice = choose(
            &poses,
            corner_count,
            sigma,
            self.prior_in_camera(),
            self.previous_robot
                .get(&robot.name)
                .map(|p| (p, self.config.previous_pose_sigma_deg.to_radians())),
        );
        let best = &found[choice.index];
        Some(RobotObservation {
            name: robot.name.clone(),
            tag_ids: ids,
            camera_from_robot: best.camera_from_model,
            reprojection_rms_px: best.reprojection_rms_px,
            covariance: best.covariance,
            candidates: poses
                .iter()
                .map(|(p, e)| PoseCandidate {
                    camera_from_tag: *p,
                    reprojection_rms_px: *e,
                })
                .collect(),
            choice,
        })
    }

    fn windows(&self, width: usize, height: usize) -> Vec<(usize, usize, usize, usize)> {
        let margin = self.config.tracking.window_margin_px;
        let mut boxes: Vec<[f64; 4]> = self
            .tracks
            .values()
            .map(|t| {
                let pred = t.corners.map(|c| c + t.velocity * f64::from(t.age));
                let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
                for p in &pred {
                    x0 = x0.min(p.x);
                    y0 = y0.min(p.y);
                    x1 = x1.max(p.x);
                    y1 = y1.max(p.y);
                }
                // The margin covers the prediction error plus the white border and the few
                // pixels of context the library's tile threshold needs; every pixel more costs
                // (about 50 ns each at decimate 1, see docs/bench/tags-speed.md).
                let m = margin + t.extra_margin;
                [x0 - m, y0 - m, x1 + m, y1 + m]
            })
            .collect();
        // Merge overlapping windows so a tag is never searched (and reported) twice.
        let mut merged = true;
        while merged {
            merged = false;
            'outer: for i in 0..boxes.len() {
                for j in i + 1..boxes.len() {
                    let (a, b) = (boxes[i], boxes[j]);
                    if a[0] <= b[2] && b[0] <= a[2] && a[1] <= b[3] && b[1] <= a[3] {
                        boxes[i] = [
                            a[0].min(b[0]),
                            a[1].min(b[1]),
                            a[2].max(b[2]),
                            a[3].max(b[3]),
                        ];
                        boxes.swap_remove(j);
                        merged = true;
                        break 'outer;
                    }
                }
            }
        }
        boxes
            .into_iter()
            .filter_map(|[x0, y0, x1, y1]| {
                let cl = |v: f64, hi: usize| v.clamp(0.0, hi as f64).round() as usize;
                let (x0, y0, x1, y1) =
                    (cl(x0, width), cl(y0, height), cl(x1, width), cl(y1, height));
                (x1 > x0 && y1 > y0).then(|| (x0, y0, x1 - x0, y1 - y0))
            })
            .collect()
    }

    fn update_state(&mut self, frame: &TagFrame) {
        let mut tracks = HashMap::new();
        for o in &frame.observations {
            let velocity = self
                .tracks
                .get(&o.id)
                .map(|t| {
                    let before: Vector2<f64> =
                        t.corners.iter().map(|c| c.coords).sum::<Vector2<f64>>() / 4.0;
                    (o.centre.coords - before) / f64::from(t.age.max(1))
                })
                .unwrap_or_else(Vector2::zeros);
            tracks.insert(
                o.id,
                Track {
                    corners: o.corners,
                    velocity,
                    age: 1,
                    extra_margin: 0.0,
                },
            );
            self.previous_tag.insert(o.id, o.camera_from_tag);
        }
        let lost = self.tracks.keys().any(|id| !tracks.contains_key(id));
        self.force_full_scan = lost && !frame.full_scan;
        self.tracks = tracks;
        for r in &frame.robots {
            self.previous_robot
                .insert(r.name.clone(), r.camera_from_robot);
        }
    }
}

/// Keeps one detection per (family, id): the higher decision margin. Two detections within a
/// pixel of each other are the same tag (found twice by overlapping searches), not a duplicate.
pub fn resolve_duplicates(detections: Vec<Detection>) -> (Vec<Detection>, Vec<DuplicateReport>) {
    let mut kept: Vec<Detection> = Vec::new();
    let mut reports = Vec::new();
    for d in detections {
        match kept
            .iter_mut()
            .find(|k| k.id == d.id && k.family == d.family)
        {
            None => kept.push(d),
            Some(k) => {
                let same_tag = (k.centre - d.centre).norm() < 1.0;
                let (winner, loser) = if d.decision_margin > k.decision_margin {
                    (d, k.clone())
                } else {
                    (k.clone(), d)
                };
                if !same_tag {
                    reports.push(DuplicateReport {
                        family: winner.family,
                        id: winner.id,
                        kept_decision_margin: winner.decision_margin,
                        kept_centre: winner.centre,
                        dropped_decision_margin: loser.decision_margin,
                        dropped_centre: loser.centre,
                    });
                }
                *k = winner;
            }
        }
    }
    (kept, reports)
}

/// Scores candidates (pose, rms over `n_points` points) by reprojection error, the facing prior
/// on the pose's z axis, and closeness to the previous pose; picks the lowest total.
pub fn choose(
    candidates: &[(Isometry3<f64>, f64)],
    n_points: usize,
    sigma_px: f64,
    normal_prior: Option<(Vector3<f64>, f64)>,
    previous: Option<(&Isometry3<f64>, f64)>,
) -> Choice {
    let costs: Vec<CostTerms> = candidates
        .iter()
        .map(|(pose, rms)| {
            let reprojection = n_points as f64 * rms * rms / (2.0 * sigma_px * sigma_px);
            let normal_prior = normal_prior.map_or(0.0, |(dir, sigma)| {
                let z = pose.rotation * Vector3::z();
                let a = z.angle(&dir);
                a * a / (2.0 * sigma * sigma)
            });
            let previous_pose = previous.map_or(0.0, |(prev, sigma)| {
                let a = pose.rotation.angle_to(&prev.rotation);
                a * a / (2.0 * sigma * sigma)
            });
            CostTerms {
                reprojection,
                normal_prior,
                previous_pose,
            }
        })
        .collect();
    let index = costs
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total().total_cmp(&b.1.total()))
        .map_or(0, |(i, _)| i);
    if costs.len() < 2 {
        return Choice {
            index,
            reason: ChoiceReason::Unambiguous,
            margin: f64::INFINITY,
            costs,
        };
    }
    let chosen = costs[index];
    let runner_up = costs
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != index)
        .min_by(|a, b| a.1.total().total_cmp(&b.1.total()))
        .map(|(_, c)| *c)
        .unwrap_or(chosen);
    let diffs = [
        (
            ChoiceReason::Reprojection,
            runner_up.reprojection - chosen.reprojection,
        ),
        (
            ChoiceReason::NormalPrior,
            runner_up.normal_prior - chosen.normal_prior,
        ),
        (
            ChoiceReason::PreviousPose,
            runner_up.previous_pose - chosen.previous_pose,
        ),
    ];
    let reason = diffs
        .iter()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(ChoiceReason::Reprojection, |d| d.0);
    Choice {
        index,
        reason,
        margin: runner_up.total() - chosen.total(),
        costs,
    }
}
