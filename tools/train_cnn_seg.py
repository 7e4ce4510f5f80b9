#!/usr/bin/env python3
"""Trains the CNN segmenter (core/vision/cnn_segmenter.h) and writes it as ONNX.

A small U-Net (Ronneberger et al., MICCAI 2015) over the seven label ids of DESIGN.md §4, trained
from scratch on LabelMeFacade's train split and on rendered scenes (citypose-synth), the same data
citypose-train-seg uses. The service runs the ONNX file through OpenCV's dnn module and needs no
Python; this script is only for making the model (see models/README.md for the exact command).

Needs Debian 12's python3-torch (1.13, CPU) and python3-opencv, run with /usr/bin/python3.
Seeded (--seed) throughout; whether two runs with the same --threads write the same bytes has
not been checked (models/README.md).
"""
import argparse
import os
import random
import sys
import time

import cv2
import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

NUM_IDS = 7  # other, facade, sky, roof, vegetation, ground, window (DESIGN.md §4)

# LabelMeFacade colours (RGB) -> DESIGN.md §4 ids; the mapping of core/vision/segmentation_data.cc.
LMF_COLOURS = {
    (128, 0, 0): 1,      # building
    (128, 128, 0): 1,    # door
    (0, 0, 128): 6,      # window
    (0, 128, 128): 2,    # sky
    (0, 128, 0): 4,      # vegetation
    (128, 64, 0): 5,     # road
    (128, 128, 128): 5,  # pavement
    (128, 0, 128): 0,    # car
}

# Input normalisation; core/vision/cnn_segmenter.cc applies the same (RGB, x / 255, minus mean,
# over std: CnnSegmenterOptions::mean / stddev). OpenCV's dnn cannot read ONNX metadata, so the
# two must be kept in agreement by hand.
MEAN, STD = 0.45, 0.25


def lmf_label(path):
    rgb = cv2.imread(path, cv2.IMREAD_COLOR)[:, :, ::-1]
    out = np.zeros(rgb.shape[:2], np.uint8)
    known = np.zeros(rgb.shape[:2], bool)
    for (r, g, b), i in LMF_COLOURS.items():
        hit = (rgb[:, :, 0] == r) & (rgb[:, :, 1] == g) & (rgb[:, :, 2] == b)
        out[hit] = i
        known |= hit
    known |= rgb.max(axis=2) == 0  # black: unlabelled ("various"), id 0
    if not known.all():
        sys.exit(f'{path}: colours outside the LabelMeFacade palette')  # as segmentation_data.cc
    return out


def load_lmf(root, split):
    with open(os.path.join(root, split + '.txt')) as f:
        stems = [s.strip() for s in f if s.strip()]
    out = []
    for s in stems:
        img = cv2.imread(os.path.join(root, 'images', s + '.jpg'), cv2.IMREAD_COLOR)
        lab = lmf_label(os.path.join(root, 'labels', s + '.png'))
        if img is None or img.shape[:2] != lab.shape:
            sys.exit(f'cannot read LabelMeFacade photo {s}')
        out.append((s, img, lab))
    return out


def load_scenes(directory):
    out = []
    for name in sorted(os.listdir(directory)):
        if not name.endswith('_label.png'):
            continue
        stem = name[:-len('_label.png')]
        img = cv2.imread(os.path.join(directory, stem + '.jpg'), cv2.IMREAD_COLOR)
        lab = cv2.imread(os.path.join(directory, name), cv2.IMREAD_UNCHANGED)
        if img is None or lab is None or lab.ndim != 2 or img.shape[:2] != lab.shape:
            sys.exit(f'cannot read scene {directory}/{stem}')
        if lab.max() >= NUM_IDS:
            sys.exit(f'{directory}/{name}: label ids above {NUM_IDS - 1}')  # as segmentation_data.cc
        out.append((stem, img, lab))
    if not out:
        sys.exit(f'no scenes (*_label.png) in {directory}')
    return out


def net_size(shape, long_side, short_side):
    """(width, height) the net sees for an image of this shape: landscape or portrait."""
    h, w = shape[:2]
    return (long_side, short_side) if w >= h else (short_side, long_side)


def to_tensor(bgr):
    x = (bgr[:, :, ::-1].astype(np.float32) / 255.0 - MEAN) / STD
    return torch.from_numpy(np.ascontiguousarray(x.transpose(2, 0, 1)))


def sample(rng, img, lab, args):
    """One augmented crop: random zoom around the serving scale, crop, flip, photometric jitter."""
    w, h = net_size(img.shape, args.width, args.height)
    zoom = rng.uniform(0.9, 1.5)
    sw, sh = max(args.crop, int(w * zoom)), max(args.crop, int(h * zoom))
    img = cv2.resize(img, (sw, sh), interpolation=cv2.INTER_AREA)
    lab = cv2.resize(lab, (sw, sh), interpolation=cv2.INTER_NEAREST)
    y0, x0 = rng.randint(0, sh - args.crop), rng.randint(0, sw - args.crop)
    img = img[y0:y0 + args.crop, x0:x0 + args.crop]
    lab = lab[y0:y0 + args.crop, x0:x0 + args.crop]
    if rng.random() < 0.5:
        img, lab = img[:, ::-1], lab[:, ::-1]
    f = img.astype(np.float32) * rng.uniform(0.7, 1.3) + rng.uniform(-25, 25)
    f = f * np.array([rng.uniform(0.9, 1.1) for _ in range(3)], np.float32)  # white balance
    img = np.clip(f, 0, 255).astype(np.uint8)
    return to_tensor(img), torch.from_numpy(np.ascontiguousarray(lab).astype(np.int64))


