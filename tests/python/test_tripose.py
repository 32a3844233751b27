#!/usr/bin/env python3
"""ctest python/calibrate_triangulate: the Python module against the C++ command line.

Calibrates and triangulates the synthetic scene through `tripose` (the module),
checks the figures against the true rig, then writes the same keypoints as a
capture and runs the `tripose` binary (TRIPOSE_BIN) on it: the cameras and the
3D poses must agree. The metrics are checked against a numpy Procrustes
written here. With the learning layer, a tiny lifter trained by the binary is
loaded and its lift() compared with `tripose infer`.
"""
import json
import os
import shutil
import subprocess
import sys
import tempfile

import numpy as np

import tripose

BIN = os.environ.get("TRIPOSE_BIN", "tripose")
failures = []


def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what)
    if not cond:
        failures.append(what)


def rot_err_deg(a, b):
    c = (np.trace(a.T @ b) - 1) / 2
    return float(np.degrees(np.arccos(np.clip(c, -1, 1))))


def p_mpjpe_numpy(pred, gt):
    """Mean over frames of the MPJPE after the optimal similarity (Umeyama)."""
    errs = []
    for p, g in zip(pred, gt):
        if not (np.isfinite(p).all() and np.isfinite(g).all()):
            continue
        p = p - p[0]
        g = g - g[0]
        mp, mg = p.mean(0), g.mean(0)
        p0, g0 = p - mp, g - mg
        u, s, vt = np.linalg.svd(g0.T @ p0)
        d = np.sign(np.linalg.det(u @ vt))
        s[-1] *= d
        u[:, -1] *= d
        r = u @ vt
        scale = s.sum() / (p0 ** 2).sum()
        aligned = scale * p0 @ r.T + mg
        errs.append(np.linalg.norm(aligned - g, axis=1).mean())
    return 1000 * float(np.mean(errs))


