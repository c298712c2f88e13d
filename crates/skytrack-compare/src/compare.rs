//! One comparison from end to end: associate, detect flips, align, score, and the thresholds
//! `--fail-if` checks.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use serde::Serialize;

use crate::align::{self, AlignMode, Alignment};
use crate::associate::{Associated, Association, associate};
use crate::error::CompareError;
use crate::metrics::{self, DeltaUnit, PoseRelation, yaw_error};
use crate::nees::{Nees, planar_nees};
use crate::offset::{OffsetEstimate, estimate_offset, estimate_offset_aligned};
use crate::stats::Stats;
use crate::trajectory::Trajectory;

/// Which metrics to compute.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Metric {
    /// Absolute pose error only.
    Ape,
    /// Relative pose error only.
    Rpe,
    /// APE and RPE.
    Both,
}

/// RPE settings (evo's `--delta`, `--delta_unit`, `--delta_tol`, `--all_pairs`,
/// `--pairs_from_reference`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RpeOptions {
    /// Distance between the two poses of a pair, in `unit`.
    pub delta: f64,
    /// What `delta` counts: frames, metres, degrees or radians.
    pub unit: DeltaUnit,
    /// Relative tolerance: with `all_pairs` by distance a pair may miss δ by `tol · δ`.
    pub tol: f64,
    /// Every pose starts a pair, instead of consecutive non-overlapping segments.
    pub all_pairs: bool,
    /// Pairs are formed on the truth's poses rather than the estimate's.
    pub pairs_from_reference: bool,
}

impl Default for RpeOptions {
    fn default() -> Self {
        Self {
            delta: 1.0,
            unit: DeltaUnit::Frames,
            tol: 0.1,
            all_pairs: false,
            pairs_from_reference: false,
        }
    }
}

/// Flip detection: a robot that believes itself mirrored on the symmetric field (rotated 180°
/// about the field centre) is far off by every metric; counting it apart says what happened and
/// keeps it from hiding the ordinary error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlipOptions {
    /// Within this x/y distance of the centre the mirrored pose is too close to tell apart.
    pub min_radius_m: f64,
}

impl Default for FlipOptions {
    fn default() -> Self {
        Self { min_radius_m: 0.3 }
    }
}

/// Everything a comparison depends on.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// APE, RPE or both.
    pub metric: Metric,
    /// Each relation gets its own statistics; orientation ones are refused for point sources.
    pub relations: Vec<PoseRelation>,
    /// The alignment fitted on the pairs and applied to the estimate before scoring.
    pub align: AlignMode,
    /// Only the first n pairs are used to fit the alignment (evo `--n_to_align`).
    pub n_to_align: Option<usize>,
    /// How truth and estimate poses are paired in time.
    pub association: Association,
    /// Added to the estimate's stamps (evo `--t_offset`).
    pub t_offset: f64,
    /// Estimate the offset from the data within ± this many seconds (replaces `t_offset`).
    pub estimate_offset: Option<f64>,
    /// How RPE pairs are formed; unused for APE only.
    pub rpe: RpeOptions,
    /// `None`: flips are neither detected nor excluded (what evo does).
    pub flips: Option<FlipOptions>,
    /// evo's `--project_to_plane xy` after alignment: z dropped, orientation reduced to its yaw.
    pub project_to_xy: bool,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            metric: Metric::Both,
            relations: vec![PoseRelation::TransPart, PoseRelation::AngleDeg],
            align: AlignMode::None,
            n_to_align: None,
            association: Association::Interpolate { max_gap: 0.1 },
            t_offset: 0.0,
            estimate_offset: None,
            rpe: RpeOptions::default(),
            flips: Some(FlipOptions::default()),
            project_to_xy: false,
        }
    }
}

/// The errors of one relation: one per pair (APE) or per index pair (RPE), with the estimate
/// stamp each belongs to (the first pose's for RPE).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Errors {
    /// Estimate stamp of each error (s), without the time offset.
    pub stamps: Vec<f64>,
    /// The errors, in the relation's unit ([`PoseRelation::unit`]).
    pub values: Vec<f64>,
}

