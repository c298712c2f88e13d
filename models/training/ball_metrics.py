"""The one definition of the ball detector's held-out metrics, shared by the training script
(models/training/train_ball.py) and the benchmark (tests/python/balls_bench.py, called by
crates/skytrack-balls/examples/bench_balls.rs), so that the AP the training script prints is the
AP the benchmark reports. Needs numpy only (the benchmark's venv has no torch).

`decode_head` is the Rust stage's decoder (crates/skytrack-balls/src/detector.rs `decode` and
`nms`): 3x3 peaks above a threshold, ties to the first in raster order, greedy NMS, the most
confident kept. Before session 4 the training script kept every tied peak and ran no NMS, and
its AP differed from the benchmark's by up to 0.007 on the same weights."""

import numpy as np

# The benchmark's loose decoding for AP (bench_balls.rs: `DecodeOptions` of the held-out part).
AP_SCORE_THRESHOLD = 0.05
AP_NMS_IOU = 0.3
AP_MAX_DETECTIONS = 20
# Balls seen (visible fraction x fraction inside the tile) less than this are "don't care".
AP_MIN_SEEN = 0.5
IOU_THRESHOLDS = (0.4, 0.5, 0.6, 0.8)


def iou(a, b):
    """IoU of two (x0, y0, x1, y1) boxes."""
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def nms(dets, nms_iou=AP_NMS_IOU, max_det=AP_MAX_DETECTIONS):
    """Greedy NMS of (score, x0, y0, x1, y1), most confident first (a stable sort, as Rust's)."""
    kept = []
    for d in sorted(dets, key=lambda d: -d[0]):
        if len(kept) >= max_det:
            break
        if all(iou(k[1:], d[1:]) < nms_iou for k in kept):
            kept.append(d)
    return kept


def decode_head(head, stride, threshold=AP_SCORE_THRESHOLD, nms_iou=AP_NMS_IOU, max_det=AP_MAX_DETECTIONS, valid=None):
    """`head`: the exported model's output for one image, [5, gh, gw] (score, centre offsets in
    cells, width and height in pixels) -> list of (score, x0, y0, x1, y1) in input pixels.
    `valid`: the largest box centre (x, y) kept; by default the last pixel centre of an
    unpadded input, (stride * gw - 0.5, stride * gh - 0.5), as the Rust detector uses."""
    score = head[0]
    gh, gw = score.shape
    if valid is None:
        valid = (stride * gw - 0.5, stride * gh - 0.5)
    dets = []
    for y, x in zip(*np.nonzero(score >= threshold)):
        v = score[y, x]
        peak = True
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                ny, nx = y + dy, x + dx
                if (dy, dx) == (0, 0) or not (0 <= ny < gh and 0 <= nx < gw):
                    continue
                n = score[ny, nx]
                if n > v or (n == v and (ny, nx) < (y, x)):
                    peak = False
        if not peak:
            continue
        cx = stride * (x + float(head[1, y, x]))
        cy = stride * (y + float(head[2, y, x]))
        w, h = float(head[3, y, x]), float(head[4, y, x])
        if not (np.isfinite(cx) and np.isfinite(cy) and w > 0 and h > 0):
            continue
        if cx > valid[0] or cy > valid[1]:
            continue
        dets.append((float(v), cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2))
    return nms(dets, nms_iou, max_det)


def average_precision(all_dets, all_boxes, thr, min_seen=AP_MIN_SEEN):
    """VOC/COCO-style AP (101-point interpolation) and the recall/precision curve.

    `all_dets[i]`: (score, x0, y0, x1, y1) of tile i; `all_boxes[i]`: its labels
    (x0, y0, x1, y1, visible, inside). A label seen less than `min_seen` is "don't care": a
    detection on it is neither a true nor a false positive."""
    records, n_gt = [], 0
    for dets, b in zip(all_dets, all_boxes):
        care = [g[4] * g[5] >= min_seen for g in b]
        n_gt += sum(care)
        used = [False] * len(b)
        for d in dets:
            best, bi = 0.0, -1
            for j, g in enumerate(b):
                if not used[j]:
                    o = iou(d[1:], g[:4])
                    if o > best:
                        best, bi = o, j
            if best >= thr and bi >= 0:
                used[bi] = True
                if care[bi]:
                    records.append((d[0], 1))
            elif not any((not care[j]) and iou(d[1:], g[:4]) >= thr for j, g in enumerate(b)):
                records.append((d[0], 0))
    if n_gt == 0:
        return float("nan"), np.zeros(0), np.zeros(0)
    records.sort(key=lambda r: -r[0])
    tp = np.cumsum([r[1] for r in records]) if records else np.zeros(0)
    fp = np.cumsum([1 - r[1] for r in records]) if records else np.zeros(0)
    recall = tp / n_gt
    precision = tp / np.maximum(tp + fp, 1)
    envelope = precision.copy()
    for i in range(len(envelope) - 2, -1, -1):
        envelope[i] = max(envelope[i], envelope[i + 1])
    ap = 0.0
    for r in np.linspace(0, 1, 101):
        k = np.searchsorted(recall, r, side="left")
        ap += envelope[k] if k < len(envelope) else 0.0
    return ap / 101, recall, precision
