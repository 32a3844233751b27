#!/usr/bin/env bash
# Vendors the browser library of the HTML viewer (`tripose render --html`):
# three.js, pinned by third_party/web/package-lock.json, installed with
# `npm ci` into third_party/web/node_modules. The build then inlines
# node_modules/three/build/three.min.js into the tripose binary
# (cmake/vendor_three.cmake); nothing is fetched when a viewer is opened.
# Without npm the rest of TriPose builds and works; only --html is missing.
# Environment: TRIPOSE_REQUIRE_WEB=1 makes a missing npm an error.
set -euo pipefail
cd "$(dirname "$0")/../third_party/web"
three=node_modules/three/build/three.min.js
if [ -f "$three" ] && grep -q '"version": "0.158.0"' node_modules/three/package.json 2>/dev/null; then
  echo "[vendor_web] three.js already vendored ($three)"
  exit 0
fi
if ! command -v npm >/dev/null 2>&1; then
  echo "[vendor_web] npm not found: the HTML viewer (tripose render --html) will be unavailable" >&2
  if [ "${TRIPOSE_REQUIRE_WEB:-0}" = "1" ]; then exit 1; fi
  exit 0
fi
echo "[vendor_web] npm ci (three.js for the HTML viewer)"
npm ci --ignore-scripts --no-audit --no-fund --loglevel=error
test -f "$three" || { echo "[vendor_web] $three missing after npm ci" >&2; exit 1; }
echo "[vendor_web] vendored $(grep '"version"' node_modules/three/package.json | head -1 | tr -d ' ,')"
