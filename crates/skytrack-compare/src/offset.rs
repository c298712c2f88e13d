//! Estimating the time offset between an estimate and the truth from the data: robots' stamps
//! often include their processing latency, which shows up as an error along the direction of
//! motion.

use nalgebra::Vector3;
use serde::Serialize;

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

/// The position residual of each estimate pose (by index) that has a truth at its stamp +
/// `offset`; `None` when fewer than 3 are covered.
fn residuals(
    truth: &Trajectory,
    estimate: &Trajectory,
    max_gap: f64,
    mirror: Option<f64>,
    offset: f64,
) -> Option<Vec<Option<Vector3<f64>>>> {
    let r: Vec<Option<Vector3<f64>>> = estimate
        .stamps
        .iter()
        .zip(&estimate.frame_from_body)
        .map(|(&t, e)| {
            let p = interpolate_at(truth, t + offset, max_gap)?
                .translation
                .vector;
            let r = e.translation.vector - p;
            // A pose mirrored about the field centre says nothing about time; it would drag
            // the optimum and inflate the uncertainty.
            let mirrored = nalgebra::Vector3::new(-p.x, -p.y, p.z);
            let flipped = mirror.is_some_and(|min_radius| {
                p.xy().norm() >= min_radius && (e.translation.vector - mirrored).norm() < r.norm()
            });
            (!flipped).then_some(r)
        })
        .collect();
    (r.iter().flatten().count() >= 3).then_some(r)
}

fn cost(
    truth: &Trajectory,
    estimate: &Trajectory,
    max_gap: f64,
    mirror: Option<f64>,
    offset: f64,
) -> f64 {
    residuals(truth, estimate, max_gap, mirror, offset)
        .map(|r| {
            let covered: Vec<f64> = r.iter().flatten().map(|v| v.norm_squared()).collect();
            covered.iter().sum::<f64>() / covered.len() as f64
        })
        .unwrap_or(f64::INFINITY)
}

/// Searches offsets in `[-max_abs, max_abs]` for the smallest mean squared position error
/// (before any alignment: both must be in the same frame). With `mirror` (the flip detector's
/// minimum radius) poses closer to the truth mirrored about the field centre are left out. Needs motion: a still robot has no
/// latency to see, and that is an error rather than a guess.
pub fn estimate_offset(
    truth: &Trajectory,
    estimate: &Trajectory,
    max_gap: f64,
    max_abs: f64,
    mirror: Option<f64>,
) -> Result<OffsetEstimate, CompareError> {
    let steps = (max_abs / GRID_STEP_S).ceil() as i64;
    let mut best = (f64::INFINITY, 0.0);
    for k in -steps..=steps {
        let o = k as f64 * GRID_STEP_S;
        let c = cost(truth, estimate, max_gap, mirror, o);
        if c < best.0 {
            best = (c, o);
        }
    }
    if !best.0.is_finite() {
        return Err(CompareError::Invalid(format!(
            "--estimate-offset: {} and the truth share fewer than 3 covered stamps at any offset within ±{max_abs} s",
            estimate.name
        )));
    }
    // Golden-section search in the grid cell around the best point.
    let (mut a, mut b) = (best.1 - GRID_STEP_S, best.1 + GRID_STEP_S);
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let mut c = b - g * (b - a);
    let mut d = a + g * (b - a);
    let (mut fc, mut fd) = (
        cost(truth, estimate, max_gap, mirror, c),
        cost(truth, estimate, max_gap, mirror, d),
    );
    while b - a > 1e-7 {
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - g * (b - a);
            fc = cost(truth, estimate, max_gap, mirror, c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + g * (b - a);
            fd = cost(truth, estimate, max_gap, mirror, d);
        }
    }
    let offset = 0.5 * (a + b);
    let Some(r) = residuals(truth, estimate, max_gap, mirror, offset) else {
        return Err(CompareError::Invalid(
            "--estimate-offset: lost coverage at the optimum".into(),
        ));
    };
    let h = 1e-3;
    let (Some(rp), Some(rm)) = (
        residuals(truth, estimate, max_gap, mirror, offset + h),
        residuals(truth, estimate, max_gap, mirror, offset - h),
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
            estimate.name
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
