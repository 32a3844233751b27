#!/usr/bin/env python3
"""Helper of scripts/bench_people.sh: scores a triangulation of a synthetic
capture with several people (tripose synth --people N) against its truth.

  people_table.py CAPTURE CAMERAS.json TRIANG_DIR [--json OUT.json]

Prints one JSON line per sequence:
- matching: per (camera, frame, true person) detection in the capture's
  people files, whether triangulate assigned it to the output person that
  stands for that true person (the output person whose assignments are most
  often that true person). Share correct over every true detection of the
  people seen by two or more cameras (a detection left out counts wrong).
- switches: per output person and camera, the times the true person of the
  assigned detection changes between consecutive assigned frames, per 1,000
  frames of that person.
- rotation errors of CAMERAS.json against the true cameras (relative
  rotations, gauge-free; scripts/calibration_table.py).
- per person P-MPJPE (mm) of TRIANG_DIR/<seq>/p<k>/pose3d_world.npy and of an
  oracle: the TRUE matching (every detection of the true person) and the TRUE
  cameras, a confidence-weighted DLT written here in numpy
  (scripts/oracle_dlt.py's undistortion), on the frames both complete.
"""
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from calibration_table import cameras_of, gt_cameras, p_mpjpe_per_frame, rotation_errors  # noqa: E402
from oracle_dlt import undistort  # noqa: E402


def load_json(p):
    with open(p) as f:
        return json.load(f)


def people_tracks(cap_dir, seq, cam):
    """[(first_row, (L,17,3) array)] in file order, and the file's rows."""
    pf = seq.get("people", {}).get(cam)
    if pf is None:
        return [], None
    a = np.load(os.path.join(cap_dir, pf["file"]))
    out, off = [], 0
    for tid, first, rows in pf["tracks"]:
        out.append((first, a[off:off + rows]))
        off += rows
    return out, a


def oracle_dlt(kp_by_cam, cams, gt_cams):
    """kp_by_cam: name -> (F,17,3) px. Confidence-weighted DLT with the true cameras."""
    names = list(kp_by_cam)
    F = next(iter(kp_by_cam.values())).shape[0]
    out = np.full((F, 17, 3), np.nan)
    rows = []
    for n in names:
        kp = kp_by_cam[n]
        c = cams[n]
        R, t = gt_cams[n]
        P = np.hstack([R, t.reshape(3, 1)])
        xy = kp[..., :2].reshape(-1, 2)
        w = kp[..., 2].reshape(-1)
        ok = np.isfinite(xy).all(1) & (w > 0)
        xn = np.full_like(xy, np.nan)
        if ok.any():
            xn[ok] = undistort(xy[ok], c["K"], c.get("dist", []))
        xn = xn.reshape(F, 17, 2)
        w = np.where(ok, w, 0).reshape(F, 17)
        r1 = w[..., None] * (xn[..., 0:1] * P[2] - P[0])
        r2 = w[..., None] * (xn[..., 1:2] * P[2] - P[1])
        rows.append((np.nan_to_num(r1), np.nan_to_num(r2), w > 0))
    for f in range(F):
        for j in range(17):
            A = [r[f, j] for r1, r2, v in rows for r in (r1, r2) if v[f, j]]
            if len(A) < 4:
                continue
            _, _, vt = np.linalg.svd(np.array(A))
            X = vt[-1]
            if abs(X[3]) > 1e-12:
                out[f, j] = X[:3] / X[3]
    return out


def complete(a):
    return np.isfinite(a).all(axis=(1, 2))


