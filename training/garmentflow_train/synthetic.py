"""Synthetic RGB-D recordings of garments with a blue-painted collar, for training until the
simulated cell exists: a crumpled garment (height field) on a table, its collar a raised band,
seen by a D435i-like depth camera (ray-cast, ~1 mm noise, holes), and an RGB image in which the
collar is blue and everything else is not. The output is what `garmentflow label` reads:
`<out>/<garment>/rgb/<frame>.png`, `<out>/<garment>/depth/<frame>.png`.

The garment names follow the paper's set (TS the template shirt for training; S1 ... D2 unseen);
each has its own size, collar radius and width, and fold statistics.

    python -m garmentflow_train.synthetic --out recordings/ --frames TS=60 --frames S1=8 ...
"""

import argparse
import sys
from pathlib import Path

import numpy as np
from PIL import Image

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools" / "reference"))
import make_scenes as scene  # noqa: E402  (the height-field renderer of the test scenes)

from .output import claim_output  # noqa: E402

# Rendered at half the D435i's resolution (the network sees 240x320 anyway).
scene.W, scene.H = 320, 240
scene.FX = scene.FY = 192.0
scene.CX, scene.CY = 160.0, 118.0

# name: (semi-axes of the body in m, collar radius, collar width, creases)
GARMENTS = {
    "TS": ((0.46, 0.36), 0.18, 0.055, 3),
    "S1": ((0.42, 0.33), 0.17, 0.050, 2),
    "S2": ((0.44, 0.34), 0.16, 0.045, 3),
    "L1": ((0.48, 0.37), 0.18, 0.055, 4),
    "L2": ((0.50, 0.38), 0.19, 0.058, 3),
    "P1": ((0.43, 0.34), 0.12, 0.040, 2),
    "P2": ((0.45, 0.35), 0.13, 0.042, 3),
    "C1": ((0.52, 0.40), 0.21, 0.070, 4),
    "C2": ((0.50, 0.39), 0.20, 0.065, 3),
    "D1": ((0.47, 0.37), 0.19, 0.060, 4),
    "D2": ((0.49, 0.38), 0.20, 0.062, 5),
}

BLUE = np.array([30, 60, 200], np.float64)


def frame(name: str, seed: int):
    semi, radius, width, creases = GARMENTS[name]
    rng = np.random.default_rng(seed)
    gx, gy = scene.grid_xy()
    # The garment lies at a random heading: rotate the grid instead of the garment.
    a = rng.uniform(0, 2 * np.pi)
    rx, ry = np.cos(a) * gx + np.sin(a) * gy, -np.sin(a) * gx + np.cos(a) * gy
    jitter = rng.uniform(0.9, 1.1, 2)
    hfield, inside = scene.garment_height(rng, rx, ry, semi=(semi[0] * jitter[0], semi[1] * jitter[1]), creases=creases)
    a0 = np.radians(rng.uniform(-240, -180))
    a1 = np.radians(rng.uniform(10, 60))
    folds = [(np.radians(rng.uniform(-150, 0)), rng.uniform(0.008, 0.02), rng.uniform(0.015, 0.03))
             for _ in range(rng.integers(0, 3))]
    centre = rng.uniform(-0.08, 0.08, 2)
    band, extra = scene.collar(rx, ry, tuple(centre), radius * rng.uniform(0.9, 1.1), width * rng.uniform(0.85, 1.15),
                               a0, a1, squash=rng.uniform(0.75, 1.0), folds=folds)
    band &= inside
    hfield = hfield + extra * band
    labels = np.zeros(hfield.shape, dtype=np.int32)
    labels[band] = 1
    labels[inside & ~band] = 100
    R, t, _ = scene.camera_pose(rng.uniform(-10, 10))
    z, lab = scene.render(hfield, labels, R, t, steps=120, bisect=20)
    collar_px, cloth_px = lab == 1, lab == 100
    depth = z + rng.normal(0.0, 0.001, z.shape)
    depth = scene.punch_holes(rng, depth, collar_px | cloth_px, int(rng.integers(2, 12)), 1.0, 3.0)
    depth[rng.random(z.shape) < 0.01] = 0.0
    depth_mm = np.clip(np.round(depth / scene.DEPTH_SCALE), 0, 65535).astype(np.uint16)
    # RGB: grey table, a light garment colour (never blue), the painted collar, some shading.
    cloth = rng.choice([[235, 235, 230], [240, 220, 200], [200, 230, 200], [230, 200, 200], [220, 220, 220]])
    rgb = np.empty(z.shape + (3,), np.float64)
    rgb[:] = rng.uniform(90, 140)
    rgb[cloth_px] = cloth
    rgb[collar_px] = BLUE
    shade = rng.uniform(0.85, 1.05, z.shape)[..., None]
    rgb = np.clip(rgb * shade + rng.normal(0, 4, rgb.shape), 0, 255).astype(np.uint8)
    return rgb, depth_mm


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--frames", action="append", default=[], help="GARMENT=N, repeatable (default: TS=40 and 6 of each other)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--force", action="store_true", help="replace --out if it already holds files")
    args = p.parse_args(argv)
    counts = {}
    for kv in args.frames or [f"{g}={40 if g == 'TS' else 6}" for g in GARMENTS]:
        g, _, n = kv.partition("=")
        if g not in GARMENTS:
            raise SystemExit(f"error: unknown garment {g!r} ({', '.join(GARMENTS)})")
        if not n.isdigit():
            raise SystemExit(f"error: --frames {kv!r}: the count after '=' is not a whole number")
        counts[g] = int(n)
    # Every garment's frame folders are this command's own: --force replaces them all, so no
    # frame of an earlier run (another garment, or beyond the new count) is left to be labelled.
    claim_output(args.out, args.force, tuple(f"{g}/{sub}" for g in GARMENTS for sub in ("rgb", "depth")))
    for g, n in counts.items():
        for sub in ("rgb", "depth"):
            (args.out / g / sub).mkdir(parents=True, exist_ok=True)
        for k in range(n):
            rgb, depth = frame(g, args.seed * 100003 + list(GARMENTS).index(g) * 1009 + k)
            Image.fromarray(rgb).save(args.out / g / f"rgb/{k:04d}.png")
            Image.fromarray(depth).save(args.out / g / f"depth/{k:04d}.png")
        print(f"{g}: {n} frames", file=sys.stderr)


if __name__ == "__main__":
    main()
