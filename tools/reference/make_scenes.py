#!/usr/bin/env python3
"""Synthetic test scenes: a crumpled shirt on a table seen by a D435i depth camera.

Writes tests/data/<scene>/{depth.png, mask.png, camera.yaml, expected.json}.
depth.png is 16-bit gray (millimetres, 0 = no data), mask.png 8-bit gray 0/255
(the collar plus a few small false-positive blobs), camera.yaml ROS format plus
depth_scale and extrinsics.  expected.json holds grasp_reference.py's output for
every strategy.  Everything is deterministic (fixed seeds).

The world frame is the robot base: the table top is the plane z = 0.05 m, the
garment is a height field on it, and each pixel's depth comes from casting its
ray against that height field.  This is a test oracle only; not part of the product.

Usage: python3 tools/reference/make_scenes.py [--out DIR] [--only SCENE ...] [--no-expected]
"""
import argparse
import json
import os
import subprocess
import sys

import numpy as np
from PIL import Image
from scipy import ndimage
from scipy.spatial.transform import Rotation

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.abspath(os.path.join(HERE, "..", ".."))

W, H = 640, 480
FX = FY = 384.0
CX, CY = 320.0, 236.0
DEPTH_SCALE = 0.001
Z_TABLE = 0.05            # table top in the world (robot base) frame
CAM_HEIGHT = 0.70         # camera above the table top
GARMENT_CENTRE = (0.5, 0.0)

GRID_RES = 0.001          # height-field grid: 1 mm
GRID_HALF = 0.6           # covers +-0.6 m around the garment centre
GRID_N = int(round(2 * GRID_HALF / GRID_RES)) + 1

STRATEGY_KEYS = [("ours", None), ("only-centering", 0), ("only-centering", 7),
                 ("only-surface-variation", None), ("centroid", None)]


# ---------------------------------------------------------------- geometry

def grid_xy():
    ax = np.linspace(-GRID_HALF, GRID_HALF, GRID_N)
    gx, gy = np.meshgrid(ax, ax)          # gx varies along columns (x), gy along rows (y)
    return gx, gy