/// Poses found mirrored about the field centre.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Flips {
    /// Pairs left out of the scores as flipped.
    pub count: usize,
    /// Estimate stamps of the flipped poses.
    pub stamps: Vec<f64>,
    /// Position error against the mirrored truth (how well the flipped belief fits it).
    pub trans_part_to_mirror: Option<Stats>,
    /// Where each flipped estimate put itself, x/y in the truth's frame (for plots).
    #[serde(skip)]
    pub positions_xy: Vec<[f64; 2]>,
}

/// The result for one estimate: the contract's `--json` object, and the arrays behind it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// Name of the truth source.
    pub truth: String,
    /// Name of the estimate source.
    pub estimate: String,
    /// APE statistics by relation name (`trans_part`, ...); a relation with no value is absent.
    pub ape: BTreeMap<&'static str, Stats>,
    /// RPE statistics by relation name, as `ape`.
    pub rpe: BTreeMap<&'static str, Stats>,
    /// Added to the estimate's stamps before association.
    pub time_offset_s: f64,
    /// When `--estimate-offset` found the offset.
    pub time_offset: Option<OffsetEstimate>,
    /// The association used.
    pub association: Association,
    /// The alignment mode asked for.
    pub align: AlignMode,
    /// The fitted `truth_from_estimate`; None for [`AlignMode::None`].
    pub alignment: Option<Alignment>,
    /// Estimate poses paired with a truth pose (evo: distinct estimate poses paired).
    pub pairs: usize,
    /// Estimate poses without a truth.
    pub uncovered: usize,
    /// Share of the estimate's poses that have a truth.
    pub coverage: f64,
    /// None when flip detection is off.
    pub flips: Option<Flips>,
    /// Index pairs RPE was computed over (0 without RPE).
    pub rpe_pairs: usize,
    /// Covariance consistency, when the estimate states covariances (PoseWithCovarianceStamped,
    /// Odometry).
    pub nees: Option<Nees>,
    /// Every APE error per relation, for plots and exports (not in the JSON).
    #[serde(skip)]
    pub ape_errors: BTreeMap<PoseRelation, Errors>,
    /// Every RPE error per relation, stamped with the pair's first pose (not in the JSON).
    #[serde(skip)]
    pub rpe_errors: BTreeMap<PoseRelation, Errors>,
    /// The pairs scored: the truth at the estimate's stamps (flipped poses left out) and the
    /// estimate after alignment, for `--export-tum` and plots.
    #[serde(skip)]
    pub paired: (Trajectory, Trajectory),
}

/// The truth rotated 180° about the field's z axis through its centre.
fn mirrored(p: &Isometry3<f64>) -> Isometry3<f64> {
    let half_turn = Isometry3::from_parts(
        nalgebra::Translation3::identity(),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI),
    );
    half_turn * p
}

