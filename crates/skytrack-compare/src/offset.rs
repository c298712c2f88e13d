//! Estimating the time offset between an estimate and the truth from the data: robots' stamps
//! often include their processing latency, which shows up as an error along the direction of
//! motion.

use nalgebra::{Isometry3, Vector3};
use serde::Serialize;

use crate::align::Alignment;
use crate::associate::interpolate_at;
use crate::error::CompareError;
use crate::trajectory::Trajectory;

/// The shift that best aligns the two, in evo's `--t_offset` sense: added to the estimate's
/// stamps. An estimate stamped `L` seconds late gives `-L`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct OffsetEstimate {
    /// The offset (s) within `[-max_abs, max_abs]`.
    pub offset_s: f64,
    /// One standard deviation, from the least-squares curvature at the optimum (residuals
    /// treated as independent: an optimistic bound when errors are correlated in time).
    pub std_s: f64,
    /// Position RMSE at the optimum.
    pub rmse_m: f64,
    /// Poses used at the optimum.
    pub n: usize,
}

/// Grid step of the coarse search; the optimum is then refined by golden-section search.
const GRID_STEP_S: f64 = 0.002;

/// With alignment, the share of the best-covered pose count an offset must keep to compete.
const MIN_ALIGNED_COVERAGE: f64 = 0.9;

/// How the estimate is put into the truth's frame at one candidate offset: a fit from the
/// covered pairs (estimate poses, truth poses at the shifted stamps). The alignment depends on
/// the offset, so it is fitted again at every candidate.
pub type AlignmentFit<'a> =
    &'a dyn Fn(&[Isometry3<f64>], &[Isometry3<f64>]) -> Result<Alignment, CompareError>;

/// A pose mirrored about the field centre says nothing about time; it would drag the optimum and
/// inflate the uncertainty. `e` and `p` are the estimate's and the truth's positions.
fn is_mirrored(min_radius: f64, e: &Vector3<f64>, p: &Vector3<f64>) -> bool {
    let mirrored = Vector3::new(-p.x, -p.y, p.z);
    p.xy().norm() >= min_radius && (e - mirrored).norm() < (e - p).norm()
}

/// The alignment fitted on the covered pairs that `keep` (by index) accepts; `None` when fewer
/// than 3 remain or the fit is degenerate at this offset.
fn fit_covered(
    pairs: &[Option<(Isometry3<f64>, Isometry3<f64>)>],
    fit: AlignmentFit<'_>,
    keep: impl Fn(usize) -> bool,
) -> Option<Alignment> {
    let (estimate, truth): (Vec<Isometry3<f64>>, Vec<Isometry3<f64>>) = pairs
        .iter()
        .enumerate()
        .filter(|&(i, _)| keep(i))
        .filter_map(|(_, p)| *p)
        .unzip();
    if estimate.len() < 3 {
        return None;
    }
    fit(&estimate, &truth).ok()
}

/// The pairs with the estimate moved by `alignment`.
fn aligned(
    pairs: &[Option<(Isometry3<f64>, Isometry3<f64>)>],
    alignment: &Alignment,
) -> Vec<Option<(Isometry3<f64>, Isometry3<f64>)>> {
    pairs
        .iter()
        .map(|p| p.map(|(e, t)| (alignment.apply(&e), t)))
        .collect()
}

/// One offset search: the two trajectories and how they are compared at each candidate.
#[derive(Clone, Copy)]
struct Problem<'a> {
    truth: &'a Trajectory,
    estimate: &'a Trajectory,
    /// Truth gaps interpolated across (s).
    max_gap: f64,
    /// The flip detector's minimum radius; mirrored poses are left out.
    mirror: Option<f64>,
    fit: Option<AlignmentFit<'a>>,
}

impl Problem<'_> {
    /// The mean squared residual at `offset`; infinite where fewer than 3 poses are covered.
    fn cost(&self, offset: f64) -> f64 {
        residuals(self, offset)
            .map(|r| mean_squared(&r))
            .unwrap_or(f64::INFINITY)
    }
}

