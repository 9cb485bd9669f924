#!/usr/bin/env python3
"""Straightforward Python reference of the garmentflow grasp pipeline (test oracle).

Usage:
    python3 grasp_reference.py --depth D.png --mask M.png --camera C.yaml \
        [--strategy ours|only-centering|only-surface-variation|centroid] [--seed N] [--time]

Prints one JSON object on stdout.  Exit status 2 with a one-line `error: ...`
on stderr for an empty mask, a cluster without valid depth, or a cloud that is
empty after radius outlier removal.  With --time, the median wall time of the
post-processing (everything after loading the images and the camera file) over
20 runs is printed to stderr.

This script is a test oracle only; it is not part of the product.
"""
import argparse
import json
import statistics
import sys
import time

import networkx as nx
import numpy as np
import yaml
from PIL import Image
from scipy.ndimage import binary_dilation
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation
from skimage.morphology import skeletonize

LINK_D2 = 24            # clusterer: pixels link iff du^2 + dv^2 <= 24
VOXEL = 0.003           # voxel size, metres
ROR_RADIUS = 0.010      # radius outlier removal: neighbours strictly closer than this
ROR_MIN_COUNT = 10      # keep a point iff its count (itself included) > this
N_CANDIDATES = 50
N_NEIGHBOURS = 50
PRE_GRASP_OFFSET = 0.05
STRATEGIES = ("ours", "only-centering", "only-surface-variation", "centroid")


class PipelineError(Exception):
    pass


# ---------------------------------------------------------------- loading

def load_depth(path):
    img = Image.open(path)
    arr = np.array(img)
    if arr.ndim == 3:
        arr = arr[..., 0]
    return arr.astype(np.int64)


def load_mask(path):
    img = Image.open(path)
    if img.mode == "P":
        img = img.convert("RGBA")
    arr = np.array(img)
    if arr.ndim == 3:
        if arr.shape[2] >= 3:
            return np.any(arr[..., :3] != 0, axis=2)
        return arr[..., 0] != 0
    return arr != 0


def load_camera(path):
    with open(path) as f:
        cfg = yaml.safe_load(f)
    k = [float(v) for v in cfg["camera_matrix"]["data"]]
    cam = {
        "width": int(cfg["image_width"]),
        "height": int(cfg["image_height"]),
        "fx": k[0], "cx": k[2], "fy": k[4], "cy": k[5],
        "depth_scale": float(cfg.get("depth_scale", 0.001)),
    }
    ext = cfg.get("extrinsics") or {}
    t = np.array([float(v) for v in ext.get("translation", [0.0, 0.0, 0.0])], dtype=float)
    q = np.array([float(v) for v in ext.get("rotation_xyzw", [0.0, 0.0, 0.0, 1.0])], dtype=float)
    q = q / np.linalg.norm(q)
    cam["R_ext"] = Rotation.from_quat(q).as_matrix()
    cam["t_ext"] = t
    return cam


# ---------------------------------------------------------------- stages

def cluster(mask):
    """Single-linkage clustering (du^2+dv^2 <= 24); largest cluster, dilated 3x3."""
    vs, us = np.nonzero(mask)             # row-major order
    if len(vs) == 0:
        raise PipelineError("empty mask")
    coords = np.stack([us, vs], axis=1).astype(float)
    pairs = cKDTree(coords).query_pairs(r=np.sqrt(LINK_D2) + 1e-6, output_type="ndarray")
    if len(pairs):
        d2 = ((coords[pairs[:, 0]] - coords[pairs[:, 1]]) ** 2).sum(axis=1)
        pairs = pairs[d2 <= LINK_D2]
    n = len(vs)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n)) \
        if len(pairs) else coo_matrix((n, n))
    _, labels = connected_components(graph, directed=False)
    sizes = np.bincount(labels)
    best = sizes.max()
    # tie -> the cluster holding the first pixel in row-major order
    keep = next(labels[i] for i in range(n) if sizes[labels[i]] == best)
    kept = np.zeros_like(mask, dtype=bool)
    sel = labels == keep
    kept[vs[sel], us[sel]] = True
    dilated = binary_dilation(kept, structure=np.ones((3, 3), dtype=bool), border_value=0)
    return int(sel.sum()), dilated


