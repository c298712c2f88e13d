//! Balls across cameras: which observations are one ball, and its fusion-level number.
//!
//! In one moment, balls of different cameras closer than `fusion.ball_gate_m` are one ball
//! (pairs taken closest first; one ball per camera per cluster) and merged by information.
//! Numbers: a fused ball keeps links to the (camera, camera track) pairs it was made of; a cluster
//! containing a linked pair continues that ball's number. A cluster with no link may continue a
//! ball another camera was tracking nearby (a ball rolling from one camera's view into the next
//! without an overlap frame); otherwise it gets a new number: the camera's own number when it is
//! higher than every number given so far (so with one camera the numbers are the ball stage's),
//! else the next unused one. A ball unseen for `fusion.ball_keep_s` is forgotten.

use nalgebra::{Matrix3, Vector3};
use skytrack_msgs::builtin_interfaces::Time;

use crate::merge::merge_points;
use crate::{BallInput, FusedBall};

#[derive(Debug, Clone)]
struct Track {
    number: u32,
    position: Vector3<f64>,
    last_ns: u64,
    links: Vec<(usize, u32)>,
}

/// Fusion-level ball numbering (see the module docs).
#[derive(Debug, Clone)]
pub struct BallNumbers {
    gate_m: f64,
    keep_ns: u64,
    tracks: Vec<Track>,
    /// One more than the highest number given so far.
    next: u32,
}

impl BallNumbers {
    /// `gate_m`: metres within which balls are one (`fusion.ball_gate_m`); `keep_s`: seconds an
    /// unseen ball keeps its number (`fusion.ball_keep_s`).
    pub fn new(gate_m: f64, keep_s: f64) -> Self {
        Self {
            gate_m,
            keep_ns: (keep_s * 1e9) as u64,
            tracks: Vec::new(),
            next: 0,
        }
    }

    /// Clusters and numbers the balls of one moment: `seen` holds (camera, ball) of every camera.
    pub fn update(&mut self, stamp: Time, seen: &[(usize, &BallInput)]) -> Vec<FusedBall> {
        let now = stamp.as_nanos();
        self.tracks
            .retain(|t| now.saturating_sub(t.last_ns) <= self.keep_ns);
        let clusters = cluster(seen, self.gate_m);
        let mut used = vec![false; self.tracks.len()];
        let mut out = Vec::with_capacity(clusters.len());
        for members in clusters {
            let sources: Vec<(usize, u32)> = members
                .iter()
                .map(|&i| (seen[i].0, seen[i].1.track))
                .collect();
            let points: Vec<(Vector3<f64>, Matrix3<f64>)> = members
                .iter()
                .map(|&i| (seen[i].1.position_in_field, seen[i].1.covariance))
                .collect();
            let Some((position, covariance)) = merge_points(&points) else {
                continue;
            };
            let confidence = members
                .iter()
                .map(|&i| seen[i].1.confidence)
                .fold(0.0f32, f32::max);
            let linked = (0..self.tracks.len())
                .find(|&t| !used[t] && sources.iter().any(|s| self.tracks[t].links.contains(s)));
            let handed_over = || {
                (0..self.tracks.len())
                    .filter(|&t| {
                        !used[t]
                            && !self.tracks[t]
                                .links
                                .iter()
                                .any(|(c, _)| sources.iter().any(|(sc, _)| sc == c))
                    })
                    .map(|t| (t, (self.tracks[t].position - position).norm()))
                    .filter(|&(_, d)| d <= self.gate_m)
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .map(|(t, _)| t)
            };
            let index = match linked.or_else(handed_over) {
                Some(t) => t,
                None => {
                    let own = sources[0].1;
                    let number = if own >= self.next { own } else { self.next };
                    self.next = number.saturating_add(1);
                    self.tracks.push(Track {
                        number,
                        position,
                        last_ns: now,
                        links: Vec::new(),
                    });
                    used.push(false);
                    self.tracks.len() - 1
                }
            };
            used[index] = true;
            // Each (camera, track) pair belongs to one fused ball.
            for t in &mut self.tracks {
                t.links.retain(|l| !sources.contains(l));
            }
            let track = &mut self.tracks[index];
            track.links.extend(sources.iter().copied());
            track.position = position;
            track.last_ns = now;
            out.push(FusedBall {
                number: track.number,
                stamp,
                position_in_field: position,
                covariance,
                confidence,
                sources,
            });
        }
        out
    }
}

