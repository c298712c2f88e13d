#!/usr/bin/env python3
"""Trains skytrack's ball detector from scratch on tiles rendered by skytrack's own renderer and
exports it to ONNX with the contract written to models/ball.json.

The network ("BallNet") is written here (Apache-2.0, like the rest of the repo): a small
CenterNet-style anchor-free single-shot detector. A plain conv backbone down to stride 16 with
dilated convolutions for context, a two-step top-down path back to stride 4, and one head at
stride 4 that predicts per cell: ball score (sigmoid), the sub-cell position of the box centre
and the box size. No anchors and no code or weights from Ultralytics or any other project.

Usage (CPU, 2 threads; torch from PyPI in a separate venv, not needed by CI):
  cargo run --release -p skytrack-balls --example ball_tiles -- DATA/train 4000 1 128
  cargo run --release -p skytrack-balls --example ball_tiles -- DATA/heldout 600 1000 160
  /work/train-venv/bin/python models/training/train_ball.py --train DATA/train \
      --heldout DATA/heldout --epochs 14 --out models
"""

import argparse
import json
import math
import os
import time

import cv2
import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from ball_metrics import IOU_THRESHOLDS, average_precision, decode_head

STRIDE = 4
# Input sides must be multiples of this (the stride-16 level and its upsampling).
MULTIPLE = 16
INPUT_NAME = "images"
OUTPUT_NAME = "heads"
CHANNELS = ["score", "centre_x_cell", "centre_y_cell", "width_px", "height_px"]
# A ball counts as a training positive when this much of its silhouette is visible in the tile;
# balls below it are neither positives nor negatives (their box is ignored in the loss).
MIN_SEEN = 0.35
# Cells around the centre cell (each side) whose offset and size are supervised too
# (`--neighbours`; 0 = CenterNet's centre cell only, the recipe of the committed model).
NEIGHBOURS = 0


def conv(cin, cout, stride=1, dilation=1):
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, stride, padding=dilation, dilation=dilation, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
    )


class BallNet(nn.Module):
    def __init__(self):
        super().__init__()
        self.s2 = conv(3, 12, 2)
        self.s4 = nn.Sequential(conv(12, 24, 2), conv(24, 24))
        self.s8 = nn.Sequential(conv(24, 48, 2), conv(48, 48), conv(48, 48, dilation=2))
        self.s16 = nn.Sequential(conv(48, 72, 2), conv(72, 72, dilation=2), conv(72, 72, dilation=3))
        self.lat8 = nn.Conv2d(72, 48, 1)
        self.fuse8 = conv(48, 48)
        self.lat4 = nn.Conv2d(48, 24, 1)
        self.fuse4 = conv(24, 24)
        self.head = nn.Sequential(conv(24, 24), nn.Conv2d(24, 5, 1))
        nn.init.constant_(self.head[1].bias[:1], -4.0)

    def forward(self, x):
        f4 = self.s4(self.s2(x))
        f8 = self.s8(f4)
        f16 = self.s16(f8)
        p8 = self.fuse8(f8 + F.interpolate(self.lat8(f16), scale_factor=2.0, mode="nearest"))
        p4 = self.fuse4(f4 + F.interpolate(self.lat4(p8), scale_factor=2.0, mode="nearest"))
        return self.head(p4)


class Exported(nn.Module):
    """Raw head -> the ONNX contract: score in [0, 1], centre in cells, size in pixels."""

    def __init__(self, net):
        super().__init__()
        self.net = net

    def forward(self, x):
        y = self.net(x)
        score = torch.sigmoid(y[:, 0:1])
        offset = y[:, 1:3]
        size = torch.exp(y[:, 3:5].clamp(-4.0, 6.0)) * STRIDE
        return torch.cat([score, offset, size], dim=1)


def load_set(folder):
    rows = [json.loads(l) for l in open(os.path.join(folder, "labels.jsonl"))]
    images = []
    boxes = []
    for r in rows:
        im = cv2.imread(os.path.join(folder, r["file"]), cv2.IMREAD_COLOR)
        if im is None:
            raise SystemExit(f"{folder}/{r['file']}: cannot read")
        images.append(im)
        boxes.append(np.array(r["boxes"], dtype=np.float32).reshape(-1, 6))
    return np.stack(images), boxes