/// The pose on the ground plane: z = 0, rotation about z only (its yaw).
fn project_to_xy(p: &Isometry3<f64>) -> Isometry3<f64> {
    let r = p.rotation.to_rotation_matrix();
    let yaw = r[(1, 0)].atan2(r[(0, 0)]);
    let v = p.translation.vector;
    Isometry3::from_parts(
        nalgebra::Translation3::new(v.x, v.y, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
    )
}

/// Scores `estimate` against `truth`.
pub fn compare(
    truth: &Trajectory,
    estimate: &Trajectory,
    options: &Options,
) -> Result<Report, CompareError> {
    check_orientation(truth, estimate, &options.relations)?;
    let (t_offset, offset_estimate) = time_offset(truth, estimate, options)?;
    let mut assoc = associate(truth, estimate, options.association, t_offset)?;
    let paired = assoc.estimate.len();

    let flips = match options.flips {
        Some(f) => {
            let orient = truth.has_orientation && estimate.has_orientation;
            let seen = in_truth_frame(&assoc, options, f, orient)?;
            Some(exclude_flips(&mut assoc, &seen, f, orient))
        }
        None => None,
    };
    if assoc.truth.is_empty() {
        return Err(CompareError::Invalid(format!(
            "{}: every associated pose is mirrored about the field centre; nothing left to score",
            estimate.name
        )));
    }

    let alignment = fit_alignment(&assoc, options.align, options.n_to_align)?;
    let (truth_poses, est_poses) = scored_poses(&assoc, alignment.as_ref(), options.project_to_xy);

    let mut report = Report {
        truth: truth.name.clone(),
        estimate: estimate.name.clone(),
        ape: BTreeMap::new(),
        rpe: BTreeMap::new(),
        time_offset_s: t_offset,
        time_offset: offset_estimate,
        association: options.association,
        align: options.align,
        alignment,
        pairs: paired,
        uncovered: assoc.uncovered,
        coverage: if estimate.is_empty() {
            0.0
        } else {
            (estimate.len() - assoc.uncovered) as f64 / estimate.len() as f64
        },
        flips,
        rpe_pairs: 0,
        nees: assoc
            .estimate
            .has_covariance()
            .then(|| {
                let (rotation, scale) = alignment
                    .as_ref()
                    .map_or((nalgebra::Matrix3::identity(), 1.0), |a| {
                        (a.rotation_matrix(), a.scale)
                    });
                planar_nees(
                    &truth_poses,
                    &est_poses,
                    &assoc.estimate.stamps,
                    &assoc.estimate.covariance,
                    &rotation,
                    scale,
                    truth.has_orientation && estimate.has_orientation,
                )
            })
            .flatten(),
        ape_errors: BTreeMap::new(),
        rpe_errors: BTreeMap::new(),
        paired: (assoc.truth.clone(), {
            let mut e = assoc.estimate.clone();
            e.frame_from_body = est_poses.clone();
            e
        }),
    };
    let stamps = &assoc.estimate.stamps;
    if matches!(options.metric, Metric::Ape | Metric::Both) {
        score_ape(
            &mut report,
            &options.relations,
            &truth_poses,
            &est_poses,
            stamps,
        );
    }
    if matches!(options.metric, Metric::Rpe | Metric::Both) {
        score_rpe(&mut report, options, &truth_poses, &est_poses, stamps)?;
    }
    Ok(report)
}

/// An orientation relation on a position-only source would score garbage; refuse up front.
fn check_orientation(
    truth: &Trajectory,
    estimate: &Trajectory,
    relations: &[PoseRelation],
) -> Result<(), CompareError> {
    for &r in relations {
        for t in [truth, estimate] {
            if r.needs_orientation() && !t.has_orientation {
                return Err(CompareError::NoOrientation {
                    relation: r.name(),
                    source_name: t.name.clone(),
                });
            }
        }
    }
    Ok(())
}

/// The offset added to the estimate's stamps, and the estimate behind it when the data chose
/// it; the search interpolates within the comparison's own gap (0.1 s under evo association).
fn time_offset(
    truth: &Trajectory,
    estimate: &Trajectory,
    options: &Options,
) -> Result<(f64, Option<OffsetEstimate>), CompareError> {
    Ok(match options.estimate_offset {
        Some(max_abs) => {
            let max_gap = match options.association {
                Association::Interpolate { max_gap } => max_gap,
                Association::Evo { .. } => 0.1,
            };
            let mirror = options.flips.map(|f| f.min_radius_m);
            let e = if options.align == AlignMode::None {
                estimate_offset(truth, estimate, max_gap, max_abs, mirror)?
            } else {
                // The estimate is in another frame: the offset is searched with the
                // alignment refitted at every candidate.
                let fit = |e: &[Isometry3<f64>], t: &[Isometry3<f64>]| {
                    fit_mode(options.align, e, t).map(|a| a.unwrap_or_else(Alignment::identity))
                };
                estimate_offset_aligned(truth, estimate, max_gap, max_abs, mirror, &fit)?
            };
            (e.offset_s, Some(e))
        }
        None => (options.t_offset, None),
    })
}

/// The estimate's poses as the mirror test must see them: in the truth's frame. Unaligned they
/// are taken as they are; aligned, the alignment is fitted without the pairs already mirrored as
/// they are (metres off, more than a frame offset, they would drag the fit), and the test is
/// then made on the aligned poses, so a `map` rotated or shifted from `field` is seen right.
fn in_truth_frame(
    assoc: &Associated,
    options: &Options,
    f: FlipOptions,
    orient: bool,
) -> Result<Vec<Isometry3<f64>>, CompareError> {
    if options.align == AlignMode::None {
        return Ok(assoc.estimate.frame_from_body.clone());
    }
    let unmirrored: Vec<usize> = (0..assoc.truth.len())
        .filter(|&i| {
            !is_flipped(
                &assoc.truth.frame_from_body[i],
                &assoc.estimate.frame_from_body[i],
                f,
                orient,
            )
        })
        .collect();
    let alignment = if unmirrored.len() >= 3 && unmirrored.len() < assoc.truth.len() {
        fit_alignment(
            &assoc.select(&unmirrored),
            options.align,
            options.n_to_align,
        )?
    } else {
        fit_alignment(assoc, options.align, options.n_to_align)?
    };
    Ok(aligned_poses(&assoc.estimate, alignment.as_ref()))
}

/// Whether estimate pose `e` fits the mirrored truth `t` better (position, and heading when both
/// sides have one), far enough from the centre for a mirror to be told apart.
fn is_flipped(t: &Isometry3<f64>, e: &Isometry3<f64>, f: FlipOptions, orient: bool) -> bool {
    let m = mirrored(t);
    let (pe, pt, pm) = (
        e.translation.vector,
        t.translation.vector,
        m.translation.vector,
    );
    let closer = (pe - pm).norm() < (pe - pt).norm();
    let heading = !orient || yaw_error(&m, e) < yaw_error(t, e);
    pt.xy().norm() >= f.min_radius_m && closer && heading
}

/// Removes the pairs whose estimate (as `seen` in the truth's frame) fits the mirrored truth
/// better, so one flipped belief does not swamp the ordinary error.
fn exclude_flips(
    assoc: &mut Associated,
    seen: &[Isometry3<f64>],
    f: FlipOptions,
    orient: bool,
) -> Flips {
    let mut keep = Vec::new();
    let mut stamps = Vec::new();
    let mut to_mirror = Vec::new();
    let mut positions_xy = Vec::new();
    for (i, (t, e)) in assoc.truth.frame_from_body.iter().zip(seen).enumerate() {
        if is_flipped(t, e, f, orient) {
            stamps.push(assoc.estimate.stamps[i]);
            positions_xy.push([e.translation.x, e.translation.y]);
            to_mirror.push((e.translation.vector - mirrored(t).translation.vector).norm());
        } else {
            keep.push(i);
        }
    }
    if keep.len() < assoc.truth.len() {
        *assoc = assoc.select(&keep);
    }
    Flips {
        count: stamps.len(),
        stamps,
        trans_part_to_mirror: Stats::of(&to_mirror),
        positions_xy,
    }
}

/// `truth_from_estimate`, fitted on the first `n_to_align` pairs only (evo's `--n_to_align`).
fn fit_alignment(
    assoc: &Associated,
    mode: AlignMode,
    n_to_align: Option<usize>,
) -> Result<Option<Alignment>, CompareError> {
    let n_fit = match mode {
        // evo's origin alignment uses the first pair whatever --n-to-align says.
        AlignMode::Origin => assoc.truth.len(),
        _ => n_to_align.map_or(assoc.truth.len(), |n| n.min(assoc.truth.len())),
    };
    fit_mode(
        mode,
        &assoc.estimate.frame_from_body[..n_fit],
        &assoc.truth.frame_from_body[..n_fit],
    )
}

/// `truth_from_estimate` of `mode` from paired poses (`None` for [`AlignMode::None`]).
fn fit_mode(
    mode: AlignMode,
    estimate: &[Isometry3<f64>],
    truth: &[Isometry3<f64>],
) -> Result<Option<Alignment>, CompareError> {
    let positions = |poses: &[Isometry3<f64>]| -> Vec<Vector3<f64>> {
        poses.iter().map(|p| p.translation.vector).collect()
    };
    let (x, y) = (positions(estimate), positions(truth));
    Ok(match mode {
        AlignMode::None => None,
        AlignMode::Se3 => Some(align::umeyama(&x, &y, false)?),
        AlignMode::Sim3 => Some(align::umeyama(&x, &y, true)?),
        AlignMode::Scale => Some(align::scale_only(&x, &y)?),
        AlignMode::Se2 => Some(align::se2(&x, &y)?),
        AlignMode::Origin => match (truth.first(), estimate.first()) {
            (Some(t0), Some(e0)) => Some(align::origin(t0, e0)),
            _ => {
                return Err(CompareError::DegenerateAlignment {
                    what: "origin".into(),
                    why: "no pose pair".into(),
                });
            }
        },
    })
}

/// The estimate's poses moved into the truth's frame (as they are without an alignment).
fn aligned_poses(estimate: &Trajectory, alignment: Option<&Alignment>) -> Vec<Isometry3<f64>> {
    match alignment {
        Some(a) => estimate
            .frame_from_body
            .iter()
            .map(|p| a.apply(p))
            .collect(),
        None => estimate.frame_from_body.clone(),
    }
}

/// The poses the metrics see: the estimate moved into the truth's frame by the alignment, and
/// both projected onto the ground plane afterwards when asked (evo projects after aligning).
fn scored_poses(
    assoc: &Associated,
    alignment: Option<&Alignment>,
    project: bool,
) -> (Vec<Isometry3<f64>>, Vec<Isometry3<f64>>) {
    let mut est_poses = aligned_poses(&assoc.estimate, alignment);
    let mut truth_projected = assoc.truth.frame_from_body.clone();
    if project {
        for p in truth_projected.iter_mut().chain(est_poses.iter_mut()) {
            *p = project_to_xy(p);
        }
    }
    (truth_projected, est_poses)
}

/// APE per relation; the errors are kept with their stamps for plots and exports, the
/// statistics only when there is at least one value.
fn score_ape(
    report: &mut Report,
    relations: &[PoseRelation],
    truth_poses: &[Isometry3<f64>],
    est_poses: &[Isometry3<f64>],
    stamps: &[f64],
) {
    for &r in relations {
        let values = metrics::ape(r, truth_poses, est_poses);
        if let Some(s) = Stats::of(&values) {
            report.ape.insert(r.name(), s);
        }
        report.ape_errors.insert(
            r,
            Errors {
                stamps: stamps.to_vec(),
                values,
            },
        );
    }
}

/// RPE per relation over one set of index pairs, formed from the truth or the estimate as
/// evo's `--pairs_from_reference` says; each error is stamped with its first pose.
fn score_rpe(
    report: &mut Report,
    options: &Options,
    truth_poses: &[Isometry3<f64>],
    est_poses: &[Isometry3<f64>],
    stamps: &[f64],
) -> Result<(), CompareError> {
    let o = &options.rpe;
    let from = if o.pairs_from_reference {
        truth_poses
    } else {
        est_poses
    };
    let pairs = metrics::rpe_pairs(from, o.delta, o.unit, o.tol, o.all_pairs)?;
    report.rpe_pairs = pairs.len();
    for &r in &options.relations {
        let values = metrics::rpe(r, truth_poses, est_poses, &pairs);
        if let Some(s) = Stats::of(&values) {
            report.rpe.insert(r.name(), s);
        }
        report.rpe_errors.insert(
            r,
            Errors {
                stamps: pairs.iter().map(|&(i, _)| stamps[i]).collect(),
                values,
            },
        );
    }
    Ok(())
}

/// The table printed on stdout: one block per estimate.
pub fn format_table(reports: &[Report]) -> String {
    let mut out = String::new();
    for r in reports {
        let _ = writeln!(out, "estimate {}  (truth {})", r.estimate, r.truth);
        let _ = write!(
            out,
            "  pairs {}  uncovered {}  coverage {:.1}%  time offset {:+.4} s",
            r.pairs,
            r.uncovered,
            100.0 * r.coverage,
            r.time_offset_s
        );
        if let Some(o) = &r.time_offset {
            let _ = write!(out, " (estimated, ±{:.4} s)", o.std_s);
        }
        let _ = writeln!(out);
        if let Some(a) = &r.alignment {
            let t = a.translation;
            let _ = writeln!(
                out,
                "  alignment {:?}: t [{:.4}, {:.4}, {:.4}] m, yaw {:.3} deg, scale {:.6}",
                r.align,
                t[0],
                t[1],
                t[2],
                a.yaw_deg(),
                a.scale
            );
        }
        if let Some(f) = &r.flips {
            let _ = write!(
                out,
                "  flipped (mirrored about the centre, excluded): {}",
                f.count
            );
            if let Some(s) = &f.trans_part_to_mirror {
                let _ = write!(out, ", {:.4} m rmse to the mirrored truth", s.rmse);
            }
            let _ = writeln!(out);
        }
        if let Some(n) = &r.nees {
            let _ = writeln!(
                out,
                "  NEES (x, y{}; dof {}): mean {:.3} (consistent in [{:.3}, {:.3}]: {}), median {:.3}, {:.1}% under chi2 95% {:.3}, n {}{}",
                if n.dof == 3 { ", yaw" } else { "" },
                n.dof,
                n.mean,
                n.mean_interval_95[0],
                n.mean_interval_95[1],
                if n.consistent { "yes" } else { "no" },
                n.median,
                100.0 * n.within_95,
                n.chi2_95,
                n.n,
                if n.skipped > 0 {
                    format!(" ({} skipped: covariance not positive definite)", n.skipped)
                } else {
                    String::new()
                }
            );
        }
        let _ = writeln!(
            out,
            "  {:<5} {:<15} {:>11} {:>11} {:>11} {:>11} {:>11} {:>11} {:>7}",
            "", "relation", "rmse", "mean", "median", "std", "min", "max", "n"
        );
        for (metric, table) in [("APE", &r.ape), ("RPE", &r.rpe)] {
            for (name, s) in table {
                let _ = writeln!(
                    out,
                    "  {metric:<5} {name:<15} {:>11.6} {:>11.6} {:>11.6} {:>11.6} {:>11.6} {:>11.6} {:>7}",
                    s.rmse, s.mean, s.median, s.std, s.min, s.max, s.n
                );
            }
        }
    }
    out
}

/// Comparison operators of `--fail-if`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Op {
    Gt,
    Ge,
    Lt,
    Le,
}

