"""Score an exported point model (`--task point`) on a dataset's splits, per garment: how often
its peak is right (a visible tag found within the hit radius, a hidden one left unfound), how
many visible tags it found, and their mean error in camera pixels. Runs the ONNX file through
ONNX Runtime, as the Rust side does.

    python -m garmentflow_train.eval_point --model runs/collar-point/model.onnx --data dataset/ [--splits val,test]
"""

import argparse
import json
import math
from collections import defaultdict
from pathlib import Path

import numpy as np
import onnxruntime
from PIL import Image

from .data import read_manifest
from .point import to_camera
from .preprocess import network_input


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--model", type=Path, required=True)
    p.add_argument("--data", type=Path, required=True)
    p.add_argument("--splits", default="val,test")
    args = p.parse_args(argv)
    cfg = json.loads(args.model.with_suffix(".json").read_text())
    if cfg.get("format") != "garmentflow-point/1":
        raise SystemExit(f"error: {args.model.with_suffix('.json')}: not a point model ({cfg.get('format')!r})")
    session = onnxruntime.InferenceSession(str(args.model), providers=["CPUExecutionProvider"])
    splits = args.splits.split(",")
    rows = defaultdict(lambda: {"frames": 0, "right": 0, "visible": 0, "found": 0, "errors": []})
    h, w = cfg["input"]["height"], cfg["input"]["width"]
    for s in read_manifest(args.data)["samples"]:
        if s["split"] not in splits or not s.get("point"):
            continue
        depth = np.asarray(Image.open(args.data / s["depth"]), dtype=np.uint16)
        logits = session.run([cfg["output_name"]], {cfg["input_name"]: network_input(depth, cfg)[None]})[0][0, 0]
        k = int(np.argmax(logits))
        u, v = to_camera(k % w, k // w, (h, w), depth.shape)
        accepted = 1 / (1 + math.exp(-float(logits.flat[k]))) >= cfg["threshold"]
        t, key = s["point"], f"{s['garment']} ({'seen' if s['split'] != 'test' else 'unseen'})"
        for r in (rows[key], rows["all"]):
            r["frames"] += 1
            if t["visible"]:
                r["visible"] += 1
                error = math.hypot(u - t["u"], v - t["v"])
                if accepted:
                    r["found"] += 1
                    r["errors"].append(error)
                r["right"] += accepted and error <= cfg["hit_radius"]
            else:
                r["right"] += not accepted
    print("| garment | frames | right | visible tags found | mean error (px) |\n|---|---|---|---|---|")
    for key in sorted(rows, key=lambda k: (k == "all", k)):
        r = rows[key]
        error = f"{np.mean(r['errors']):.1f}" if r["errors"] else "—"
        print(f"| {key} | {r['frames']} | {r['right'] / r['frames']:.2f} | {r['found']}/{r['visible']} | {error} |")


if __name__ == "__main__":
    main()
