"""Replay folders for the dataflow tests, made from the committed scenes.

One folder per camera under tests/recordings/: `scenes` (the scenes taken with the sample's
camera) and `tilted` (scene-tilted, whose camera looks at the table at an angle). Each holds
camera.yaml, depth/<scene>.png (the scene's depth) and rgb/<scene>.png, an RGB view in which the
region mask is painted blue on white cloth (what the paper's blue-collar recordings look like to
the HSV segmenter). Run from the repository root:
    python3 tools/reference/make_recordings.py
The MCAP recordings beside them are made by the dataflow itself:
    GARMENTFLOW_BLESS=1 cargo test -p garmentflow --test dora_replay recording_a_run
"""
import pathlib
import shutil

import numpy as np
from PIL import Image

root = pathlib.Path("tests/data")
groups = {"scenes": ["sample", "scene-holes", "scene-two-collars"], "tilted": ["scene-tilted"]}
for group, scenes in groups.items():
    out = pathlib.Path("tests/recordings") / group
    (out / "depth").mkdir(parents=True, exist_ok=True)
    (out / "rgb").mkdir(parents=True, exist_ok=True)
    camera = (root / scenes[0] / "camera.yaml").read_text()
    for name in scenes:
        scene = root / name
        assert (scene / "camera.yaml").read_text() == camera, f"{name}: one recording has one camera"
        shutil.copyfile(scene / "depth.png", out / "depth" / f"{name}.png")
        mask = np.array(Image.open(scene / "mask.png")) > 0
        depth = np.array(Image.open(scene / "depth.png"))
        rgb = np.full(mask.shape + (3,), 235, dtype=np.uint8)  # white cloth
        rgb[depth == 0] = (60, 60, 60)  # holes read as dark
        rgb[mask] = (30, 60, 200)  # blue paint
        Image.fromarray(rgb, "RGB").save(out / "rgb" / f"{name}.png", optimize=True)
    (out / "camera.yaml").write_text(camera)
