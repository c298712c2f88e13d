"""Held-out AP of the ball detector, for crates/skytrack-balls/tests/heldout_ap.rs: the one AP
definition (models/training/ball_metrics.py, shared with training and balls_bench.py) over the
tiles of HELDOUT_DIR (labels.jsonl as ball_tiles writes it) and the detections DETS.json (per
tile a list of [score, x0, y0, x1, y1], decoded loosely as ball_metrics says).

usage: balls_ap.py HELDOUT_DIR DETS.json
prints one line per IoU threshold: `AP@<iou>: <ap> (<n> balls at least half seen)`"""

import json
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "models", "training"))
from ball_metrics import IOU_THRESHOLDS, AP_MIN_SEEN, average_precision  # noqa: E402


def main():
    heldout, dets_path = sys.argv[1], sys.argv[2]
    with open(os.path.join(heldout, "labels.jsonl")) as f:
        boxes = [json.loads(line)["boxes"] for line in f if line.strip()]
    with open(dets_path) as f:
        dets = json.load(f)
    if len(dets) != len(boxes):
        raise SystemExit(f"{dets_path}: {len(dets)} tiles of detections, {heldout} has {len(boxes)}")
    counted = sum(1 for b in boxes for g in b if g[4] * g[5] >= AP_MIN_SEEN)
    for thr in IOU_THRESHOLDS:
        ap, _, _ = average_precision(dets, boxes, thr)
        print(f"AP@{thr}: {ap:.4f} ({counted} balls at least half seen)")


if __name__ == "__main__":
    main()
