#include "tripose/pipeline/demo.h"

#include <chrono>
#include <filesystem>
#include <cstdio>
#include <iomanip>
#include <iostream>
#include <sstream>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/output_folder.h"
#include "tripose/geometry/rotation.h"
#include "tripose/io/capture.h"
#include "tripose/pipeline/calibrate.h"
#include "tripose/pipeline/eval.h"
#include "tripose/pipeline/export.h"
#include "tripose/pipeline/render.h"
#include "tripose/pipeline/triangulate.h"
#include "tripose/synth/procedural_motion.h"
#include "tripose/synth/rig.h"
#include "tripose/synth/synthesize.h"
#ifdef TRIPOSE_HAVE_TORCH
#include "tripose/pipeline/infer.h"
#include "tripose/pipeline/train.h"
#endif

namespace tripose {

void DemoOptions::Check() const {
  TRIPOSE_CHECK(!out_dir.empty(), "demo: --out must not be empty");
  TRIPOSE_CHECK(threads >= 1 && threads <= 256, "demo: --threads must be in [1, 256], got " << threads);
  TRIPOSE_CHECK(noise_px >= 0 && noise_px < 100, "demo: --noise-px must be in [0, 100)");
  TRIPOSE_CHECK(outliers >= 0 && outliers <= 0.5, "demo: --outliers must be in [0, 0.5]");
  TRIPOSE_CHECK(hidden >= 8, "demo: --hidden must be >= 8");
  TRIPOSE_CHECK(epochs >= 1 && steps_per_epoch >= 1, "demo: --epochs and --steps must be >= 1");
  TRIPOSE_CHECK(take_seconds >= 1, "demo: --take-seconds must be >= 1");
  TRIPOSE_CHECK(train_minutes > 0 && train_minutes <= 24 * 60,
                "demo: --train-minutes must be in (0, 1440], got " << train_minutes);
}

namespace {

using Clock = std::chrono::steady_clock;

double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

void Step(int n, const std::string& what) { std::cout << "\n[" << n << "/6] " << what << std::endl; }

}  // namespace

Json RunDemoImpl(const DemoOptions& in) {
  DemoOptions o = in;
  if (o.quick) {
    o.hidden = std::min<int64_t>(o.hidden, 32);
    o.epochs = 1;
    o.steps_per_epoch = std::min<int64_t>(o.steps_per_epoch, 30);
    o.take_seconds = std::min(o.take_seconds, 4.0);
    o.train_minutes = std::min(o.train_minutes, 1.0);
  }
  o.Check();
  const auto t_all = Clock::now();
  FolderLock lock(o.out_dir, "demo");  // one demo per output folder at a time
  MakeDirs(o.out_dir);
  Json summary;
  summary["options"] = {{"quick", o.quick},
                        {"threads", o.threads},
                        {"seed", o.seed},
                        {"noise_px", o.noise_px},
                        {"outliers", o.outliers},
                        {"hidden", o.hidden},
                        {"epochs", o.epochs},
                        {"steps_per_epoch", o.steps_per_epoch},
                        {"train_minutes", o.train_minutes}};

  // 1. synth ------------------------------------------------------------------
  Step(1, "synth: built-in procedural motion on a virtual 4-camera ring");
  auto t = Clock::now();
  RingRigOptions ring;
  ring.num_cameras = 4;
  const std::vector<Camera> rig = MakeRingRig(ring);
  const std::vector<std::string> train_actions = {"walk", "jog", "jump", "turn", "squat", "wave"};
  std::vector<SynthSequence> seqs;
  SynthesizeOptions so;
  so.fps = 50;
  so.noise_px = o.noise_px;
  so.outlier_fraction = o.outliers;
  so.dropout_fraction = 0.02;
  so.seed = o.seed;
  std::vector<std::string> train_names;
  int index = 0;
  for (const std::string& action : train_actions) {
    ProceduralMotionOptions mo;
    mo.action = action;
    mo.duration_s = o.take_seconds;
    mo.fps = 50;
    mo.seed = o.seed * 101 + index;
    MotionClip clip = MakeProceduralMotion(mo);
    clip.name = action;
    seqs.push_back(SynthesizeSequence(clip, rig, so, index++));
    train_names.push_back(action);
  }
  {
    ProceduralMotionOptions mo;
    mo.action = "mixed";
    mo.duration_s = std::max(4.0, o.take_seconds / 2);
    mo.fps = 50;
    mo.seed = o.seed * 101 + 77;
    MotionClip clip = MakeProceduralMotion(mo);
    clip.name = "heldout_mixed";
    seqs.push_back(SynthesizeSequence(clip, rig, so, index++));
  }
  const std::string heldout = seqs.back().name;
  const std::string capture_dir = JoinPath(o.out_dir, "capture");
  {
    StagedFolder staged(capture_dir, "demo", "capture.json");
    WriteSyntheticCapture(staged.path(), rig, seqs);
    staged.Commit();
  }
  int64_t frames = 0;
  SynthStats stats;
  for (const auto& s : seqs) {
    frames += s.poses3d_world.frames;
    stats.Add(s.stats);
  }
  std::cout << "  " << seqs.size() << " takes (" << frames << " frames at 50 fps) x " << rig.size() << " cameras -> "
            << capture_dir << "\n  " << stats.BriefReport() << "\n  (" << std::fixed << std::setprecision(1) << Since(t)
            << " s)" << std::endl;
  summary["synth"] = {{"capture", capture_dir}, {"takes", seqs.size()},   {"frames", frames},
                      {"cameras", rig.size()},  {"noise_px", o.noise_px}, {"outliers", o.outliers}};

  // 2. calibrate --------------------------------------------------------------
  Step(2, "calibrate: self-calibration from the 2D keypoints alone");
  t = Clock::now();
  CalibrateOptions co;
  co.capture_dir = capture_dir;
  co.out_path = JoinPath(o.out_dir, "cameras.json");
  co.calib.threads = o.threads;
  co.progress = false;
  CalibrateResult cr = RunCalibrateImpl(co);
  std::vector<double> rot_err = RelativeRotationErrorsDeg(cr.rig.cameras, rig);
  std::sort(rot_err.begin(), rot_err.end());
  const double rot_med = 0.5 * (rot_err[(rot_err.size() - 1) / 2] + rot_err[rot_err.size() / 2]);
  std::cout << std::setprecision(3) << "  relative rotation error over " << rot_err.size() << " pairs: median "
            << rot_med << " deg, max " << rot_err.back() << " deg\n  reprojection: median " << cr.calib.reproj_median_px
            << " px, p90 " << cr.calib.reproj_p90_px << " px\n  scale: " << cr.rig.scale_source << "\n  -> "
            << co.out_path << std::setprecision(1) << " (" << Since(t) << " s)" << std::endl;
  summary["calibrate"] = {{"cameras", co.out_path},
                          {"rotation_error_median_deg", rot_med},
                          {"rotation_error_max_deg", rot_err.back()},
                          {"reproj_median_px", cr.calib.reproj_median_px},
                          {"reproj_p90_px", cr.calib.reproj_p90_px},
                          {"seconds", Since(t)}};

  // 3. triangulate ------------------------------------------------------------
  Step(3, "triangulate: 3D pose of every frame with the self-calibrated rig");
  t = Clock::now();
  TriangulateOptions to;
  to.capture_dir = capture_dir;
  to.cameras_path = co.out_path;
  to.out_dir = JoinPath(o.out_dir, "triangulation");
  to.calib.threads = o.threads;
  to.progress = false;
  RunTriangulateImpl(to);
  EvalOptions eo;
  eo.pred = to.out_dir;
  eo.gt = capture_dir;
  eo.json_out = JoinPath(o.out_dir, "eval_triangulation.json");
  EvalResult er = RunEvalImpl(eo);
  std::cout << er.Table() << "  -> " << to.out_dir << " (" << Since(t) << " s)" << std::endl;
  summary["triangulate"] = {{"dir", to.out_dir},
                            {"p_mpjpe_mm", er.overall.p_mpjpe_mm},
                            {"n_mpjpe_mm", er.overall.n_mpjpe_mm},
                            {"mpjpe_mm", er.overall.mpjpe_mm},
                            {"coverage", er.coverage},
                            {"seconds", Since(t)}};
  {
    // What the triangulation looks like, and files other tools read: a PNG
    // still of the held-out take's 3D skeleton with the rig and the truth,
    // the HTML viewer, and TRC / C3D exports (world = camera 0: -y up).
    const std::string views = JoinPath(o.out_dir, "views");
    MakeDirs(views);
    const std::string pose3d = JoinPath(JoinPath(to.out_dir, heldout), "pose3d_world.npy");
    const JointArray tri = ReadJointArray(pose3d, 3);
    RenderOptions ro;
    ro.pose3d = pose3d;
    ro.pose3d_label = "triangulated";
    ro.up = UpAxis::kNegY;  // the self-calibrated world is camera 0's frame
    ro.cameras = co.out_path;
    ro.stills_dir = views;
    ro.still_frames = {tri.frames / 2};
    ro.html = JoinPath(views, heldout + ".html");
    ro.html_title = "TriPose demo: " + heldout;
    ro.fps = 50;
    ro.progress = false;
    const RenderResult rr = RunRenderImpl(ro);
    ExportOptions xo;
    xo.poses = pose3d;
    xo.capture = capture_dir;
    xo.up = UpAxis::kNegY;
    xo.outs = {JoinPath(views, heldout + ".trc"), JoinPath(views, heldout + ".c3d")};
    RunExportImpl(xo);
    std::cout << "  views of " << heldout << ":";
    for (const std::string& p : rr.still_paths) std::cout << " " << p;
    std::cout << " " << rr.html_path;
    for (const std::string& p : xo.outs) std::cout << " " << p;
    std::cout << std::endl;
    summary["views"] = {{"stills", rr.still_paths}, {"html", rr.html_path}, {"exports", xo.outs}};
  }

#ifdef TRIPOSE_HAVE_TORCH
  if (o.train) {
    // 4. train ----------------------------------------------------------------
    Step(4, "train: a small GRUA lifter in mv mode (L_T + L_R; no 3D labels)");
    t = Clock::now();
    TrainCommandOptions tr;
    tr.capture = capture_dir;
    tr.triangulation = to.out_dir;
    tr.cameras = co.out_path;
    tr.train_seqs = train_names;
    tr.val_seqs = {heldout};
    tr.train.mode = TrainMode::kMv;
    tr.train.model.kind = LifterKind::kGru;
    tr.train.model.window = 27;
    tr.train.model.hidden = o.hidden;
    tr.train.epochs = o.epochs;
    tr.train.batch = 128;
    tr.train.max_steps_per_epoch = o.steps_per_epoch;
    tr.train.seed = o.seed;
    tr.train.threads = o.threads;
    tr.train.out_dir = JoinPath(o.out_dir, "model");
    // A re-run of the demo trains afresh: the previous demo's model folder
    // (inside the demo's own locked output folder) is replaced.
    {
      std::error_code ec;
      std::filesystem::remove_all(tr.train.out_dir, ec);
      TRIPOSE_CHECK(!ec, tr.train.out_dir << ": cannot remove the previous demo's model (" << ec.message() << ")");
    }
    // The time budget, checked after every step: once it is spent the
    // trainer is asked to stop (it writes a checkpoint and returns with
    // interrupted = true). At least one step is always taken.
    TrainResult res;
    {
      const auto budget = std::chrono::duration<double>(o.train_minutes * 60.0);
      const auto train_start = std::chrono::steady_clock::now();
      bool fired = false;
      tr.hooks.on_step = [&](int64_t, double) {
        if (fired || std::chrono::steady_clock::now() - train_start < budget) return TrainCallbackReturn::kContinue;
        fired = true;
        return TrainCallbackReturn::kStop;
      };
      res = RunTrainImpl(tr);
      if (fired && res.interrupted)
        std::cout << "  the training budget (" << std::defaultfloat << std::setprecision(3) << o.train_minutes
                  << " min) was spent: stopped after " << res.global_step << " step(s) (--train-minutes sets it)"
                  << std::endl;
    }
    std::cout << "  " << res.BriefReport() << "\n  -> " << tr.train.out_dir << " (" << Since(t) << " s)" << std::endl;
    summary["train"] = {{"model_dir", tr.train.out_dir},
                        {"mode", "mv"},
                        {"hidden", o.hidden},
                        {"epochs", res.epochs_completed},
                        {"steps", res.global_step},
                        {"best_val_mpjpe_mm", res.best_val_mpjpe_mm},
                        {"stopped_by_time_budget", res.interrupted},
                        {"train_minutes", o.train_minutes},
                        {"seconds", Since(t)}};

    // 5. infer ----------------------------------------------------------------
    Step(5, "infer: lift the held-out take from one camera's 2D alone");
    t = Clock::now();
    InferOptions io;
    io.model_dir = tr.train.out_dir;
    io.checkpoint = "last";  // never a checkpoint picked on the held-out take
    io.capture = capture_dir;
    io.camera = rig[0].name;
    io.seqs = {heldout};
    io.out_dir = JoinPath(o.out_dir, "pred");
    io.threads = o.threads;
    io.progress = false;
    InferResult ir = RunInferImpl(io);
    std::cout << "  " << ir.BriefReport() << "\n  -> " << io.out_dir << " (" << Since(t) << " s)" << std::endl;

    // 6. eval -----------------------------------------------------------------
    Step(6, "eval: the lifter on the held-out take against the ground truth");
    EvalOptions le;
    le.pred = io.out_dir;
    le.gt = capture_dir;
    le.json_out = JoinPath(o.out_dir, "eval_lifter.json");
    EvalResult lr = RunEvalImpl(le);
    std::cout << lr.Table();
    summary["lifter"] = {{"sequence", heldout},
                         {"camera", io.camera},
                         {"mpjpe_mm", lr.overall.mpjpe_mm},
                         {"n_mpjpe_mm", lr.overall.n_mpjpe_mm},
                         {"p_mpjpe_mm", lr.overall.p_mpjpe_mm},
                         {"infer_frames_per_s", ir.frames_per_s}};
  }
#else
  std::cout << "\n[4-6/6] skipped: this build has no LibTorch (TRIPOSE_WITH_TORCH=OFF)" << std::endl;
#endif
  summary["seconds"] = Since(t_all);
  const std::string summary_path = JoinPath(o.out_dir, "demo_summary.json");
  WriteJsonFile(summary_path, summary);
  std::cout << "\nDone in " << std::setprecision(0) << Since(t_all) << " s. Outputs in " << o.out_dir
            << "/: capture/, cameras.json, triangulation/, views/ (PNG still, HTML viewer, TRC, C3D), model/, pred/, "
               "eval_*.json, demo_summary.json"
            << std::endl;
  return summary;
}

}  // namespace tripose
