"""Peer for skytrack-tags: pupil_apriltags corners and OpenCV IPPE_SQUARE poses.

Usage: tags_peer.py IMAGE.pgm FAMILY RESULTS.txt
RESULTS.txt, one line per detection of ours:
  id size fx fy cx cy  8 corner values (our pixels: x0 y0 .. x3 y3)  8 normalized values
  then 2 x 12 values: our two IPPE solutions, each R (row-major 9) and t (3).
Checks (1) pupil_apriltags finds the same ids, and its corners minus 0.5 px (its pixel centres are
at +0.5) agree with ours: each coordinate within 0.3 px (pupil_apriltags 1.0.4 bundles an older C
library whose edge refinement lands up to ~0.27 px from the rendered truth, ours within 0.1 px) and
the mean signed difference over all corners within 0.1 px, which an uncorrected 0.5 px shift fails; (2) cv2.solvePnPGeneric(SOLVEPNP_IPPE_SQUARE) on our
normalized corners (K = I) gives the same two poses as ours within 1e-6.
Prints "ok <n>" or exits non-zero with the first disagreement.
"""
import sys

import cv2
import numpy as np
import pupil_apriltags


def fail(msg):
    print(msg, file=sys.stderr)
    sys.exit(1)


def main():
    image_path, family, results_path = sys.argv[1:4]
    img = cv2.imread(image_path, cv2.IMREAD_UNCHANGED)
    if img is None:
        fail(f"cannot read {image_path}")
    det = pupil_apriltags.Detector(families=family, quad_decimate=1.0, refine_edges=1, decode_sharpening=0.25)
    theirs = {d.tag_id: d for d in det.detect(img)}
    n = 0
    diffs = []
    with open(results_path) as f:
        for line in f:
            v = [float(x) for x in line.split()]
            tag_id, size = int(v[0]), v[1]
            corners = np.array(v[6:14]).reshape(4, 2)
            normalized = np.array(v[14:22]).reshape(4, 2)
            sols = np.array(v[22:46]).reshape(2, 12)
            if tag_id not in theirs:
                fail(f"pupil_apriltags did not find id {tag_id}; it found {sorted(theirs)}")
            pc = np.asarray(theirs[tag_id].corners) - 0.5
            diffs.append(pc - corners)
            err = np.abs(pc - corners).max()
            if err > 0.3:
                fail(f"id {tag_id}: corners differ by {err} px\nours {corners}\npupil-0.5 {pc}")
            # OpenCV's square order: (-s/2, s/2), (s/2, s/2), (s/2, -s/2), (-s/2, -s/2); ours is
            # (-,-), (+,-), (+,+), (-,+) in the same tag frame, so indices 3, 2, 1, 0.
            h = size / 2
            obj = np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]], dtype=np.float64)
            pts = normalized[[3, 2, 1, 0]].astype(np.float64).reshape(-1, 1, 2)
            ok, rvecs, tvecs, _ = cv2.solvePnPGeneric(obj, pts, np.eye(3), None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
            if not ok or len(rvecs) != 2:
                fail(f"id {tag_id}: OpenCV IPPE_SQUARE returned {len(rvecs) if ok else 'failure'}")
            cv_sols = []
            for r, t in zip(rvecs, tvecs):
                R, _ = cv2.Rodrigues(r)
                cv_sols.append(np.concatenate([R.reshape(9), t.reshape(3)]))
            for s in sols:
                d = min(np.abs(s - c).max() for c in cv_sols)
                if d > 1e-6:
                    fail(f"id {tag_id}: our IPPE solution {s} is {d} from OpenCV's {cv_sols}")
            n += 1
    if n == 0:
        fail("no detections to compare")
    mean = np.concatenate(diffs).mean(axis=0)
    if np.abs(mean).max() > 0.1:
        fail(f"mean corner offset pupil-0.5 minus ours is {mean} px: pixel convention mismatch")
    print(f"ok {n}")


if __name__ == "__main__":
    main()
