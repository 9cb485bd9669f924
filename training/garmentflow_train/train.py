"""Train the region segmenter: a U-Net (ResNet-50 encoder by default, as in the paper) on depth
stacked to three channels, Dice loss, flips / rotation / grid distortion, validation IoU each
epoch, the best checkpoint kept, runs resumable; then export to ONNX. `--task point` trains the
same network to find the tagged region centre instead (the Predicted-Point baselines): a
Gaussian heatmap with the same Dice loss, scored by how often its peak is right.

    python -m garmentflow_train.train --data dataset/ --out runs/collar [--encoder resnet50]
    python -m garmentflow_train.train --task point --data dataset/ --out runs/collar-point
    python -m garmentflow_train.train --smoke --out /tmp/smoke      # a few steps on generated data
"""

import argparse
import json
import sys
import tempfile
from pathlib import Path

import segmentation_models_pytorch as smp
import torch
from tqdm import tqdm

from .data import SegmentationSet, data_hash, read_manifest
from .export import export
from . import point, smoke


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, help="a dataset from `garmentflow label`")
    p.add_argument("--out", type=Path, required=True, help="run folder: checkpoints, model.onnx, model.json")
    p.add_argument("--task", choices=["segmentation", "point"], default="segmentation",
                   help="segment the region, or find its tagged centre (a heatmap)")
    p.add_argument("--sigma", type=float, default=4.0, help="point: the label's Gaussian, network pixels")
    p.add_argument("--hit-radius", type=float, default=12.0,
                   help="point: a peak this close to the tag (camera pixels) counts as found")
    p.add_argument("--encoder", default="resnet50", help="segmentation-models-pytorch encoder (resnet50, resnet18, mobilenet_v2, ...)")
    p.add_argument("--encoder-weights", default="imagenet", help="`imagenet` (needs a download) or `none`")
    p.add_argument("--encoder-depth", type=int, default=5, help="encoder stages (3 to 5; fewer makes a smaller network)")
    p.add_argument("--decoder-channels", default="256,128,64,32,16", help="decoder widths, one per encoder stage")
    p.add_argument("--size", default="240x320", help="network input, HxW")
    p.add_argument("--epochs", type=int, default=40)
    p.add_argument("--batch", type=int, default=8)
    p.add_argument("--lr", type=float, default=1e-4)
    p.add_argument("--threshold", type=float, default=None,
                   help="probability above which a pixel is the region (0.5), or a peak is a point (0.3)")
    p.add_argument("--depth-scale", type=float, default=0.001, help="metres per raw depth unit")
    p.add_argument("--near", type=float, default=0.3, help="metres: nearer is clipped")
    p.add_argument("--far", type=float, default=1.2, help="metres: farther (and no data) is 0")
    p.add_argument("--bn-frames", type=int, default=256,
                   help="re-estimate BatchNorm statistics on this many unaugmented training frames before "
                        "each validation (0: keep the running averages)")
    p.add_argument("--max-steps", type=int, default=0, help="stop after this many training steps (0: no limit)")
    p.add_argument("--resume", action="store_true", help="continue from the run folder's last.pt")
    p.add_argument("--force", action="store_true",
                   help="start a new run in a folder that holds one (its model and checkpoints are replaced)")
    p.add_argument("--init-from", type=Path, default=None,
                   help="start from the weights of another run's checkpoint of the same network (e.g. the "
                        "segmenter's best.pt for a point model: it already finds the region)")
    p.add_argument("--smoke", action="store_true", help="a few steps of a small network on generated data")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=0, help="torch threads (0: default)")
    return p.parse_args(argv)


def reestimate_batchnorm(model, dataset, frames: int, batch: int) -> None:
    """Precise BatchNorm: replace the running statistics, which drift with small, augmented
    batches, by the plain average over `frames` unaugmented training frames. Measured here on
    simulated scenes (batch 4): validation IoU 0.11 with the running averages, 0.70 with these,
    same weights."""
    layers = [m for m in model.modules() if isinstance(m, torch.nn.modules.batchnorm._BatchNorm)]
    if not layers or frames <= 0 or not len(dataset):
        return
    momenta = [m.momentum for m in layers]
    for m in layers:
        m.reset_running_stats()
        m.momentum = None  # cumulative average over the batches below
    model.train()
    n = min(frames, len(dataset))
    with torch.no_grad():
        for start in range(0, n, batch):
            model(torch.stack([dataset[k][0] for k in range(start, min(start + batch, n))]))
    for m, momentum in zip(layers, momenta):
        m.momentum = momentum


