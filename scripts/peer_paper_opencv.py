#!/usr/bin/env python3
"""The paper's per-frame self-calibration and triangulation, written the way
a Python user would with OpenCV: the peer that scripts/bench_paper_e2e.sh
times tripose against (`calibrate --method paper` + `triangulate --method
paper`, view filter off).

Per frame and camera pair (a < b), on the joints with confidence > 0 in both
views (at least 8):
  cv2.undistortPoints (once per camera, all frames) -> normalised points;
  cv2.findFundamentalMat(FM_RANSAC, 3 / (f_a + f_b), 0.999), which on
  normalised points is E up to the essential projection;
  cv2.recoverPose(E, ...) -> R, t (cheirality);
  cv2.correctMatches + cv2.triangulatePoints -> the joints in camera a;
  scaled so that the sum of the H36M-17 bone lengths equals the prior's.
A pair with fewer than 12 RANSAC inliers is not used (tripose's default).
Calibration: per pair, the chordal mean of the per-frame rotations (then the
mean of those within max(2 deg, 3 median deviations)) and the per-axis median
of the metric translations; camera b's pose from the pair (0, b).
Triangulation: each frame's pose in its reference camera (the lowest camera
in a valid pair, the mean over its valid pairs), mapped to the world (camera 0).

Usage: peer_paper_opencv.py CAPTURE_DIR [--sequence NAME] [--json OUT]
Prints the CPU and wall seconds of the whole computation (loading excluded)
and the rotation error of every pair against the capture's ground truth when
it has one. Needs numpy and cv2 (Debian: python3-numpy, python3-opencv).
"""
import argparse
import json
import os
import sys
import time

import numpy as np

try:
    import cv2
except ImportError:  # pragma: no cover
    sys.exit("peer_paper_opencv: needs python3-opencv (cv2)")

# H36M-17 parents and the H36M mean bone lengths (m), as tripose's core/skeleton.
PARENTS = [-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 9, 8, 11, 12, 8, 14, 15]
PRIOR = [0.133, 0.443, 0.446, 0.133, 0.443, 0.446, 0.233, 0.257,
         0.116, 0.115, 0.150, 0.280, 0.250, 0.150, 0.280, 0.250]
MIN_INLIERS = 12


def rotation_error_deg(A, B):
    c = (np.trace(A.T @ B) - 1) / 2
    return float(np.degrees(np.arccos(np.clip(c, -1, 1))))


def project_rotation(M):
    U, _, Vt = np.linalg.svd(M)
    R = U @ Vt
    if np.linalg.det(R) < 0:
        U[:, -1] *= -1
        R = U @ Vt
    return R


def scale_to_prior(X):
    measured = 0.0
    prior = 0.0
    for j in range(1, 17):
        p = PARENTS[j]
        if np.isfinite(X[j]).all() and np.isfinite(X[p]).all():
            measured += float(np.linalg.norm(X[j] - X[p]))
            prior += PRIOR[j - 1]
    return prior / measured if measured > 0 else 0.0


