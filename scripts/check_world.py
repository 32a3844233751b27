#!/usr/bin/env python3
"""Independent check of a session's world (numpy and the files only, no
TriPose code): `tripose session DIR --out OUT`, then

    python3 scripts/check_world.py OUT BOARD_TOML [--ref-trc TRIAL=FILE ...]

1. Vertical: per camera, the angle between our world's +Z and the board
   world's +Z (both worlds hold the same physical cameras: board_from_ours =
   R_board^T R_ours).
2. Consistency as Pose2Sim reads the files: each trial's TRC (Y up) turned
   back into the TOML's Z-up world (x, y, z) = (Z, X, Y), projected through
   OUT/Calib_tripose.toml (Rodrigues rotation, translation, K, k1 k2 p1 p2),
   against the capture's 2D keypoints; median px per trial, and the
   calibration's reported reprojection median from cameras.json.
3. Floor: our world mapped into the board's by the similarity that takes our
   camera centres onto the board's; the lowest ankle height per trial in
   our world (scaled to the board's metres) and in the board world, and,
   with --ref-trc, the reference TRC's ankles, heels and toes.
Prints one JSON object; exits 1 when a --max-* bound is exceeded.
"""
import argparse
import json
import math
import os
import sys
import tomllib

import numpy as np


def rodrigues(r):
    r = np.asarray(r, float)
    th = np.linalg.norm(r)
    if th < 1e-12:
        return np.eye(3)
    k = r / th
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(th) * K + (1 - math.cos(th)) * K @ K


def read_toml_cams(path):
    with open(path, "rb") as f:
        t = tomllib.load(f)
    cams = {}
    for k, v in t.items():
        if not isinstance(v, dict) or "matrix" not in v:
            continue
        cams[v.get("name", k)] = dict(K=np.array(v["matrix"], float), d=np.array(v["distortions"], float),
                                      R=rodrigues(v["rotation"]), t=np.array(v["translation"], float))
    return cams


def project(cam, X):  # X (N,3) world -> (N,2) px, OpenCV's k1 k2 p1 p2 model
    Xc = X @ cam["R"].T + cam["t"]
    x, y = Xc[:, 0] / Xc[:, 2], Xc[:, 1] / Xc[:, 2]
    k1, k2, p1, p2 = cam["d"][:4]
    r2 = x * x + y * y
    rad = 1 + k1 * r2 + k2 * r2 * r2
    xd = x * rad + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * rad + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    K = cam["K"]
    return np.stack([K[0, 0] * xd + K[0, 1] * yd + K[0, 2], K[1, 1] * yd + K[1, 2]], 1)


def read_trc(path):
    with open(path) as f:
        lines = f.read().splitlines()
    names = [n for n in lines[3].split("\t")[2:] if n]
    rows = []
    for line in lines[5:]:
        if not line.strip():
            continue
        vals = line.split("\t")[2:2 + 3 * len(names)]
        vals += [""] * (3 * len(names) - len(vals))
        rows.append([float(v) if v.strip() else np.nan for v in vals])
    return names, np.array(rows, float).reshape(len(rows), len(names), 3)