/// The position residual of each estimate pose (by index) that has a truth at its stamp +
/// `offset`; `None` when fewer than 3 are covered. With `fit`, the estimate is aligned first
/// (fitted on the pairs not mirrored as they are), and the mirror test is made after it.
fn residuals(problem: &Problem<'_>, offset: f64) -> Option<Vec<Option<Vector3<f64>>>> {
    let Problem {
        truth,
        estimate,
        max_gap,
        mirror,
        fit,
    } = *problem;
    let pairs: Vec<Option<(Isometry3<f64>, Isometry3<f64>)>> = estimate
        .stamps
        .iter()
        .zip(&estimate.frame_from_body)
        .map(|(&t, e)| Some((*e, interpolate_at(truth, t + offset, max_gap)?)))
        .collect();
    let pairs = match fit {
        None => pairs,
        Some(fit) => {
            // Fitted without the poses already mirrored as they are: mirrored about the centre
            // they are metres off, more than any frame offset, and would drag the fit.
            let unmirrored = |i: usize| {
                pairs[i].is_some_and(|(e, t)| {
                    mirror.is_none_or(|min_radius| {
                        !is_mirrored(min_radius, &e.translation.vector, &t.translation.vector)
                    })
                })
            };
            let alignment = fit_covered(&pairs, fit, unmirrored)?;
            aligned(&pairs, &alignment)
        }
    };
    let r: Vec<Option<Vector3<f64>>> = pairs
        .iter()
        .map(|pair| {
            let (e, p) = pair.as_ref()?;
            let (e, p) = (e.translation.vector, p.translation.vector);
            let flipped = mirror.is_some_and(|min_radius| is_mirrored(min_radius, &e, &p));
            (!flipped).then_some(e - p)
        })
        .collect();
    (r.iter().flatten().count() >= 3).then_some(r)
}

/// The mean squared norm of the covered residuals.
fn mean_squared(r: &[Option<Vector3<f64>>]) -> f64 {
    let covered: Vec<f64> = r.iter().flatten().map(|v| v.norm_squared()).collect();
    covered.iter().sum::<f64>() / covered.len() as f64
}

/// Searches offsets in `[-max_abs, max_abs]` for the smallest mean squared position error,
/// before any alignment: both must be in the same frame (see [`estimate_offset_aligned`]
/// otherwise). With `mirror` (the flip detector's minimum radius) poses closer to the truth
/// mirrored about the field centre are left out. Needs motion: a still robot has no latency to
/// see, and that is an error rather than a guess.
pub fn estimate_offset(
    truth: &Trajectory,
    estimate: &Trajectory,
    max_gap: f64,
    max_abs: f64,
    mirror: Option<f64>,
) -> Result<OffsetEstimate, CompareError> {
    search(truth, estimate, max_gap, max_abs, mirror, None)
}

/// As [`estimate_offset`], for an estimate in another frame (a robot's `map`): at every
/// candidate offset the alignment is fitted by `fit` and the aligned error scored, so the
/// offset and the alignment are found together (an unaligned search mistakes the frame offset
/// for motion, and lands anywhere).
pub fn estimate_offset_aligned(
    truth: &Trajectory,
    estimate: &Trajectory,
    max_gap: f64,
    max_abs: f64,
    mirror: Option<f64>,
    fit: AlignmentFit<'_>,
) -> Result<OffsetEstimate, CompareError> {
    search(truth, estimate, max_gap, max_abs, mirror, Some(fit))
}

