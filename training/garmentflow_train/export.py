"""ONNX export with the sidecar JSON the Rust segmenter reads."""

import json
import os
from pathlib import Path

import numpy as np
import onnxruntime
import torch


def export(model: torch.nn.Module, cfg: dict, out: Path) -> tuple[float, float]:
    """Writes `out` (.onnx, opset 18, dynamic batch) and `out`.json; returns the max abs
    difference between PyTorch and ONNX Runtime logits on a random input, and the largest
    |logit| (a trained network's logits reach tens, so the difference is judged relative to it).

    Both files are written beside their targets as `.<name>.partial`, the model is loaded back
    from there, and only then are they renamed into place: an export killed half way leaves the
    previous model and sidecar as they were."""
    model = model.eval()
    h, w = cfg["input"]["height"], cfg["input"]["width"]
    example = torch.rand(2, 3, h, w)
    partial = out.with_name(f".{out.name}.partial")
    sidecar_path = out.with_suffix(".json")
    partial_sidecar = sidecar_path.with_name(f".{sidecar_path.name}.partial")
    try:
        return _export_then_rename(model, cfg, example, out, partial, sidecar_path, partial_sidecar)
    finally:
        # Whatever failed on the way leaves no temporaries (after a success they are renamed).
        for path in (partial, partial_sidecar):
            path.unlink(missing_ok=True)


def _export_then_rename(model, cfg, example, out, partial, sidecar_path, partial_sidecar):
    torch.onnx.export(
        model,
        (example,),
        str(partial),
        input_names=["depth"],
        output_names=["logits"],
        opset_version=18,
        dynamo=True,
        dynamic_shapes={"x": {0: torch.export.Dim("batch", min=1, max=64)}},
        external_data=False,
    )
    sidecar = dict(cfg, format=cfg.get("format", "garmentflow-segmenter/1"), input_name="depth", output_name="logits")
    partial_sidecar.write_text(json.dumps(sidecar, indent=2))
    with torch.no_grad():
        expected = model(example).numpy()
    session = onnxruntime.InferenceSession(str(partial), providers=["CPUExecutionProvider"])
    got = session.run(["logits"], {"depth": example.numpy()})[0]
    for path in (partial, partial_sidecar):
        with open(path, "rb") as f:
            os.fsync(f.fileno())
    # Two renames, not one: a crash between them leaves the new model beside the old sidecar.
    os.replace(partial, out)
    os.replace(partial_sidecar, sidecar_path)
    return float(np.abs(got - expected).max()), float(np.abs(expected).max())
