#!/usr/bin/env python3
"""Helper of scripts/bench_calibration.sh: builds ground-truth camera files and
prints the calibration acceptance table (issue 3).

  calibration_table.py gt-cameras CAPTURE OUT.json
      a tripose-cameras file with the capture's true extrinsics (the oracle's rig)
  calibration_table.py guess-focal CAPTURE F1,F2,...
      makes the capture's focal lengths a guess (K x factor, focal_is_guess), the true K kept for the oracle
  calibration_table.py rig-row CAPTURE CAMERAS.json TRIANG_DIR [--ref REF_TRIANG_DIR] [--offsets O1,O2,...]
      one JSON line: rotation, focal and time-offset errors against the truth, P-MPJPE (and the reference's)
  calibration_table.py table ROWS.tsv [--json OUT.json]
      one row per line, tab-separated:
        synth  CONDITION METHOD CAPTURE CAMERAS.json TRIANG_DIR CALIB_S TRI_S
        real   CONDITION METHOD CAPTURE CAMERAS.json TRIANG_DIR CALIB_S TRI_S REF_CAMERAS.json REF_TRIANG_DIR
               [TRIANG_DIR_ALL_VIEWS REF_TRIANG_DIR_ALL_VIEWS]
      METHOD "oracle" is the reference of its CONDITION: P-MPJPE of the other
      methods is compared with it on the frames both triangulated.

Metrics: relative rotations R_b R_a^T against the truth (gauge-free), geodesic
degrees, median and max over camera pairs; P-MPJPE (mm) as VideoPose3D: per
frame, root-relative, similarity Procrustes with the reflection fix, mean over
joints, then mean over frames; coverage = frames with all 17 joints.
"""
import json
import math
import os
import sys

import numpy as np


def load_json(path):
    with open(path) as f:
        return json.load(f)


def cameras_of(path):
    """name -> (R, t) of a tripose-cameras file."""
    j = load_json(path)
    return {c["name"]: (np.array(c["R"], float), np.array(c["t"], float)) for c in j["cameras"]}


def gt_cameras(capture):
    cap = load_json(os.path.join(capture, "capture.json"))
    gt = cap["ground_truth"]["cameras"]
    return {n: (np.array(v["R"], float), np.array(v["t"], float)) for n, v in gt.items()}


def write_gt_cameras(capture, out):
    cap = load_json(os.path.join(capture, "capture.json"))
    gt = cap["ground_truth"]["cameras"]
    cams = []
    for c in cap["cameras"]:
        d = dict(c)
        d["R"] = gt[c["name"]]["R"]
        d["t"] = gt[c["name"]]["t"]
        if "K" in gt[c["name"]]:  # the capture's K was made a guess (guess-focal)
            d["K"] = gt[c["name"]]["K"]
            d.pop("focal_is_guess", None)
        cams.append(d)
    j = {"format": "tripose-cameras", "version": 1, "world": "ground truth (capture's world)",
         "cameras": cams, "scale_source": "ground truth", "summary": {}}
    tmp = out + ".tmp.%d" % os.getpid()
    with open(tmp, "w") as f:
        json.dump(j, f, indent=1)
    os.replace(tmp, out)


def guess_focal(capture, factors):
    """Makes the capture's focal lengths a guess: each camera's K focal times
    its factor (the list cycles), focal_is_guess set; the true K is kept in
    ground_truth.cameras[name].K for the oracle and the focal error."""
    path = os.path.join(capture, "capture.json")
    cap = load_json(path)
    gt = cap["ground_truth"]["cameras"]
    for i, c in enumerate(cap["cameras"]):
        k = factors[i % len(factors)]
        gt[c["name"]].setdefault("K", [list(row) for row in c["K"]])
        K = np.array(gt[c["name"]]["K"], float)
        K[0, 0] *= k
        K[1, 1] *= k
        K[0, 1] *= k
        c["K"] = K.tolist()
        c["focal_is_guess"] = True
    tmp = path + ".tmp.%d" % os.getpid()
    with open(tmp, "w") as f:
        json.dump(cap, f, indent=1)
    os.replace(tmp, path)


def focal_errors_pct(cams_path, capture):
    """Per camera: 100 * (estimated / true - 1) of the mean focal."""
    cap = load_json(os.path.join(capture, "capture.json"))
    gt = cap["ground_truth"]["cameras"]
    true_k = {c["name"]: np.array(gt[c["name"]].get("K", c["K"]), float) for c in cap["cameras"]}
    out = []
    for c in load_json(cams_path)["cameras"]:
        K = np.array(c["K"], float)
        T = true_k[c["name"]]
        out.append(100.0 * ((K[0, 0] + K[1, 1]) / (T[0, 0] + T[1, 1]) - 1.0))
    return out


