//! Plain-text tables of evaluations: one column per evaluation, so ours and the reference
//! read side by side.

use std::fmt::Write;

use crate::{ClassScore, Evaluation, ObjectClass, Stats};

/// One table row: a label and its value per column.
fn rows(class: ObjectClass, scores: &[Option<&ClassScore>]) -> Vec<(String, Vec<String>)> {
    let cell = |f: &dyn Fn(&ClassScore) -> String| -> Vec<String> {
        scores
            .iter()
            .map(|s| s.map_or_else(|| "-".to_string(), f))
            .collect()
    };
    let stat = |s: &Option<Stats>, pick: fn(&Stats) -> f64, digits: usize| match s {
        Some(s) => format!("{:.*}", digits, pick(s)),
        None => "-".into(),
    };
    let mut out = vec![
        (
            "visible".to_string(),
            cell(&|s| format!("{}/{}", s.visible, s.truth)),
        ),
        (
            "recall of visible".into(),
            cell(&|s| match s.recall() {
                Some(r) => format!("{:.1} % ({})", 100.0 * r, s.visible_detected),
                None => "-".into(),
            }),
        ),
        (
            "reports (true/false)".into(),
            cell(&|s| format!("{}/{}", s.true_reports, s.false_reports)),
        ),
        (
            "3D error mean/p95/max mm".into(),
            cell(&|s| {
                format!(
                    "{} / {} / {}",
                    stat(&s.error_3d_mm, |x| x.mean, 3),
                    stat(&s.error_3d_mm, |x| x.p95, 3),
                    stat(&s.error_3d_mm, |x| x.max, 3)
                )
            }),
        ),
        (
            "2D error mean/p95/max mm".into(),
            cell(&|s| {
                format!(
                    "{} / {} / {}",
                    stat(&s.error_2d_mm, |x| x.mean, 3),
                    stat(&s.error_2d_mm, |x| x.p95, 3),
                    stat(&s.error_2d_mm, |x| x.max, 3)
                )
            }),
        ),
    ];
    if class.has_orientation() {
        out.push((
            "orientation mean/p95/max deg".into(),
            cell(&|s| {
                format!(
                    "{} / {} / {}",
                    stat(&s.orientation_error_deg, |x| x.mean, 4),
                    stat(&s.orientation_error_deg, |x| x.p95, 4),
                    stat(&s.orientation_error_deg, |x| x.max, 4)
                )
            }),
        ));
        out.push(("flips (> 10 deg)".into(), cell(&|s| s.flips.to_string())));
    }
    out
}

/// A table with one column per labelled evaluation, one block of rows per object class.
pub fn side_by_side(title: &str, columns: &[(&str, &Evaluation)]) -> String {
    let mut classes: Vec<ObjectClass> = columns
        .iter()
        .flat_map(|(_, e)| e.scores.iter().map(|s| s.class))
        .collect();
    classes.sort();
    classes.dedup();
    let mut table: Vec<(String, Vec<String>)> = Vec::new();
    for class in classes {
        let scores: Vec<Option<&ClassScore>> =
            columns.iter().map(|(_, e)| e.score(class)).collect();
        for (label, cells) in rows(class, &scores) {
            table.push((format!("{}: {label}", class.label()), cells));
        }
    }
    let label_w = table
        .iter()
        .map(|(l, _)| l.len())
        .chain([6])
        .max()
        .unwrap_or(6);
    let col_w: Vec<usize> = (0..columns.len())
        .map(|i| {
            table
                .iter()
                .map(|(_, c)| c[i].len())
                .chain([columns[i].0.len()])
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut s = String::new();
    let _ = writeln!(s, "{title}");
    let _ = write!(s, "| {:label_w$} |", "metric");
    for (i, (name, _)) in columns.iter().enumerate() {
        let _ = write!(s, " {:>w$} |", name, w = col_w[i]);
    }
    let _ = writeln!(s);
    let _ = write!(s, "|{}|", "-".repeat(label_w + 2));
    for w in &col_w {
        let _ = write!(s, "{}:|", "-".repeat(w + 1));
    }
    let _ = writeln!(s);
    for (label, cells) in &table {
        let _ = write!(s, "| {label:label_w$} |");
        for (i, c) in cells.iter().enumerate() {
            let _ = write!(s, " {:>w$} |", c, w = col_w[i]);
        }
        let _ = writeln!(s);
    }
    s
}

/// The table of one evaluation, plus the false reports (at most `max_false` listed).
pub fn summary(title: &str, evaluation: &Evaluation, max_false: usize) -> String {
    let mut s = side_by_side(title, &[("value", evaluation)]);
    let _ = writeln!(
        s,
        "{} ground-truth stamps{}",
        evaluation.stamps,
        if evaluation.visibility_known {
            ""
        } else {
            "; no visibility topic: every ground-truth object counted as visible"
        }
    );
    if evaluation.foreign_parent > 0 {
        let _ = writeln!(
            s,
            "{} estimates not relative to `field` (or invalid) were not scored",
            evaluation.foreign_parent
        );
    }
    for f in evaluation.false_reports.iter().take(max_false) {
        let _ = writeln!(
            s,
            "false report: {} at {:.9} s, ({:.3}, {:.3}, {:.3}) m: {:?}",
            f.name,
            f.stamp_ns as f64 * 1e-9,
            f.position[0],
            f.position[1],
            f.position[2],
            f.reason
        );
    }
    if evaluation.false_reports.len() > max_false {
        let _ = writeln!(
            s,
            "... and {} more false reports",
            evaluation.false_reports.len() - max_false
        );
    }
    s
}
