"""RGB -> HSV (OpenCV 8-bit) pairs for the segmenter's colour test.

Writes operators/segmenter/tests/fixtures/hsv_opencv.txt: one "r g b h s v" line per colour,
as cv2.cvtColor(..., cv2.COLOR_RGB2HSV) computes it. Run from the repository root:
    python3 tools/reference/make_hsv_fixture.py
"""
import cv2
import numpy as np

rng = np.random.default_rng(20261212)
colours = rng.integers(0, 256, size=(3000, 3), dtype=np.uint8)
# Edge cases: greys, primaries, ties between channels.
extra = [[v, v, v] for v in (0, 1, 127, 254, 255)] + [[255, 255, 0], [0, 255, 255], [255, 0, 255], [10, 10, 9], [9, 10, 10]]
colours = np.concatenate([colours, np.array(extra, dtype=np.uint8)])
hsv = cv2.cvtColor(colours.reshape(-1, 1, 3), cv2.COLOR_RGB2HSV).reshape(-1, 3)
with open("operators/segmenter/tests/fixtures/hsv_opencv.txt", "w") as f:
    f.write(f"# r g b h s v, from OpenCV {cv2.__version__} cvtColor(COLOR_RGB2HSV)\n")
    for c, h in zip(colours, hsv):
        f.write(" ".join(str(int(x)) for x in (*c, *h)) + "\n")