def rotation_errors(est, truth, names):
    errs = []
    for a in range(len(names)):
        for b in range(a + 1, len(names)):
            Ra, Rb = est[names[a]][0], est[names[b]][0]
            Ta, Tb = truth[names[a]][0], truth[names[b]][0]
            D = (Rb @ Ra.T).T @ (Tb @ Ta.T)
            c = max(-1.0, min(1.0, 0.5 * (np.trace(D) - 1)))
            s = 0.5 * np.linalg.norm([D[2, 1] - D[1, 2], D[0, 2] - D[2, 0], D[1, 0] - D[0, 1]])
            errs.append(math.degrees(math.atan2(min(1.0, s), c)))
    return errs


def p_mpjpe_per_frame(pred, gt):
    """(F,17,3) each, finite; returns (F,) mm. Root-relative, then the
    similarity (rotation with the reflection fix, scale, translation) that
    best maps pred onto gt, per frame."""
    p = pred - pred[:, :1]
    g = gt - gt[:, :1]
    mu_g = g.mean(axis=1, keepdims=True)
    mu_p = p.mean(axis=1, keepdims=True)
    g0 = g - mu_g
    p0 = p - mu_p
    n_g = np.sqrt((g0 ** 2).sum(axis=(1, 2), keepdims=True))
    n_p = np.sqrt((p0 ** 2).sum(axis=(1, 2), keepdims=True))
    g0 = g0 / n_g
    p0 = p0 / n_p
    H = np.matmul(g0.transpose(0, 2, 1), p0)          # 3x3 per frame
    U, s, Vt = np.linalg.svd(H)
    V = Vt.transpose(0, 2, 1)
    R = np.matmul(V, U.transpose(0, 2, 1))            # p0 @ R ~ g0
    d = np.sign(np.linalg.det(R))
    V[:, :, -1] *= d[:, None]
    s[:, -1] *= d
    R = np.matmul(V, U.transpose(0, 2, 1))
    scale = (s.sum(axis=1)[:, None, None] * n_g / n_p)
    t = mu_g - scale * np.matmul(mu_p, R)
    aligned = scale * np.matmul(p, R) + t
    return 1000.0 * np.linalg.norm(aligned - g, axis=2).mean(axis=1)


def complete(a):
    return np.isfinite(a).all(axis=(1, 2))


def seq_names(capture):
    cap = load_json(os.path.join(capture, "capture.json"))
    return [s["name"] for s in cap["sequences"]], [c["name"] for c in cap["cameras"]], cap


def load_pose(triang, seq):
    return np.load(os.path.join(triang, seq, "pose3d_world.npy")).astype(np.float64)


def reprojection_median(triang):
    j = load_json(os.path.join(triang, "triangulation.json"))
    q = []
    for s in j["sequences"]:
        a = np.load(os.path.join(triang, s["name"], "quality.npy"))
        q.append(a[np.isfinite(a)])
    q = np.concatenate(q) if q else np.zeros(0)
    return float(np.median(q)) if q.size else float("nan"), float(np.percentile(q, 90)) if q.size else float("nan")


