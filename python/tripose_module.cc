// The Python module `tripose`: the C++ API on numpy arrays.
//
//   import tripose
//   cams = [{"name": "c0", "width": 1920, "height": 1080, "K": K0}, ...]
//   rig = tripose.calibrate([kp_c0, kp_c1, ...], cams)   # kp: (F,17,3) x, y px, confidence
//   tri = tripose.triangulate([kp_c0, kp_c1, ...], rig["cameras"])
//   tri["pose3d_world"]                                   # (F,17,3) metres, NaN where missing
//   tripose.score(pred, gt)                               # MPJPE, N-MPJPE, P-MPJPE in mm
//   lifter = tripose.load_lifter("model_dir"); lifter.lift(kp_c0, 1920, 1080)
//
// docs/api.md has the whole list.
#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstring>

#include "tripose/calib/rig_triangulation.h"
#include "tripose/calib/self_calibration.h"
#include "tripose/calib/synthetic_scene.h"
#include "tripose/core/error.h"
#include "tripose/core/json.h"
#include "tripose/geometry/metrics.h"
#ifdef TRIPOSE_HAVE_TORCH
#include "tripose/learn/trainer.h"
#endif

namespace py = pybind11;
using namespace tripose;

namespace {

using FloatArray = py::array_t<float, py::array::c_style | py::array::forcecast>;
using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

JointArray ToJointArray(const py::handle& h, const std::string& what) {
  const FloatArray a = FloatArray::ensure(h);
  TRIPOSE_CHECK(a, what << ": expected a numeric array of shape (F,17,3)");
  TRIPOSE_CHECK(a.ndim() == 3 && a.shape(1) == kNumJoints && a.shape(2) == 3 && a.shape(0) >= 1,
                what << ": expected shape (F,17,3), got ndim " << a.ndim());
  JointArray j(a.shape(0), kNumJoints, 3);
  std::memcpy(j.data.data(), a.data(), j.data.size() * sizeof(float));
  return j;
}

py::array_t<float> ToNumpy(const JointArray& a) {
  py::array_t<float> out({a.frames, static_cast<int64_t>(a.joints), static_cast<int64_t>(a.channels)});
  std::memcpy(out.mutable_data(), a.data.data(), a.data.size() * sizeof(float));
  return out;
}

Eigen::Matrix3d Mat3(const py::handle& h, const std::string& what) {
  const DoubleArray a = DoubleArray::ensure(h);
  TRIPOSE_CHECK(a && a.ndim() == 2 && a.shape(0) == 3 && a.shape(1) == 3, what << ": expected a 3x3 matrix");
  Eigen::Matrix3d m;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m(r, c) = a.at(r, c);
  return m;
}

py::array_t<double> FromMat3(const Eigen::Matrix3d& m) {
  py::array_t<double> out({3, 3});
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out.mutable_at(r, c) = m(r, c);
  return out;
}

// A camera from a dict: name, width, height, K (3x3), optional dist (up to
// 5: k1 k2 p1 p2 k3), optional R (3x3, cam_from_world) and t (3, metres).
Camera ToCamera(const py::dict& d, size_t index) {
  const std::string w = "cameras[" + std::to_string(index) + "]";
  for (const char* k : {"width", "height", "K"}) TRIPOSE_CHECK(d.contains(k), w << ": needs '" << k << "'");
  Camera c;
  c.name = d.contains("name") ? py::str(d["name"]).cast<std::string>() : "cam" + std::to_string(index);
  c.width = d["width"].cast<int>();
  c.height = d["height"].cast<int>();
  TRIPOSE_CHECK(c.width > 0 && c.height > 0, w << ": width and height must be positive");
  c.K = Mat3(d["K"], w + " K");
  if (d.contains("dist")) {
    const std::vector<double> dist = d["dist"].cast<std::vector<double>>();
    TRIPOSE_CHECK(dist.size() <= 5, w << ": dist has at most 5 entries");
    for (size_t i = 0; i < dist.size(); ++i) c.dist[i] = dist[i];
  }
  if (d.contains("time_offset_frames")) c.time_offset_frames = d["time_offset_frames"].cast<double>();
  if (d.contains("R")) c.cam_from_world_R = Mat3(d["R"], w + " R");
  if (d.contains("t")) {
    const std::vector<double> t = d["t"].cast<std::vector<double>>();
    TRIPOSE_CHECK(t.size() == 3, w << ": t must have 3 entries");
    c.cam_from_world_t = Eigen::Vector3d(t[0], t[1], t[2]);
  }
  return c;
}

py::dict FromCamera(const Camera& c) {
  py::dict d;
  d["name"] = c.name;
  d["width"] = c.width;
  d["height"] = c.height;
  d["K"] = FromMat3(c.K);
  d["dist"] = std::vector<double>(c.dist.begin(), c.dist.end());
  d["R"] = FromMat3(c.cam_from_world_R);
  d["t"] = std::vector<double>{c.cam_from_world_t.x(), c.cam_from_world_t.y(), c.cam_from_world_t.z()};
  d["time_offset_frames"] = c.time_offset_frames;
  return d;
}

std::vector<Camera> ToCameras(const py::list& cameras) {
  std::vector<Camera> out;
  for (size_t i = 0; i < cameras.size(); ++i) out.push_back(ToCamera(cameras[i].cast<py::dict>(), i));
  return out;
}

// keypoints: one array per camera (one sequence), or a list of sequences,
// each a list of one array per camera.
std::vector<MultiViewSequence> ToSequences(const py::list& keypoints, size_t num_cameras) {
  TRIPOSE_CHECK(!keypoints.empty(), "keypoints: empty");
  std::vector<py::list> seqs;
  if (py::isinstance<py::list>(keypoints[0]) || py::isinstance<py::tuple>(keypoints[0])) {
    for (const py::handle& s : keypoints) seqs.push_back(py::reinterpret_borrow<py::object>(s).cast<py::list>());
  } else {
    seqs.push_back(keypoints);
  }
  std::vector<MultiViewSequence> out;
  for (size_t s = 0; s < seqs.size(); ++s) {
    TRIPOSE_CHECK(seqs[s].size() == num_cameras, "keypoints: sequence " << s << " has " << seqs[s].size()
                                                                        << " arrays for " << num_cameras << " cameras");
    MultiViewSequence m;
    m.name = "seq" + std::to_string(s);
    for (size_t c = 0; c < num_cameras; ++c)
      m.kp2d_px.push_back(ToJointArray(seqs[s][c], "keypoints[" + std::to_string(s) + "][" + std::to_string(c) + "]"));
    out.push_back(std::move(m));
  }
  return out;
}

py::object JsonToPython(const Json& j) { return py::module_::import("json").attr("loads")(j.dump()); }

py::dict Calibrate(const py::list& keypoints, const py::list& cameras, const std::string& method, int threads,
                   bool refine_focal, const std::string& sync, double fps) {
  const std::vector<Camera> intrinsics = ToCameras(cameras);
  const std::vector<MultiViewSequence> seqs = ToSequences(keypoints, intrinsics.size());
  SelfCalibrationOptions o;
  o.method = ParseCalibrationMethod(method, "calibrate(method=...)");
  o.threads = threads;
  o.ba.refine_focal = refine_focal;
  o.sync_mode = ParseSyncMode(sync, "calibrate(sync=...)");
  o.sync.fps = fps;
  SelfCalibrationResult r;
  {
    py::gil_scoped_release release;
    r = SelfCalibrate(intrinsics, seqs, o);
  }
  py::dict out;
  py::list cams;
  for (const Camera& c : r.cameras) cams.append(FromCamera(c));
  out["cameras"] = cams;
  out["reprojection_median_px"] = r.reproj_median_px;
  out["reprojection_p90_px"] = r.reproj_p90_px;
  out["scale_source"] = r.scale_source;
  py::list warnings;
  for (const std::string& w : r.warnings) warnings.append(w);
  out["warnings"] = warnings;
  out["report"] = r.BriefReport();
  out["summary"] = JsonToPython(r.Summary());
  return out;
}

py::dict Triangulate(const py::list& keypoints, const py::list& cameras, double min_confidence, int threads) {
  const std::vector<Camera> rig = ToCameras(cameras);
  const std::vector<MultiViewSequence> seqs = ToSequences(keypoints, rig.size());
  TRIPOSE_CHECK(seqs.size() == 1, "triangulate: give one sequence (one array per camera)");
  RigTriangulationOptions o;
  o.min_confidence = min_confidence;
  o.threads = threads;
  RigTriangulation t;
  {
    py::gil_scoped_release release;
    t = TriangulateSequence(rig, OnRigTimeline(rig, seqs)[0], o);
  }
  const int64_t F = t.pose3d_world.frames;
  py::array_t<float> quality({F, static_cast<int64_t>(kNumJoints)});
  std::memcpy(quality.mutable_data(), t.quality_px.data(), t.quality_px.size() * sizeof(float));
  py::array_t<uint8_t> views({F, static_cast<int64_t>(kNumJoints)});
  std::memcpy(views.mutable_data(), t.views_used.data(), t.views_used.size());
  py::dict out;
  out["pose3d_world"] = ToNumpy(t.pose3d_world);
  out["quality_px"] = quality;
  out["views_used"] = views;
  out["coverage"] = t.stats.coverage;
  out["stats"] = JsonToPython(t.stats.ToJson());
  return out;
}

py::dict Score(const py::handle& pred, const py::handle& gt) {
  const PoseErrorSummary s = ScorePoses(ToJointArray(pred, "pred"), ToJointArray(gt, "gt"));
  py::dict d;
  d["mpjpe_mm"] = s.mpjpe_mm;
  d["n_mpjpe_mm"] = s.n_mpjpe_mm;
  d["p_mpjpe_mm"] = s.p_mpjpe_mm;
  d["frames"] = s.frames;
  d["frames_skipped"] = s.frames_skipped;
  return d;
}

}  // namespace

