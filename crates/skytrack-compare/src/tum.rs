//! TUM trajectory files: one pose a line, `t x y z qx qy qz qw`, `#` comments.

use std::fmt::Write as _;
use std::path::Path;

use crate::error::CompareError;
use crate::trajectory::{Trajectory, pose_from_parts};

/// Reads a TUM file. Separators are spaces, tabs or commas (evo accepts both); a line with the
/// wrong number of columns or a zero quaternion is an error naming the line.
pub fn read_tum(path: &Path) -> Result<Trajectory, CompareError> {
    let text = std::fs::read_to_string(path).map_err(|source| CompareError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_tum(&text, path)
}

/// Parses TUM text; `path` only names it in errors.
pub fn parse_tum(text: &str, path: &Path) -> Result<Trajectory, CompareError> {
    let mut traj = Trajectory::new(path.display().to_string());
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let err = |what: String| CompareError::Tum {
            path: path.to_path_buf(),
            line: i + 1,
            what,
        };
        let values: Vec<f64> = line
            .split(|c: char| c.is_whitespace() || c == ',')
            .filter(|s| !s.is_empty())
            .map(|s| s.parse::<f64>().map_err(|e| err(format!("{s:?}: {e}"))))
            .collect::<Result<_, _>>()?;
        if values.len() != 8 {
            return Err(err(format!(
                "expected 8 columns (t x y z qx qy qz qw), found {}",
                values.len()
            )));
        }
        let pose = pose_from_parts(
            [values[1], values[2], values[3]],
            [values[4], values[5], values[6], values[7]],
        )
        .ok_or_else(|| err("non-finite value or zero quaternion".into()))?;
        traj.push(values[0], pose);
    }
    Ok(traj)
}

/// TUM text of a trajectory, full precision (`{:?}` of f64 round-trips exactly).
pub fn format_tum(traj: &Trajectory) -> String {
    let mut out = String::new();
    for (t, p) in traj.stamps.iter().zip(&traj.frame_from_body) {
        let v = p.translation.vector;
        let q = p.rotation.quaternion();
        let _ = writeln!(
            out,
            "{t:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?}",
            v.x, v.y, v.z, q.i, q.j, q.k, q.w
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_comments_and_separators() {
        let t = parse_tum(
            "# t x y z qx qy qz qw\n1.0 1 2 3 0 0 0 1\n\n2.5,1,2,3,0,0,1,0\n",
            Path::new("x.txt"),
        )
        .unwrap();
        assert_eq!(t.stamps, vec![1.0, 2.5]);
        assert!((t.frame_from_body[1].rotation.angle() - std::f64::consts::PI).abs() < 1e-12);
    }

    #[test]
    fn names_the_bad_line() {
        let e = parse_tum("1 2 3\n", Path::new("bad.txt")).unwrap_err();
        assert!(
            e.to_string().starts_with("bad.txt:1: expected 8 columns"),
            "{e}"
        );
        let e = parse_tum("1 0 0 0 0 0 0 1\n2 0 0 0 0 0 0 0\n", Path::new("q.txt")).unwrap_err();
        assert!(e.to_string().starts_with("q.txt:2:"), "{e}");
    }

    #[test]
    fn format_round_trips() {
        let t = parse_tum("0.1 0.3 -2 1e-3 0.1 0.2 0.3 0.9\n", Path::new("a")).unwrap();
        let back = parse_tum(&format_tum(&t), Path::new("b")).unwrap();
        assert_eq!(t.stamps, back.stamps);
        assert!(
            (t.frame_from_body[0]
                .rotation
                .angle_to(&back.frame_from_body[0].rotation))
                < 1e-15
        );
    }
}
