"""Ball benchmark, Python side: AP and precision-recall curve of skytrack's detections on the
held-out tiles, and two colour-threshold baselines on the same scene frames skytrack processed,
printed side by side with it: the naive one (HSV + contours, OpenCV, each frame on its own) and
the same HSV blobs run through skytrack's own ball tracker with the stage's defaults and
still-ball averaging (bench_balls does that part, in Rust, with the stage's code). Called by
crates/skytrack-balls/examples/bench_balls.rs, twice: `balls_bench.py --hsv-measurements OUT_DIR`
writes the blobs (hsv_measurements.json), then `balls_bench.py HELDOUT_DIR OUT_DIR` reads them
and bench_balls' hsv_tracked.json and prints the tables."""

import json
import os
import sys
import time

import cv2
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "models", "training"))
from ball_metrics import average_precision, iou  # noqa: E402  (the one AP, shared with training)


def quat_to_matrix(q):
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def hsv_blobs(image):
    """The naive baseline's blobs: saturated ball colours and bright white blobs of ball size, off
    the green carpet, each as (centre x, centre y, radius) of its enclosing circle in pixels and
    its fill (contour area over that circle's), 0..1."""
    hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
    coloured = cv2.inRange(hsv, (0, 120, 90), (35, 255, 255)) | cv2.inRange(hsv, (140, 80, 90), (180, 255, 255))
    white = cv2.inRange(hsv, (0, 0, 170), (180, 50, 255))
    out = []
    for mask in (coloured, white):
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        for c in contours:
            area = cv2.contourArea(c)
            if area < 200 or area > 4000:
                continue
            (cx, cy), rr = cv2.minEnclosingCircle(c)
            fill = area / (np.pi * rr * rr)
            if fill < 0.6:
                continue
            out.append((float(cx), float(cy), float(rr), float(min(fill, 1.0))))
    return out


def hsv_place(blobs, cam, radius):
    """The naive baseline's placement: each blob's centre undistorted and cut with the plane
    z = radius, one frame at a time."""
    k = np.array([[cam["k"][0], 0, cam["k"][2]], [0, cam["k"][1], cam["k"][3]], [0, 0, 1]])
    d = np.array(cam["d"])
    r_fc = quat_to_matrix(cam["q"])
    t = np.array(cam["t"])
    out = []
    for cx, cy, _, _ in blobs:
        n = cv2.undistortPoints(np.array([[[cx, cy]]], np.float64), k, d)[0, 0]
        ray = r_fc @ np.array([n[0], n[1], 1.0])
        s = (radius - t[2]) / ray[2]
        out.append(t + ray * s)
    return out


def write_hsv_measurements(out):
    """`--hsv-measurements OUT_DIR`: the HSV blobs of every scene frame (pixel centre, radius,
    fill as the score) for bench_balls to run through the ball stage's tracker, and the naive
    baseline's own reports of the same blobs, to hsv_measurements.json."""
    scenes = json.load(open(os.path.join(out, "scenes.json")))
    result = {}
    for name, sc in scenes.items():
        blobs_of, naive_of, t_blobs, t_place = [], [], 0.0, 0.0
        for i in range(len(sc["frames"])):
            img = cv2.imread(os.path.join(out, sc["frames_dir"], f"{i:03d}.png"))
            t0 = time.perf_counter()
            blobs = hsv_blobs(img)
            t1 = time.perf_counter()
            naive = hsv_place(blobs, sc["camera"], sc["radius"])
            t_blobs += t1 - t0
            t_place += time.perf_counter() - t1
            blobs_of.append([[round(v, 4) for v in b] for b in blobs])
            naive_of.append([[float(v) for v in p] for p in naive])
        result[name] = {"blobs": blobs_of, "naive": naive_of, "blob_ms": 1e3 * t_blobs, "place_ms": 1e3 * t_place}
        print(f"{name}: HSV blobs of {len(blobs_of)} frames", file=sys.stderr)
    with open(os.path.join(out, "hsv_measurements.json"), "w") as f:
        json.dump(result, f)


