"""Depth preprocessing shared by training and (mirrored exactly) the Rust segmenter.

A raw depth image (uint16, metres = value * depth_scale, 0 = no data) becomes a float32 image in
[0, 1]: near objects bright, far and missing ones 0. It is resized by nearest neighbour with the
pixel-centre rule src = floor((dst + 0.5) * src_size / dst_size) and stacked three times (the
encoders take three channels).
"""

import numpy as np


def nearest_indices(src: int, dst: int) -> np.ndarray:
    """Source index of every destination index (pixel-centre nearest neighbour)."""
    return ((np.arange(dst, dtype=np.float64) + 0.5) * src / dst).astype(np.int64).clip(0, src - 1)


def normalise(depth: np.ndarray, depth_scale: float, near: float, far: float) -> np.ndarray:
    """uint16 raw depth -> float32 in [0, 1]: (far - d) / (far - near), clipped; no data -> 0."""
    metres = depth.astype(np.float64) * depth_scale
    out = np.clip((far - metres) / (far - near), 0.0, 1.0)
    out[depth == 0] = 0.0
    return out.astype(np.float32)


def resize_nearest(image: np.ndarray, height: int, width: int) -> np.ndarray:
    rows = nearest_indices(image.shape[0], height)
    cols = nearest_indices(image.shape[1], width)
    return image[rows][:, cols]


def network_input(depth: np.ndarray, cfg: dict) -> np.ndarray:
    """Raw depth (H, W) -> (3, h, w) float32, as the exported model expects."""
    d = cfg["depth"]
    x = normalise(depth, d["scale"], d["near"], d["far"])
    x = resize_nearest(x, cfg["input"]["height"], cfg["input"]["width"])
    return np.repeat(x[None], 3, axis=0)
