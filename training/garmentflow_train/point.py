"""The point-prediction task of the paper's Predicted-Point baselines (B1, B2): the same U-Net
regresses a heatmap of the tagged region centre. The label is a Gaussian at the tag, or nothing
where the tag is hidden; the loss is the soft Dice loss of the segmenter on that heatmap; the
prediction is the heatmap's peak, accepted when its probability reaches the sidecar's
threshold.

CenterNet's penalty-reduced focal loss, tried first, did not get off the ground in the training
budget this machine affords (after 4 epochs on 544 simulated frames no peak reached the
threshold); Dice at least starts to move within 15 epochs (see training/README.md)."""

import math

import numpy as np
import torch
from PIL import Image

from .data import SegmentationSet
from .preprocess import normalise, resize_nearest


def to_network(u: float, v: float, size: tuple[int, int], shape: tuple[int, int]) -> tuple[float, float]:
    """A camera pixel (column u, row v) in network pixels, pixel centres aligned."""
    (h, w), (rows, cols) = size, shape
    return (u + 0.5) * w / cols - 0.5, (v + 0.5) * h / rows - 0.5


def to_camera(c: float, r: float, size: tuple[int, int], shape: tuple[int, int]) -> tuple[float, float]:
    """A network pixel back in camera pixels (the inverse of `to_network`)."""
    (h, w), (rows, cols) = size, shape
    return (c + 0.5) * cols / w - 0.5, (r + 0.5) * rows / h - 0.5


def heatmap(point: dict, size: tuple[int, int], shape: tuple[int, int], sigma: float) -> np.ndarray:
    """The label at network size: a Gaussian peaking at exactly 1 on the tag's nearest pixel, or
    all zeros where the tag is not visible."""
    h, w = size
    out = np.zeros((h, w), np.float32)
    if not point["visible"]:
        return out
    c, r = to_network(point["u"], point["v"], size, shape)
    rr, cc = np.mgrid[0:h, 0:w]
    g = np.exp(-((cc - c) ** 2 + (rr - r) ** 2) / (2 * sigma**2))
    pc, pr = int(round(c)), int(round(r))
    if 0 <= pr < h and 0 <= pc < w:
        g = g / g[pr, pc]
        out[:] = np.minimum(g, 1.0)
        out[pr, pc] = 1.0
    return out


class PointSet(SegmentationSet):
    """One split's frames with a tag label: (3, h, w) normalised depth, (1, h, w) heatmap, and the
    label in camera pixels (u, v, visible) for scoring."""

    def __init__(self, root, split: str, cfg: dict, augment: bool):
        super().__init__(root, split, cfg, augment)
        self.samples = [s for s in self.samples if s.get("point")]

    def __getitem__(self, i):
        s = self.samples[i]
        depth = np.asarray(Image.open(self.root / s["depth"]), dtype=np.uint16)
        d, size = self.cfg["depth"], (self.cfg["input"]["height"], self.cfg["input"]["width"])
        x = resize_nearest(normalise(depth, d["scale"], d["near"], d["far"]), *size)
        y = heatmap(s["point"], size, depth.shape, self.cfg["sigma"])
        if self.augment is not None:
            out = self.augment(image=x, mask=y)
            x, y = out["image"], out["mask"]
        x = np.repeat(x[None], 3, axis=0).astype(np.float32)
        p = s["point"]
        truth = torch.tensor([p["u"], p["v"], float(p["visible"])], dtype=torch.float64)
        return torch.from_numpy(x), torch.from_numpy(y[None].astype(np.float32)), truth, torch.tensor(depth.shape)


def peaks(logits: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Each heatmap's peak: (row, column, probability); ties go to the first in row-major order."""
    b, _, h, w = logits.shape
    flat = logits.reshape(b, -1)
    best, index = flat.max(dim=1)
    return index // w, index % w, torch.sigmoid(best)


def score(model, loader, threshold: float, hit_radius: float) -> dict:
    """How often the peak is right: a visible tag found within `hit_radius` camera pixels, or a
    hidden one left unfound. Also the mean error on the visible tags that were found."""
    model.eval()
    right = total = found = 0
    errors = []
    with torch.no_grad():
        for x, _, truth, shape in loader:
            rows, cols, prob = peaks(model(x))
            size = (x.shape[2], x.shape[3])
            for k in range(x.shape[0]):
                u, v = to_camera(cols[k].item(), rows[k].item(), size, tuple(shape[k].tolist()))
                accepted = prob[k].item() >= threshold
                total += 1
                if truth[k, 2] > 0:
                    error = math.hypot(u - truth[k, 0].item(), v - truth[k, 1].item())
                    if accepted:
                        found += 1
                        errors.append(error)
                    right += accepted and error <= hit_radius
                else:
                    right += not accepted
    return {
        "accuracy": right / total if total else float("nan"),
        "found": found,
        "mean_error_px": float(np.mean(errors)) if errors else float("nan"),
    }