/// One `--fail-if` threshold: a dotted path into the report's JSON, an operator, a number.
#[derive(Debug, Clone, PartialEq)]
pub struct FailIf {
    /// The threshold as written, for messages.
    pub text: String,
    path: Vec<String>,
    op: Op,
    value: f64,
}

impl FailIf {
    /// Parses e.g. `ape.trans_part.rmse > 0.10`, `flips.count > 0`, `coverage < 0.9`.
    pub fn parse(text: &str) -> Result<Self, CompareError> {
        let bad = |why: &str| {
            CompareError::Invalid(format!(
                "--fail-if {text:?}: {why} (expected e.g. 'ape.trans_part.rmse > 0.10')"
            ))
        };
        let (i, op, len) = [(">=", Op::Ge), ("<=", Op::Le), (">", Op::Gt), ("<", Op::Lt)]
            .into_iter()
            .find_map(|(s, op)| text.find(s).map(|i| (i, op, s.len())))
            .ok_or_else(|| bad("no comparison operator"))?;
        let path: Vec<String> = text[..i].trim().split('.').map(str::to_owned).collect();
        if path.iter().any(String::is_empty) {
            return Err(bad("empty name in the path"));
        }
        let value = text[i + len..]
            .trim()
            .parse::<f64>()
            .map_err(|_| bad("the right side is not a number"))?;
        Ok(Self {
            text: text.to_owned(),
            path,
            op,
            value,
        })
    }