work = tempfile.mkdtemp(prefix="tripose_python_")
try:
    scene = tripose.synthetic_scene(frames=200, noise_px=1.0)
    truth = scene["cameras"]
    intrinsics = [{k: c[k] for k in ("name", "width", "height", "K", "dist")} for c in truth]

    # --- the module
    rig = tripose.calibrate(scene["keypoints"], intrinsics)
    cams = rig["cameras"]
    worst = max(rot_err_deg(cams[b]["R"] @ cams[a]["R"].T, truth[b]["R"] @ truth[a]["R"].T)
                for a in range(4) for b in range(a + 1, 4))
    check(worst < 0.3, f"calibrate: worst pair rotation error {worst:.4f} deg < 0.3")
    check(rig["reprojection_median_px"] < 3, f"calibrate: reprojection median {rig['reprojection_median_px']:.3f} px")
    tri = tripose.triangulate(scene["keypoints"], cams)
    pose = tri["pose3d_world"]
    check(pose.shape == (200, 17, 3) and pose.dtype == np.float32, f"triangulate: shape {pose.shape} {pose.dtype}")
    score = tripose.score(pose, scene["pose3d_world"])
    check(score["p_mpjpe_mm"] < 10, f"triangulate: P-MPJPE {score['p_mpjpe_mm']:.3f} mm < 10 over {score['frames']} frames")
    ref = p_mpjpe_numpy(pose, scene["pose3d_world"])
    check(abs(ref - score["p_mpjpe_mm"]) < 1e-3, f"score: P-MPJPE {score['p_mpjpe_mm']:.6f} = numpy {ref:.6f}")
    check(abs(tripose.p_mpjpe(pose, scene["pose3d_world"]) - score["p_mpjpe_mm"]) < 1e-12, "p_mpjpe() = score()")
    try:
        tripose.triangulate([scene["keypoints"][0][:, :5]], cams[:1])
        check(False, "a (F,5,3) array is refused")
    except ValueError as e:
        check("expected shape (F,17,3)" in str(e), f"a (F,5,3) array is refused: {e}")

    # --- the same keypoints through the command line
    cap = os.path.join(work, "cap")
    os.makedirs(os.path.join(cap, "walk"))
    j = {"format": "tripose-capture", "version": 1, "skeleton": "h36m17", "fps": 50, "cameras": [],
         "sequences": [{"name": "walk", "frames": 200, "keypoints": {}}]}
    for c, kp in zip(intrinsics, scene["keypoints"]):
        j["cameras"].append({"name": c["name"], "image_size": [c["width"], c["height"]],
                             "K": np.asarray(c["K"]).tolist(), "dist": list(c["dist"])})
        np.save(os.path.join(cap, "walk", c["name"] + ".npy"), kp.astype("<f4"))
        j["sequences"][0]["keypoints"][c["name"]] = "walk/" + c["name"] + ".npy"
    json.dump(j, open(os.path.join(cap, "capture.json"), "w"))
    out = os.path.join(work, "cameras.json")
    subprocess.run([BIN, "calibrate", cap, "--out", out, "--threads", "1", "--quiet"], check=True)
    cli_file = json.load(open(out))
    cli = cli_file["cameras"]
    check(rig["warnings"] == cli_file["summary"]["warnings"] and len(rig["warnings"]) >= 1,
          f"the module's warnings are the command line's: {rig['warnings']}")
    dr = max(np.abs(np.asarray(a["R"]) - b["R"]).max() for a, b in zip(cli, cams))
    dt = max(np.abs(np.asarray(a["t"]) - b["t"]).max() for a, b in zip(cli, cams))
    check(dr < 1e-6 and dt < 1e-6, f"calibrate: module and command line agree (R {dr:.2e}, t {dt:.2e} m)")
    tri_dir = os.path.join(work, "tri")
    subprocess.run([BIN, "triangulate", cap, "--cameras", out, "--out", tri_dir, "--quiet"], check=True)
    cli_pose = np.load(os.path.join(tri_dir, "walk", "pose3d_world.npy"))
    cli_rig = [dict(c, R=np.asarray(c["R"]), K=np.asarray(c["K"]), width=c["image_size"][0],
                    height=c["image_size"][1]) for c in cli]
    mod_pose = tripose.triangulate(scene["keypoints"], cli_rig)["pose3d_world"]
    both = np.isfinite(cli_pose) & np.isfinite(mod_pose)
    same_nan = bool((np.isfinite(cli_pose) == np.isfinite(mod_pose)).all())
    d = float(np.abs(cli_pose[both] - mod_pose[both]).max())
    check(same_nan and d < 1e-6, f"triangulate: module and command line agree (max {d:.2e} m, same missing joints)")

    # --- the lifter
    if hasattr(tripose, "load_lifter"):
        small = os.path.join(work, "small")
        subprocess.run([BIN, "synth", "--builtin", "walk,jog", "--builtin-seconds", "1", "--rig", "ring:2",
                        "--out", small], check=True, stdout=subprocess.DEVNULL)
        model = os.path.join(work, "model")
        subprocess.run([BIN, "train", "--capture", small, "--train-seqs", "builtin_walk", "--val-seqs",
                        "builtin_jog", "--mode", "supervised", "--model", "gru", "--window", "3", "--hidden", "8",
                        "--epochs", "1", "--seed", "1", "--threads", "1", "--out", model],
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        pred = os.path.join(work, "pred")
        subprocess.run([BIN, "infer", "--model", model, "--capture", small, "--camera", "cam0", "--out", pred,
                        "--quiet"], check=True)
        lifter = tripose.load_lifter(model)
        kp = np.load(os.path.join(small, "builtin_jog", "cam0.npy"))
        cj = json.load(open(os.path.join(small, "capture.json")))["cameras"][0]
        lifted = lifter.lift(kp, cj["image_size"][0], cj["image_size"][1])
        ref = np.load(os.path.join(pred, "builtin_jog.npy"))
        ok = np.isfinite(ref) & np.isfinite(lifted)
        d = float(np.abs(ref[ok] - lifted[ok]).max()) if ok.any() else float("nan")
        check(lifter.window == 3 and d < 1e-5, f"lift: module and `tripose infer` agree (max {d:.2e} m, window {lifter.window})")
        # Without the test-time flip, on both sides.
        pred_nf = os.path.join(work, "pred_noflip")
        subprocess.run([BIN, "infer", "--model", model, "--capture", small, "--camera", "cam0", "--out", pred_nf,
                        "--flip-test", "off", "--quiet"], check=True)
        lifted_nf = lifter.lift(kp, cj["image_size"][0], cj["image_size"][1], flip_test=False)
        ref_nf = np.load(os.path.join(pred_nf, "builtin_jog.npy"))
        ok = np.isfinite(ref_nf) & np.isfinite(lifted_nf)
        d = float(np.abs(ref_nf[ok] - lifted_nf[ok]).max()) if ok.any() else float("nan")
        moved = float(np.abs(ref_nf[ok] - ref[ok]).max()) if ok.any() else float("nan")
        check(d < 1e-5 and moved > 1e-6,
              f"lift(flip_test=False) and `infer --flip-test off` agree (max {d:.2e} m; the flip moves poses by {moved:.2e} m)")
    else:
        print("skip lift: the module was built without the learning layer")
finally:
    shutil.rmtree(work, ignore_errors=True)

print(f"python/calibrate_triangulate: {len(failures)} failure(s)")
sys.exit(1 if failures else 0)
