"""Decodes a raw detector head with models/training/ball_metrics.py (the decoder behind the
training script's and the benchmark's AP) for crates/skytrack-balls/tests/decode_python.rs, which
checks it against the Rust stage's decoder: balls_decode_peer.py HEAD.f32 GRID_H GRID_W STRIDE
THRESHOLD NMS_IOU MAX OUT.json (head little-endian float32, [5, GRID_H, GRID_W])."""

import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "models", "training"))
from ball_metrics import decode_head  # noqa: E402


def main():
    head, gh, gw, stride, thr, nms_iou, max_det, out = sys.argv[1:9]
    gh, gw, stride, max_det = int(gh), int(gw), int(stride), int(max_det)
    x = np.fromfile(head, dtype="<f4")
    if x.size != 5 * gh * gw:
        raise SystemExit(f"{head}: {x.size} floats, expected 5 * {gh} * {gw}")
    dets = decode_head(x.reshape(5, gh, gw), stride, float(np.float32(thr)), float(nms_iou), max_det)
    with open(out, "w") as f:
        json.dump(dets, f)
    print(f"{len(dets)} detections")


if __name__ == "__main__":
    main()
