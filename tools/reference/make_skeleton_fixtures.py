#!/usr/bin/env python3
"""Generate skeletoniser test fixtures from scikit-image's 2-D skeletonize.

Each fixture is written to
    operators/skeletoniser/tests/fixtures/shapes/<name>.txt
in the format:
    line 1: "H W"
    H lines: the input image, '0'/'1' per pixel, row 0 first
    one empty line
    H lines: skimage.morphology.skeletonize(input) (default method), same format

This is a test oracle only; it is not part of the product.
Usage: python3 tools/reference/make_skeleton_fixtures.py [--out DIR]
"""
import argparse
import os

import numpy as np
from scipy import ndimage
from skimage.morphology import skeletonize

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
DEFAULT_OUT = os.path.join(REPO, "operators", "skeletoniser", "tests", "fixtures", "shapes")


def canvas(h, w):
    return np.zeros((h, w), dtype=bool)


def rect(h, w, r0, c0, rh, rw):
    img = canvas(h, w)
    img[r0:r0 + rh, c0:c0 + rw] = True
    return img


def grid(h, w):
    return np.mgrid[0:h, 0:w].astype(float)


def disk(h=41, w=41, r=15.0):
    y, x = grid(h, w)
    return (y - h // 2) ** 2 + (x - w // 2) ** 2 <= r * r


def ring(h=48, w=48, r_in=10.0, r_out=19.0):
    y, x = grid(h, w)
    d2 = (y - 23.5) ** 2 + (x - 23.5) ** 2
    return (d2 <= r_out ** 2) & (d2 >= r_in ** 2)


def l_shape():
    img = canvas(40, 40)
    img[4:36, 5:13] = True
    img[28:36, 5:34] = True
    return img


def t_shape():
    img = canvas(40, 40)
    img[4:11, 4:36] = True
    img[4:36, 17:24] = True
    return img


def cross():
    img = canvas(41, 41)
    img[16:25, 3:38] = True
    img[3:38, 16:25] = True
    return img


def collar_arc():
    """A U-shaped band ~10 px thick, like a shirt collar seen from above."""
    h, w = 64, 64
    y, x = grid(h, w)
    cy, cx = 14.0, 31.5
    d = np.sqrt(((y - cy) / 1.15) ** 2 + (x - cx) ** 2)
    band = (d >= 16.0) & (d <= 26.0) & (y >= 10)
    return band


def diagonal_bar():
    h, w = 48, 48
    y, x = grid(h, w)
    # distance to the line y = 0.7 x + 5
    dist = np.abs(0.7 * x - y + 5.0) / np.sqrt(0.7 ** 2 + 1)
    return (dist <= 3.2) & (x >= 3) & (x <= 44)


def blob_with_holes():
    h, w = 50, 50
    y, x = grid(h, w)
    img = ((y - 25) / 20.0) ** 2 + ((x - 25) / 22.0) ** 2 <= 1.0
    img &= ~(((y - 18) ** 2 + (x - 17) ** 2) <= 16)
    img &= ~(((y - 30) ** 2 + (x - 32) ** 2) <= 25)
    img[35:38, 14:18] = False
    return img


def touching_border():
    img = canvas(30, 40)
    img[0:12, 0:40] = True        # touches top, left and right edges
    img[12:30, 28:36] = True      # runs down to the bottom edge
    img[20:30, 0:4] = True        # separate piece in the bottom-left corner
    return img


def checkerboard():
    img = canvas(16, 16)
    y, x = np.mgrid[0:16, 0:16]
    img[2:14, 2:14] = ((y + x) % 2 == 0)[2:14, 2:14]
    return img


def single_pixel():
    img = canvas(5, 5)
    img[2, 2] = True
    return img


def random_blob(seed, h=64, w=64, sigma=4.0, thresh=0.55):
    rng = np.random.default_rng(seed)
    noise = ndimage.gaussian_filter(rng.random((h, w)), sigma)
    noise = (noise - noise.min()) / (noise.max() - noise.min())
    return noise > thresh


def shapes():
    return {
        "rect_1x20": rect(5, 26, 2, 3, 1, 20),
        "rect_20x1": rect(26, 5, 3, 2, 20, 1),
        "rect_2x2": rect(6, 6, 2, 2, 2, 2),
        "rect_3x3": rect(7, 7, 2, 2, 3, 3),
        "rect_2x15": rect(8, 21, 3, 3, 2, 15),
        "rect_8x30_even": rect(14, 36, 3, 3, 8, 30),
        "rect_9x31_odd": rect(15, 37, 3, 3, 9, 31),
        "rect_20x20": rect(26, 26, 3, 3, 20, 20),
        "disk_r15": disk(),
        "ring": ring(),
        "l_shape": l_shape(),
        "t_shape": t_shape(),
        "cross": cross(),
        "collar_arc": collar_arc(),
        "diagonal_bar": diagonal_bar(),
        "blob_with_holes": blob_with_holes(),
        "touching_border": touching_border(),
        "full_image": np.ones((12, 18), dtype=bool),
        "checkerboard": checkerboard(),
        "single_pixel": single_pixel(),
        "empty": canvas(8, 10),
        "random_blob_0": random_blob(0),
        "random_blob_1": random_blob(1, sigma=3.0, thresh=0.5),
        "random_blob_2": random_blob(2, sigma=5.0, thresh=0.45),
    }


def to_lines(img):
    return ["".join("1" if v else "0" for v in row) for row in img]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=DEFAULT_OUT)
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    for name, img in shapes().items():
        img = np.ascontiguousarray(img, dtype=bool)
        assert img.shape[0] <= 64 and img.shape[1] <= 64, name
        skel = skeletonize(img)
        h, w = img.shape
        text = [f"{h} {w}"] + to_lines(img) + [""] + to_lines(skel)
        with open(os.path.join(args.out, name + ".txt"), "w") as f:
            f.write("\n".join(text) + "\n")
        print(f"{name:18s} {h:2d}x{w:<2d} input={int(img.sum()):4d} skeleton={int(skel.sum()):4d}")


if __name__ == "__main__":
    main()