def score_scene(frames, reports_of, discs):
    """Per-frame ball scores. Visible = at least half of the ball seen (as skytrack-eval counts
    it); a report is true within 0.3 m of a ball; a disc report is a report on a flat disc
    (within its radius + 5 cm in x, y) and 0.3 m or more from every ball."""
    errs_rest, errs_roll, visible, found, reports, good_reports, far_frames = [], [], 0, 0, 0, 0, 0
    disc_reports = 0
    by_ball = {}
    for fi, (fr, reps) in enumerate(zip(frames, reports_of)):
        reps = [np.array(r) for r in reps]
        truths = [np.array(t["p"]) for t in fr["truth"]]
        for ti, (t, tp) in enumerate(zip(fr["truth"], truths)):
            if t["visible"] < 0.5:
                continue
            visible += 1
            ds = [np.linalg.norm(r - tp) for r in reps]
            if ds and min(ds) < 0.3:
                found += 1
                (errs_rest if t["speed"] < 0.05 else errs_roll).append(min(ds))
                by_ball[(name_of(fr), fi, ti)] = (t["speed"] < 0.05, min(ds))
        far = False
        for r in reps:
            reports += 1
            if truths and min(np.linalg.norm(r - tp) for tp in truths) < 0.3:
                good_reports += 1
            else:
                far = True
                if any(np.hypot(r[0] - d[0], r[1] - d[1]) <= d[2] + 0.05 for d in discs):
                    disc_reports += 1
        far_frames += far
    return {
        "rest": errs_rest, "rolling": errs_roll, "found": found, "visible": visible,
        "reports": reports, "good": good_reports, "far_frames": far_frames, "frames": len(frames),
        "disc_reports": disc_reports, "by_ball": by_ball,
    }


def name_of(fr):
    return fr.get("scene", "")


def merge(a, b):
    return {k: ({**a[k], **b[k]} if isinstance(a[k], dict) else a[k] + b[k]) for k in a}


def stats(e):
    return (1e3 * np.mean(e), 1e3 * np.percentile(e, 95)) if e else (float("nan"), float("nan"))


COLUMNS = ("skytrack", "HSV naive", "HSV + tracker")


def print_table(title, methods):
    """Ours, the naive HSV baseline and the HSV blobs through our tracker, side by side."""
    print(title)
    w = 17
    print(f"  {'':30s}" + "".join(f"{c:>{w}s}" for c in COLUMNS))
    row = lambda label, cells, note="": print(f"  {label:30s}" + "".join(f"{c:>{w}s}" for c in cells) + note)
    pair = lambda v, fmt: f"{v[0]:{fmt}} /{v[1]:{fmt}}"
    for label, key in (("mean / p95 error at rest mm", "rest"), ("mean / p95 error rolling mm", "rolling")):
        row(label, [pair(stats(m[key]), "6.1f") for m in methods],
            f"   ({' / '.join(str(len(m[key])) for m in methods)} ball-frames)")
    common = set.intersection(*(set(m["by_ball"]) for m in methods))
    for label, rest in (("  same balls, at rest mm", True), ("  same balls, rolling mm", False)):
        keys = [k for k in common if methods[0]["by_ball"][k][0] == rest]
        row(label, [pair(stats([m["by_ball"][k][1] for k in keys]), "6.2f") for m in methods],
            f"   ({len(keys)} ball-frames all three found)")
    worst = lambda m: f"{1e3 * max(m['rest'] + m['rolling']):.1f}" if m["rest"] + m["rolling"] else "nan"
    row("max error mm", [worst(m) for m in methods])
    row("recall (visible >= 0.5)", [f"{m['found'] / max(m['visible'], 1):.3f} ({m['found']}/{m['visible']})" for m in methods])
    row("precision", [f"{m['good'] / max(m['reports'], 1):.3f} ({m['good']}/{m['reports']})" for m in methods])
    row("false reports per frame", [f"{(m['reports'] - m['good']) / max(m['frames'], 1):.3f}" for m in methods])
    row("frames, no report >0.3 m off",
        [f"{1 - m['far_frames'] / max(m['frames'], 1):.3f} ({m['frames'] - m['far_frames']}/{m['frames']})" for m in methods])
    row("reports on flat discs", [str(m["disc_reports"]) for m in methods])