def solve_pair(pa, pb, th):
    F, mask = cv2.findFundamentalMat(pa, pb, cv2.FM_RANSAC, th, 0.999)
    if F is None or F.shape != (3, 3) or mask is None or int(mask.sum()) < MIN_INLIERS:
        return None
    n_in, R, t, _ = cv2.recoverPose(F, pa, pb, np.eye(3), mask=mask.copy())
    if n_in <= 0:
        return None
    ca, cb = cv2.correctMatches(F, pa.reshape(1, -1, 2), pb.reshape(1, -1, 2))
    P1 = np.hstack([np.eye(3), np.zeros((3, 1))])
    P2 = np.hstack([R, t])
    X4 = cv2.triangulatePoints(P1, P2, ca.reshape(-1, 2).T, cb.reshape(-1, 2).T)
    X = (X4[:3] / X4[3]).T
    return R, t.ravel(), X


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("capture")
    ap.add_argument("--sequence", help="sequence name (default: the first)")
    ap.add_argument("--json", help="write the figures here")
    args = ap.parse_args()
    cap = json.load(open(os.path.join(args.capture, "capture.json")))
    cams = cap["cameras"]
    seqs = cap["sequences"]
    seq = seqs[0] if not args.sequence else next(s for s in seqs if s["name"] == args.sequence)
    names = [c["name"] for c in cams]
    kp = []
    for c in cams:
        rel = seq.get("keypoints", {}).get(c["name"])
        path = os.path.join(args.capture, rel if rel else os.path.join(seq["name"], c["name"] + ".npy"))
        kp.append(np.load(path).astype(np.float64))
    C = len(cams)
    frames = min(k.shape[0] for k in kp)
    K = [np.array(c["K"], dtype=np.float64) for c in cams]
    dist = [np.array(c.get("dist", [0, 0, 0, 0, 0]), dtype=np.float64) for c in cams]
    focal = [0.5 * (k[0, 0] + k[1, 1]) for k in K]

    wall0, cpu0 = time.perf_counter(), time.process_time()
    norm = []
    for c in range(C):
        xy = kp[c][:frames, :, :2].reshape(-1, 1, 2)
        ok = np.isfinite(xy).all(axis=2).ravel()
        out = np.full((xy.shape[0], 2), np.nan)
        if ok.any():
            out[ok] = cv2.undistortPoints(xy[ok], K[c], dist[c]).reshape(-1, 2)
        norm.append(out.reshape(frames, 17, 2))
    conf = [np.nan_to_num(kp[c][:frames, :, 2]) for c in range(C)]

    per_pair = {(a, b): [] for a in range(C) for b in range(a + 1, C)}
    frame_results = []
    for f in range(frames):
        valid = {}
        for a in range(C):
            for b in range(a + 1, C):
                use = (conf[a][f] > 0) & (conf[b][f] > 0) & np.isfinite(norm[a][f]).all(1) & np.isfinite(norm[b][f]).all(1)
                if use.sum() < 8:
                    continue
                pa = np.ascontiguousarray(norm[a][f][use])
                pb = np.ascontiguousarray(norm[b][f][use])
                r = solve_pair(pa, pb, 3.0 / (focal[a] + focal[b]))
                if r is None:
                    continue
                R, t, Xu = r
                X = np.full((17, 3), np.nan)
                X[use] = Xu
                s = scale_to_prior(X)
                if not (s > 0 and np.isfinite(s)):
                    continue
                valid[(a, b)] = (R, s * t, s * X)
                per_pair[(a, b)].append((R, s * t))
        ref = min((a for (a, _) in valid), default=-1)
        if ref < 0:
            frame_results.append((-1, None))
            continue
        poses = [v[2] for (a, _), v in valid.items() if a == ref]
        frame_results.append((ref, np.nanmean(np.stack(poses), axis=0) if len(poses) > 1 else poses[0]))

    rig_R = [np.eye(3)] + [None] * (C - 1)
    rig_t = [np.zeros(3)] + [None] * (C - 1)
    pair_R = {}
    for (a, b), lst in per_pair.items():
        if not lst:
            continue
        Rs = np.stack([r for r, _ in lst])
        mean = project_rotation(Rs.sum(0))
        dev = np.array([rotation_error_deg(mean, r) for r in Rs])
        keep = dev <= max(2.0, 3.0 * np.median(dev))
        if keep.any():
            mean = project_rotation(Rs[keep].sum(0))
        t = np.median(np.stack([tt for _, tt in lst])[keep], axis=0)
        pair_R[(a, b)] = mean
        if a == 0:
            rig_R[b], rig_t[b] = mean, t
    world = np.full((frames, 17, 3), np.nan)
    complete = 0
    for f, (ref, X) in enumerate(frame_results):
        if ref < 0 or rig_R[ref] is None:
            continue
        world[f] = (X - rig_t[ref]) @ rig_R[ref]  # R^T (X - t), row vectors
        complete += bool(np.isfinite(world[f]).all())
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0

    out = {"frames": frames, "cameras": C, "cpu_s": cpu, "wall_s": wall, "frames_per_cpu_s": frames / cpu,
           "complete_frames": complete, "pairs_valid_frames": {f"{a}-{b}": len(l) for (a, b), l in per_pair.items()}}
    gt = cap.get("ground_truth", {}).get("cameras")
    if gt:
        Rt = [np.array(gt[n]["R"]) for n in names]
        errs = {}
        for (a, b), R in pair_R.items():
            errs[f"{a}-{b}"] = rotation_error_deg(R, Rt[b] @ Rt[a].T)
        out["pair_rotation_error_deg"] = errs
        out["mean_pair_rotation_error_deg"] = float(np.mean(list(errs.values()))) if errs else None
    print(json.dumps(out))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)


if __name__ == "__main__":
    main()