def augment(im, b, rng, crop):
    """Random crop (translation), flips and quarter turns: exact for boxes, and the camera
    looks straight down so every orientation is plausible."""
    b = b.copy()
    h, w = im.shape[:2]
    if crop < min(h, w):
        ox, oy = int(rng.integers(0, w - crop + 1)), int(rng.integers(0, h - crop + 1))
        im = im[oy : oy + crop, ox : ox + crop]
        if len(b):
            area = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
            b[:, [0, 2]] -= ox
            b[:, [1, 3]] -= oy
            lo, hi = -0.5, crop - 0.5
            cw = np.clip(b[:, 2], lo, hi) - np.clip(b[:, 0], lo, hi)
            ch = np.clip(b[:, 3], lo, hi) - np.clip(b[:, 1], lo, hi)
            b[:, 5] = np.minimum(b[:, 5], np.maximum(cw, 0) * np.maximum(ch, 0) / np.maximum(area, 1e-6))
        h, w = crop, crop
    if rng.random() < 0.5:
        im = im[:, ::-1]
        b[:, [0, 2]] = (w - 1) - b[:, [2, 0]]
    if rng.random() < 0.5:
        im = im[::-1]
        b[:, [1, 3]] = (h - 1) - b[:, [3, 1]]
    if rng.random() < 0.5 and h == w:
        im = np.ascontiguousarray(im.transpose(1, 0, 2))
        b[:, [0, 1, 2, 3]] = b[:, [1, 0, 3, 2]]
    return np.ascontiguousarray(im), b


def targets(b, h, w):
    """CenterNet targets at stride 4: Gaussian heatmap, ignore mask, centre offset, log size.

    Offset and size are supervised not only at the centre cell but also at its 8 neighbours
    (weighted by the heatmap there, as in TTFNet): the decoder's peak often lands one cell off
    for a ball whose centre sits near a cell border, and an untrained neighbour then gives a box
    that misses IoU 0.8. The neighbours' offset targets lie outside [0, 1), which is fine."""
    gh, gw = h // STRIDE, w // STRIDE
    heat = np.zeros((gh, gw), np.float32)
    weight = np.ones((gh, gw), np.float32)
    reg = np.zeros((4, gh, gw), np.float32)
    regmask = np.zeros((gh, gw), np.float32)
    ys, xs = np.mgrid[0:gh, 0:gw].astype(np.float32)
    for x0, y0, x1, y1, vis, inside in b:
        cx, cy = (x0 + x1) / 2.0, (y0 + y1) / 2.0
        bw, bh = x1 - x0, y1 - y0
        gx, gy = cx / STRIDE, cy / STRIDE
        if vis * inside < MIN_SEEN:
            m = (xs >= x0 / STRIDE - 1) & (xs <= x1 / STRIDE + 1) & (ys >= y0 / STRIDE - 1) & (ys <= y1 / STRIDE + 1)
            weight[m] = 0.0
            continue
        ix, iy = int(math.floor(gx)), int(math.floor(gy))
        if not (0 <= ix < gw and 0 <= iy < gh):
            continue
        sigma = max(0.6, 0.15 * max(bw, bh) / STRIDE)
        g = np.exp(-((xs - ix) ** 2 + (ys - iy) ** 2) / (2 * sigma * sigma))
        heat = np.maximum(heat, g)
        heat[iy, ix] = 1.0
        for jy in range(max(0, iy - NEIGHBOURS), min(gh, iy + NEIGHBOURS + 1)):
            for jx in range(max(0, ix - NEIGHBOURS), min(gw, ix + NEIGHBOURS + 1)):
                wgt = 1.0 if (jx, jy) == (ix, iy) else float(g[jy, jx])
                # A cell shared by two balls regresses the one it is closer to (higher weight).
                if wgt > regmask[jy, jx]:
                    reg[:, jy, jx] = [gx - jx, gy - jy, math.log(bw / STRIDE), math.log(bh / STRIDE)]
                    regmask[jy, jx] = wgt
    return heat, weight, reg, regmask


