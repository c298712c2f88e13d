"""Independent checks of rendered synthetic frames.

Input: a JSON file describing frames (PNG paths, ground-truth tag corners from skytrack's camera
model, the tag corners' 3D points in the camera frame, the calibration). For each frame it runs the
AprilTag C library (pupil_apriltags) on the PNG and OpenCV's projectPoints on the 3D points, and
writes the results as JSON for the Rust test to assert on.
"""
import json
import sys

import cv2
import numpy as np
import pupil_apriltags


def main(inp, out):
    spec = json.load(open(inp))
    K = np.array(spec["K"], dtype=np.float64).reshape(3, 3)
    D = np.array(spec["D"], dtype=np.float64)
    det = pupil_apriltags.Detector(families=spec["family"], nthreads=1, quad_decimate=1.0,
                                   refine_edges=True, decode_sharpening=0.25)
    frames = []
    for f in spec["frames"]:
        img = cv2.imread(f["png"], cv2.IMREAD_GRAYSCALE)
        detections = det.detect(img)
        found = {int(d.tag_id): [[float(x) - 0.5, float(y) - 0.5] for x, y in d.corners] for d in detections}
        tags = []
        for t in f["tags"]:
            pts = np.array(t["points_in_camera"], dtype=np.float64).reshape(-1, 1, 3)
            projected, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), K, D)
            tags.append({"id": t["id"], "projected": projected.reshape(-1, 2).tolist(),
                         "detected": found.get(int(t["id"]))})
        frames.append({"tags": tags, "detected_ids": sorted(found.keys())})
    json.dump({"frames": frames}, open(out, "w"))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