def iou(model, loader, threshold):
    inter = union = 0.0
    model.eval()
    with torch.no_grad():
        for x, y, *_ in loader:
            pred = torch.sigmoid(model(x)) > threshold
            truth = y > 0.5
            inter += (pred & truth).sum().item()
            union += (pred | truth).sum().item()
    return inter / union if union else 1.0


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    torch.manual_seed(args.seed)
    if args.threads:
        torch.set_num_threads(args.threads)
    if args.smoke:
        args.data = smoke.make(Path(tempfile.mkdtemp(prefix="gf-smoke-")))
        args.encoder, args.encoder_weights, args.size = "resnet18", "none", "48x64"
        args.encoder_depth, args.decoder_channels = 3, "32,16,8"
        args.epochs, args.batch, args.max_steps = 2, 2, 4
    if args.data is None:
        raise SystemExit("error: --data is required (or --smoke)")
    if not (args.resume or args.force) and args.out.exists() and (not args.out.is_dir() or any(args.out.iterdir())):
        raise SystemExit(f"error: {args.out}: already holds a run: pass --resume to carry it on, "
                         "--force to replace it, or choose another folder")
    if args.force and not args.resume:
        # Starting over: nothing of the old run may pass for this one's (its best.pt exported).
        for name in ("best.pt", "last.pt", "history.json"):
            (args.out / name).unlink(missing_ok=True)
    try:
        h, w = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        raise SystemExit(f"error: --size {args.size!r} is not HxW")
    if h % 32 or w % 32:
        print(f"warning: {h}x{w} is not a multiple of 32; the U-Net pads internally", file=sys.stderr)
    read_manifest(args.data)
    if args.threshold is None:
        args.threshold = 0.3 if args.task == "point" else 0.5
    cfg = {
        "input": {"height": h, "width": w, "channels": 3},
        "depth": {"scale": args.depth_scale, "near": args.near, "far": args.far},
        "threshold": args.threshold,
        "encoder": args.encoder,
        "encoder_depth": args.encoder_depth,
        "decoder_channels": args.decoder_channels,
        "training_data_sha256": data_hash(args.data),
    }
    if args.init_from is not None:
        cfg["initialised_from"] = str(args.init_from)
    if args.task == "point":
        cfg.update(format="garmentflow-point/1", sigma=args.sigma, hit_radius=args.hit_radius)
        make_set, metric = point.PointSet, "accuracy"
        loss_fn = smp.losses.DiceLoss(mode="binary", from_logits=True)

        def validate(model, loader):
            return point.score(model, loader, args.threshold, args.hit_radius)["accuracy"]
    else:
        make_set, loss_fn, metric = SegmentationSet, smp.losses.DiceLoss(mode="binary", from_logits=True), "IoU"

        def validate(model, loader):
            return iou(model, loader, args.threshold)
    weights = None if args.encoder_weights == "none" else args.encoder_weights
    try:
        decoder = tuple(int(c) for c in args.decoder_channels.split(","))
        model = smp.Unet(encoder_name=args.encoder, encoder_weights=weights, encoder_depth=args.encoder_depth,
                         decoder_channels=decoder, in_channels=3, classes=1)
    except Exception as e:  # a download that cannot work here, an unknown encoder
        raise SystemExit(f"error: cannot build a U-Net with encoder {args.encoder!r} ({weights}): {e}")
    train = make_set(args.data, "train", cfg, augment=True)
    plain_train = make_set(args.data, "train", cfg, augment=False)
    val = make_set(args.data, "val", cfg, augment=False)
    if not len(train):
        what = "with a tagged point (point/<frame>.json in the recordings)" if args.task == "point" else ""
        raise SystemExit(f"error: {args.data}: no training samples {what}".rstrip())
    train_loader = torch.utils.data.DataLoader(train, batch_size=args.batch, shuffle=True, drop_last=len(train) > args.batch)
    val_loader = torch.utils.data.DataLoader(val, batch_size=args.batch)
    optimiser = torch.optim.Adam(model.parameters(), lr=args.lr)

    args.out.mkdir(parents=True, exist_ok=True)
    start_epoch, best, step = 0, -1.0, 0
    last = args.out / "last.pt"
    if args.resume:
        if not last.exists():
            raise SystemExit(f"error: {last}: nothing to resume")
        state = torch.load(last, weights_only=False)
        if state["cfg"] != cfg:
            raise SystemExit(f"error: {last}: was trained with other settings or data ({state['cfg']})")
        model.load_state_dict(state["model"])
        optimiser.load_state_dict(state["optimiser"])
        start_epoch, best, step = state["epoch"] + 1, state["best_iou"], state["step"]
    elif args.init_from is not None:
        try:
            state = torch.load(args.init_from, weights_only=False)
            model.load_state_dict(state["model"])
        except Exception as e:  # missing file, another architecture
            raise SystemExit(f"error: --init-from {args.init_from}: cannot start from it: {e}")
    history_path = args.out / "history.json"
    history = json.loads(history_path.read_text()) if args.resume and history_path.exists() else []
    for epoch in range(start_epoch, args.epochs):
        model.train()
        bar = tqdm(train_loader, desc=f"epoch {epoch + 1}/{args.epochs}", file=sys.stderr)
        for x, y, *_ in bar:
            loss = loss_fn(model(x), y)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            step += 1
            bar.set_postfix(loss=f"{loss.item():.4f}")
            if args.max_steps and step >= args.max_steps:
                break
        reestimate_batchnorm(model, plain_train, args.bn_frames, args.batch)
        score = validate(model, val_loader) if len(val) else float("nan")
        history.append({"epoch": epoch + 1, "step": step, "loss": loss.item(), "val_" + metric.lower(): score})
        print(f"epoch {epoch + 1}: loss {loss.item():.4f}, val {metric} {score:.4f}", file=sys.stderr)
        if not (score <= best):  # NaN (no validation set) keeps the latest
            best = score
            torch.save({"model": model.state_dict(), "cfg": cfg, "epoch": epoch, "val_iou": score}, args.out / "best.pt")
        torch.save({"model": model.state_dict(), "optimiser": optimiser.state_dict(), "cfg": cfg,
                    "epoch": epoch, "best_iou": best, "step": step}, last)
        if args.max_steps and step >= args.max_steps:
            break
    model.load_state_dict(torch.load(args.out / "best.pt", weights_only=False)["model"])
    diff, scale = export(model, cfg, args.out / "model.onnx")
    history_path.write_text(json.dumps(history, indent=2))
    print(f"{args.out / 'model.onnx'}: best val {metric} {best:.4f}; ONNX Runtime vs PyTorch max |diff| {diff:.2e} "
          f"(logits up to {scale:.1f})")
    if diff > 1e-4 * max(1.0, scale):
        raise SystemExit(f"error: the exported model differs from PyTorch by {diff:.2e} (> 1e-4 x {max(1.0, scale):.1f})")


if __name__ == "__main__":
    main()