def skeleton_centre(dilated):
    skel = skeletonize(dilated)
    vs, us = np.nonzero(skel)
    n_skel = len(vs)
    if n_skel == 0:
        dv, du = np.nonzero(dilated)
        mu, mv = du.mean(), dv.mean()
        d2 = (du - mu) ** 2 + (dv - mv) ** 2
        i = int(np.argmin(d2))               # first minimum = row-major first
        return n_skel, (int(du[i]), int(dv[i]))
    g = nx.Graph()
    pix = set(zip(vs.tolist(), us.tolist()))
    for v, u in zip(vs.tolist(), us.tolist()):
        g.add_node((v, u))
        for dv_, du_ in ((0, 1), (1, -1), (1, 0), (1, 1)):
            if (v + dv_, u + du_) in pix:
                g.add_edge((v, u), (v + dv_, u + du_))
    comps = list(nx.connected_components(g))
    best = max(len(c) for c in comps)
    # tie -> the component holding the first skeleton pixel in row-major order
    comp = min((c for c in comps if len(c) == best), key=min)
    sub = g.subgraph(comp)
    best_key = None
    for node in sorted(comp):
        total = sum(nx.single_source_shortest_path_length(sub, node).values())
        key = (total, node)
        if best_key is None or key < best_key:
            best_key = key
    v, u = best_key[1]
    return n_skel, (int(u), int(v))


def deproject(u, v, z, cam):
    x = (u - cam["cx"]) * z / cam["fx"]
    y = (v - cam["cy"]) * z / cam["fy"]
    return np.stack([x, y, z], axis=-1)


def cluster_cloud(dilated, depth, cam):
    vs, us = np.nonzero(dilated & (depth > 0))    # row-major order
    if len(vs) == 0:
        raise PipelineError("no valid depth in cluster")
    z = depth[vs, us].astype(float) * cam["depth_scale"]
    return deproject(us.astype(float), vs.astype(float), z, cam)


def voxel_down_sample(pts, voxel=VOXEL):
    vmin = pts.min(axis=0) - voxel * 0.5
    idx = np.floor((pts - vmin) / voxel).astype(np.int64)
    keys, inv = np.unique(idx, axis=0, return_inverse=True)   # sorted by (ix, iy, iz)
    inv = inv.reshape(-1)
    sums = np.zeros((len(keys), 3))
    np.add.at(sums, inv, pts)                 # sequential, in input order
    counts = np.bincount(inv, minlength=len(keys)).astype(float)
    return sums / counts[:, None]


def radius_outlier_removal(pts, radius=ROR_RADIUS, min_count=ROR_MIN_COUNT):
    tree = cKDTree(pts)
    r2 = radius * radius
    keep = np.zeros(len(pts), dtype=bool)
    for i, nb in enumerate(tree.query_ball_point(pts, r=radius * (1 + 1e-9))):
        nb = np.asarray(nb, dtype=np.int64)
        d2 = ((pts[nb] - pts[i]) ** 2).sum(axis=1)
        keep[i] = int((d2 < r2).sum()) > min_count
    return pts[keep]


def knn(cloud, q, k):
    """Indices of the k nearest points, ordered by (squared distance, index)."""
    k = min(k, len(cloud))
    d2 = ((cloud - q) ** 2).sum(axis=1)
    order = np.lexsort((np.arange(len(cloud)), d2))
    return order[:k]


def neighbourhood_pca(cloud, i, n=N_NEIGHBOURS):
    nb = np.sort(knn(cloud, cloud[i], n))
    p = cloud[nb]
    m = len(nb)
    mu = np.cumsum(p, axis=0)[-1] / m                       # sequential sum
    d = p - mu
    cov = np.cumsum(d[:, :, None] * d[:, None, :], axis=0)[-1] / m
    w, v = np.linalg.eigh(cov)
    return np.maximum(w, 0.0), v


def surface_variation(cloud, i):
    w, _ = neighbourhood_pca(cloud, i)
    s = w.sum()
    return float(w[0] / s) if s > 0 else 0.0


def splitmix64(seed):
    mask = (1 << 64) - 1
    z = (seed + 0x9E3779B97F4A7C15) & mask
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & mask
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & mask
    return z ^ (z >> 31)


def argmax_first(values):
    best = 0
    for i, s in enumerate(values):
        if s > values[best]:
            best = i
    return best