def heldout_breakdown(dets, boxes, threshold=0.35):
    """Recall at the stage's score threshold by ball size and visible fraction (an addition next
    to the unchanged overall AP)."""
    bins = {}
    for ds, b in zip(dets, boxes):
        ds = [d for d in ds if d[0] >= threshold]
        for g in b:
            seen = g[4] * g[5]
            if seen < 0.5:
                continue
            side = max(g[2] - g[0], g[3] - g[1])
            size = "< 16 px" if side < 16 else ("16-32 px" if side < 32 else ">= 32 px")
            vis = "seen 0.5-0.8" if seen < 0.8 else "seen >= 0.8"
            best = max((iou(d[1:], g[:4]) for d in ds), default=0.0)
            for key in (size, vis):
                n, r5, r8 = bins.get(key, (0, 0, 0))
                bins[key] = (n + 1, r5 + (best >= 0.5), r8 + (best >= 0.8))
    print(f"  recall at score >= {threshold} by ball (IoU 0.5 / IoU 0.8):")
    for key in ("< 16 px", "16-32 px", ">= 32 px", "seen 0.5-0.8", "seen >= 0.8"):
        if key in bins:
            n, r5, r8 = bins[key]
            print(f"    {key:14s} {r5 / n:.3f} / {r8 / n:.3f}  ({n} balls)")