def similarity(A, B):  # s, R, t with B ~ s R A + t (Umeyama)
    ma, mb = A.mean(0), B.mean(0)
    a, b = A - ma, B - mb
    U, S, Vt = np.linalg.svd(b.T @ a)
    D = np.diag([1, 1, np.sign(np.linalg.det(U @ Vt))])
    R = U @ D @ Vt
    s = (S * np.diag(D)).sum() / (a * a).sum()
    return s, R, mb - s * R @ ma


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out")
    ap.add_argument("board_toml")
    ap.add_argument("--ref-trc", action="append", default=[], help="TRIAL=FILE: a reference TRC in the board world")
    ap.add_argument("--max-vertical-deg", type=float, default=None)
    ap.add_argument("--max-reproj-over-calib-px", type=float, default=None)
    ap.add_argument("--max-floor-m", type=float, default=None)
    a = ap.parse_args()

    board = read_toml_cams(a.board_toml)
    ours_toml = read_toml_cams(os.path.join(a.out, "Calib_tripose.toml"))
    names = [n for n in ours_toml if n in board]
    rep = {"cameras": names}

    # 1. vertical.
    ang = []
    for n in names:
        M = board[n]["R"].T @ ours_toml[n]["R"]  # board_from_ours (rotation part)
        z = M @ np.array([0, 0, 1.0])
        ang.append(math.degrees(math.acos(max(-1, min(1, z[2])))))
    rep["vertical_deg"] = {"per_camera": dict(zip(names, ang)), "median": float(np.median(ang)), "max": max(ang)}

    # Similarity ours -> board from the camera centres.
    C_o = np.array([-ours_toml[n]["R"].T @ ours_toml[n]["t"] for n in names])
    C_b = np.array([-board[n]["R"].T @ board[n]["t"] for n in names])
    s, R, t = similarity(C_o, C_b)
    rep["similarity"] = {"scale": s, "centre_residual_m": float(np.linalg.norm(C_b - (s * C_o @ R.T + t), axis=1).max())}

    cams_json = json.load(open(os.path.join(a.out, "cameras.json")))
    calib_px = cams_json.get("summary", {}).get("reprojection_px", {}).get("median")
    rep["calibration_reprojection_median_px"] = calib_px
    refs = dict(x.split("=", 1) for x in a.ref_trc)
    session = json.load(open(os.path.join(a.out, "session.json")))
    rep["trials"] = {}
    ok = True
    for tr in session["trials"]:
        trial = tr["trial"]
        trc = [f for f in tr["files"] if f.endswith(".trc") and not f.endswith(tuple(f"_p{k}.trc" for k in range(1, 9)))
               and not f.endswith("_h36m.trc")]
        mk, P = read_trc(trc[0])
        W = np.stack([P[..., 2], P[..., 0], P[..., 1]], -1)  # TRC Y up -> TOML Z up
        err = []
        for n in names:
            full = os.path.join(a.out, "capture", trial, n + ".full.npy")
            kp = np.load(os.path.join(a.out, "capture", trial, n + ".npy"))
            if kp.shape[1] != len(mk) and os.path.exists(full):
                kp = np.load(full)  # the detector's own keypoints, in the TRC's marker order
            assert kp.shape[1] == len(mk), f"{trc[0]}: {len(mk)} markers, 2D has {kp.shape[1]}"
            F = min(len(kp), len(W))
            uv = project(ours_toml[n], W[:F].reshape(-1, 3)).reshape(F, -1, 2)
            ok2 = (kp[:F, :, 2] > 0.3) & np.all(np.isfinite(uv), -1) & np.all(np.isfinite(kp[:F, :, :2]), -1)
            err.append(np.linalg.norm(uv - kp[:F, :, :2], axis=-1)[ok2])
        err = np.concatenate(err)
        t_rep = {"markers": len(mk), "reprojection_median_px": float(np.median(err))}
        ia, il = mk.index("RFoot") if "RFoot" in mk else mk.index("RAnkle"), mk.index("LFoot") if "LFoot" in mk else mk.index("LAnkle")
        ank = W[:, [ia, il]]
        t_rep["ankle_lowest_ours_m"] = float(np.nanmin(ank[..., 2]) * s)
        t_rep["ankle_lowest_in_board_m"] = float(np.nanmin((s * ank.reshape(-1, 3) @ R.T + t)[:, 2]))
        feet = [mk.index(m) for m in ("RHeel", "LHeel", "RBigToe", "LBigToe", "RSmallToe", "LSmallToe") if m in mk]
        if feet:
            t_rep["feet_lowest_ours_m"] = float(np.nanmin(W[:, feet, 2]) * s)
            t_rep["feet_lowest_in_board_m"] = float(np.nanmin((s * W[:, feet].reshape(-1, 3) @ R.T + t)[:, 2]))
        if trial in refs:
            rmk, RP = read_trc(refs[trial])
            low = {}
            for m in ("RAnkle", "LAnkle", "RHeel", "LHeel", "RBigToe", "LBigToe"):
                if m in rmk:
                    low[m] = float(np.nanmin(RP[:, rmk.index(m), 1]))
            t_rep["reference_lowest_m"] = low
            t_rep["reference_markers_missing"] = [m for m in rmk if m not in mk]
            ref_ank = min(low.get("RAnkle", np.inf), low.get("LAnkle", np.inf))
            t_rep["floor_error_m"] = t_rep["ankle_lowest_ours_m"] - ref_ank  # same ankles, ours vs Pose2Sim's heights
            if a.max_floor_m is not None and abs(t_rep["floor_error_m"]) > a.max_floor_m:
                ok = False
        if a.max_reproj_over_calib_px is not None and calib_px is not None and \
                t_rep["reprojection_median_px"] > calib_px + a.max_reproj_over_calib_px:
            ok = False
        rep["trials"][trial] = t_rep
    if a.max_vertical_deg is not None and rep["vertical_deg"]["max"] > a.max_vertical_deg:
        ok = False
    rep["pass"] = ok
    print(json.dumps(rep, indent=1))
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