def block(cin, cout):
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, padding=1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True),
        nn.Conv2d(cout, cout, 3, padding=1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class UNet(nn.Module):
    """Encoder of len(channels) levels (max-pool between), decoder with skip connections.

    Upsampling is by a fixed factor of 2, so the net's input sides must be multiples of
    2^(levels - 1) (16 for five levels)."""

    def __init__(self, channels):
        super().__init__()
        c = channels
        self.down = nn.ModuleList([block(3, c[0])] + [block(c[i], c[i + 1]) for i in range(len(c) - 1)])
        self.up = nn.ModuleList([block(c[i + 1] + c[i], c[i]) for i in range(len(c) - 1)])
        self.head = nn.Conv2d(c[0], NUM_IDS, 1)

    def forward(self, x):
        skips = []
        for i, b in enumerate(self.down):
            x = b(x if i == 0 else F.max_pool2d(x, 2))
            skips.append(x)
        for i in reversed(range(len(self.up))):
            x = F.interpolate(x, scale_factor=2.0, mode='bilinear', align_corners=False)
            x = self.up[i](torch.cat([x, skips[i]], 1))
        return self.head(x)


def evaluate(net, photos, args):
    """Pooled IoU on photos (windows merged into façade, as citypose-eval-seg scores)."""
    inter, union = np.zeros(NUM_IDS), np.zeros(NUM_IDS)
    net.eval()
    with torch.no_grad():
        for _, img, lab in photos:
            w, h = net_size(img.shape, args.width, args.height)
            x = to_tensor(cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA))[None]
            p = torch.softmax(net(x), 1)[0].numpy()
            p[1] += p[6]
            p[6] = 0
            p = np.stack([cv2.resize(q, (lab.shape[1], lab.shape[0]), interpolation=cv2.INTER_LINEAR)
                          for q in p])
            pred = p.argmax(0)
            truth = np.where(lab == 6, 1, lab)
            for c in range(NUM_IDS):
                a, g = pred == c, truth == c
                inter[c] += (a & g).sum()
                union[c] += (a | g).sum()
    return inter / np.maximum(union, 1)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--data', required=True, help='LabelMeFacade root (train.txt, images/, labels/)')
    ap.add_argument('--scenes', action='append', default=[], help='citypose-synth output (repeatable)')
    ap.add_argument('--out', required=True, help='ONNX file to write')
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('--epochs', type=int, default=60)
    ap.add_argument('--photo-repeats', type=int, default=2,
                    help='crops per LabelMeFacade photo per epoch (renders: one each)')
    ap.add_argument('--renders-per-epoch', type=int, default=200)
    ap.add_argument('--batch', type=int, default=8)
    ap.add_argument('--crop', type=int, default=128, help='training crop side (multiple of 16)')
    ap.add_argument('--width', type=int, default=192,
                    help='long side of the training scale (crops are cut from the image zoomed to '
                         '0.9-1.5 times it), of the ONNX export and of --val (multiple of 16)')
    ap.add_argument('--height', type=int, default=144, help='short side of that scale')
    ap.add_argument('--channels', default='8,16,32,64,96')
    ap.add_argument('--lr', type=float, default=3e-3)
    ap.add_argument('--threads', type=int, default=2)
    ap.add_argument('--val', action='store_true', help='score LabelMeFacade val at the end')
    args = ap.parse_args()
    channels = [int(v) for v in args.channels.split(',')]
    step = 2 ** (len(channels) - 1)
    for name in ('crop', 'width', 'height'):
        if getattr(args, name) % step:
            sys.exit(f'--{name} must be a multiple of {step}')

    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    rng = random.Random(args.seed)
    photos = load_lmf(args.data, 'train')
    renders = [r for d in args.scenes for r in load_scenes(d)]
    print(f'{len(photos)} LabelMeFacade photos, {len(renders)} renders', flush=True)

    net = UNet(channels)
    print('parameters', sum(p.numel() for p in net.parameters()), flush=True)
    per_epoch = len(photos) * args.photo_repeats + min(args.renders_per_epoch, len(renders))
    steps = args.epochs * ((per_epoch + args.batch - 1) // args.batch)
    opt = torch.optim.AdamW(net.parameters(), args.lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, args.lr, total_steps=steps)
    t0 = time.time()
    for epoch in range(args.epochs):
        net.train()
        items = [p for p in photos for _ in range(args.photo_repeats)]
        items += rng.sample(renders, min(args.renders_per_epoch, len(renders)))
        rng.shuffle(items)
        total, batches = 0.0, 0
        for b in range(0, len(items), args.batch):
            xs, ys = zip(*[sample(rng, img, lab, args) for _, img, lab in items[b:b + args.batch]])
            loss = F.cross_entropy(net(torch.stack(xs)), torch.stack(ys))
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            total += loss.item()
            batches += 1
        elapsed = time.time() - t0
        eta = elapsed / (epoch + 1) * (args.epochs - epoch - 1)
        print(f'epoch {epoch + 1}/{args.epochs} loss {total / batches:.3f} '
              f'{elapsed:.0f} s, {eta:.0f} s left', flush=True)

    net.eval()
    # A fixed-shape export: OpenCV's dnn reshapes the net to whatever input it is given (the
    # service runs it at 256x192 and its transpose), which a dynamic-axes export would not add.
    dummy = torch.zeros(1, 3, args.height, args.width)
    torch.onnx.export(net, dummy, args.out, opset_version=11, input_names=['image'],
                      output_names=['logits'])
    print('wrote', args.out, os.path.getsize(args.out), 'bytes', flush=True)
    if args.val:
        iou = evaluate(net, load_lmf(args.data, 'val'), args)
        print('LabelMeFacade val IoU: facade %.3f sky %.3f vegetation %.3f ground %.3f other %.3f'
              % (iou[1], iou[2], iou[4], iou[5], iou[0]), flush=True)


if __name__ == '__main__':
    main()