def table(rows_path, json_out=None):
    rows = []
    with open(rows_path) as f:
        for line in f:
            line = line.rstrip("\n")
            if line and not line.startswith("#"):
                rows.append(line.split("\t"))
    results = []
    oracle = {}
    for r in rows:
        if r[0] == "synth" and r[2] == "oracle":
            oracle[r[1]] = r
    for r in rows:
        kind, cond, method, capture, cams, triang, calib_s, tri_s = r[:8]
        seqs, names, cap = seq_names(capture)
        res = {"kind": kind, "condition": cond, "method": method, "calibrate_s": float(calib_s),
               "triangulate_s": float(tri_s)}
        if kind == "synth":
            truth = gt_cameras(capture)
            errs = rotation_errors(cameras_of(cams), truth, names)
            res["rot_median_deg"] = float(np.median(errs))
            res["rot_max_deg"] = float(np.max(errs))
            if method != "oracle":
                fe = focal_errors_pct(cams, capture)
                res["focal_err_max_pct"] = float(np.max(np.abs(fe)))
            gt_files = cap["ground_truth"]["poses3d_world"]
            per_frame, per_frame_oracle = [], []
            frames_total, frames_complete = 0, 0
            orow = oracle.get(cond)
            for s in seqs:
                gt = np.load(os.path.join(capture, gt_files[s])).astype(np.float64)
                pred = load_pose(triang, s)
                ok = complete(pred) & complete(gt)
                frames_total += pred.shape[0]
                frames_complete += int(complete(pred).sum())
                if orow is not None:
                    opred = load_pose(orow[5], s)
                    ok &= complete(opred)
                    if ok.any():
                        per_frame_oracle.append(p_mpjpe_per_frame(opred[ok], gt[ok]))
                if ok.any():
                    per_frame.append(p_mpjpe_per_frame(pred[ok], gt[ok]))
            pm = np.concatenate(per_frame) if per_frame else np.zeros(0)
            res["p_mpjpe_mm"] = float(pm.mean()) if pm.size else float("nan")
            res["frames_scored"] = int(pm.size)
            if per_frame_oracle:
                po = np.concatenate(per_frame_oracle)
                res["oracle_p_mpjpe_mm"] = float(po.mean())
                res["ratio_to_oracle"] = res["p_mpjpe_mm"] / res["oracle_p_mpjpe_mm"]
            res["coverage"] = frames_complete / max(1, frames_total)
            res["frames"] = frames_total
        else:
            ref_cams, ref_tri = r[8], r[9]
            ref = cameras_of(ref_cams)
            errs = rotation_errors(cameras_of(cams), ref, names)
            res["rot_median_deg"] = float(np.median(errs))
            res["rot_max_deg"] = float(np.max(errs))
            res["rot_per_pair_deg"] = errs
            res["reproj_median_px"], res["reproj_p90_px"] = reprojection_median(triang)
            res["ref_reproj_median_px"], res["ref_reproj_p90_px"] = reprojection_median(ref_tri)
            if len(r) > 11:  # every detection, no view rejected, for both rigs
                res["all_reproj_median_px"], res["all_reproj_p90_px"] = reprojection_median(r[10])
                res["ref_all_reproj_median_px"], res["ref_all_reproj_p90_px"] = reprojection_median(r[11])
            per_frame = []
            frames_total, frames_complete = 0, 0
            for s in seqs:
                pred = load_pose(triang, s)
                refp = load_pose(ref_tri, s)
                ok = complete(pred) & complete(refp)
                frames_total += pred.shape[0]
                frames_complete += int(complete(pred).sum())
                if ok.any():
                    per_frame.append(p_mpjpe_per_frame(pred[ok], refp[ok]))
            pm = np.concatenate(per_frame) if per_frame else np.zeros(0)
            res["p_mpjpe_vs_board_mm"] = float(pm.mean()) if pm.size else float("nan")
            res["coverage"] = frames_complete / max(1, frames_total)
            res["frames"] = frames_total
        results.append(res)

    def f(x, d=3):
        return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else ("%.*f" % (d, x))

    print("\nSynthetic captures (tripose synth, H36M S1 rig, 50 fps, CMU takes)")
    print("| condition | method | rot median (deg) | rot max (deg) | P-MPJPE (mm) | vs oracle | coverage | frames | calibrate (s) | triangulate (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in results:
        if r["kind"] != "synth":
            continue
        rot_med = None if r["method"] == "oracle" else r["rot_median_deg"]
        rot_max = None if r["method"] == "oracle" else r["rot_max_deg"]
        print("| %s | %s | %s | %s | %s | %s | %s | %d | %s | %s |" % (
            r["condition"], r["method"], f(rot_med, 4), f(rot_max, 4), f(r["p_mpjpe_mm"], 2),
            f(r.get("ratio_to_oracle"), 3) + "x" if "ratio_to_oracle" in r else "-",
            f(100 * r["coverage"], 2) + "%", r["frames"], f(r["calibrate_s"], 2), f(r["triangulate_s"], 2)))
    real = [r for r in results if r["kind"] == "real"]
    if real:
        print("\nReal data (Pose2Sim balancing trial, OpenPose BODY_25B, 4 cameras): ours vs the board calibration")
        print("| method | rot median (deg) | rot max (deg) | per pair (deg) | reproj median ours / board (px) | reproj p90 ours / board (px) | P-MPJPE vs board triangulation (mm) | coverage | calibrate (s) |")
        print("|---|---|---|---|---|---|---|---|---|")
        for r in real:
            print("| %s | %s | %s | %s | %s / %s | %s / %s | %s | %s | %s |" % (
                r["method"], f(r["rot_median_deg"], 3), f(r["rot_max_deg"], 3),
                " ".join(f(e, 2) for e in r["rot_per_pair_deg"]),
                f(r["reproj_median_px"], 2), f(r["ref_reproj_median_px"], 2),
                f(r["reproj_p90_px"], 2), f(r["ref_reproj_p90_px"], 2),
                f(r["p_mpjpe_vs_board_mm"], 2), f(100 * r["coverage"], 1) + "%", f(r["calibrate_s"], 2)))
        print("\nReprojection of the same detections (every view of every joint, none rejected), ours / board:")
        for r in real:
            if "all_reproj_median_px" in r:
                print("  %s: median %s / %s px, p90 %s / %s px" % (
                    r["method"], f(r["all_reproj_median_px"], 2), f(r["ref_all_reproj_median_px"], 2),
                    f(r["all_reproj_p90_px"], 2), f(r["ref_all_reproj_p90_px"], 2)))
        print("  (the table's columns use the default view rejection, which rejects a different set for each rig)")
    if json_out:
        tmp = json_out + ".tmp.%d" % os.getpid()
        with open(tmp, "w") as fo:
            json.dump(results, fo, indent=1)
        os.replace(tmp, json_out)
    return results


def rig_row(capture, cams_path, triang, ref_triang=None, offsets=None):
    """One case of the unknown-lens / time-offset rows: rotation and focal
    errors of CAMERAS against the truth, the time offsets against the true
    ones (max abs error, share of cameras exact to the whole frame), P-MPJPE
    of TRIANG (and of REF_TRIANG on the same frames; with offsets, the frames
    that every camera recorded)."""
    seqs, names, cap = seq_names(capture)
    errs = rotation_errors(cameras_of(cams_path), gt_cameras(capture), names)
    res = {"rot_median_deg": float(np.median(errs)), "rot_max_deg": float(np.max(errs)),
           "focal_err_max_pct": float(np.max(np.abs(focal_errors_pct(cams_path, capture))))}
    if offsets is not None:
        est = {c["name"]: float(c.get("time_offset_frames", 0.0)) for c in load_json(cams_path)["cameras"]}
        d = [est[n] - t for n, t in zip(names, offsets)]
        res["offset_err_max_frames"] = float(np.max(np.abs(d)))
        res["offset_exact_share"] = float(np.mean([round(est[n]) == round(t) for n, t in zip(names, offsets)]))
        res["offsets"] = [est[n] for n in names]
    gt_files = cap["ground_truth"]["poses3d_world"]
    pm, pr = [], []
    for s in seqs:
        gt = np.load(os.path.join(capture, gt_files[s])).astype(np.float64)
        pred = load_pose(triang, s)
        ok = complete(pred) & complete(gt)
        if offsets is not None:
            # Only the frames every camera recorded: camera c's frame f + o_c
            # shows frame f, so f in [-min o, F - max o). Elsewhere a camera
            # has no keypoints at all, in any calibration.
            f = np.arange(pred.shape[0])
            ok &= (f >= -min(offsets)) & (f < pred.shape[0] - max(offsets))
        if ref_triang:
            refp = load_pose(ref_triang, s)
            ok &= complete(refp)
            if ok.any():
                pr.append(p_mpjpe_per_frame(refp[ok], gt[ok]))
        if ok.any():
            pm.append(p_mpjpe_per_frame(pred[ok], gt[ok]))
    res["p_mpjpe_mm"] = float(np.concatenate(pm).mean()) if pm else float("nan")
    if pr:
        res["ref_p_mpjpe_mm"] = float(np.concatenate(pr).mean())
    return res


def main(argv):
    if len(argv) >= 5 and argv[1] == "rig-row":
        ref = argv[argv.index("--ref") + 1] if "--ref" in argv else None
        off = [float(x) for x in argv[argv.index("--offsets") + 1].split(",")] if "--offsets" in argv else None
        print(json.dumps(rig_row(argv[2], argv[3], argv[4], ref, off)))
        return 0
    if len(argv) >= 4 and argv[1] == "gt-cameras":
        write_gt_cameras(argv[2], argv[3])
        return 0
    if len(argv) >= 4 and argv[1] == "guess-focal":
        guess_focal(argv[2], [float(x) for x in argv[3].split(",")])
        return 0
    if len(argv) >= 3 and argv[1] == "table":
        json_out = argv[argv.index("--json") + 1] if "--json" in argv else None
        table(argv[2], json_out)
        return 0
    sys.stderr.write(__doc__)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv))