PYBIND11_MODULE(tripose, m) {
  m.doc() = "TriPose: self-calibration, triangulation and lifting of human poses from 2D keypoints";
  m.attr("__version__") = "0.1.0";
  m.attr("joints") = kNumJoints;
  py::register_exception<Error>(m, "Error", PyExc_ValueError);

  m.def("calibrate", &Calibrate, py::arg("keypoints"), py::arg("cameras"), py::arg("method") = "default",
        py::arg("threads") = 1, py::arg("refine_focal") = false, py::arg("sync") = "auto", py::arg("fps") = 50.0,
        "Self-calibrates a rig from 2D keypoints alone.\n\n"
        "keypoints: one (F,17,3) float array per camera (x px, y px, confidence; NaN/0 where missing), or a list\n"
        "of such lists (several sequences). cameras: one dict per camera with width, height, K (3x3) and\n"
        "optionally name and dist (k1 k2 p1 p2 k3). Returns a dict: cameras (each with R, t: cam_from_world,\n"
        "metres; world = camera 0; time_offset_frames), reprojection_median_px, scale_source, report, summary.\n"
        "sync: 'auto' estimates the cameras' time offsets (fps: the keypoints' frame rate), 'none' assumes sync.");
  m.def("triangulate", &Triangulate, py::arg("keypoints"), py::arg("cameras"), py::arg("min_confidence") = 0.05,
        py::arg("threads") = 1,
        "Triangulates one sequence with a calibrated rig (cameras with R and t, as calibrate returns them).\n"
        "Returns a dict: pose3d_world (F,17,3) metres (NaN where missing), quality_px (F,17), views_used (F,17),\n"
        "coverage, stats.");
  m.def("score", &Score, py::arg("pred"), py::arg("gt"),
        "MPJPE, N-MPJPE and P-MPJPE in mm of two (F,17,3) arrays in metres (root-relative inside; frames with\n"
        "a non-finite joint are skipped and counted).");
  m.def(
      "mpjpe",
      [](const py::handle& p, const py::handle& g) {
        return ScorePoses(ToJointArray(p, "pred"), ToJointArray(g, "gt")).mpjpe_mm;
      },
      py::arg("pred"), py::arg("gt"), "mean per-joint position error, mm (root-relative)");
  m.def(
      "n_mpjpe",
      [](const py::handle& p, const py::handle& g) {
        return ScorePoses(ToJointArray(p, "pred"), ToJointArray(g, "gt")).n_mpjpe_mm;
      },
      py::arg("pred"), py::arg("gt"), "MPJPE after the optimal scale, mm");
  m.def(
      "p_mpjpe",
      [](const py::handle& p, const py::handle& g) {
        return ScorePoses(ToJointArray(p, "pred"), ToJointArray(g, "gt")).p_mpjpe_mm;
      },
      py::arg("pred"), py::arg("gt"), "MPJPE after Procrustes alignment, mm");
  m.def(
      "synthetic_scene",
      [](int64_t frames, double noise_px, int num_cameras, uint64_t seed) {
        SyntheticSceneOptions so;
        so.frames = frames;
        so.noise_px = noise_px;
        so.num_cameras = num_cameras;
        so.seed = seed;
        const SyntheticScene s = MakeSyntheticScene(so);
        py::dict d;
        py::list cams, kp;
        for (const Camera& c : s.cameras) cams.append(FromCamera(c));
        for (const JointArray& a : s.sequence.kp2d_px) kp.append(ToNumpy(a));
        d["cameras"] = cams;
        d["keypoints"] = kp;
        d["pose3d_world"] = ToNumpy(s.pose3d_world);
        return d;
      },
      py::arg("frames") = 200, py::arg("noise_px") = 0.0, py::arg("num_cameras") = 4, py::arg("seed") = 1,
      "The calibration layer's synthetic scene: true cameras, their 2D keypoints and the 3D poses (metres,\n"
      "world Z up), for trying the API.");
#ifdef TRIPOSE_HAVE_TORCH
  py::class_<LoadedLifter>(m, "Lifter")
      .def_property_readonly("window", [](const LoadedLifter& l) { return l.model->window(); })
      .def_property_readonly("checkpoint", [](const LoadedLifter& l) { return l.checkpoint.path; })
      .def(
          "lift",
          [](const LoadedLifter& l, const py::handle& kp, int width, int height, int64_t batch,
             const std::string& device, bool flip_test) {
            const JointArray k = ToJointArray(kp, "keypoints");
            LiftOptions o;
            o.batch = batch;
            o.device = device;
            o.flip_test = flip_test;
            LiftResult r;
            {
              py::gil_scoped_release release;
              r = LiftSequence(l, k, width, height, o);
            }
            return ToNumpy(r.pose3d_cam);
          },
          py::arg("keypoints"), py::arg("width"), py::arg("height"), py::arg("batch") = 256, py::arg("device") = "cpu",
          py::arg("flip_test") = true,
          "Lifts one camera's (F,17,3) pixel keypoints of a width x height image to (F,17,3) root-relative 3D\n"
          "poses in that camera's frame, metres (NaN for frames without 2D). flip_test: also lift every window\n"
          "mirrored and average (test-time flip, as `tripose infer` does by default).");
  m.def("load_lifter", &LoadLifter, py::arg("model_dir"), py::arg("checkpoint") = "best",
        "Loads a lifter trained by `tripose train` (MODEL_DIR; checkpoint best, last or a path).");
#endif
}
