#!/usr/bin/env python3
"""Checks `tripose detect` on real video against another detector and a board
calibration, from the files alone (numpy; no TriPose code).

1. 2D: per camera, our MoveNet detections (DETECTIONS/<cam>.json, COCO-17
   results) against OpenPose's (a folder of per-frame JSON, BODY_25/BODY_25B,
   whose first keypoints share COCO's order for the joints compared). In each
   frame the OpenPose person nearest to ours is the same person; the distance
   is taken on the shared joints (shoulders, elbows, wrists, hips, knees,
   ankles) where both detectors give a confidence above --min-conf.
   BODY_25B (the Pose2Sim demo's, the default) starts with COCO-17's order;
   BODY_25 (--openpose-layout body25) has other indices (MidHip at 8) and is
   mapped by name. Both have 25 keypoints, so the layout is not guessed.
2. Rotations: a self-calibration (tripose-cameras JSON) against the board's
   (the capture's reference_cameras.json): every camera pair's relative
   rotation R_b R_a^T, geodesic error in degrees.

  check_detect.py --detections DIR --openpose CAM=FOLDER ... [--cameras CAL.json --reference REF.json]
                  [--max-median-px X] [--max-rotation-deg Y]
Exit status 1 when a bound is exceeded.
"""
import argparse
import glob
import json
import math
import os
import sys

import numpy as np

COCO = ["Nose", "LEye", "REye", "LEar", "REar", "LShoulder", "RShoulder", "LElbow", "RElbow", "LWrist", "RWrist",
        "LHip", "RHip", "LKnee", "RKnee", "LAnkle", "RAnkle"]
SHARED = ["LShoulder", "RShoulder", "LElbow", "RElbow", "LWrist", "RWrist", "LHip", "RHip", "LKnee", "RKnee",
          "LAnkle", "RAnkle"]
BODY25 = {"Nose": 0, "RShoulder": 2, "RElbow": 3, "RWrist": 4, "LShoulder": 5, "LElbow": 6, "LWrist": 7, "RHip": 9,
          "RKnee": 10, "RAnkle": 11, "LHip": 12, "LKnee": 13, "LAnkle": 14}


def openpose_frames(folder):
    files = sorted(glob.glob(os.path.join(folder, "*.json")))
    out = []
    for f in files:
        people = json.load(open(f)).get("people", [])
        out.append([np.array(p["pose_keypoints_2d"], float).reshape(-1, 3) for p in people])
    return out


def shared_of_openpose(kp, layout):
    if layout == "body25":  # by name
        return np.array([kp[BODY25[n]] for n in SHARED])
    return np.array([kp[COCO.index(n)] for n in SHARED])  # BODY_25B / COCO order


def rotation_errors(est, ref):
    names = [n for n in est if n in ref]
    errs = []
    for a in range(len(names)):
        for b in range(a + 1, len(names)):
            E = est[names[b]] @ est[names[a]].T
            T = ref[names[b]] @ ref[names[a]].T
            D = E.T @ T
            c = max(-1.0, min(1.0, 0.5 * (np.trace(D) - 1)))
            s = 0.5 * np.linalg.norm([D[2, 1] - D[1, 2], D[0, 2] - D[2, 0], D[1, 0] - D[0, 1]])
            errs.append((names[a], names[b], math.degrees(math.atan2(s, c))))
    return errs


def rotations(path):
    return {c["name"]: np.array(c["R"], float) for c in json.load(open(path))["cameras"]}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--detections", required=True)
    ap.add_argument("--openpose", nargs="*", default=[], help="CAM=FOLDER of OpenPose JSON")
    ap.add_argument("--openpose-layout", choices=["body25b", "body25", "coco17"], default="body25b")
    ap.add_argument("--min-conf", type=float, default=0.3)
    ap.add_argument("--cameras")
    ap.add_argument("--reference")
    ap.add_argument("--max-median-px", type=float)
    ap.add_argument("--max-rotation-deg", type=float)
    ap.add_argument("--json")
    a = ap.parse_args()
    ok = True
    report = {"cameras": {}}
    for spec in a.openpose:
        cam, folder = spec.split("=", 1)
        ours = json.load(open(os.path.join(a.detections, cam + ".json")))
        by_frame = {}
        for r in ours:
            by_frame.setdefault(r["image_id"], []).append(np.array(r["keypoints"], float).reshape(-1, 3))
        op = openpose_frames(folder)
        dists, heights = [], []
        for f, people in enumerate(op):
            if f not in by_frame or not people:
                continue
            mine = max(by_frame[f], key=lambda k: k[:, 2].mean())
            m = np.array([mine[COCO.index(n)] for n in SHARED])
            best = None
            for p in people:
                q = shared_of_openpose(p, a.openpose_layout)
                use = (m[:, 2] > a.min_conf) & (q[:, 2] > a.min_conf)
                if use.sum() < 4:
                    continue
                d = np.linalg.norm(m[use, :2] - q[use, :2], axis=1)
                if best is None or np.median(d) < np.median(best):
                    best = d
                    h = np.ptp(q[q[:, 2] > a.min_conf, 1])
            if best is not None:
                dists.extend(best.tolist())
                heights.append(h)
        d = np.array(dists)
        med = float(np.median(d)) if d.size else float("nan")
        rep = {"joints_compared": int(d.size), "median_px": med, "p90_px": float(np.percentile(d, 90)) if d.size else None,
               "person_height_px": float(np.median(heights)) if heights else None}
        report["cameras"][cam] = rep
        print(f"{cam}: {d.size} joints compared, median {med:.1f} px, p90 {rep['p90_px']:.1f} px "
              f"(person ~{rep['person_height_px']:.0f} px tall: {100 * med / rep['person_height_px']:.1f}%)")
        if a.max_median_px is not None and not med <= a.max_median_px:
            print(f"  FAIL: median above {a.max_median_px} px")
            ok = False
    if a.cameras and a.reference:
        errs = rotation_errors(rotations(a.cameras), rotations(a.reference))
        e = np.array([x[2] for x in errs])
        for n1, n2, v in errs:
            print(f"relative rotation {n1}-{n2}: {v:.2f} deg off the board")
        print(f"relative rotations: median {np.median(e):.2f} deg, max {e.max():.2f} deg over {len(e)} pairs")
        report["rotation_median_deg"] = float(np.median(e))
        report["rotation_max_deg"] = float(e.max())
        if a.max_rotation_deg is not None and not np.median(e) <= a.max_rotation_deg:
            print(f"  FAIL: median above {a.max_rotation_deg} deg")
            ok = False
    if a.json:
        json.dump(report, open(a.json, "w"), indent=2)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
