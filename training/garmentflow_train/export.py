"""ONNX export with the sidecar JSON the Rust segmenter reads."""

import json
from pathlib import Path

import numpy as np
import onnxruntime
import torch


def export(model: torch.nn.Module, cfg: dict, out: Path) -> tuple[float, float]:
    """Writes `out` (.onnx, opset 18, dynamic batch) and `out`.json; returns the max abs
    difference between PyTorch and ONNX Runtime logits on a random input, and the largest
    |logit| (a trained network's logits reach tens, so the difference is judged relative to it)."""
    model = model.eval()
    h, w = cfg["input"]["height"], cfg["input"]["width"]
    example = torch.rand(2, 3, h, w)
    torch.onnx.export(
        model,
        (example,),
        str(out),
        input_names=["depth"],
        output_names=["logits"],
        opset_version=18,
        dynamo=True,
        dynamic_shapes={"x": {0: torch.export.Dim("batch", min=1, max=64)}},
        external_data=False,
    )
    sidecar = dict(cfg, format=cfg.get("format", "garmentflow-segmenter/1"), input_name="depth", output_name="logits")
    out.with_suffix(".json").write_text(json.dumps(sidecar, indent=2))
    with torch.no_grad():
        expected = model(example).numpy()
    session = onnxruntime.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    got = session.run(["logits"], {"depth": example.numpy()})[0]
    return float(np.abs(got - expected).max()), float(np.abs(expected).max())
