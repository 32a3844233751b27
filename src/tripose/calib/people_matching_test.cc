#include "tripose/calib/people_matching.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "tripose/calib/synthetic_scene.h"

namespace tripose {
namespace {

// Two people: the scene's walker (A) and the same motion played backwards
// 1.3 m to the side (B), projected with 1 px noise.
struct TwoPeople {
  std::vector<Camera> cameras;
  JointArray a, b;  // world poses
  int64_t rows = 0;
};

TwoPeople MakeTwoPeople(int frames = 200) {
  SyntheticSceneOptions so;
  so.frames = frames;
  so.seed = 3;
  const SyntheticScene s = MakeSyntheticScene(so);
  TwoPeople t;
  t.cameras = s.cameras;
  t.rows = frames;
  t.a = s.pose3d_world;
  t.b = JointArray(frames);
  for (int64_t f = 0; f < frames; ++f)
    for (int j = 0; j < kNumJoints; ++j) {
      const float* p = s.pose3d_world.at(frames - 1 - f, j);
      t.b(f, j, 0) = p[0] + 1.3f;
      t.b(f, j, 1) = p[1] - 0.4f;
      t.b(f, j, 2) = p[2];
    }
  return t;
}

// The projection of `world` rows [r0, r1) into `cam` as a track.
PersonTrack Project(const Camera& cam, const JointArray& world, int64_t r0, int64_t r1, int id, std::mt19937* rng) {
  std::normal_distribution<double> n(0, 1.0);
  PersonTrack t;
  t.id = id;
  t.first_row = r0;
  t.kp2d_px = JointArray(r1 - r0);
  for (int64_t r = r0; r < r1; ++r)
    for (int j = 0; j < kNumJoints; ++j) {
      const float* p = world.at(r, j);
      const Eigen::Vector2d px = cam.Project({p[0], p[1], p[2]});
      float* o = t.kp2d_px.at(r - r0, j);
      o[0] = static_cast<float>(px.x() + n(*rng));
      o[1] = static_cast<float>(px.y() + n(*rng));
      o[2] = 0.9f;
    }
  return t;
}

// Person k's track in camera c covers these rows (from the projection's id).
int TrackOf(const MatchedPerson& p, int c, int64_t r) { return p.track_at[c][r]; }

TEST(PeopleMatching, FindsWhoIsWhoBeforeCalibrationWithShuffledAndBrokenTracks) {
  const TwoPeople s = MakeTwoPeople();
  std::mt19937 rng(9);
  // Track lists per camera; `truth[c][t]` is the person of track t.
  std::vector<std::vector<PersonTrack>> tracks(4);
  std::vector<std::vector<int>> truth(4);
  for (int c = 0; c < 4; ++c) {
    const bool swap = c % 2 == 1;  // the importer's order differs per camera
    for (int k = 0; k < 2; ++k) {
      const int person = swap ? 1 - k : k;
      const JointArray& w = person == 0 ? s.a : s.b;
      if (c == 2 && person == 1) {  // B's track broke in camera 2
        tracks[c].push_back(Project(s.cameras[c], w, 0, 90, static_cast<int>(tracks[c].size()), &rng));
        truth[c].push_back(1);
        tracks[c].push_back(Project(s.cameras[c], w, 110, s.rows, static_cast<int>(tracks[c].size()), &rng));
        truth[c].push_back(1);
        continue;
      }
      if (c == 3 && person == 1) continue;  // camera 3 never sees B
      tracks[c].push_back(Project(s.cameras[c], w, 0, s.rows, static_cast<int>(tracks[c].size()), &rng));
      truth[c].push_back(person);
    }
  }
  std::vector<Camera> intrinsics = s.cameras;  // no extrinsics before calibration
  for (Camera& c : intrinsics) {
    c.cam_from_world_R.setIdentity();
    c.cam_from_world_t.setZero();
  }
  const PeopleMatchingResult r = MatchPeople(intrinsics, tracks, s.rows, /*calibrated=*/false);
  ASSERT_EQ(r.people.size(), 2u) << r.BriefReport();
  EXPECT_EQ(r.tracks, 8);
  EXPECT_EQ(r.tracks_unmatched, 0);
  // Person 0 is the one seen by all 4 cameras (A), person 1 is B in 3.
  EXPECT_EQ(r.people[0].cameras, 4);
  EXPECT_EQ(r.people[1].cameras, 3);
  for (int k = 0; k < 2; ++k)
    for (int c = 0; c < 4; ++c)
      for (int64_t row = 0; row < s.rows; ++row) {
        const int t = TrackOf(r.people[k], c, row);
        if (t < 0) continue;
        ASSERT_EQ(truth[c][t], k) << "person " << k << " camera " << c << " row " << row;
      }
  EXPECT_EQ(r.people[1].track_at[3][50], -1);
  EXPECT_GE(r.people[1].track_at[2][150], 0);  // both fragments joined
  EXPECT_EQ(r.people[0].rows_two_views, s.rows);
  // The per-camera arrays of a person are its detections.
  const std::vector<JointArray> kp = PersonKeypoints(r.people[1], tracks, s.rows);
  ASSERT_EQ(kp.size(), 4u);
  EXPECT_EQ(kp[3](10, 0, 2), 0.f);
  EXPECT_GT(kp[0](10, 0, 2), 0.f);
  EXPECT_EQ(kp[2](100, 0, 2), 0.f);  // the gap between B's fragments
}

TEST(PeopleMatching, ACameraThatOnlySeesSomeoneElseIsReported) {
  const TwoPeople s = MakeTwoPeople();
  std::mt19937 rng(4);
  std::vector<std::vector<PersonTrack>> tracks(4);
  for (int c = 0; c < 4; ++c) tracks[c].push_back(Project(s.cameras[c], c == 3 ? s.b : s.a, 0, s.rows, 0, &rng));
  std::vector<Camera> intrinsics = s.cameras;
  for (Camera& c : intrinsics) {
    c.cam_from_world_R.setIdentity();
    c.cam_from_world_t.setZero();
  }
  const PeopleMatchingResult r = MatchPeople(intrinsics, tracks, s.rows, false);
  ASSERT_GE(r.people.size(), 1u);
  EXPECT_EQ(r.people[0].cameras, 3) << r.BriefReport();
  EXPECT_EQ(r.people[0].track_at[3][0], -1);
  ASSERT_EQ(r.warnings.size(), 1u);
  EXPECT_NE(r.warnings[0].find("camera " + s.cameras[3].name), std::string::npos) << r.warnings[0];
  EXPECT_EQ(r.tracks_unmatched, 1);
}

// A person standing still (the same pose every frame, as in a static trial)
// cannot be matched before calibration: one warning for the sequence that
// says why, not one per camera.
TEST(PeopleMatching, AStillPersonBeforeCalibrationIsOneWarningThatSaysWhy) {
  const TwoPeople s = MakeTwoPeople();
  JointArray still(s.rows);
  for (int64_t f = 0; f < s.rows; ++f)
    std::copy(s.a.at(0, 0), s.a.at(0, 0) + 3 * kNumJoints, still.at(f, 0));
  std::mt19937 rng(5);
  std::vector<std::vector<PersonTrack>> tracks(4);
  for (int c = 0; c < 4; ++c) tracks[c].push_back(Project(s.cameras[c], still, 0, s.rows, 0, &rng));
  std::vector<Camera> intrinsics = s.cameras;
  for (Camera& c : intrinsics) {
    c.cam_from_world_R.setIdentity();
    c.cam_from_world_t.setZero();
  }
  const PeopleMatchingResult r = MatchPeople(intrinsics, tracks, s.rows, false);
  ASSERT_EQ(r.tracks_unmatched, 4) << r.BriefReport();
  ASSERT_EQ(r.warnings.size(), 1u) << r.BriefReport();
  EXPECT_NE(r.warnings[0].find("no person is matched across the cameras (4 tracks in 4 cameras)"), std::string::npos)
      << r.warnings[0];
  EXPECT_NE(r.warnings[0].find("standing still"), std::string::npos);
}

TEST(PeopleMatching, WithTheRigUndoesAnIdentitySwitchFrameByFrame) {
  const TwoPeople s = MakeTwoPeople();
  std::mt19937 rng(5);
  std::vector<std::vector<PersonTrack>> tracks(4);
  const int64_t sw = 140;  // camera 1's tracker swaps the two people here
  for (int c = 0; c < 4; ++c) {
    PersonTrack ta = Project(s.cameras[c], s.a, 0, s.rows, 0, &rng);
    PersonTrack tb = Project(s.cameras[c], s.b, 0, s.rows, 1, &rng);
    if (c == 1)
      for (int64_t r = sw; r < s.rows; ++r)
        std::swap_ranges(ta.kp2d_px.at(r, 0), ta.kp2d_px.at(r, 0) + 3 * kNumJoints, tb.kp2d_px.at(r, 0));
    tracks[c] = {ta, tb};
  }
  const PeopleMatchingResult r = MatchPeople(s.cameras, tracks, s.rows, /*calibrated=*/true);
  ASSERT_EQ(r.people.size(), 2u) << r.BriefReport();
  EXPECT_EQ(r.per_frame_reassigned, 2 * (s.rows - sw)) << r.BriefReport();
  // After the switch, person "track 0 in camera 0" is camera 1's track 1.
  const int pa = r.people[0].track_at[0][0] == 0 ? 0 : 1;
  for (int64_t row = 0; row < s.rows; ++row) {
    ASSERT_EQ(r.people[pa].track_at[1][row], row < sw ? 0 : 1) << "row " << row;
    ASSERT_EQ(r.people[1 - pa].track_at[1][row], row < sw ? 1 : 0) << "row " << row;
  }
  // Without the per-frame step the switch stays.
  PeopleMatchingOptions o;
  o.per_frame = false;
  const PeopleMatchingResult q = MatchPeople(s.cameras, tracks, s.rows, true, o);
  EXPECT_EQ(q.per_frame_reassigned, 0);
}

TEST(PeopleMatching, NoTracksNoPeopleAndBadOptionsThrow) {
  const TwoPeople s = MakeTwoPeople(20);
  const PeopleMatchingResult r = MatchPeople(s.cameras, std::vector<std::vector<PersonTrack>>(4), s.rows, false);
  EXPECT_TRUE(r.people.empty());
  EXPECT_TRUE(r.warnings.empty());
  PeopleMatchingOptions bad;
  bad.min_inlier_ratio = 0;
  EXPECT_THROW(bad.Check(), std::exception);
  EXPECT_THROW(MatchPeople(s.cameras, {}, s.rows, false), std::exception);
}

}  // namespace
}  // namespace tripose