    /// Whether the report breaks this threshold; an unknown path is an error naming it.
    pub fn check(&self, report: &Report) -> Result<bool, CompareError> {
        self.check_value(report, &report.estimate)
    }

    /// [`Self::check`] for any report that serializes (a ball report: `balls.recall < 0.9`);
    /// a number in the path indexes a list (`bins.0.recall`); `name` names it in errors.
    pub fn check_value<T: Serialize>(&self, report: &T, name: &str) -> Result<bool, CompareError> {
        let json = serde_json::to_value(report)
            .map_err(|e| CompareError::Invalid(format!("cannot serialize the report: {e}")))?;
        let mut v = &json;
        for key in &self.path {
            let next = match v {
                serde_json::Value::Array(a) => key.parse::<usize>().ok().and_then(|i| a.get(i)),
                _ => v.get(key.as_str()),
            };
            v = next.ok_or_else(|| {
                CompareError::Invalid(format!(
                    "--fail-if {:?}: {name} has no {key:?} (is the metric and relation computed?)",
                    self.text
                ))
            })?;
        }
        let x = v.as_f64().ok_or_else(|| {
            CompareError::Invalid(format!("--fail-if {:?}: not a number: {v}", self.text))
        })?;
        Ok(match self.op {
            Op::Gt => x > self.value,
            Op::Ge => x >= self.value,
            Op::Lt => x < self.value,
            Op::Le => x <= self.value,
        })
    }
}
