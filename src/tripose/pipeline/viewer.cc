#include "tripose/pipeline/viewer.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include <Eigen/Geometry>
#include <Eigen/LU>

#include "tripose/core/error.h"
#include "tripose/core/statistics.h"
#include "tripose/core/json.h"
#include "tripose/core/skeleton.h"
#include "tripose/pipeline/render.h"

namespace tripose {

namespace {

double Round4(double v) { return std::round(v * 1e4) / 1e4; }

std::string HexColour(const std::array<uint8_t, 3>& bgr) {
  char b[8];
  std::snprintf(b, sizeof(b), "#%02x%02x%02x", bgr[2], bgr[1], bgr[0]);
  return b;
}

// Side of the bone ending at joint j: "l", "r" or "c".
const char* SideOf(int j) {
  switch (SideOfJoint(j)) {
    case BodySide::kLeft:
      return "l";
    case BodySide::kRight:
      return "r";
    case BodySide::kCentre:
      break;
  }
  return "c";
}

double NiceStep(double extent) {
  const double raw = extent / 12.0;
  for (double s : {0.1, 0.25, 0.5, 1.0, 2.0, 5.0, 10.0})
    if (raw <= s) return s;
  return 20.0;
}

// "</" cannot appear inside a <script> element; "<\/" is the same JSON string.
std::string ScriptSafe(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '<' && i + 1 < s.size() && s[i + 1] == '/') {
      out += "<\\/";
      ++i;
    } else {
      out += s[i];
    }
  }
  return out;
}

std::string HtmlEscape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