def main(argv):
    cap_dir, cams_path, tri = argv[1], argv[2], argv[3]
    json_out = argv[argv.index("--json") + 1] if "--json" in argv else None
    cap = load_json(os.path.join(cap_dir, "capture.json"))
    tj = load_json(os.path.join(tri, "triangulation.json"))
    cams = {c["name"]: c for c in cap["cameras"]}
    for c in cams.values():
        c["K"] = [list(map(float, r)) for r in c["K"]]
    gtc = gt_cameras(cap_dir)
    names = [c["name"] for c in cap["cameras"]]
    rot = rotation_errors(cameras_of(cams_path), gtc, names)
    results = []
    for seq in cap["sequences"]:
        sname, F = seq["name"], seq["frames"]
        g = cap["ground_truth"]["people"][sname]
        gt_poses = [np.load(os.path.join(cap_dir, p)) for p in g["poses3d_world"]]
        truth = {n: np.load(os.path.join(cap_dir, g["track_people"][n])).astype(int) for n in names
                 if n in g["track_people"]}
        tracks = {n: people_tracks(cap_dir, seq, n)[0] for n in names}
        # label[cam][track][row - first] = true person
        labels = {}
        for n in names:
            off, lab = 0, []
            for first, arr in tracks[n]:
                lab.append(truth[n][off:off + len(arr)])
                off += len(arr)
            labels[n] = lab
        # Output people: per camera runs [track, first, end).
        out_people = tj["people"][sname]["people"]
        assign = []  # per output person: cam -> (F,) track or -1
        for p in out_people:
            a = {n: np.full(F, -1, int) for n in names}
            for n, runs in p["tracks"].items():
                for t, r0, r1 in runs:
                    a[n][r0:r1] = t
            assign.append(a)

        def true_of(n, t, r):
            first, arr = tracks[n][t]
            i = r - first
            return int(labels[n][t][i]) if 0 <= i < len(arr) else -1

        n_true = len(gt_poses)
        # Which true person each output person stands for (majority).
        stands = []
        for a in assign:
            votes = np.zeros(n_true + 1, int)
            for n in names:
                for r in np.nonzero(a[n] >= 0)[0]:
                    votes[true_of(n, a[n][r], r) + 1] += 1
            stands.append(int(np.argmax(votes[1:])) if votes[1:].sum() > 0 else -1)
        # True detections of people seen by 2+ cameras.
        seen_cams = np.zeros(n_true, int)
        for m in range(n_true):
            for n in names:
                if any((lab == m).any() for lab in labels[n]):
                    seen_cams[m] += 1
        total = correct = 0
        for n in names:
            for t, (first, arr) in enumerate(tracks[n]):
                for i in range(len(arr)):
                    m = int(labels[n][t][i])
                    if m < 0 or seen_cams[m] < 2:
                        continue
                    total += 1
                    r = first + i
                    ok = any(stands[k] == m and assign[k][n][r] == t for k in range(len(assign)))
                    correct += ok
        # Switches per output person.
        switches, person_frames = 0, 0
        for k, a in enumerate(assign):
            rows_k = set()
            for n in names:
                prev = None
                for r in np.nonzero(a[n] >= 0)[0]:
                    rows_k.add(int(r))
                    m = true_of(n, a[n][r], r)
                    if prev is not None and m != prev and m >= 0:
                        switches += 1
                    if m >= 0:
                        prev = m
            person_frames += len(rows_k)
        # P-MPJPE per true person: tripose's person k standing for it, and the oracle.
        per_person = []
        for m in range(n_true):
            if seen_cams[m] < 2:
                continue
            kp = {}
            for n in names:
                a = np.full((F, 17, 3), np.nan, np.float32)
                a[..., 2] = 0
                for t, (first, arr) in enumerate(tracks[n]):
                    sel = labels[n][t] == m
                    rr = np.nonzero(sel)[0]
                    a[first + rr] = arr[rr]
                kp[n] = a
            orc = oracle_dlt(kp, cams, gtc)
            ks = [k for k in range(len(assign)) if stands[k] == m]
            row = {"true_person": m, "output_person": ks[0] if ks else None}
            if ks:
                k = ks[0]
                path = os.path.join(tri, sname, "p%d" % k, "pose3d_world.npy")
                pred = np.load(path) if os.path.exists(path) else np.full((F, 17, 3), np.nan)
                both = complete(pred) & complete(orc) & complete(gt_poses[m])
                if both.any():
                    row["p_mpjpe_mm"] = float(np.mean(p_mpjpe_per_frame(pred[both], gt_poses[m][both])))
                    row["oracle_p_mpjpe_mm"] = float(np.mean(p_mpjpe_per_frame(orc[both], gt_poses[m][both])))
                    row["ratio"] = row["p_mpjpe_mm"] / row["oracle_p_mpjpe_mm"]
                    row["frames_scored"] = int(both.sum())
                row["coverage"] = float(complete(pred).mean())
                row["oracle_coverage"] = float(complete(orc).mean())
            per_person.append(row)
        # Output people standing for the same true person: the person was split
        # (left every camera's view, or no camera pair linked the pieces).
        standing = [m for m in stands if m >= 0]
        res = {"sequence": sname, "frames": F, "people": n_true, "output_people": len(assign),
               "fragments": len(standing) - len(set(standing)),
               "matching_correct": correct / total if total else None, "matching_detections": total,
               "switches": switches, "switches_per_1000_person_frames": 1000.0 * switches / max(1, person_frames),
               "rotation_median_deg": float(np.median(rot)), "rotation_max_deg": float(np.max(rot)),
               "per_person": per_person}
        results.append(res)
        print(json.dumps(res))
    if json_out:
        with open(json_out, "w") as f:
            json.dump(results, f, indent=1)


if __name__ == "__main__":
    main(sys.argv)
