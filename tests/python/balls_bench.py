"""Ball benchmark, Python side: AP and precision-recall curve of skytrack's detections on the
held-out tiles, and a naive colour-threshold baseline (HSV + contours, OpenCV) on the same scene
frames skytrack processed, printed side by side. Called by
crates/skytrack-balls/examples/bench_balls.rs: balls_bench.py HELDOUT_DIR OUT_DIR."""

import json
import os
import sys
import time

import cv2
import numpy as np


def iou(a, b):
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def average_precision(all_dets, all_boxes, thr, min_seen=0.5):
    """101-point interpolated AP; balls seen less than `min_seen` are don't-care."""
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
            if best >= thr:
                used[bi] = True
                if care[bi]:
                    records.append((d[0], 1))
            elif not any((not care[j]) and iou(d[1:], g[:4]) >= thr for j, g in enumerate(b)):
                records.append((d[0], 0))
    records.sort(key=lambda r: -r[0])
    tp = np.cumsum([r[1] for r in records])
    fp = np.cumsum([1 - r[1] for r in records])
    recall = tp / max(n_gt, 1)
    precision = tp / np.maximum(tp + fp, 1)
    env = precision.copy()
    for i in range(len(env) - 2, -1, -1):
        env[i] = max(env[i], env[i + 1])
    ap = sum(env[np.searchsorted(recall, r, side="left")] if np.searchsorted(recall, r, side="left") < len(env) else 0.0 for r in np.linspace(0, 1, 101)) / 101
    return ap, recall, precision


def quat_to_matrix(q):
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def hsv_baseline(image, cam, radius):
    """Saturated ball colours and bright white blobs of ball size, off the green carpet."""
    hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
    coloured = cv2.inRange(hsv, (0, 120, 90), (35, 255, 255)) | cv2.inRange(hsv, (140, 80, 90), (180, 255, 255))
    white = cv2.inRange(hsv, (0, 0, 170), (180, 50, 255))
    out = []
    k = np.array([[cam["k"][0], 0, cam["k"][2]], [0, cam["k"][1], cam["k"][3]], [0, 0, 1]])
    d = np.array(cam["d"])
    r_fc = quat_to_matrix(cam["q"])
    t = np.array(cam["t"])
    for mask in (coloured, white):
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        for c in contours:
            area = cv2.contourArea(c)
            if area < 200 or area > 4000:
                continue
            (cx, cy), rr = cv2.minEnclosingCircle(c)
            if area / (np.pi * rr * rr) < 0.6:
                continue
            n = cv2.undistortPoints(np.array([[[cx, cy]]], np.float64), k, d)[0, 0]
            ray = r_fc @ np.array([n[0], n[1], 1.0])
            s = (radius - t[2]) / ray[2]
            out.append(t + ray * s)
    return out


def score_scene(frames, reports_of):
    errs_rest, errs_roll, visible, found, reports, good_reports, far_frames = [], [], 0, 0, 0, 0, 0
    for fr, reps in zip(frames, reports_of):
        reps = [np.array(r) for r in reps]
        truths = [np.array(t["p"]) for t in fr["truth"]]
        for t, tp in zip(fr["truth"], truths):
            if t["visible"] <= 0.5:
                continue
            visible += 1
            ds = [np.linalg.norm(r - tp) for r in reps]
            if ds and min(ds) < 0.3:
                found += 1
                (errs_rest if t["speed"] < 0.05 else errs_roll).append(min(ds))
        far = False
        for r in reps:
            reports += 1
            if truths and min(np.linalg.norm(r - tp) for tp in truths) < 0.3:
                good_reports += 1
            else:
                far = True
        far_frames += far
    def stats(e):
        return (1e3 * np.mean(e), 1e3 * np.percentile(e, 95)) if e else (float("nan"), float("nan"))
    return {
        "rest": stats(errs_rest), "rolling": stats(errs_roll),
        "recall": found / max(visible, 1), "precision": good_reports / max(reports, 1),
        "far_free": 1 - far_frames / max(len(frames), 1), "visible": visible,
    }


def main():
    heldout, out = sys.argv[1], sys.argv[2]
    labels = [json.loads(l) for l in open(os.path.join(heldout, "labels.jsonl"))]
    boxes = [l["boxes"] for l in labels]
    dets = json.load(open(os.path.join(out, "heldout_dets.json")))
    print(f"Detection, {len(labels)} held-out tiles (seed 1000, 160x160; training used seeds 1-2, 128x128):")
    curves = {}
    for thr in (0.4, 0.5, 0.6, 0.8):
        ap, rec, prec = average_precision(dets, boxes, thr)
        curves[thr] = (rec, prec)
        print(f"  AP@{thr}: {ap:.3f}")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    plt.figure(figsize=(5, 4))
    for thr, (rec, prec) in curves.items():
        plt.plot(rec, prec, label=f"IoU {thr}")
    plt.xlabel("recall"); plt.ylabel("precision"); plt.xlim(0, 1); plt.ylim(0, 1.02); plt.legend(); plt.grid(alpha=0.3)
    plt.title("skytrack ball detector, held-out tiles")
    plt.tight_layout(); plt.savefig(os.path.join(out, "balls_pr.png"), dpi=100)
    scenes = json.load(open(os.path.join(out, "scenes.json")))
    for name, sc in scenes.items():
        frames = sc["frames"]
        ours = score_scene(frames, [[r["p"] for r in fr["reports"]] for fr in frames])
        base_reports, t_base = [], 0.0
        for i in range(len(frames)):
            img = cv2.imread(os.path.join(out, "frames", f"{name}_{i:03d}.png"))
            t0 = time.perf_counter()
            base_reports.append(hsv_baseline(img, sc["camera"], sc["radius"]))
            t_base += time.perf_counter() - t0
        base = score_scene(frames, base_reports)
        print(f"\nScene {name}: {len(frames)} frames at 2048x1536, {ours['visible']} visible ball-frames")
        print(f"  {'':28s}{'skytrack':>14s}{'HSV baseline':>16s}")
        print(f"  {'mean / p95 error at rest mm':28s}{ours['rest'][0]:7.1f} /{ours['rest'][1]:5.1f}{base['rest'][0]:9.1f} /{base['rest'][1]:5.1f}")
        print(f"  {'mean / p95 error rolling mm':28s}{ours['rolling'][0]:7.1f} /{ours['rolling'][1]:5.1f}{base['rolling'][0]:9.1f} /{base['rolling'][1]:5.1f}")
        print(f"  {'recall':28s}{ours['recall']:14.3f}{base['recall']:16.3f}")
        print(f"  {'precision':28s}{ours['precision']:14.3f}{base['precision']:16.3f}")
        print(f"  {'frames, no report >0.3 m off':28s}{ours['far_free']:14.3f}{base['far_free']:16.3f}")
        print(f"  {'ms/frame':28s}{sc['stage_ms']:14.1f}{1e3 * t_base / len(frames):16.1f}")
        print(f"  skytrack: whole-frame pass {sc['full_frame_ms']:.1f} ms (every 8th frame), crop pass {sc['crop_ms']:.1f} ms/frame -> {1e3 / sc['stage_ms']:.1f} ball updates/s sustained")


if __name__ == "__main__":
    main()