// The viewer's own code (no third-party code besides the inlined three.js).
const char kViewerJs[] = R"js(
(function () {
  'use strict';
  const D = JSON.parse(document.getElementById('tripose-data').textContent);
  function fail(msg) {
    const e = document.createElement('pre');
    e.id = 'tripose-error';
    e.textContent = msg;
    e.style.cssText = 'position:absolute;top:36px;left:10px;color:#ff6060;white-space:pre-wrap';
    document.body.appendChild(e);
    document.body.dataset.state = 'error';
  }
  if (typeof THREE === 'undefined') { fail('three.js is missing from this file'); return; }
  let renderer;
  try {
    renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  } catch (e) { fail('WebGL is not available in this browser: ' + e); return; }
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  renderer.setSize(window.innerWidth, window.innerHeight);
  renderer.setClearColor(new THREE.Color(D.colors.background));
  document.body.insertBefore(renderer.domElement, document.body.firstChild);

  const scene = new THREE.Scene();
  scene.add(new THREE.AmbientLight(0xffffff, 0.7));
  const sun = new THREE.DirectionalLight(0xffffff, 0.9);
  sun.position.set(3, -4, 6);
  scene.add(sun);
  const camera = new THREE.PerspectiveCamera(45, window.innerWidth / window.innerHeight, 0.01, 1000);
  camera.up.set(0, 0, 1);

  // Floor grid (z = 0).
  {
    const g = D.grid, p = [];
    for (let x = g.min[0]; x <= g.max[0] + 1e-9; x += g.step) p.push(x, g.min[1], 0, x, g.max[1], 0);
    for (let y = g.min[1]; y <= g.max[1] + 1e-9; y += g.step) p.push(g.min[0], y, 0, g.max[0], y, 0);
    const geo = new THREE.BufferGeometry();
    geo.setAttribute('position', new THREE.Float32BufferAttribute(p, 3));
    scene.add(new THREE.LineSegments(geo, new THREE.LineBasicMaterial({ color: D.colors.grid })));
  }
  // Camera rig.
  for (const c of D.cameras) {
    const geo = new THREE.BufferGeometry();
    geo.setAttribute('position', new THREE.Float32BufferAttribute(c.lines.flat(), 3));
    scene.add(new THREE.LineSegments(geo, new THREE.LineBasicMaterial({ color: D.colors.camera })));
    scene.add(makeLabel(c.name, c.center, D.colors.camera, 0.6 * D.scale));
  }
  function makeLabel(text, pos, color, height) {
    const cv = document.createElement('canvas');
    const ctx = cv.getContext('2d');
    ctx.font = '48px sans-serif';
    cv.width = Math.ceil(ctx.measureText(text).width) + 16;
    cv.height = 64;
    ctx.font = '48px sans-serif';
    ctx.fillStyle = color;
    ctx.textBaseline = 'middle';
    ctx.fillText(text, 8, 32);
    const tex = new THREE.CanvasTexture(cv);
    const sp = new THREE.Sprite(new THREE.SpriteMaterial({ map: tex, depthTest: false }));
    sp.scale.set(height * cv.width / cv.height * 0.25, height * 0.25, 1);
    sp.position.set(pos[0], pos[1], pos[2]);
    return sp;
  }

  // Skeletons: a cylinder per bone, a sphere per joint (unit size, scaled per frame).
  const cyl = new THREE.CylinderGeometry(1, 1, 1, 10);
  const sph = new THREE.SphereGeometry(1, 12, 8);
  const boneMat = {
    l: new THREE.MeshBasicMaterial({ color: D.colors.left }),
    r: new THREE.MeshBasicMaterial({ color: D.colors.right }),
    c: new THREE.MeshBasicMaterial({ color: D.colors.center }),
  };
  const jointMat = new THREE.MeshLambertMaterial({ color: 0xf0f0f0 });
  const R = D.bone_radius;
  const seqs = D.sequences.map(function (s) {
    const bones = [], joints = [];
    for (let j = 0; j < D.parents.length; ++j) {
      const m = new THREE.Mesh(sph, jointMat);
      m.scale.setScalar(R * 1.6);
      scene.add(m);
      joints.push(m);
      if (D.parents[j] >= 0) {
        const b = new THREE.Mesh(cyl, boneMat[D.side[j]]);
        scene.add(b);
        bones.push({ mesh: b, a: D.parents[j], b: j });
      }
    }
    scene.add(makeLabel(s.label, s.label_at, '#e0e0e0', 0.8 * D.scale));
    return { data: s, bones: bones, joints: joints };
  });
  const Y = new THREE.Vector3(0, 1, 0), va = new THREE.Vector3(), vb = new THREE.Vector3(), dir = new THREE.Vector3();
  function setFrame(i) {
    for (const s of seqs) {
      const P = s.data.poses[Math.min(i, s.data.poses.length - 1)];
      const ok = (j) => P !== null && P[3 * j] !== null;
      for (let j = 0; j < s.joints.length; ++j) {
        s.joints[j].visible = ok(j);
        if (ok(j)) s.joints[j].position.set(P[3 * j], P[3 * j + 1], P[3 * j + 2]);
      }
      for (const b of s.bones) {
        const vis = ok(b.a) && ok(b.b);
        b.mesh.visible = vis;
        if (!vis) continue;
        va.set(P[3 * b.a], P[3 * b.a + 1], P[3 * b.a + 2]);
        vb.set(P[3 * b.b], P[3 * b.b + 1], P[3 * b.b + 2]);
        dir.subVectors(vb, va);
        const len = dir.length();
        if (len < 1e-9) { b.mesh.visible = false; continue; }
        b.mesh.position.addVectors(va, vb).multiplyScalar(0.5);
        b.mesh.quaternion.setFromUnitVectors(Y, dir.divideScalar(len));
        b.mesh.scale.set(R, len, R);
      }
    }
  }

  // Orbit controls: drag rotates, wheel zooms, shift or right drag pans.
  const target = new THREE.Vector3(D.view.target[0], D.view.target[1], D.view.target[2]);
  let az = D.view.azimuth, el = D.view.elevation, dist = D.view.distance;
  function placeCamera() {
    camera.position.set(target.x + dist * Math.cos(el) * Math.cos(az),
                        target.y + dist * Math.cos(el) * Math.sin(az),
                        target.z + dist * Math.sin(el));
    camera.lookAt(target);
  }
  let drag = null;
  const el3d = renderer.domElement;
  el3d.addEventListener('contextmenu', (e) => e.preventDefault());
  el3d.addEventListener('pointerdown', (e) => {
    drag = { x: e.clientX, y: e.clientY, pan: e.shiftKey || e.button === 2 };
    el3d.setPointerCapture(e.pointerId);
  });
  el3d.addEventListener('pointerup', () => { drag = null; });
  el3d.addEventListener('pointermove', (e) => {
    if (!drag) return;
    const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
    drag.x = e.clientX; drag.y = e.clientY;
    if (drag.pan) {
      const right = new THREE.Vector3().setFromMatrixColumn(camera.matrixWorld, 0);
      const up = new THREE.Vector3().setFromMatrixColumn(camera.matrixWorld, 1);
      const k = dist * 0.0015;
      target.addScaledVector(right, -dx * k).addScaledVector(up, dy * k);
    } else {
      az -= dx * 0.008;
      el = Math.max(-1.5, Math.min(1.5, el + dy * 0.008));
    }
  });
  el3d.addEventListener('wheel', (e) => {
    e.preventDefault();
    dist = Math.max(0.2, Math.min(200, dist * Math.exp(e.deltaY * 0.001)));
  }, { passive: false });

  // Playback.
  const slider = document.getElementById('slider');
  const label = document.getElementById('label');
  const play = document.getElementById('play');
  slider.max = String(D.frames - 1);
  let frame = 0, playing = D.autoplay, acc = 0, last = null;
  function setPlaying(p) { playing = p; play.textContent = p ? 'Pause' : 'Play'; }
  setPlaying(playing);
  play.addEventListener('click', () => setPlaying(!playing));
  slider.addEventListener('input', () => { frame = parseInt(slider.value, 10); setPlaying(false); });
  window.addEventListener('keydown', (e) => {
    if (e.code === 'Space') { e.preventDefault(); setPlaying(!playing); }
    if (e.code === 'ArrowRight') { frame = Math.min(D.frames - 1, frame + 1); setPlaying(false); }
    if (e.code === 'ArrowLeft') { frame = Math.max(0, frame - 1); setPlaying(false); }
  });
  window.addEventListener('resize', () => {
    camera.aspect = window.innerWidth / window.innerHeight;
    camera.updateProjectionMatrix();
    renderer.setSize(window.innerWidth, window.innerHeight);
  });
  function draw() {
    setFrame(frame);
    slider.value = String(frame);
    label.textContent = 'frame ' + frame + ' / ' + (D.frames - 1) + '   t = ' + (frame / D.fps).toFixed(2) + ' s';
    placeCamera();
    renderer.render(scene, camera);
  }
  function tick(now) {
    if (last !== null && playing) {
      acc += (now - last) / 1000 * D.fps;
      const n = Math.floor(acc);
      if (n > 0) { frame = (frame + n) % D.frames; acc -= n; }
    }
    last = now;
    draw();
    requestAnimationFrame(tick);
  }
  draw();
  document.body.dataset.state = 'drawn';
  requestAnimationFrame(tick);
})();
)js";

}  // namespace

