"""A tiny generated dataset in `garmentflow label`'s format, for the smoke run: a table at 0.75 m,
a garment lying on it and a raised collar band whose mask is the label; the band's middle is the
tagged point (hidden in every fourth frame)."""

import json
from pathlib import Path

import numpy as np
from PIL import Image


def make(root: Path, count: int = 8, height: int = 48, width: int = 64, seed: int = 0) -> Path:
    rng = np.random.default_rng(seed)
    (root / "depth").mkdir(parents=True, exist_ok=True)
    (root / "mask").mkdir(parents=True, exist_ok=True)
    samples = []
    for k in range(count):
        depth = np.full((height, width), 750, np.uint16)
        top, left = rng.integers(4, height // 2), rng.integers(4, width // 2)
        depth[top : top + height // 3, left : left + width // 3] = 720  # the garment
        mask = np.zeros((height, width), np.uint8)
        band = slice(top, top + 4), slice(left, left + width // 3)
        depth[band] = 700  # the collar stands 2 cm above the garment
        mask[band] = 255
        depth = (depth + rng.integers(0, 3, depth.shape)).astype(np.uint16)
        sid = f"G{k % 2}__{k:04d}"
        Image.fromarray(depth).save(root / f"depth/{sid}.png")
        Image.fromarray(mask).save(root / f"mask/{sid}.png")
        samples.append({
            "id": sid, "garment": f"G{k % 2}", "frame": f"{k:04d}",
            "split": "val" if k % 4 == 3 else "train",
            "depth": f"depth/{sid}.png", "mask": f"mask/{sid}.png",
            "region_pixels": int((mask > 0).sum()), "source": "generated",
            "point": {"u": float(left + width // 6), "v": float(top + 2), "visible": k % 4 != 2},
        })
    manifest = {
        "format": "garmentflow-dataset/1", "hsv": [[100, 130], [80, 255], [40, 255]], "open_radius": 0,
        "seed": seed, "val_fraction": 0.25, "unseen": [], "skipped": 0,
        "counts": [sum(s["split"] == "train" for s in samples), sum(s["split"] == "val" for s in samples), 0],
        "samples": samples,
    }
    (root / "manifest.json").write_text(json.dumps(manifest, indent=2))
    return root