/// Groups of indices into `seen`, in the order of their first member; closest pairs first.
fn cluster(seen: &[(usize, &BallInput)], gate: f64) -> Vec<Vec<usize>> {
    let mut group: Vec<usize> = (0..seen.len()).collect();
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for i in 0..seen.len() {
        for j in i + 1..seen.len() {
            if seen[i].0 != seen[j].0 {
                let d = (seen[i].1.position_in_field - seen[j].1.position_in_field).norm();
                if d <= gate {
                    pairs.push((d, i, j));
                }
            }
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    for (_, i, j) in pairs {
        let (gi, gj) = (group[i], group[j]);
        if gi == gj {
            continue;
        }
        let cameras = |g: usize| -> Vec<usize> {
            (0..seen.len())
                .filter(|&k| group[k] == g)
                .map(|k| seen[k].0)
                .collect()
        };
        let (ci, cj) = (cameras(gi), cameras(gj));
        if ci.iter().any(|c| cj.contains(c)) {
            continue;
        }
        let (keep, gone) = (gi.min(gj), gi.max(gj));
        for g in group.iter_mut() {
            if *g == gone {
                *g = keep;
            }
        }
    }
    let mut out: Vec<Vec<usize>> = Vec::new();
    let mut heads: Vec<usize> = Vec::new();
    for (k, &g) in group.iter().enumerate() {
        match heads.iter().position(|&h| h == g) {
            Some(p) => out[p].push(k),
            None => {
                heads.push(g);
                out.push(vec![k]);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ball(track: u32, x: f64) -> BallInput {
        BallInput {
            track,
            position_in_field: Vector3::new(x, 0.0, 0.07),
            covariance: Matrix3::identity() * 1e-4,
            confidence: 0.8,
        }
    }

    fn t(ms: u64) -> Time {
        Time::from_nanos(ms * 1_000_000)
    }

    #[test]
    fn one_camera_keeps_the_ball_stage_numbers() {
        let mut n = BallNumbers::new(0.3, 1.0);
        let (a, b) = (ball(0, 0.0), ball(1, 2.0));
        let out = n.update(t(0), &[(0, &a), (0, &b)]);
        assert_eq!(out.iter().map(|b| b.number).collect::<Vec<_>>(), [0, 1]);
        // Even two balls of one camera within the gate stay two balls.
        let c = ball(2, 0.1);
        let out = n.update(t(50), &[(0, &a), (0, &c)]);
        assert_eq!(out.iter().map(|b| b.number).collect::<Vec<_>>(), [0, 2]);
        assert_eq!(out[0].position_in_field, a.position_in_field);
    }

    #[test]
    fn a_ball_keeps_its_number_from_one_camera_to_the_next() {
        let mut n = BallNumbers::new(0.3, 1.0);
        // Left camera sees it as its track 4, right one (later) as its track 0.
        let out = n.update(t(0), &[(0, &ball(4, -0.5))]);
        assert_eq!(out[0].number, 4);
        let out = n.update(t(50), &[(0, &ball(4, -0.1)), (1, &ball(0, -0.08))]);
        assert_eq!(out.len(), 1, "{out:?}");
        assert_eq!(out[0].number, 4);
        assert_eq!(out[0].sources, vec![(0, 4), (1, 0)]);
        assert!((out[0].position_in_field.x + 0.09).abs() < 1e-9);
        let out = n.update(t(100), &[(1, &ball(0, 0.3))]);
        assert_eq!(out[0].number, 4, "the right camera's track 0 is ball 4");
        // Another ball appearing in the right camera with a number already given: a fresh one.
        let out = n.update(t(150), &[(1, &ball(0, 0.35)), (1, &ball(1, 2.0))]);
        assert_eq!(out.iter().map(|b| b.number).collect::<Vec<_>>(), [4, 5]);
    }

    #[test]
    fn handover_without_overlap_and_expiry() {
        let mut n = BallNumbers::new(0.3, 0.2);
        n.update(t(0), &[(0, &ball(0, -0.05))]);
        // Next moment only the other camera sees a ball right there.
        let out = n.update(t(50), &[(1, &ball(7, 0.05))]);
        assert_eq!(out[0].number, 0);
        // Unseen for longer than keep: forgotten, a new number.
        let out = n.update(t(400), &[(1, &ball(7, 0.1))]);
        assert_eq!(out[0].number, 7);
    }

    #[test]
    fn balls_outside_the_gate_stay_apart() {
        let mut n = BallNumbers::new(0.3, 1.0);
        let out = n.update(t(0), &[(0, &ball(0, 0.0)), (1, &ball(0, 0.5))]);
        assert_eq!(out.len(), 2);
        assert_ne!(out[0].number, out[1].number);
    }
}
