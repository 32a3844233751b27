#!/usr/bin/env python3
"""The world of a self-calibrated cameras.json against a synthetic capture's
true cameras (numpy only): per camera the angle between our +Z and the true
+Z (R_true^T R_ours maps our world into the true one), and the floor error:
our camera heights, scaled by the ratio of the rigs' spreads, less the true
heights (> 0: our floor sits too low). Prints one JSON line.
    python3 scripts/world_vs_truth.py CAPTURE CAMERAS.json
"""
import json
import math
import sys

import numpy as np

cap, cams = sys.argv[1], sys.argv[2]
gt = json.load(open(cap + "/capture.json"))["ground_truth"]["cameras"]
ours = json.load(open(cams))
ang, Co, Cg = [], [], []
for c in ours["cameras"]:
    Rg, tg = np.array(gt[c["name"]]["R"]), np.array(gt[c["name"]]["t"])
    Ro, to = np.array(c["R"]), np.array(c["t"])
    z = Rg.T @ Ro @ np.array([0, 0, 1.0])
    ang.append(math.degrees(math.acos(min(1, max(-1, z[2])))))
    Co.append(-Ro.T @ to)
    Cg.append(-Rg.T @ tg)
Co, Cg = np.array(Co), np.array(Cg)
s = np.linalg.norm(Cg - Cg.mean(0), axis=1).sum() / np.linalg.norm(Co - Co.mean(0), axis=1).sum()
w = ours["summary"]["world"]
print(json.dumps({"method": w["method"], "vertical_deg_median": round(float(np.median(ang)), 2),
                  "vertical_deg_max": round(max(ang), 2),
                  "floor_error_m": round(float(np.mean(Co[:, 2] * s - Cg[:, 2])), 3),
                  "feet_spread_m": w.get("feet_spread_m"), "warnings": len(w.get("warnings", []))}))
