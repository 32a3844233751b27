#!/usr/bin/env python3
"""The triangulation oracle of scripts/bench_calibration.sh: a
confidence-weighted linear (DLT) triangulation over every view, with the
capture's TRUE cameras, written here in numpy and sharing no code with the
project's triangulator. Compares a tripose TRIANG_DIR with it against the
ground truth.

  oracle_dlt.py CAPTURE TRIANG_DIR [--json OUT.json] [--cameras a,b,c]

CAPTURE: a synthetic capture with ground truth (tripose synth). TRIANG_DIR:
the output of `tripose triangulate` on it. --cameras: use only these cameras
in the oracle (the TRIANG_DIR must come from the same subset).

The oracle per joint: every view with a finite keypoint and confidence > 0;
the keypoint undistorted by fixed-point iteration of OpenCV's Brown model
(k1 k2 p1 p2 k3) and normalised by K; rows w (x P3 - P1), w (y P3 - P2) of
the world-to-camera [R|t]; the point is the right singular vector of the
smallest singular value. At least two views, else missing.

Prints one line: P-MPJPE (mm) of tripose and of the oracle on the frames
both complete, their ratio, and the complete-frame coverage of each.
"""
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from calibration_table import p_mpjpe_per_frame  # noqa: E402  (the metric only)


def undistort(xy_px, K, dist):
    """(N,2) pixels -> (N,2) ideal normalised coordinates."""
    d = np.zeros(5)
    d[:len(dist)] = dist
    k1, k2, p1, p2, k3 = d
    fx, s, cx = K[0]
    fy, cy = K[1][1], K[1][2]
    yd = (xy_px[:, 1] - cy) / fy
    xd = (xy_px[:, 0] - cx - s * yd) / fx
    x, y = xd.copy(), yd.copy()
    for _ in range(20):
        r2 = x * x + y * y
        radial = 1 + k1 * r2 + k2 * r2 * r2 + k3 * r2 ** 3
        dx = 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        dy = p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        x = (xd - dx) / radial
        y = (yd - dy) / radial
    return np.stack([x, y], axis=1)


def oracle_sequence(cap_dir, cap, seq, names):
    cams = {c["name"]: c for c in cap["cameras"]}
    gt = cap["ground_truth"]["cameras"]
    F = seq["frames"]
    rows = []  # per camera: (F,17,2,4) weighted rows
    for n in names:
        if n not in seq["keypoints"]:
            continue
        kp = np.load(os.path.join(cap_dir, seq["keypoints"][n])).astype(np.float64)
        c = cams[n]
        K = np.array(c["K"], float)
        P = np.hstack([np.array(gt[n]["R"], float), np.array(gt[n]["t"], float).reshape(3, 1)])
        xy = undistort(kp[:, :, :2].reshape(-1, 2), K, c.get("dist", [])).reshape(F, 17, 2)
        w = kp[:, :, 2]
        ok = np.isfinite(xy).all(axis=2) & np.isfinite(w) & (w > 0)
        w = np.where(ok, w, 0.0)
        xy = np.where(ok[:, :, None], xy, 0.0)
        r1 = xy[:, :, 0:1] * P[2] - P[0]
        r2 = xy[:, :, 1:2] * P[2] - P[1]
        rows.append((w[:, :, None, None] * np.stack([r1, r2], axis=2), ok))
    A = np.concatenate([r for r, _ in rows], axis=2)       # (F,17,2C,4)
    views = np.sum([ok for _, ok in rows], axis=0)          # (F,17)
    _, _, Vt = np.linalg.svd(A)
    X = Vt[:, :, -1, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        pts = X[:, :, :3] / X[:, :, 3:4]
    pts[views < 2] = np.nan
    return pts


def main(argv):
    if len(argv) < 3:
        print(__doc__, file=sys.stderr)
        return 2
    cap_dir, tri_dir = argv[1], argv[2]
    json_out = argv[argv.index("--json") + 1] if "--json" in argv else None
    with open(os.path.join(cap_dir, "capture.json")) as f:
        cap = json.load(f)
    names = [c["name"] for c in cap["cameras"]]
    if "--cameras" in argv:
        names = argv[argv.index("--cameras") + 1].split(",")
    ours_err, oracle_err = [], []
    ours_complete = oracle_complete = frames = 0
    for seq in cap["sequences"]:
        gt = np.load(os.path.join(cap_dir, cap["ground_truth"]["poses3d_world"][seq["name"]])).astype(np.float64)
        oracle = oracle_sequence(cap_dir, cap, seq, names)
        ours = np.load(os.path.join(tri_dir, seq["name"], "pose3d_world.npy")).astype(np.float64)
        g_ok = np.isfinite(gt).all(axis=(1, 2))
        o_ok = np.isfinite(ours).all(axis=(1, 2)) & g_ok
        r_ok = np.isfinite(oracle).all(axis=(1, 2)) & g_ok
        frames += int(g_ok.sum())
        ours_complete += int(o_ok.sum())
        oracle_complete += int(r_ok.sum())
        both = o_ok & r_ok
        if both.any():
            ours_err.append(p_mpjpe_per_frame(ours[both], gt[both]))
            oracle_err.append(p_mpjpe_per_frame(oracle[both], gt[both]))
    ours_mm = float(np.concatenate(ours_err).mean()) if ours_err else float("nan")
    oracle_mm = float(np.concatenate(oracle_err).mean()) if oracle_err else float("nan")
    res = {
        "cameras": names,
        "frames": frames,
        "p_mpjpe_mm": ours_mm,
        "oracle_p_mpjpe_mm": oracle_mm,
        "ratio": ours_mm / oracle_mm if oracle_mm > 0 else float("nan"),
        "coverage": ours_complete / frames if frames else float("nan"),
        "oracle_coverage": oracle_complete / frames if frames else float("nan"),
    }
    print("P-MPJPE %.2f mm vs oracle DLT %.2f mm (x%.3f); coverage %.2f%% vs %.2f%% (%d cameras, %d frames)" % (
        ours_mm, oracle_mm, res["ratio"], 100 * res["coverage"], 100 * res["oracle_coverage"], len(names),
        frames))
    if json_out:
        with open(json_out, "w") as f:
            json.dump(res, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
