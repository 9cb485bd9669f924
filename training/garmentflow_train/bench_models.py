"""Untrained models for the segmenter latency benchmark (`cargo bench -p garmentflow-segmenter
--features onnx --bench onnx`): a ResNet-50 U-Net (the paper's) at 240x320 and 480x640, its int8
dynamic quantisation at 240x320, each with its sidecar. Weights do not change latency.

    python -m garmentflow_train.bench_models --out ~/.cache/garmentflow/bench-models
"""

import argparse
import json
import shutil
from pathlib import Path

import segmentation_models_pytorch as smp
from onnxruntime.quantization import QuantType, quantize_dynamic

from .export import export
from .output import claim_output


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--force", action="store_true", help="replace --out if it already holds files")
    args = p.parse_args(argv)
    # Every file this writes is written anew, so --force needs to remove nothing.
    claim_output(args.out, args.force)
    for h, w in [(240, 320), (480, 640)]:
        cfg = {
            "input": {"height": h, "width": w, "channels": 3},
            "depth": {"scale": 0.001, "near": 0.3, "far": 1.2},
            "threshold": 0.5,
            "encoder": "resnet50",
            "training_data_sha256": "untrained",
        }
        model = smp.Unet(encoder_name="resnet50", encoder_weights=None, in_channels=3, classes=1)
        out = args.out / f"resnet50-{h}x{w}.onnx"
        diff, _ = export(model, cfg, out)
        print(f"{out}: max |diff| {diff:.2e}")
        if (h, w) == (240, 320):
            q = args.out / f"resnet50-{h}x{w}-int8.onnx"
            quantize_dynamic(str(out), str(q), weight_type=QuantType.QInt8)
            sidecar = json.loads(out.with_suffix(".json").read_text())
            q.with_suffix(".json").write_text(json.dumps(sidecar, indent=2))
            print(f"{q}: {q.stat().st_size / 1e6:.1f} MB (fp32 {out.stat().st_size / 1e6:.1f} MB)")
    default = Path(__file__).resolve().parents[2] / "models"
    for f in default.glob("*.onnx"):
        shutil.copy(f, args.out / f.name)
        shutil.copy(f.with_suffix(".json"), args.out / f.with_suffix(".json").name)


if __name__ == "__main__":
    main()