/// A grid over `[-max_abs, max_abs]`, then golden-section search in the best cell (kept
/// inside the range), then the uncertainty from the curvature at the optimum.
fn search(
    truth: &Trajectory,
    estimate: &Trajectory,
    max_gap: f64,
    max_abs: f64,
    mirror: Option<f64>,
    fit: Option<AlignmentFit<'_>>,
) -> Result<OffsetEstimate, CompareError> {
    let problem = Problem {
        truth,
        estimate,
        max_gap,
        mirror,
        fit,
    };
    let steps = (max_abs / GRID_STEP_S).ceil() as i64;
    // (cost, offset, poses covered) at every grid point.
    let grid: Vec<(f64, f64, usize)> = (-steps..=steps)
        .map(|k| {
            let o = (k as f64 * GRID_STEP_S).clamp(-max_abs, max_abs);
            match residuals(&problem, o) {
                Some(r) => (mean_squared(&r), o, r.iter().flatten().count()),
                None => (f64::INFINITY, o, 0),
            }
        })
        .collect();
    // Aligned, a short overlap fits its own alignment too well: only offsets that keep at least
    // MIN_ALIGNED_COVERAGE of the best-covered count compete. Unaligned, every offset does.
    let most = grid.iter().map(|g| g.2).max().unwrap_or(0);
    let competes = |n: usize| fit.is_none() || n as f64 >= MIN_ALIGNED_COVERAGE * most as f64;
    let mut best = (f64::INFINITY, 0.0);
    for &(c, o, n) in &grid {
        if c < best.0 && competes(n) {
            best = (c, o);
        }
    }
    if !best.0.is_finite() {
        return Err(CompareError::Invalid(format!(
            "--estimate-offset: {} and the truth share fewer than 3 covered stamps at any offset within ±{max_abs} s",
            estimate.name
        )));
    }
    let offset = golden_section(
        &problem,
        (best.1 - GRID_STEP_S).max(-max_abs),
        (best.1 + GRID_STEP_S).min(max_abs),
    );
    with_uncertainty(&problem, offset)
}

/// The minimum of the cost in `[a, b]` (one grid cell around the grid's best), to 1e-7 s.
fn golden_section(problem: &Problem<'_>, mut a: f64, mut b: f64) -> f64 {
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let mut c = b - g * (b - a);
    let mut d = a + g * (b - a);
    let (mut fc, mut fd) = (problem.cost(c), problem.cost(d));
    while b - a > 1e-7 {
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - g * (b - a);
            fc = problem.cost(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + g * (b - a);
            fd = problem.cost(d);
        }
    }
    0.5 * (a + b)
}

/// The estimate at `offset`, with its uncertainty from the least-squares curvature there.
fn with_uncertainty(problem: &Problem<'_>, offset: f64) -> Result<OffsetEstimate, CompareError> {
    let Some(r) = residuals(problem, offset) else {
        return Err(CompareError::Invalid(
            "--estimate-offset: lost coverage at the optimum".into(),
        ));
    };
    let h = 1e-3;
    let (Some(rp), Some(rm)) = (
        residuals(problem, offset + h),
        residuals(problem, offset - h),
    ) else {
        return Err(CompareError::Invalid(
            "--estimate-offset: lost coverage near the optimum".into(),
        ));
    };
    let sse: f64 = r.iter().flatten().map(|v| v.norm_squared()).sum();
    let n = r.iter().flatten().count();
    // Jacobian by central differences, over the poses covered at all three offsets.
    let jtj: f64 = r
        .iter()
        .zip(rp.iter().zip(&rm))
        .filter_map(|(c, (p, m))| c.and(p.zip(*m)))
        .map(|(p, m)| ((p - m) / (2.0 * h)).norm_squared())
        .sum();
    if jtj.is_nan() || jtj <= 1e-12 {
        return Err(CompareError::Invalid(format!(
            "--estimate-offset: the truth hardly moves while {} is covered: no time offset can be seen",
            problem.estimate.name
        )));
    }
    let dof = (3 * n).saturating_sub(1).max(1) as f64;
    Ok(OffsetEstimate {
        offset_s: offset,
        std_s: ((sse / dof) / jtj).sqrt(),
        rmse_m: (sse / n as f64).sqrt(),
        n,
    })
}