def batch(images, boxes, idx, rng, train, crop):
    ims, heats, weights, regs, masks = [], [], [], [], []
    for i in idx:
        im, b = images[i], boxes[i]
        if train:
            im, b = augment(im, b, rng, crop)
        h, w = im.shape[:2]
        heat, weight, reg, regmask = targets(b, h, w)
        ims.append(im)
        heats.append(heat)
        weights.append(weight)
        regs.append(reg)
        masks.append(regmask)
    x = torch.from_numpy(np.stack(ims)).permute(0, 3, 1, 2).float() / 255.0
    return (
        x,
        torch.from_numpy(np.stack(heats)),
        torch.from_numpy(np.stack(weights)),
        torch.from_numpy(np.stack(regs)),
        torch.from_numpy(np.stack(masks)),
    )


def loss_fn(y, heat, weight, reg, regmask):
    logit = y[:, 0]
    p = torch.sigmoid(logit).clamp(1e-4, 1 - 1e-4)
    pos = (heat >= 1.0).float()
    neg = (1.0 - pos) * weight
    pos_loss = -torch.log(p) * (1 - p) ** 2 * pos
    neg_loss = -torch.log(1 - p) * p**2 * (1 - heat) ** 4 * neg
    n = pos.sum().clamp(min=1.0)
    focal = (pos_loss.sum() + neg_loss.sum()) / n
    m = regmask.unsqueeze(1)
    # Normalised by the number of balls, so neighbour cells add to the centre cell's weight
    # rather than dilute it.
    off = (F.l1_loss(y[:, 1:3], reg[:, 0:2], reduction="none") * m).sum() / n
    size = (F.l1_loss(y[:, 3:5], reg[:, 2:4], reduction="none") * m).sum() / n
    return focal + off + 2.0 * size, (focal.item(), off.item(), size.item())