def pose(cloud, gi, cam):
    p = cloud[gi]
    _, vecs = neighbourhood_pca(cloud, gi)
    z = vecs[:, 0].copy()
    if np.dot(z, p) < 0:
        z = -z
    y = vecs[:, 2].copy()
    if abs(y[0]) < 1e-9:
        if y[1] < 0:
            y = -y
    elif y[0] < 0:
        y = -y
    x = np.cross(y, z)
    r_cam = np.stack([x, y, z], axis=1)
    r_world = cam["R_ext"] @ r_cam
    pos = cam["R_ext"] @ p + cam["t_ext"]
    q = Rotation.from_matrix(r_world).as_quat()
    if q[3] < 0:
        q = -q
    approach = r_world[:, 2]
    return {
        "position_camera": p.tolist(),
        "position": pos.tolist(),
        "rotation_xyzw": q.tolist(),
        "approach": approach.tolist(),
        "closing": r_world[:, 0].tolist(),
    }, (pos - PRE_GRASP_OFFSET * approach).tolist(), q.tolist()


def run_pipeline(depth, mask, cam, strategy="ours", seed=0):
    cluster_pixels, dilated = cluster(mask)
    skeleton_pixels, (cu, cv) = skeleton_centre(dilated)
    pts = cluster_cloud(dilated, depth, cam)
    cloud = radius_outlier_removal(voxel_down_sample(pts))
    if len(cloud) == 0:
        raise PipelineError("no points left after radius outlier removal")

    # P: the skeleton centre de-projected (nearest valid dilated pixel if no depth there)
    if depth[cv, cu] > 0:
        pu, pv = cu, cv
    else:
        vs, us = np.nonzero(dilated & (depth > 0))
        d2 = (us - cu) ** 2 + (vs - cv) ** 2
        i = int(np.argmin(d2))
        pu, pv = int(us[i]), int(vs[i])
    P = deproject(float(pu), float(pv), depth[pv, pu] * cam["depth_scale"], cam)

    cand = knn(cloud, P, N_CANDIDATES)
    cand_s = [surface_variation(cloud, int(c)) for c in cand]

    if strategy == "ours":
        best_s = max(cand_s)              # tie -> lowest cloud index
        gi = min(int(cand[k]) for k in range(len(cand)) if cand_s[k] == best_s)
    elif strategy == "only-centering":
        gi = int(cand[splitmix64(seed) % len(cand)])
    elif strategy == "only-surface-variation":
        all_s = [surface_variation(cloud, i) for i in range(len(cloud))]
        gi = argmax_first(all_s)
    elif strategy == "centroid":
        c = np.cumsum(cloud, axis=0)[-1] / len(cloud)
        gi = int(knn(cloud, c, 1)[0])
    else:
        raise ValueError(strategy)

    grasp, pre_pos, q = pose(cloud, gi, cam)
    grasp["surface_variation"] = surface_variation(cloud, gi)
    return {
        "strategy": strategy,
        "cluster_pixels": cluster_pixels,
        "skeleton_pixels": skeleton_pixels,
        "center_px": [cu, cv],
        "grasp": grasp,
        "pre_grasp": {"position": pre_pos, "rotation_xyzw": q},
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--depth", required=True)
    ap.add_argument("--mask", required=True)
    ap.add_argument("--camera", required=True)
    ap.add_argument("--strategy", default="ours", choices=STRATEGIES)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--time", action="store_true")
    args = ap.parse_args(argv)

    depth = load_depth(args.depth)
    mask = load_mask(args.mask)
    cam = load_camera(args.camera)
    try:
        if mask.shape != depth.shape:
            raise PipelineError(f"mask is {mask.shape[1]}x{mask.shape[0]} but depth is "
                                f"{depth.shape[1]}x{depth.shape[0]}")
        out = run_pipeline(depth, mask, cam, args.strategy, args.seed)
        if args.time:
            times = []
            for _ in range(20):
                t0 = time.perf_counter()
                run_pipeline(depth, mask, cam, args.strategy, args.seed)
                times.append(time.perf_counter() - t0)
            print(f"median post-processing time over 20 runs: "
                  f"{statistics.median(times) * 1000:.1f} ms", file=sys.stderr)
    except PipelineError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
