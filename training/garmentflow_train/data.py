"""The dataset `garmentflow label` writes: manifest.json, depth/*.png, mask/*.png."""

import hashlib
import json
from pathlib import Path

import albumentations as A
import cv2
import numpy as np
import torch
from PIL import Image

from .preprocess import normalise, resize_nearest


def read_manifest(root: Path) -> dict:
    path = root / "manifest.json"
    try:
        manifest = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise SystemExit(f"error: {path}: {e}")
    if manifest.get("format") != "garmentflow-dataset/1":
        raise SystemExit(f"error: {path}: not a garmentflow dataset (format {manifest.get('format')!r})")
    return manifest


def data_hash(root: Path) -> str:
    """SHA-256 of the manifest: names the exact data a model was trained on."""
    return hashlib.sha256((root / "manifest.json").read_bytes()).hexdigest()


def augmentation() -> A.Compose:
    """The paper's augmentations: flips, rotation and grid distortion (image and mask alike)."""
    return A.Compose([
        A.HorizontalFlip(p=0.5),
        A.VerticalFlip(p=0.5),
        A.Rotate(limit=30, border_mode=cv2.BORDER_CONSTANT, fill=0, fill_mask=0, p=0.5),
        A.GridDistortion(num_steps=5, distort_limit=0.3, border_mode=cv2.BORDER_CONSTANT, p=0.3),
    ])


class SegmentationSet(torch.utils.data.Dataset):
    """One split: (3, h, w) normalised depth, (1, h, w) mask in {0, 1}."""

    def __init__(self, root: Path, split: str, cfg: dict, augment: bool):
        self.root = root
        self.cfg = cfg
        self.samples = [s for s in read_manifest(root)["samples"] if s["split"] == split]
        self.augment = augmentation() if augment else None

    def __len__(self):
        return len(self.samples)

    def __getitem__(self, i):
        s = self.samples[i]
        depth = np.asarray(Image.open(self.root / s["depth"]), dtype=np.uint16)
        mask = (np.asarray(Image.open(self.root / s["mask"])) > 0).astype(np.uint8)
        if depth.shape != mask.shape:
            raise ValueError(f"{self.root / s['mask']}: {mask.shape} does not match its depth {depth.shape}")
        d, size = self.cfg["depth"], self.cfg["input"]
        x = resize_nearest(normalise(depth, d["scale"], d["near"], d["far"]), size["height"], size["width"])
        y = resize_nearest(mask, size["height"], size["width"])
        if self.augment is not None:
            out = self.augment(image=x, mask=y)
            x, y = out["image"], out["mask"]
        x = np.repeat(x[None], 3, axis=0).astype(np.float32)
        return torch.from_numpy(x), torch.from_numpy(y[None].astype(np.float32))