def main():
    if sys.argv[1] == "--hsv-measurements":
        write_hsv_measurements(sys.argv[2])
        return
    heldout, out = sys.argv[1], sys.argv[2]
    labels = [json.loads(l) for l in open(os.path.join(heldout, "labels.jsonl"))]
    boxes = [l["boxes"] for l in labels]
    dets = json.load(open(os.path.join(out, "heldout_dets.json")))
    counted = sum(1 for b in boxes for g in b if g[4] * g[5] >= 0.5)
    print(f"Detection, {len(labels)} held-out tiles in {heldout} ({counted} balls at least half seen):")
    curves = {}
    for thr in (0.4, 0.5, 0.6, 0.8):
        ap, rec, prec = average_precision(dets, boxes, thr)
        curves[thr] = (rec, prec)
        print(f"  AP@{thr}: {ap:.4f}")
    heldout_breakdown(dets, boxes)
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
    hsv = json.load(open(os.path.join(out, "hsv_measurements.json")))
    tracked = json.load(open(os.path.join(out, "hsv_tracked.json")))
    seeds = ", ".join(f"{name} {sc['seed']}" for name, sc in scenes.items())
    print()
    print(f"Seed set: {tracked['seed_set']} ({seeds})")
    totals = None
    all_frame_ms, all_tracking_ms, all_ball_ms, core_total = [], [], [], []
    for name, sc in scenes.items():
        frames = sc["frames"]
        for fr in frames:
            fr["scene"] = name
        ours = score_scene(frames, [[r["p"] for r in fr["reports"]] for fr in frames], sc["discs"])
        naive = score_scene(frames, hsv[name]["naive"], sc["discs"])
        hsv_tracked = tracked["scenes"][name]
        with_tracker = score_scene(frames, [[r["p"] for r in reps] for reps in hsv_tracked["reports"]], sc["discs"])
        methods = (ours, naive, with_tracker)
        totals = methods if totals is None else tuple(merge(a, b) for a, b in zip(totals, methods))
        print()
        print_table(f"Scene {name} (seed {sc['seed']}, {sc['balls']} balls): {len(frames)} frames at 2048x1536, "
                    f"36 frames/s, {len(sc['discs'])} flat discs", methods)
        n = len(frames)
        ms_naive = (hsv[name]["blob_ms"] + hsv[name]["place_ms"]) / n
        ms_tracked = (hsv[name]["blob_ms"] + hsv_tracked["ms"]) / n
        tm = sc["timings"]
        frame_ms = [t["frame_ms"] for t in tm]
        tracking_ms = [t["tracking_frame_ms"] for t in tm]
        ball_ms = [t["ball_ms"] for t in tm]
        # The first frame waits for its own whole-frame pass; the steady state is what follows.
        all_frame_ms += frame_ms[1:]
        all_tracking_ms += tracking_ms[1:]
        all_ball_ms += ball_ms[1:]
        full = [t["full_ms"] for t in tm if t["full_ms"] is not None]
        p = lambda v, q: np.percentile(v, q) if v else float("nan")
        print(f"  {'ms/frame (mean)':30s}{np.mean(ball_ms):17.1f}{ms_naive:17.1f}{ms_tracked:17.1f}")
        print(f"  skytrack ball stage, caller's thread: p50 {p(ball_ms[1:], 50):.1f} ms, p99 {p(ball_ms[1:], 99):.1f} ms "
              f"(frame 0, waiting for its own whole-frame pass: {ball_ms[0]:.1f} ms)")
        print(f"  whole-frame pass on the worker: {np.mean(full):.1f} ms mean over {len(full)} passes "
              f"(every {sc['interval']} frames, used {sc['lag']} frames later; caller waited "
              f"{sum(t['wait_ms'] for t in tm[1:]):.1f} ms in all after frame 0); "
              f"crop pass {np.mean([t['crop_ms'] for t in tm]):.1f} ms/frame, "
              f"{np.mean([t['crops'] for t in tm]):.1f} crops/frame, {sum(t['catch_up'] for t in tm)} catch-up crops")
        # One core's worth: the caller's path plus the whole-frame pass's share (one pass per
        # interval), the ball stage alone.
        core_ms = np.mean(ball_ms[1:]) + (np.mean(full) / sc["interval"] if full else 0.0)
        per_frame = np.mean([len(fr["reports"]) for fr in frames])
        core_total.append((core_ms * (len(frames) - 1), per_frame * (len(frames) - 1), len(frames) - 1))
        print(f"  ball stage sustained on one core (crops + whole-frame passes): {core_ms:.1f} ms/frame -> "
              f"{1e3 / core_ms:.0f} frames/s, {per_frame:.2f} balls reported per frame -> "
              f"{per_frame * 1e3 / core_ms:.0f} ball updates/s")
        print(f"  balls + tags side by side: p50 {p(frame_ms[1:], 50):.1f} ms, p99 {p(frame_ms[1:], 99):.1f} ms per frame "
              f"-> {1e3 / np.mean(frame_ms[1:]):.1f} frames/s sustained")
        # The tracker's whole-frame scans and the ball stage's whole-frame passes run on their
        # own threads; here they catch up while the next frame is read from its PNG, so this is
        # the caller's path, not a throughput (bench_pipeline measures that, decoding included).
        print(f"  balls + tag tracker side by side, caller's path: p50 {p(tracking_ms[1:], 50):.1f} ms, "
              f"p99 {p(tracking_ms[1:], 99):.1f} ms per frame (tags found per frame "
              f"{np.mean([t['tags'] for t in tm]):.2f} whole-frame, {np.mean([t['tracked_tags'] for t in tm]):.2f} tracked)")
    print()
    print_table(f"All scenes ({tracked['seed_set']} seeds): {totals[0]['frames']} frames", totals)
    print(f"  ball stage, caller's thread: p50 {np.percentile(all_ball_ms, 50):.1f} ms, p99 {np.percentile(all_ball_ms, 99):.1f} ms, "
          f"mean {np.mean(all_ball_ms):.1f} ms")
    core_ms = sum(c[0] for c in core_total) / sum(c[2] for c in core_total)
    per_frame = sum(c[1] for c in core_total) / sum(c[2] for c in core_total)
    print(f"  ball stage sustained on one core (crops + whole-frame passes): {core_ms:.1f} ms/frame -> "
          f"{1e3 / core_ms:.0f} frames/s, {per_frame * 1e3 / core_ms:.0f} ball updates/s ({per_frame:.2f} balls per frame)")
    print(f"  balls + tags side by side: p50 {np.percentile(all_frame_ms, 50):.1f} ms, p99 {np.percentile(all_frame_ms, 99):.1f} ms "
          f"-> {1e3 / np.mean(all_frame_ms):.1f} frames/s sustained")
    print(f"  balls + tag tracker side by side, caller's path: p50 {np.percentile(all_tracking_ms, 50):.1f} ms, "
          f"p99 {np.percentile(all_tracking_ms, 99):.1f} ms (scans off this path: see bench_pipeline for throughput)")


if __name__ == "__main__":
    main()
