#!/usr/bin/python3
"""Scores monocular lifter predictions against Pose2Sim's TRC (numpy only).

    lifter_pose2sim.py TRC PRED_NPY [PRED_NPY ...] [--json OUT.json]

Each PRED_NPY is one camera's `tripose infer` output for the trial, (F,17,3)
root-relative metres in that camera's frame. The TRC is Pose2Sim's own
triangulation of the same trial (calibrated, from the OpenPose detections; a
reference, not independent ground truth). Its markers map to H36M-17 as
  Hip = mid(RHip, LHip), Spine = mid(Hip, Neck), Thorax = Neck,
  NeckNose = Nose, Head = Head, the limbs by name
(RHip RKnee RAnkle LHip LKnee LAnkle RShoulder RElbow RWrist LShoulder LElbow
LWrist). The frames of a camera differ from the TRC's world, so only the
Procrustes-aligned error (P-MPJPE: rotation, translation and scale fitted
per frame) is meaningful; it is printed per camera with two constant-pose
baselines scored the same way: the trial's own mean pose (the TRC's mean
root-relative pose in its world frame: an oracle that knows the trial) and
a generic standing pose (the H36M mean bone lengths, arms down).
"""
import argparse
import json
import sys

import numpy as np

H36M = ["Hip", "RHip", "RKnee", "RFoot", "LHip", "LKnee", "LFoot", "Spine", "Thorax", "NeckNose", "Head",
        "LShoulder", "LElbow", "LWrist", "RShoulder", "RElbow", "RWrist"]
BY_NAME = {"RHip": "RHip", "RKnee": "RKnee", "RFoot": "RAnkle", "LHip": "LHip", "LKnee": "LKnee",
           "LFoot": "LAnkle", "Thorax": "Neck", "NeckNose": "Nose", "Head": "Head", "LShoulder": "LShoulder",
           "LElbow": "LElbow", "LWrist": "LWrist", "RShoulder": "RShoulder", "RElbow": "RElbow", "RWrist": "RWrist"}


def read_trc(path):
    lines = open(path).read().splitlines()
    names = [n for n in lines[3].split("\t")[2:] if n]
    rows = [l.split("\t") for l in lines[5:] if l.strip()]
    data = np.array([[float(v) for v in r[2:2 + 3 * len(names)]] for r in rows])
    return {n: data[:, 3 * k:3 * k + 3] for k, n in enumerate(names)}


def trc_to_h36m(m):
    F = next(iter(m.values())).shape[0]
    out = np.zeros((F, 17, 3))
    for j, n in enumerate(H36M):
        if n in BY_NAME:
            out[:, j] = m[BY_NAME[n]]
    out[:, 0] = 0.5 * (m["RHip"] + m["LHip"])
    out[:, 7] = 0.5 * (out[:, 0] + m["Neck"])
    return out - out[:, :1]


def procrustes_error(pred, ref, per_joint=False):
    """Per-frame mean joint error (m) after the best similarity transform of
    pred onto ref; per_joint: (F,17) errors instead (NaN where not scored)."""
    errs = []
    for p, r in zip(pred, ref):
        ok = np.isfinite(p).all(1) & np.isfinite(r).all(1)
        if ok.sum() < 4:
            errs.append(np.full(17, np.nan) if per_joint else np.nan)
            continue
        X, Y = p[ok] - p[ok].mean(0), r[ok] - r[ok].mean(0)
        U, S, Vt = np.linalg.svd(X.T @ Y)
        d = np.sign(np.linalg.det(U @ Vt))
        D = np.diag([1, 1, d])
        R = U @ D @ Vt
        s = (S * np.diag(D)).sum() / (X ** 2).sum()
        d = np.linalg.norm(s * X @ R - Y, axis=1)
        if per_joint:
            row = np.full(17, np.nan)
            row[ok] = d
            errs.append(row)
        else:
            errs.append(d.mean())
    return np.array(errs)


def generic_pose():
    # A standing person, Z up, metres (H36M-like proportions, arms down).
    p = np.zeros((17, 3))
    p[1], p[4] = [-0.13, 0, 0], [0.13, 0, 0]
    p[2], p[5] = [-0.13, 0, -0.45], [0.13, 0, -0.45]
    p[3], p[6] = [-0.13, 0, -0.89], [0.13, 0, -0.89]
    p[8] = [0, 0, 0.50]
    p[7] = 0.5 * p[8]
    p[9], p[10] = [0, 0.02, 0.62], [0, 0, 0.74]
    p[11], p[14] = [0.17, 0, 0.48], [-0.17, 0, 0.48]
    p[12], p[15] = [0.19, 0, 0.20], [-0.19, 0, 0.20]
    p[13], p[16] = [0.20, 0, -0.05], [-0.20, 0, -0.05]
    return p


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("trc")
    ap.add_argument("preds", nargs="+")
    ap.add_argument("--json")
    a = ap.parse_args()
    ref = trc_to_h36m(read_trc(a.trc))
    F = ref.shape[0]
    rows = []
    for path in a.preds:
        pred = np.load(path).astype(np.float64)
        n = min(F, pred.shape[0])
        e = procrustes_error(pred[:n], ref[:n]) * 1000
        pj = np.nanmean(procrustes_error(pred[:n], ref[:n], per_joint=True) * 1000, 0)
        rows.append({"prediction": path, "frames": int(np.isfinite(e).sum()), "p_mpjpe_mm": float(np.nanmean(e)),
                     "per_joint_mm": {H36M[j]: float(pj[j]) for j in range(17)}})
    mean_pose = np.repeat(np.nanmean(ref, 0, keepdims=True), F, 0)
    base_mean = float(np.nanmean(procrustes_error(mean_pose, ref)) * 1000)
    base_generic = float(np.nanmean(procrustes_error(np.repeat(generic_pose()[None], F, 0), ref)) * 1000)
    for r in rows:
        print(f"{r['prediction']}: P-MPJPE {r['p_mpjpe_mm']:.1f} mm over {r['frames']} frames")
    mean = float(np.mean([r["p_mpjpe_mm"] for r in rows]))
    print(f"mean over {len(rows)} camera(s): {mean:.1f} mm; constant poses: the trial's own mean {base_mean:.1f} mm, "
          f"a generic standing pose {base_generic:.1f} mm")
    joints = {n: float(np.mean([r["per_joint_mm"][n] for r in rows])) for n in H36M}
    print("per joint, mean over the cameras (mm): " + ", ".join(f"{n} {v:.0f}" for n, v in joints.items()))
    if a.json:
        json.dump({"cameras": rows, "mean_p_mpjpe_mm": mean, "per_joint_mm": joints, "trial_mean_pose_p_mpjpe_mm": base_mean,
                   "generic_pose_p_mpjpe_mm": base_generic}, open(a.json, "w"), indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
