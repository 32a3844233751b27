#include "tripose/calib/self_calibration.h"

#include <cmath>
#include <cstdio>
#include <limits>

#include <gtest/gtest.h>

#include "tripose/calib/rig_triangulation.h"
#include "tripose/calib/synthetic_scene.h"
#include "tripose/core/error.h"
#include "tripose/geometry/metrics.h"
#include "tripose/geometry/rotation.h"

namespace tripose {
namespace {

// Relative rotations R_b R_a^T against the truth (gauge-free), degrees.
std::vector<double> PairRotationErrors(const std::vector<Camera>& est, const std::vector<Camera>& truth) {
  std::vector<double> out;
  for (size_t a = 0; a < est.size(); ++a)
    for (size_t b = a + 1; b < est.size(); ++b)
      out.push_back(RotationErrorDeg(est[b].cam_from_world_R * est[a].cam_from_world_R.transpose(),
                                     truth[b].cam_from_world_R * truth[a].cam_from_world_R.transpose()));
  return out;
}

double Max(const std::vector<double>& v) {
  double m = 0;
  for (double x : v) m = std::max(m, x);
  return m;
}
double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// Mean P-MPJPE (mm) over frames where the prediction is complete.
double MeanPMpjpeMm(const JointArray& pred, const JointArray& gt, int64_t* scored) {
  double sum = 0;
  *scored = 0;
  for (int64_t f = 0; f < pred.frames; ++f) {
    Pose17 p, g;
    bool ok = true;
    for (int j = 0; j < kNumJoints; ++j)
      for (int k = 0; k < 3; ++k) {
        p(k, j) = pred(f, j, k);
        g(k, j) = gt(f, j, k);
        ok = ok && std::isfinite(p(k, j));
      }
    if (!ok) continue;
    sum += PMpjpe(p, g);
    ++*scored;
  }
  return *scored ? 1000.0 * sum / *scored : std::numeric_limits<double>::infinity();
}

// Baseline length between cameras 0 and 1, estimated / true.
double BaselineRatio(const std::vector<Camera>& est, const std::vector<Camera>& truth) {
  return (est[1].CenterInWorld() - est[0].CenterInWorld()).norm() /
         (truth[1].CenterInWorld() - truth[0].CenterInWorld()).norm();
}

TEST(SelfCalibration, ExactKeypointsRecoverTheRigAndThePoses) {
  SyntheticSceneOptions so;
  so.frames = 200;
  const SyntheticScene scene = MakeSyntheticScene(so);
  SelfCalibrationOptions o;
  const SelfCalibrationResult r = SelfCalibrate(scene.cameras, {scene.sequence}, o);
  ASSERT_EQ(r.cameras.size(), 4u);
  const std::vector<double> err = PairRotationErrors(r.cameras, scene.cameras);
  EXPECT_LT(Max(err), 0.05) << r.BriefReport();
  EXPECT_LT(r.reproj_median_px, 0.05);
  // The synthetic skeleton has the prior's bone lengths: the scale is exact.
  EXPECT_NEAR(BaselineRatio(r.cameras, scene.cameras), 1.0, 0.01);
  for (const PairPoseResult& p : r.pairs) EXPECT_TRUE(p.valid) << p.BriefReport();

  const auto seqs = NormalizeSequences(r.cameras, {scene.sequence});
  const RigTriangulation tri = TriangulateWithRig(r.cameras, seqs[0], RigTriangulationOptions());
  EXPECT_EQ(tri.stats.coverage, 1.0);
  int64_t scored = 0;
  EXPECT_LT(MeanPMpjpeMm(tri.pose3d_world, scene.pose3d_world, &scored), 1.0);
  EXPECT_EQ(scored, 200);
  EXPECT_LT(tri.stats.reproj_p90_px, 0.05);
}

TEST(SelfCalibration, NoisyKeypointsWithOutliers) {
  SyntheticSceneOptions so;
  so.frames = 200;
  so.noise_px = 3.0;
  so.outlier_fraction = 0.02;
  so.seed = 5;
  const SyntheticScene scene = MakeSyntheticScene(so);
  SelfCalibrationOptions o;
  const SelfCalibrationResult r = SelfCalibrate(scene.cameras, {scene.sequence}, o);
  const std::vector<double> err = PairRotationErrors(r.cameras, scene.cameras);
  EXPECT_LT(Median(err), 0.3) << r.BriefReport();
  EXPECT_LT(Max(err), 0.6);
  EXPECT_NEAR(BaselineRatio(r.cameras, scene.cameras), 1.0, 0.05);

  const auto seqs = NormalizeSequences(r.cameras, {scene.sequence});
  const RigTriangulation tri = TriangulateWithRig(r.cameras, seqs[0], RigTriangulationOptions());
  EXPECT_GE(tri.stats.coverage, 0.99);
  // With the true rig as the reference ("oracle"), the self-calibrated rig
  // costs little accuracy.
  const RigTriangulation oracle = TriangulateWithRig(scene.cameras, seqs[0], RigTriangulationOptions());
  int64_t n1 = 0, n2 = 0;
  const double ours = MeanPMpjpeMm(tri.pose3d_world, scene.pose3d_world, &n1);
  const double ref = MeanPMpjpeMm(oracle.pose3d_world, scene.pose3d_world, &n2);
  EXPECT_LT(ours, 1.1 * ref) << "ours " << ours << " mm, oracle " << ref << " mm";
  // The view RANSAC rejects most of the 2% outliers.
  EXPECT_GT(tri.stats.views_rejected, 0);
}

TEST(SelfCalibration, PaperMethodOnExactKeypoints) {
  SyntheticSceneOptions so;
  so.frames = 60;
  const SyntheticScene scene = MakeSyntheticScene(so);
  SelfCalibrationOptions o;
  o.method = CalibrationMethod::kPaper;
  const SelfCalibrationResult r = SelfCalibrate(scene.cameras, {scene.sequence}, o);
  EXPECT_LT(Max(PairRotationErrors(r.cameras, scene.cameras)), 0.05) << r.BriefReport();
  EXPECT_NEAR(BaselineRatio(r.cameras, scene.cameras), 1.0, 0.01);
  const auto seqs = NormalizeSequences(r.cameras, {scene.sequence});
  const auto frames = SolvePaperFrames(r.cameras, seqs, o.paper, 1);
  const RigTriangulation tri = PaperTriangulation(r.cameras, frames[0], seqs[0]);
  EXPECT_EQ(tri.stats.coverage, 1.0);
  int64_t scored = 0;
  EXPECT_LT(MeanPMpjpeMm(tri.pose3d_world, scene.pose3d_world, &scored), 1.0);
}

TEST(SelfCalibration, PerFrameTriangulationOnExactKeypoints) {
  SyntheticSceneOptions so;
  so.frames = 10;
  const SyntheticScene scene = MakeSyntheticScene(so);
  const auto seqs = NormalizeSequences(scene.cameras, {scene.sequence});
  const RigTriangulation tri =
      PerFrameTriangulation(scene.cameras, seqs[0], SelfCalibrationOptions(), RigTriangulationOptions());
  EXPECT_GE(tri.stats.coverage, 0.9);
  int64_t scored = 0;
  EXPECT_LT(MeanPMpjpeMm(tri.pose3d_world, scene.pose3d_world, &scored), 1.0);
}

// ---------------------------------------------------------------- warnings

bool HasWarning(const SelfCalibrationResult& r, const std::string& text) {
  for (const std::string& w : r.warnings)
    if (w.find(text) != std::string::npos) return true;
  return false;
}

TEST(SelfCalibrationWarnings, ShortRecordingAndPriorScaleAreSaid) {
  SyntheticSceneOptions so;
  so.frames = 120;
  so.noise_px = 1.0;
  const SyntheticScene scene = MakeSyntheticScene(so);
  const SelfCalibrationResult r = SelfCalibrate(scene.cameras, {scene.sequence}, SelfCalibrationOptions());
  EXPECT_TRUE(HasWarning(r, "only 120 frames have two usable views")) << r.Summary().dump();
  EXPECT_TRUE(HasWarning(r, "H36M mean bone lengths"));
  EXPECT_EQ(r.Summary()["warnings"].size(), r.warnings.size());
  // Enough frames and the subject's bone lengths: no warning.
  so.frames = 400;
  const SyntheticScene long_scene = MakeSyntheticScene(so);
  SelfCalibrationOptions o;
  o.scale.bone_lengths_m = H36mMeanBoneLengths();
  const SelfCalibrationResult q = SelfCalibrate(long_scene.cameras, {long_scene.sequence}, o);
  EXPECT_TRUE(q.warnings.empty()) << q.Summary()["warnings"].dump();
}

// One camera's keypoints follow another moment of the motion (another
// person, as far as geometry goes): its pairs' inlier ratio stands out.
TEST(SelfCalibrationWarnings, ACameraFollowingAnotherPersonIsSaid) {
  SyntheticSceneOptions so;
  so.frames = 400;
  so.noise_px = 1.0;
  so.num_cameras = 5;
  SyntheticScene scene = MakeSyntheticScene(so);
  JointArray& kp = scene.sequence.kp2d_px[4];
  const JointArray orig = kp;
  // Mostly the right person, a third of the time the other one.
  for (int64_t f = 0; f < so.frames; ++f) {
    if (f % 3 != 0) continue;
    const int64_t g = (f + so.frames / 2) % so.frames;
    for (int j = 0; j < kNumJoints; ++j)
      for (int k = 0; k < 3; ++k) kp(f, j, k) = orig(g, j, k);
  }
  SelfCalibrationResult r;
  std::string failure;
  const std::vector<NormalizedSequence> norm = NormalizeSequences(scene.cameras, {scene.sequence});
  ASSERT_TRUE(TrySelfCalibrateNormalized(scene.cameras, norm, SelfCalibrationOptions(), nullptr, &r, &failure))
      << failure;
  EXPECT_TRUE(HasWarning(r, "camera 'cam4': its pairs have a mean inlier ratio")) << r.Summary()["pairs"].dump();
  for (int c = 0; c < 4; ++c) EXPECT_FALSE(HasWarning(r, "camera 'cam" + std::to_string(c) + "'"));
  // The per-camera table and summary show the same.
  const Json pc = r.Summary()["per_camera"];
  ASSERT_EQ(pc.size(), 5u);
  for (int c = 0; c < 4; ++c)
    EXPECT_LT(pc["cam4"]["inlier_ratio"].get<double>() + 0.1,
              pc["cam" + std::to_string(c)]["inlier_ratio"].get<double>());
  const std::string table = r.QualityTable();
  for (int c = 0; c < 5; ++c) EXPECT_NE(table.find("cam" + std::to_string(c)), std::string::npos) << table;
  EXPECT_NE(table.find("inlier ratio"), std::string::npos) << table;
}

// The subject's height sets the scale through the scaled prior; the scale's
// statistical uncertainty is reported and small next to the prior's error.
TEST(SelfCalibrationScale, SubjectHeightScalesTheRig) {
  SyntheticSceneOptions so;
  so.frames = 300;
  so.noise_px = 1.0;
  const SyntheticScene scene = MakeSyntheticScene(so);
  const double d_true = (scene.cameras[1].CenterInWorld() - scene.cameras[0].CenterInWorld()).norm();
  const SelfCalibrationResult a = SelfCalibrate(scene.cameras, {scene.sequence}, SelfCalibrationOptions());
  SelfCalibrationOptions o;
  o.scale.bone_lengths_m = BoneLengthsForHeight(0.8 * H36mMeanBoneHeightM());
  o.scale.prior_source = "--subject-height test";
  const SelfCalibrationResult b = SelfCalibrate(scene.cameras, {scene.sequence}, o);
  const double da = (a.cameras[1].CenterInWorld() - a.cameras[0].CenterInWorld()).norm();
  const double db = (b.cameras[1].CenterInWorld() - b.cameras[0].CenterInWorld()).norm();
  EXPECT_NEAR(db / da, 0.8, 0.002);
  EXPECT_NEAR(da / d_true, 1.0, 0.03);  // the scene's subject has the H36M mean bones
  EXPECT_GT(a.scale.relative_uncertainty, 0.0);
  EXPECT_LT(a.scale.relative_uncertainty, 0.01);
  EXPECT_NE(b.scale_source.find("--subject-height test"), std::string::npos) << b.scale_source;
  EXPECT_FALSE(HasWarning(b, "H36M mean bone lengths"));
  EXPECT_TRUE(HasWarning(a, "H36M mean bone lengths"));
  EXPECT_EQ(a.Summary()["scale"]["relative_uncertainty"].get<double>(), a.scale.relative_uncertainty);
}

// A guessed focal (all 10% long) is refined by default: the rotations come
// back near the truth; kept fixed, they are off and the result says so.
TEST(SelfCalibrationFocal, AGuessedFocalIsRefinedByDefault) {
  SyntheticSceneOptions so;
  so.frames = 400;
  so.noise_px = 1.0;
  const SyntheticScene scene = MakeSyntheticScene(so);
  std::vector<Camera> guess = scene.cameras;
  for (Camera& c : guess) {
    c.K(0, 0) *= 1.1;
    c.K(1, 1) *= 1.1;
    c.focal_is_guess = true;
  }
  auto max_rot_err = [&](const std::vector<Camera>& est) { return Max(PairRotationErrors(est, scene.cameras)); };
  const SelfCalibrationResult refined = SelfCalibrate(guess, {scene.sequence}, SelfCalibrationOptions());
  SelfCalibrationOptions keep;
  keep.refine_guessed_focal = false;
  const SelfCalibrationResult fixed = SelfCalibrate(guess, {scene.sequence}, keep);
  const double e_refined = max_rot_err(refined.cameras), e_fixed = max_rot_err(fixed.cameras);
  std::printf(
      "[ focal 10%% long: max pair rotation error %.3f deg refined, %.3f deg fixed; focal %.1f vs true %.1f ]\n",
      e_refined, e_fixed, refined.cameras[0].MeanFocal(), scene.cameras[0].MeanFocal());
  EXPECT_TRUE(refined.focal_refined);
  EXPECT_FALSE(fixed.focal_refined);
  EXPECT_LT(e_refined, 0.5 * e_fixed);
  EXPECT_LT(std::abs(refined.cameras[0].MeanFocal() / scene.cameras[0].MeanFocal() - 1), 0.05);
  EXPECT_FALSE(refined.cameras[0].focal_is_guess);  // an estimate now
  EXPECT_TRUE(fixed.cameras[0].focal_is_guess);
  EXPECT_FALSE(HasWarning(refined, "focal length is a guess"));
  EXPECT_TRUE(HasWarning(fixed, "camera 'cam0': its focal length is a guess"));
}

// The paper method on noisy keypoints: its per-frame rotations scatter, and
// the result says so; on exact ones it does not.
TEST(SelfCalibrationWarnings, PaperMethodSpreadIsSaid) {
  SyntheticSceneOptions so;
  so.frames = 300;
  so.noise_px = 5.0;
  so.outlier_fraction = 0.02;
  const SyntheticScene noisy = MakeSyntheticScene(so);
  SelfCalibrationOptions o;
  o.method = CalibrationMethod::kPaper;
  o.paper.use_view_filter = false;
  const SelfCalibrationResult r = SelfCalibrate(noisy.cameras, {noisy.sequence}, o);
  double spread = 0;
  for (const PaperPairAggregate& a : r.paper_pairs) spread = std::max(spread, a.rotation_spread_deg);
  std::printf("[ paper method at 5 px + 2%%: largest per-frame rotation spread %.1f deg ]\n", spread);
  EXPECT_TRUE(HasWarning(r, "per-frame relative rotations lie")) << r.Summary()["warnings"].dump();
  so.noise_px = 0;
  so.outlier_fraction = 0;
  const SyntheticScene exact = MakeSyntheticScene(so);
  const SelfCalibrationResult e = SelfCalibrate(exact.cameras, {exact.sequence}, o);
  EXPECT_FALSE(HasWarning(e, "per-frame relative rotations lie"));
  EXPECT_FALSE(HasWarning(e, "reprojects the keypoints with a median"));
}

// A given focal (not flagged as a guess) that is 10% long: the calibration
// keeps it, and says that the keypoints ask for another one. The true focal
// raises nothing.
TEST(SelfCalibrationFocal, AWrongGivenFocalIsSaid) {
  SyntheticSceneOptions so;
  so.frames = 300;
  so.noise_px = 1.0;
  so.k1 = so.k2 = 0;
  const SyntheticScene scene = MakeSyntheticScene(so);
  std::vector<Camera> wrong = scene.cameras;
  for (Camera& c : wrong) {
    c.K(0, 0) *= 1.1;
    c.K(1, 1) *= 1.1;
  }
  const SelfCalibrationResult bad = SelfCalibrate(wrong, {scene.sequence}, SelfCalibrationOptions());
  const SelfCalibrationResult good = SelfCalibrate(scene.cameras, {scene.sequence}, SelfCalibrationOptions());
  ASSERT_EQ(bad.focal_pull.size(), 4u);
  ASSERT_EQ(good.focal_pull.size(), 4u);
  std::printf("[ focal pull: 10%% long %.2f%% (+-%.2f%%), true %.2f%% (+-%.2f%%) ]\n", 100 * bad.focal_pull[1],
              100 * bad.focal_pull_sigma[1], 100 * good.focal_pull[1], 100 * good.focal_pull_sigma[1]);
  EXPECT_LT(bad.focal_pull[1], -0.05);  // towards the truth, 1/1.1 - 1 = -9.1%
  EXPECT_LT(std::abs(good.focal_pull[1]), 0.01);
  EXPECT_TRUE(HasWarning(bad, "the keypoints prefer a focal"));
  EXPECT_FALSE(HasWarning(good, "the keypoints prefer a focal"));
  EXPECT_FALSE(bad.focal_refined);  // kept as given
}

// Focal lengths far off (+50% on two cameras, -40% on the other two, no
// distortion as an import from an image size has none): the search and the
// passes find each camera's focal, and the rotations come back.
TEST(SelfCalibrationFocal, FocalsFarOffAreEstimatedPerCamera) {
  SyntheticSceneOptions so;
  so.frames = 300;
  so.noise_px = 1.0;
  so.k1 = so.k2 = 0;
  const SyntheticScene scene = MakeSyntheticScene(so);
  std::vector<Camera> guess = scene.cameras;
  const double factor[4] = {1.5, 0.6, 1.5, 0.6};
  for (size_t c = 0; c < guess.size(); ++c) {
    guess[c].K(0, 0) *= factor[c];
    guess[c].K(1, 1) *= factor[c];
    guess[c].focal_is_guess = true;
  }
  const SelfCalibrationResult r = SelfCalibrate(guess, {scene.sequence}, SelfCalibrationOptions());
  const double worst_rot = Max(PairRotationErrors(r.cameras, scene.cameras));
  double worst_focal = 0;
  for (size_t a = 0; a < r.cameras.size(); ++a)
    worst_focal = std::max(worst_focal, std::abs(r.cameras[a].MeanFocal() / scene.cameras[a].MeanFocal() - 1));
  std::printf("[ focals +50%%/-40%%: worst focal error %.3f%%, worst pair rotation %.4f deg, %d passes, model %s ]\n",
              100 * worst_focal, worst_rot, r.focal_passes, FocalModelName(r.focal_model_used));
  EXPECT_LT(worst_focal, 0.01);
  EXPECT_LT(worst_rot, 0.1);
  EXPECT_EQ(r.focal_model_used, FocalModel::kPerCamera);  // the guesses differ: no camera model to share
  EXPECT_GE(r.focal_passes, 1);
  EXPECT_EQ(r.focal_search.size(), 9u);
  for (const Camera& c : r.cameras) {
    EXPECT_TRUE(c.focal_estimated);
    EXPECT_FALSE(c.focal_is_guess);
  }
  // The covariance says how sure the estimate is, and it is sure here.
  ASSERT_EQ(r.ba.focal_sigma_rel.size(), 4u);
  for (int c = 0; c < 4; ++c) {
    EXPECT_TRUE(std::isfinite(r.ba.focal_sigma_rel[c]));
    EXPECT_LT(r.ba.focal_sigma_rel[c], 0.01);
    EXPECT_TRUE(std::isfinite(r.ba.rotation_sigma_deg[c]));
  }
  EXPECT_EQ(r.ba.rotation_sigma_deg[0], 0.0);  // the reference
  EXPECT_GT(r.ba.rotation_sigma_deg[1], 0.0);
  EXPECT_FALSE(HasWarning(r, "focal lengths estimated from the keypoints are uncertain"));
  const Json j = r.Summary();
  EXPECT_TRUE(j["per_camera"]["cam1"]["focal_estimated"].get<bool>());
  EXPECT_NEAR(j["per_camera"]["cam1"]["focal_guess_px"].get<double>(), guess[1].MeanFocal(), 1e-9);
  EXPECT_EQ(j["focal_estimation"]["model"].get<std::string>(), "per-camera");

  // Without the search only the bundle adjustment refines them (one solve).
  SelfCalibrationOptions plain;
  plain.focal_search_steps = 0;
  const SelfCalibrationResult p = SelfCalibrate(guess, {scene.sequence}, plain);
  EXPECT_TRUE(p.focal_search.empty());
  EXPECT_EQ(p.focal_passes, 0);
  EXPECT_TRUE(p.focal_refined);
  EXPECT_FALSE(p.Summary().contains("focal_estimation"));
}

// One guess for every camera (an image size and a field of view, as
// `import --image-size` makes): one camera model, one focal is estimated.
TEST(SelfCalibrationFocal, OneGuessForAllGivesOneSharedFocal) {
  SyntheticSceneOptions so;
  so.frames = 300;
  so.noise_px = 1.0;
  so.k1 = so.k2 = 0;
  const SyntheticScene scene = MakeSyntheticScene(so);
  std::vector<Camera> guess = scene.cameras;
  for (Camera& c : guess) {
    c.K(0, 0) = c.K(1, 1) = 700.0;  // true 1150
    c.focal_is_guess = true;
  }
  const SelfCalibrationResult r = SelfCalibrate(guess, {scene.sequence}, SelfCalibrationOptions());
  std::printf("[ one guess 700 px (true 1150): model %s, focal %.1f px, scores shared %.3f / per camera %.3f px ]\n",
              FocalModelName(r.focal_model_used), r.cameras[0].MeanFocal(), r.focal_score_shared_px,
              r.focal_score_per_camera_px);
  EXPECT_EQ(r.focal_model_used, FocalModel::kShared);
  for (size_t c = 0; c < r.cameras.size(); ++c) {
    EXPECT_NEAR(r.cameras[c].MeanFocal(), r.cameras[0].MeanFocal(), 1e-9);
    EXPECT_LT(std::abs(r.cameras[c].MeanFocal() / scene.cameras[c].MeanFocal() - 1), 0.01);
  }
  SelfCalibrationOptions pc;
  pc.focal_model = FocalModel::kPerCamera;
  const SelfCalibrationResult q = SelfCalibrate(guess, {scene.sequence}, pc);
  EXPECT_EQ(q.focal_model_used, FocalModel::kPerCamera);
  EXPECT_THROW(ParseFocalModel("both", "--focal-model"), Error);
}

// ---------------------------------------------------------------- degenerate input

std::string CalibrationError(const std::vector<Camera>& cams, const MultiViewSequence& seq,
                             CalibrationMethod method = CalibrationMethod::kDefault) {
  SelfCalibrationOptions o;
  o.method = method;
  try {
    SelfCalibrate(cams, {seq}, o);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(SelfCalibrationDegenerate, OneCamera) {
  SyntheticSceneOptions so;
  so.frames = 20;
  so.num_cameras = 1;
  const SyntheticScene scene = MakeSyntheticScene(so);
  EXPECT_NE(CalibrationError(scene.cameras, scene.sequence).find("at least 2 cameras"), std::string::npos);
}

TEST(SelfCalibrationDegenerate, CameraThatNeverSeesThePerson) {
  SyntheticSceneOptions so;
  so.frames = 50;
  SyntheticScene scene = MakeSyntheticScene(so);
  // Camera 2 sees nothing: all NaN with confidence 0.
  for (float& v : scene.sequence.kp2d_px[2].data) v = std::numeric_limits<float>::quiet_NaN();
  const std::string msg = CalibrationError(scene.cameras, scene.sequence);
  EXPECT_NE(msg.find("'cam2' never sees the person"), std::string::npos) << msg;
}

TEST(SelfCalibrationDegenerate, NoFrameWithTwoViews) {
  SyntheticSceneOptions so;
  so.frames = 40;
  so.num_cameras = 2;
  SyntheticScene scene = MakeSyntheticScene(so);
  // Each camera sees only the frames the other does not.
  for (int64_t f = 0; f < so.frames; ++f) {
    JointArray& a = scene.sequence.kp2d_px[f % 2];
    for (int j = 0; j < kNumJoints; ++j) a(f, j, 2) = 0.f;
  }
  const std::string msg = CalibrationError(scene.cameras, scene.sequence);
  EXPECT_NE(msg.find("fewer than 2 usable views"), std::string::npos) << msg;
}

// The outcomes of the data come back as a failure, not an exception (the
// per-frame path calls this once a frame); the throwing form says the same.
TEST(SelfCalibrationDegenerate, TryFormReturnsTheReasonWithoutThrowing) {
  SyntheticSceneOptions so;
  so.frames = 50;
  SyntheticScene scene = MakeSyntheticScene(so);
  for (float& v : scene.sequence.kp2d_px[2].data) v = std::numeric_limits<float>::quiet_NaN();
  const std::vector<NormalizedSequence> norm = NormalizeSequences(scene.cameras, {scene.sequence});
  SelfCalibrationResult r;
  std::string failure;
  bool ok = true;
  EXPECT_NO_THROW(ok =
                      TrySelfCalibrateNormalized(scene.cameras, norm, SelfCalibrationOptions(), nullptr, &r, &failure));
  EXPECT_FALSE(ok);
  EXPECT_NE(failure.find("'cam2' never sees the person"), std::string::npos) << failure;
  EXPECT_EQ(CalibrationError(scene.cameras, scene.sequence), failure);
  // A good scene succeeds through the same call.
  const SyntheticScene good = MakeSyntheticScene(so);
  const std::vector<NormalizedSequence> gn = NormalizeSequences(good.cameras, {good.sequence});
  failure.clear();
  EXPECT_TRUE(TrySelfCalibrateNormalized(good.cameras, gn, SelfCalibrationOptions(), nullptr, &r, &failure)) << failure;
  EXPECT_EQ(r.cameras.size(), good.cameras.size());
}

// Replaces the 2D with projections of points on a plane (or a line).
void FlattenScene(SyntheticScene* scene, bool line) {
  for (int64_t f = 0; f < scene->pose3d_world.frames; ++f)
    for (int j = 0; j < kNumJoints; ++j) {
      const double u = 0.1 * j - 0.8 + 0.01 * (f % 7), v = 0.05 * ((j * 7 + f) % 11);
      const Eigen::Vector3d X =
          line ? Eigen::Vector3d(u, 0.5 * u, 1.0 + 0.3 * u) : Eigen::Vector3d(u, v, 1.0 + 0.5 * u);
      for (size_t c = 0; c < scene->cameras.size(); ++c) {
        const Eigen::Vector2d px = scene->cameras[c].Project(X);
        scene->sequence.kp2d_px[c](f, j, 0) = static_cast<float>(px.x());
        scene->sequence.kp2d_px[c](f, j, 1) = static_cast<float>(px.y());
      }
    }
}

TEST(SelfCalibrationDegenerate, PlanarPoints) {
  SyntheticSceneOptions so;
  so.frames = 40;
  so.noise_px = 0.5;
  SyntheticScene scene = MakeSyntheticScene(so);
  FlattenScene(&scene, false);
  const std::string msg = CalibrationError(scene.cameras, scene.sequence);
  EXPECT_NE(msg.find("planar"), std::string::npos) << msg;
}

TEST(SelfCalibrationDegenerate, CollinearPoints) {
  SyntheticSceneOptions so;
  so.frames = 40;
  so.noise_px = 0.5;
  SyntheticScene scene = MakeSyntheticScene(so);
  FlattenScene(&scene, true);
  const std::string msg = CalibrationError(scene.cameras, scene.sequence);
  EXPECT_TRUE(msg.find("collinear") != std::string::npos || msg.find("no epipolar geometry") != std::string::npos)
      << msg;
  EXPECT_FALSE(msg.empty());
}

TEST(SelfCalibrationDegenerate, NanKeypointsAreMissingNotGarbage) {
  SyntheticSceneOptions so;
  so.frames = 120;
  SyntheticScene scene = MakeSyntheticScene(so);
  // A third of camera 1's keypoints are NaN with a positive confidence,
  // some have an infinite coordinate.
  int64_t k = 0;
  for (int64_t f = 0; f < so.frames; ++f)
    for (int j = 0; j < kNumJoints; ++j, ++k) {
      if (k % 3 == 0) scene.sequence.kp2d_px[1](f, j, 0) = std::numeric_limits<float>::quiet_NaN();
      if (k % 7 == 0) scene.sequence.kp2d_px[1](f, j, 1) = std::numeric_limits<float>::infinity();
    }
  SelfCalibrationOptions o;
  const SelfCalibrationResult r = SelfCalibrate(scene.cameras, {scene.sequence}, o);
  EXPECT_GT(r.input.non_finite, 0);
  EXPECT_LT(Max(PairRotationErrors(r.cameras, scene.cameras)), 0.05);
}

TEST(SelfCalibrationDegenerate, PaperMethodWithNoViewPassingTheFilter) {
  SyntheticSceneOptions so;
  so.frames = 30;
  SyntheticScene scene = MakeSyntheticScene(so);
  for (auto& a : scene.sequence.kp2d_px)
    for (int64_t f = 0; f < a.frames; ++f) a(f, 3, 2) = 0.5f;  // one weak joint per view
  const std::string msg = CalibrationError(scene.cameras, scene.sequence, CalibrationMethod::kPaper);
  EXPECT_NE(msg.find("view filter"), std::string::npos) << msg;
}

TEST(SelfCalibrationOptionsTest, BadValuesThrow) {
  SelfCalibrationOptions o;
  o.ba_rounds = 0;
  EXPECT_THROW(o.Check(), Error);
  o = SelfCalibrationOptions();
  o.pair.sampson_threshold_px = -1;
  EXPECT_THROW(o.Check(), Error);
  EXPECT_THROW(ParseCalibrationMethod("magic", "--method"), Error);
  EXPECT_EQ(ParseCalibrationMethod("paper", "--method"), CalibrationMethod::kPaper);
}

}  // namespace
}  // namespace tripose