def evaluate(model, images, boxes):
    model.eval()
    dets = []
    with torch.no_grad():
        for i in range(len(images)):
            x = torch.from_numpy(images[i]).permute(2, 0, 1).float().unsqueeze(0) / 255.0
            dets.append(decode_head(model(x)[0].numpy(), STRIDE))
    return {f"AP@{t}": average_precision(dets, boxes, t)[0] for t in IOU_THRESHOLDS}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--train", required=True, nargs="+", help="tile folders")
    ap.add_argument("--heldout", required=True)
    ap.add_argument("--epochs", type=int, default=14)
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--crop", type=int, default=96, help="training crop side (random position)")
    ap.add_argument("--lr", type=float, default=3e-3)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out", default="models")
    ap.add_argument("--resume", help="state dict to start from (a second, fine-tuning run)")
    ap.add_argument("--eval-every", type=int, default=4, help="held-out AP every N epochs")
    ap.add_argument("--export-only", action="store_true", help="no training: evaluate and export the --resume weights")
    ap.add_argument("--history", help="how the --resume weights were made, recorded in ball.json")
    ap.add_argument("--neighbours", type=int, default=0, help="also regress offset and size in this many cells around the centre")
    args = ap.parse_args()
    global NEIGHBOURS
    NEIGHBOURS = args.neighbours
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    t0 = time.time()
    sets = [load_set(folder) for folder in args.train]
    images = np.concatenate([s[0] for s in sets])
    boxes = [b for s in sets for b in s[1]]
    hold_images, hold_boxes = load_set(args.heldout)
    print(f"loaded {len(images)} training and {len(hold_images)} held-out tiles in {time.time() - t0:.1f} s", flush=True)
    model = BallNet()
    if args.resume:
        model.load_state_dict(torch.load(args.resume))
        # The starting point's own numbers, to check it is the model it claims to be.
        metrics = evaluate(Exported(model), hold_images, hold_boxes)
        print(f"resumed from {args.resume}: " + " ".join(f"{k} {v:.4f}" for k, v in metrics.items()), flush=True)
    print(f"parameters: {sum(p.numel() for p in model.parameters())}", flush=True)
    os.makedirs(os.path.join(args.out, "training"), exist_ok=True)
    if args.export_only and not args.resume:
        raise SystemExit("--export-only needs --resume")
    epochs = 0 if args.export_only else args.epochs
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=1e-4)
    steps_per_epoch = len(images) // args.batch
    total = max(1, steps_per_epoch * epochs)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=args.lr, total_steps=total, pct_start=0.1)
    start = time.time()
    for epoch in range(epochs):
        model.train()
        order = rng.permutation(len(images))
        parts = np.zeros(3)
        for s in range(steps_per_epoch):
            x, heat, weight, reg, regmask = batch(images, boxes, order[s * args.batch : (s + 1) * args.batch], rng, True, args.crop)
            loss, p = loss_fn(model(x), heat, weight, reg, regmask)
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            parts += p
        parts /= steps_per_epoch
        msg = f"epoch {epoch + 1}/{args.epochs} focal {parts[0]:.3f} offset {parts[1]:.3f} size {parts[2]:.3f} ({time.time() - start:.0f} s)"
        if epoch + 1 == args.epochs or (epoch + 1) % args.eval_every == 0:
            metrics = evaluate(Exported(model), hold_images, hold_boxes)
            msg += " " + " ".join(f"{k} {v:.3f}" for k, v in metrics.items())
        print(msg, flush=True)
        # The last epoch's weights, so that a run cut short can still be resumed.
        torch.save(model.state_dict(), os.path.join(args.out, "training", "ball_last.pt"))
    wall = time.time() - start
    model.eval()
    exported = Exported(model)
    metrics = evaluate(exported, hold_images, hold_boxes)
    torch.save(model.state_dict(), os.path.join(args.out, "training", "ball.pt"))
    onnx_path = os.path.join(args.out, "ball.onnx")
    dummy = torch.zeros(1, 3, 128, 160)
    torch.onnx.export(
        exported,
        (dummy,),
        onnx_path,
        input_names=[INPUT_NAME],
        output_names=[OUTPUT_NAME],
        dynamic_axes={INPUT_NAME: {2: "height", 3: "width"}, OUTPUT_NAME: {2: "grid_height", 3: "grid_width"}},
        opset_version=17,
        dynamo=False,
    )
    contract = {
        "format": "skytrack-ball-detector/1",
        "classes": ["ball"],
        "input": {
            "name": INPUT_NAME,
            "shape": [1, 3, "height", "width"],
            "layout": "NCHW",
            "channel_order": "BGR",
            "scale": 1.0 / 255.0,
            "multiple": MULTIPLE,
        },
        "output": {
            "name": OUTPUT_NAME,
            "shape": [1, len(CHANNELS), "height/4", "width/4"],
            "stride": STRIDE,
            "channels": CHANNELS,
            "pixel_convention": "centre of pixel (i, j) at (i, j); centre_x = stride * (column + centre_x_cell)",
        },
        "training": {
            "seed": args.seed,
            "resumed_from": args.resume,
            "epochs": epochs,
            "history": args.history,
            "batch": args.batch,
            "crop": args.crop,
            "lr": args.lr,
            "neighbours": args.neighbours,
            "train_tiles": len(images),
            "heldout_tiles": len(hold_images),
            "wall_s": round(wall, 1),
            "threads": args.threads,
            "heldout_metrics": {k: round(v, 4) for k, v in metrics.items()},
        },
    }
    with open(os.path.join(args.out, "ball.json"), "w") as f:
        json.dump(contract, f, indent=2)
        f.write("\n")
    # Check the exported graph against torch on an odd (but allowed) size.
    import onnxruntime as ort

    sess = ort.InferenceSession(onnx_path, providers=["CPUExecutionProvider"])
    x = torch.rand(1, 3, 96, 224)
    ref = exported(x).detach().numpy()
    got = sess.run([OUTPUT_NAME], {INPUT_NAME: x.numpy()})[0]
    diff = float(np.abs(ref - got).max())
    print(f"onnx check: shape {got.shape}, max |torch - onnxruntime| = {diff:.2e}")
    if got.shape != (1, 5, 24, 56) or diff > 1e-3:
        raise SystemExit("exported model disagrees with torch")
    print(f"done in {wall:.0f} s: " + " ".join(f"{k} {v:.4f}" for k, v in metrics.items()))


if __name__ == "__main__":
    main()
