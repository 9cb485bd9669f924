"""Replay folders for the dataflow tests, made from the committed scenes.

tests/recordings/scenes/{depth,rgb}/<scene>.png, for the scenes taken with the sample's camera:
the scene's depth, and an RGB view in which
the region mask is painted blue on white cloth (what the paper's blue-collar recordings look
like to the HSV segmenter). Run from the repository root:
    python3 tools/reference/make_recordings.py
"""
import pathlib
import shutil

import numpy as np
from PIL import Image

root = pathlib.Path("tests/data")
out = pathlib.Path("tests/recordings/scenes")
(out / "depth").mkdir(parents=True, exist_ok=True)
(out / "rgb").mkdir(parents=True, exist_ok=True)
camera = (root / "sample" / "camera.yaml").read_text()
# One recording has one camera: only the scenes taken with the sample's camera.
for scene in sorted(p for p in root.iterdir() if (p / "camera.yaml").exists() and (p / "camera.yaml").read_text() == camera):
    shutil.copyfile(scene / "depth.png", out / "depth" / f"{scene.name}.png")
    mask = np.array(Image.open(scene / "mask.png")) > 0
    depth = np.array(Image.open(scene / "depth.png"))
    rgb = np.full(mask.shape + (3,), 235, dtype=np.uint8)  # white cloth
    rgb[depth == 0] = (60, 60, 60)  # holes read as dark
    rgb[mask] = (30, 60, 200)  # blue paint
    Image.fromarray(rgb, "RGB").save(out / "rgb" / f"{scene.name}.png", optimize=True)
shutil.copyfile(root / "sample" / "camera.yaml", out / "camera.yaml")