def smooth_field(rng, sigma_m, shape=(GRID_N, GRID_N)):
    # generate at 4 mm and upsample, for speed
    step = 4
    small = rng.standard_normal((shape[0] // step + 2, shape[1] // step + 2))
    small = ndimage.gaussian_filter(small, sigma_m / (GRID_RES * step), mode="wrap")
    small /= np.abs(small).max()
    return ndimage.zoom(small, step, order=1)[: shape[0], : shape[1]]


def crease(gx, gy, p0, p1, width, height):
    """A sharp tent-shaped ridge along the segment p0-p1, fading at its ends."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    d = p1 - p0
    length = np.linalg.norm(d)
    d /= length
    rx, ry = gx - p0[0], gy - p0[1]
    along = rx * d[0] + ry * d[1]
    across = np.abs(-rx * d[1] + ry * d[0])
    tent = np.clip(1.0 - across / width, 0.0, None)
    fade = np.clip(np.minimum(along, length - along) / (0.25 * length), 0.0, 1.0)
    return height * tent * fade


def garment_height(rng, gx, gy, semi=(0.46, 0.36), creases=3):
    """Height field (m above the table) of a crumpled shirt and its footprint."""
    ang = np.arctan2(gy / semi[1], gx / semi[0])
    wobble = 1.0 + 0.08 * np.sin(3 * ang + rng.uniform(0, 6.3)) + 0.05 * np.sin(7 * ang + rng.uniform(0, 6.3))
    rho = np.sqrt((gx / semi[0]) ** 2 + (gy / semi[1]) ** 2) / wobble
    inside = rho <= 1.0
    edge = np.clip((1.0 - rho) / 0.08, 0.0, 1.0)          # soft drop towards the hem
    folds = 0.5 * (smooth_field(rng, 0.06) + 1.0)           # 0..1, broad folds
    bumps = 0.5 * (smooth_field(rng, 0.02) + 1.0)           # 0..1, smaller bumps
    h = 0.004 + 0.045 * folds ** 1.5 + 0.012 * bumps
    for _ in range(creases):
        c = rng.uniform(-0.25, 0.25, 2)
        a = rng.uniform(0, np.pi)
        half = rng.uniform(0.08, 0.18)
        dv = np.array([np.cos(a), np.sin(a)]) * half
        h = h + crease(gx, gy, c - dv, c + dv, rng.uniform(0.006, 0.012), rng.uniform(0.012, 0.022))
    h = np.minimum(h, 0.08) * edge
    return np.where(inside, h, 0.0), inside


def collar(gx, gy, centre, radius, width, a0, a1, squash=1.0, folds=()):
    """A curved band (arc of an ellipse) with a rolled cross-section and sharp folds.

    Returns (mask, extra height in m).  Angles in radians, a0 < a1.
    """
    rx, ry = gx - centre[0], (gy - centre[1]) / squash
    r = np.sqrt(rx ** 2 + ry ** 2)
    ang = np.arctan2(ry, rx)
    ang = np.where(ang < a0, ang + 2 * np.pi, ang)
    across = (r - radius) / (width / 2)
    band = (np.abs(across) <= 1.0) & (ang >= a0) & (ang <= a1)
    extra = 0.006 + 0.008 * np.sqrt(np.clip(1 - across ** 2, 0, 1))
    for af, fh, fw in folds:            # a fold across the band at angle af
        arc_dist = np.abs(ang - af) * radius
        extra = extra + fh * np.clip(1.0 - arc_dist / fw, 0.0, None)
    return band, np.where(band, extra, 0.0)


# ---------------------------------------------------------------- camera

def camera_pose(tilt_deg):
    """Camera looking down at the garment centre from CAM_HEIGHT above the table."""
    th = np.radians(tilt_deg)
    rot = Rotation.from_euler("x", 180.0 + tilt_deg, degrees=True)
    dist = CAM_HEIGHT / np.cos(th)               # along the optical axis
    axis = rot.apply([0.0, 0.0, 1.0])
    target = np.array([GARMENT_CENTRE[0], GARMENT_CENTRE[1], Z_TABLE])
    t = target - dist * axis
    q = rot.as_quat()
    if q[3] < 0:
        q = -q
    return rot.as_matrix(), t, q


def render(hfield, labels, R, t, steps=160, bisect=24):
    """Cast every pixel's ray against the height field; returns camera z and labels."""
    v, u = np.mgrid[0:H, 0:W].astype(float)
    dc = np.stack([(u - CX) / FX, (v - CY) / FY, np.ones_like(u)], axis=-1).reshape(-1, 3)
    dw = dc @ R.T                                  # ray directions in the world (z of dc = 1)
    hmax = hfield.max() + 0.002

    def height_at(lam):
        p = t + lam[:, None] * dw
        ci = (p[:, 0] - GARMENT_CENTRE[0] + GRID_HALF) / GRID_RES
        ri = (p[:, 1] - GARMENT_CENTRE[1] + GRID_HALF) / GRID_RES
        return p, ci, ri, ndimage.map_coordinates(hfield, [ri, ci], order=1, cval=0.0)

    lam_top = (Z_TABLE + hmax - t[2]) / dw[:, 2]
    lam_bot = (Z_TABLE - t[2]) / dw[:, 2]
    lo = lam_top.copy()
    hi = lam_bot.copy()
    found = np.zeros(len(dw), dtype=bool)
    for k in range(1, steps + 1):
        lam = lam_top + (lam_bot - lam_top) * k / steps
        p, _, _, h = height_at(lam)
        below = (p[:, 2] <= Z_TABLE + h) & ~found
        hi[below] = lam[below]
        lo[below] = (lam_top + (lam_bot - lam_top) * (k - 1) / steps)[below]
        found |= below
    for _ in range(bisect):
        mid = 0.5 * (lo + hi)
        p, _, _, h = height_at(mid)
        below = p[:, 2] <= Z_TABLE + h
        hi = np.where(below, mid, hi)
        lo = np.where(below, lo, mid)
    _, ci, ri, _ = height_at(hi)
    lab = ndimage.map_coordinates(labels, [ri, ci], order=0, cval=0)
    return hi.reshape(H, W), lab.reshape(H, W)


# ---------------------------------------------------------------- scene parts

def add_false_positives(rng, mask, garment_px, count):
    """Small irregular blobs, a few hundred px each, more than 10 px from everything."""
    added = 0
    for _ in range(2000):
        if added == count:
            break
        dist = ndimage.distance_transform_edt(~mask)
        r = rng.uniform(8.0, 12.0)
        cu, cv = rng.uniform(30, W - 30), rng.uniform(30, H - 30)
        v, u = np.mgrid[0:H, 0:W]
        a = rng.uniform(0, np.pi)
        du, dv = u - cu, v - cv
        e = rng.uniform(0.6, 1.0)
        x1 = du * np.cos(a) + dv * np.sin(a)
        y1 = (-du * np.sin(a) + dv * np.cos(a)) / e
        blob = x1 ** 2 + y1 ** 2 <= r * r
        if not (200 <= blob.sum() <= 600):
            continue
        if dist[blob].min() <= 14 or not garment_px[blob].all():
            continue
        mask |= blob
        added += 1
    return mask


def punch_holes(rng, depth, region, n, rmin, rmax):
    vs, us = np.nonzero(region)
    v, u = np.mgrid[0:H, 0:W]
    for _ in range(n):
        i = rng.integers(len(vs))
        r = rng.uniform(rmin, rmax)
        depth[((u - us[i]) ** 2 + (v - vs[i]) ** 2 <= r * r)] = 0.0
    return depth


SCENES = {
    "sample": dict(seed=11, tilt=0.0, fp=2, holes=6, dropout=0.0,
                   collars=[dict(centre=(0.0, -0.05), radius=0.18, width=0.054,
                                 a0=np.radians(-215), a1=np.radians(35), squash=0.85,
                                 folds=[(np.radians(-60), 0.018, 0.025)])]),
    "scene-two-collars": dict(seed=22, tilt=0.0, fp=1, holes=5, dropout=0.0,
                              collars=[dict(centre=(-0.18, 0.0), radius=0.175, width=0.056,
                                            a0=np.radians(-210), a1=np.radians(30), squash=0.9,
                                            folds=[(np.radians(-120), 0.015, 0.02)]),
                                       dict(centre=(0.27, 0.02), radius=0.09, width=0.048,
                                            a0=np.radians(-180), a1=np.radians(0), squash=1.0,
                                            folds=[(np.radians(-90), 0.012, 0.02)])]),
    "scene-holes": dict(seed=33, tilt=0.0, fp=3, holes=70, dropout=0.06,
                        collars=[dict(centre=(0.02, -0.04), radius=0.18, width=0.056,
                                      a0=np.radians(-220), a1=np.radians(40), squash=0.8,
                                      folds=[(np.radians(-100), 0.02, 0.02),
                                             (np.radians(0), 0.012, 0.015)])]),
    "scene-tilted": dict(seed=44, tilt=20.0, fp=2, holes=6, dropout=0.0,
                         collars=[dict(centre=(0.0, 0.0), radius=0.21, width=0.068,
                                       a0=np.radians(-215), a1=np.radians(35), squash=0.85,
                                       folds=[(np.radians(-80), 0.018, 0.025)])]),
}


def camera_yaml(t, q):
    f = lambda a: "[" + ", ".join(repr(round(float(x), 12) + 0.0) for x in a) + "]"
    return (
        f"image_width: {W}\n"
        f"image_height: {H}\n"
        "camera_name: d435i_depth\n"
        f"camera_matrix: {{rows: 3, cols: 3, data: [{FX}, 0.0, {CX}, 0.0, {FY}, {CY}, 0.0, 0.0, 1.0]}}\n"
        "distortion_model: plumb_bob\n"
        "distortion_coefficients: {rows: 1, cols: 5, data: [0.0, 0.0, 0.0, 0.0, 0.0]}\n"
        f"depth_scale: {DEPTH_SCALE}\n"
        f"extrinsics: {{translation: {f(t)}, rotation_xyzw: {f(q)}}}\n"
    )


def make_scene(name, spec, out_dir):
    rng = np.random.default_rng(spec["seed"])
    gx, gy = grid_xy()
    hfield, inside = garment_height(rng, gx, gy)
    labels = np.zeros(hfield.shape, dtype=np.int32)
    for k, c in enumerate(spec["collars"], start=1):
        band, extra = collar(gx, gy, **c)
        band &= inside
        hfield = hfield + extra * band
        labels[band] = k
    labels[inside & (labels == 0)] = 100        # garment cloth, not collar
    R, t, q = camera_pose(spec["tilt"])
    z, lab = render(hfield, labels, R, t)

    collar_px = (lab > 0) & (lab < 100)
    garment_px = lab > 0
    mask = add_false_positives(rng, collar_px.copy(), garment_px & ~collar_px, spec["fp"])

    depth = z + rng.normal(0.0, 0.001, z.shape)             # ~1 mm noise
    depth = punch_holes(rng, depth, collar_px, spec["holes"], 2.0, 6.0)
    if spec["dropout"] > 0:
        drop = rng.random(z.shape) < spec["dropout"]
        depth[drop & collar_px] = 0.0
    # a few holes off the collar as well (glossy buttons, edge shadows)
    depth = punch_holes(rng, depth, garment_px & ~collar_px, 4, 2.0, 5.0)
    depth_mm = np.clip(np.round(depth / DEPTH_SCALE), 0, 65535).astype(np.uint16)

    os.makedirs(out_dir, exist_ok=True)
    Image.fromarray(depth_mm).save(os.path.join(out_dir, "depth.png"), optimize=True)
    Image.fromarray((mask * 255).astype(np.uint8)).save(os.path.join(out_dir, "mask.png"), optimize=True)
    with open(os.path.join(out_dir, "camera.yaml"), "w") as f:
        f.write(camera_yaml(t, q))
    sizes = [int((lab == k).sum()) for k in range(1, len(spec["collars"]) + 1)]
    print(f"{name}: collar px {sizes}, mask px {int(mask.sum())}, "
          f"depth range {depth_mm[depth_mm > 0].min()}..{depth_mm.max()} mm, "
          f"zeros in collar {int(((depth_mm == 0) & collar_px).sum())}")


def write_expected(out_dir):
    result = {}
    for strategy, seed in STRATEGY_KEYS:
        cmd = [sys.executable, os.path.join(HERE, "grasp_reference.py"),
               "--depth", os.path.join(out_dir, "depth.png"),
               "--mask", os.path.join(out_dir, "mask.png"),
               "--camera", os.path.join(out_dir, "camera.yaml"),
               "--strategy", strategy]
        key = strategy
        if seed is not None:
            cmd += ["--seed", str(seed)]
            key = f"{strategy}:{seed}"
        out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
        result[key] = json.loads(out)
    with open(os.path.join(out_dir, "expected.json"), "w") as f:
        json.dump(result, f, indent=2)
        f.write("\n")
    o = result["ours"]
    print(f"  expected.json: cluster_pixels={o['cluster_pixels']} skeleton_pixels={o['skeleton_pixels']} "
          f"center_px={o['center_px']} s={o['grasp']['surface_variation']:.4g}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=os.path.join(REPO, "tests", "data"))
    ap.add_argument("--only", nargs="*", default=None)
    ap.add_argument("--no-expected", action="store_true")
    args = ap.parse_args()
    for name, spec in SCENES.items():
        if args.only and name not in args.only:
            continue
        d = os.path.join(args.out, name)
        make_scene(name, spec, d)
        if not args.no_expected:
            write_expected(d)


if __name__ == "__main__":
    main()