bool ViewerAvailable() { return VendoredThreeJs()[0] != '\0'; }

std::vector<CameraGlyph> RigGlyphs(const RigFile& rig, const Eigen::Matrix3d& display_from_world, double depth_m) {
  std::vector<CameraGlyph> out;
  for (const Camera& c : rig.cameras) {
    CameraGlyph g;
    g.name = c.name;
    const Eigen::Vector3d center_w = c.CenterInWorld();
    g.center = display_from_world * center_w;
    const double w = c.width > 0 ? c.width : 2 * c.K(0, 2);
    const double h = c.height > 0 ? c.height : 2 * c.K(1, 2);
    const Eigen::Matrix3d Kinv = c.K.inverse();
    std::array<Eigen::Vector3d, 4> corner;
    const double uv[4][2] = {{0, 0}, {w, 0}, {w, h}, {0, h}};
    for (int k = 0; k < 4; ++k) {
      const Eigen::Vector3d ray = Kinv * Eigen::Vector3d(uv[k][0], uv[k][1], 1.0);
      const Eigen::Vector3d p_cam = ray * depth_m;  // z = depth
      const Eigen::Vector3d p_w = c.cam_from_world_R.transpose() * (p_cam - c.cam_from_world_t);
      corner[k] = display_from_world * p_w;
    }
    auto seg = [&](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
      g.lines.push_back({a.x(), a.y(), a.z(), b.x(), b.y(), b.z()});
    };
    for (int k = 0; k < 4; ++k) {
      seg(g.center, corner[k]);
      seg(corner[k], corner[(k + 1) % 4]);
    }
    // A tick on the image's top edge tells up from down.
    const Eigen::Vector3d top_mid = 0.5 * (corner[0] + corner[1]);
    seg(top_mid, top_mid + 0.25 * (top_mid - 0.5 * (corner[2] + corner[3])));
    out.push_back(std::move(g));
  }
  return out;
}

std::string BuildViewerHtml(const ViewerInput& in) {
  TRIPOSE_CHECK(ViewerAvailable(),
                "render --html: three.js was not vendored at build time, so the viewer cannot be written. Run "
                "scripts/vendor_web.sh (needs npm), then rebuild (cmake --build <build dir>)");
  TRIPOSE_CHECK(!in.sequences.empty(), "render --html: no 3D sequence to show (give --pose3d and/or --gt3d)");
  TRIPOSE_CHECK(in.fps > 0, "render --html: fps must be > 0");
  int64_t frames = 0;
  for (const ViewerSequence& s : in.sequences) frames = std::max(frames, s.pose3d.frames);
  TRIPOSE_CHECK(frames > 0, "render --html: the 3D sequences have no frames");

  // Place the sequences side by side along x, each on the floor: floor (1st
  // percentile of its joint heights) at z = 0, mean root at y = 0, and its
  // xy extent (the rig's too for the first) 1 m clear of the previous one.
  struct Placement {
    Eigen::Vector3d shift = Eigen::Vector3d::Zero();
    Eigen::Vector2d lo, hi;  // xy extent of the poses before the shift
  };
  std::vector<Placement> place(in.sequences.size());
  double cursor = 0;
  for (size_t k = 0; k < in.sequences.size(); ++k) {
    const JointArray& a = in.sequences[k].pose3d;
    std::vector<double> z;
    Eigen::Vector2d root_sum(0, 0);
    int64_t root_n = 0;
    Eigen::Vector2d lo(1e9, 1e9), hi(-1e9, -1e9);
    for (int64_t f = 0; f < a.frames; ++f)
      for (int j = 0; j < kNumJoints; ++j) {
        const float* p = a.at(f, j);
        if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2])) continue;
        z.push_back(p[2]);
        lo = lo.cwiseMin(Eigen::Vector2d(p[0], p[1]));
        hi = hi.cwiseMax(Eigen::Vector2d(p[0], p[1]));
        if (j == kHip) {
          root_sum += Eigen::Vector2d(p[0], p[1]);
          ++root_n;
        }
      }
    if (z.empty()) lo = hi = Eigen::Vector2d(0, 0);
    const Eigen::Vector2d root = root_n ? Eigen::Vector2d(root_sum / double(root_n)) : Eigen::Vector2d(0.5 * (lo + hi));
    place[k].lo = lo;
    place[k].hi = hi;
    Eigen::Vector2d all_lo = lo, all_hi = hi;
    if (k == 0)
      for (const CameraGlyph& c : in.cameras)
        for (const auto& l : c.lines)
          for (int e = 0; e < 2; ++e) {
            all_lo = all_lo.cwiseMin(Eigen::Vector2d(l[3 * e], l[3 * e + 1]));
            all_hi = all_hi.cwiseMax(Eigen::Vector2d(l[3 * e], l[3 * e + 1]));
          }
    // x: left edge of this sequence's extent at the cursor (the first stays at its root).
    const double x_shift = k == 0 ? -root.x() : cursor - all_lo.x();
    place[k].shift = Eigen::Vector3d(x_shift, -root.y(), -(z.empty() ? 0.0 : Quantile(z, 0.01)));
    cursor = all_hi.x() + x_shift + 1.0;
  }

  Json d;
  d["title"] = in.title;
  d["fps"] = in.fps;
  d["frames"] = frames;
  d["autoplay"] = in.autoplay;
  d["joints"] = Json::array();
  d["parents"] = Json::array();
  d["side"] = Json::array();
  for (int j = 0; j < kNumJoints; ++j) {
    d["joints"].push_back(H36mJointNames()[j]);
    d["parents"].push_back(H36mParents()[j]);
    d["side"].push_back(SideOf(j));
  }
  d["colors"] = {{"left", HexColour(kRenderLeftBgr)},
                 {"right", HexColour(kRenderRightBgr)},
                 {"center", HexColour(kRenderCenterBgr)},
                 {"background", HexColour(kRenderBackgroundBgr)},
                 {"grid", "#555555"},
                 {"camera", "#c080d0"}};
  Eigen::Vector3d lo(1e9, 1e9, 0), hi(-1e9, -1e9, 1.0);
  auto grow = [&](const Eigen::Vector3d& p) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  };
  d["sequences"] = Json::array();
  for (size_t k = 0; k < in.sequences.size(); ++k) {
    const JointArray& a = in.sequences[k].pose3d;
    const Eigen::Vector3d& s = place[k].shift;
    Json poses = Json::array();
    for (int64_t f = 0; f < a.frames; ++f) {
      Json fr = Json::array();
      for (int j = 0; j < kNumJoints; ++j) {
        const float* p = a.at(f, j);
        if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2])) {
          fr.push_back(nullptr);
          fr.push_back(nullptr);
          fr.push_back(nullptr);
          continue;
        }
        const Eigen::Vector3d q = Eigen::Vector3d(p[0], p[1], p[2]) + s;
        grow(q);
        fr.push_back(Round4(q.x()));
        fr.push_back(Round4(q.y()));
        fr.push_back(Round4(q.z()));
      }
      poses.push_back(std::move(fr));
    }
    const Eigen::Vector2d mid = 0.5 * (place[k].lo + place[k].hi);
    Json seq;
    seq["label"] = in.sequences[k].label;
    seq["label_at"] = {Round4(mid.x() + s.x()), Round4(mid.y() + s.y()), 2.1};
    seq["poses"] = std::move(poses);
    d["sequences"].push_back(std::move(seq));
  }
  d["cameras"] = Json::array();
  for (const CameraGlyph& c : in.cameras) {
    const Eigen::Vector3d& s = place[0].shift;
    Json lines = Json::array();
    for (const auto& l : c.lines) {
      lines.push_back({Round4(l[0] + s.x()), Round4(l[1] + s.y()), Round4(l[2] + s.z()), Round4(l[3] + s.x()),
                       Round4(l[4] + s.y()), Round4(l[5] + s.z())});
      grow(Eigen::Vector3d(l[0], l[1], l[2]) + s);
    }
    const Eigen::Vector3d ctr = c.center + s;
    d["cameras"].push_back(
        {{"name", c.name}, {"center", {Round4(ctr.x()), Round4(ctr.y()), Round4(ctr.z() + 0.1)}}, {"lines", lines}});
  }
  if (lo.x() > hi.x()) lo = hi = Eigen::Vector3d(0, 0, 1);
  const double extent = std::max(1.0, (hi - lo).head<2>().maxCoeff());
  const double step = NiceStep(extent + 1.0);
  Eigen::Vector2d glo(std::floor((lo.x() - 0.5) / step) * step, std::floor((lo.y() - 0.5) / step) * step);
  Eigen::Vector2d ghi(std::ceil((hi.x() + 0.5) / step) * step, std::ceil((hi.y() + 0.5) / step) * step);
  d["grid"] = {{"min", {glo.x(), glo.y()}}, {"max", {ghi.x(), ghi.y()}}, {"step", step}};
  const Eigen::Vector3d target = 0.5 * (lo + hi);
  const double radius = std::max(1.0, 0.5 * (hi - lo).norm());
  d["view"] = {{"target", {Round4(target.x()), Round4(target.y()), Round4(target.z())}},
               {"azimuth", in.azimuth_deg * M_PI / 180},
               {"elevation", in.elevation_deg * M_PI / 180},
               {"distance", radius / std::sin(22.5 * M_PI / 180) * 1.05}};
  d["scale"] = std::max(1.0, radius / 2.0);
  d["bone_radius"] = 0.018 * std::max(1.0, radius / 3.0);

  std::string html;
  html.reserve(std::strlen(VendoredThreeJs()) + 64 * 1024 + frames * 2000);
  html += "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>";
  html += HtmlEscape(in.title);
  html += "</title>\n<meta name=\"generator\" content=\"tripose render --html; three.js ";
  html += HtmlEscape(VendoredThreeJsVersion());
  html +=
      " inlined\">\n<style>\n"
      "html,body{margin:0;height:100%;overflow:hidden;background:" +
      HexColour(kRenderBackgroundBgr) +
      ";color:#ddd;font:13px sans-serif}\n"
      "canvas{display:block}\n"
      "#title{position:absolute;left:10px;top:8px;pointer-events:none}\n"
      "#ui{position:absolute;left:0;right:0;bottom:0;display:flex;gap:10px;align-items:center;"
      "padding:6px 10px;background:rgba(0,0,0,0.45)}\n"
      "#slider{flex:1}\n"
      "</style>\n</head>\n<body>\n<div id=\"title\">";
  html += HtmlEscape(in.title);
  html +=
      "</div>\n<div id=\"ui\"><button id=\"play\">Pause</button><input id=\"slider\" type=\"range\" min=\"0\" "
      "value=\"0\" step=\"1\"><span id=\"label\"></span></div>\n";
  html += "<script id=\"tripose-data\" type=\"application/json\">";
  html += ScriptSafe(d.dump());
  html += "</script>\n<script>\n";
  html += VendoredThreeJs();
  html += "\n</script>\n<script>";
  html += kViewerJs;
  html += "</script>\n</body>\n</html>\n";
  return html;
}

}  // namespace tripose
