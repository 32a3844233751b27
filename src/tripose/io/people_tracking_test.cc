#include "tripose/io/people_tracking.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <gtest/gtest.h>

namespace tripose {
namespace {

// A standing person 300 px tall whose pelvis is at (x, y).
TrackerDetection Person(double x, double y, int64_t source_id = -1) {
  static const double kOffsets[kNumJoints][2] = {{0, 0},    {-20, 0},   {-20, 70},  {-20, 140}, {20, 0},   {20, 70},
                                                 {20, 140}, {0, -50},   {0, -100},  {0, -120},  {0, -150}, {30, -95},
                                                 {45, -50}, {50, -5},   {-30, -95}, {-45, -50}, {-50, -5}};
  TrackerDetection d;
  d.source_id = source_id;
  for (int j = 0; j < kNumJoints; ++j) {
    d.kp.push_back(static_cast<float>(x + kOffsets[j][0]));
    d.kp.push_back(static_cast<float>(y + kOffsets[j][1]));
    d.kp.push_back(0.9f);
  }
  return d;
}

double PelvisX(const PersonTrack& t, int64_t row) { return t.kp2d_px(row - t.first_row, 0, 0); }

TEST(PeopleTracking, TwoPeopleCrossingInShuffledOrderKeepTheirTracks) {
  std::mt19937 rng(5);
  std::vector<TrackerFrame> frames;
  const int rows = 200;
  for (int r = 0; r < rows; ++r) {
    TrackerFrame f;
    f.row = r;
    f.people = {Person(100 + 4.0 * r, 400), Person(900 - 4.0 * r, 430)};  // they cross at row 100
    std::shuffle(f.people.begin(), f.people.end(), rng);
    frames.push_back(f);
  }
  const PeopleTracks out = TrackPeople(frames, rows);
  ASSERT_EQ(out.tracks.size(), 2u) << out.stats.BriefReport();
  for (const PersonTrack& t : out.tracks) {
    EXPECT_EQ(t.first_row, 0);
    EXPECT_EQ(t.kp2d_px.frames, rows);
    const double dir = PelvisX(t, 1) - PelvisX(t, 0);
    for (int r = 1; r < rows; ++r)
      ASSERT_NEAR(PelvisX(t, r) - PelvisX(t, r - 1), dir, 1e-3) << "identity switch at row " << r;
  }
  EXPECT_EQ(out.stats.frames_with_several, rows);
  EXPECT_EQ(out.stats.max_people_in_frame, 2);
  EXPECT_EQ(out.stats.detections, 2 * rows);
}

// A walks right and is seen every frame; B, hidden behind A for 4 frames,
// was last seen where A now is. Both tracks pass the gate for A's
// detection; A's own track (seen a frame ago) keeps it, and B's track does
// not take a far detection of someone entering instead (a cost-sum
// Hungarian over every track would: two fair pairs beat one close pair).
TEST(PeopleTracking, ATrackBackFromAnOcclusionNeverTakesTheDetectionOfTheTrackSeenAFrameAgo) {
  std::vector<TrackerFrame> frames;
  for (int r = 0; r < 40; ++r) {
    TrackerFrame f;
    f.row = r;
    f.people.push_back(Person(300 + 6.0 * r, 400));                     // A
    if (r < 20) f.people.push_back(Person(440 - 2.0 * r, 400));          // B, then hidden
    if (r >= 24) f.people.push_back(Person(300 + 6.0 * r + 160, 400));   // C enters beside A
    frames.push_back(f);
  }
  const PeopleTracks out = TrackPeople(frames, 40);
  // A keeps one track over every row, moving right 6 px a frame.
  const PersonTrack* a = nullptr;
  for (const PersonTrack& t : out.tracks)
    if (t.first_row == 0 && t.kp2d_px.frames == 40) a = &t;
  ASSERT_NE(a, nullptr) << out.stats.BriefReport();
  for (int r = 1; r < 40; ++r) ASSERT_NEAR(PelvisX(*a, r) - PelvisX(*a, r - 1), 6.0, 1e-3) << "row " << r;
  // B's track ends where B was hidden; C is a track of its own.
  for (const PersonTrack& t : out.tracks) {
    if (&t == a) continue;
    for (int64_t r = 0; r < t.kp2d_px.frames; ++r) {
      const float x = t.kp2d_px(r, 0, 0);
      if (!std::isfinite(x)) continue;
      const int64_t row = t.first_row + r;
      const bool is_b = row < 20 && std::abs(x - (440 - 2.0 * row)) < 1e-3;
      const bool is_c = row >= 24 && std::abs(x - (460 + 6.0 * row)) < 1e-3;
      EXPECT_TRUE(t.first_row < 20 ? is_b : is_c) << "track from row " << t.first_row << " at row " << row;
    }
  }
}

// A person leaving the image and another appearing 160 px away 3 frames
// later (a person size is about 330 px) are two tracks, not one that jumps.
TEST(PeopleTracking, SomeoneEnteringNearWhereAnotherLeftIsANewTrack) {
  std::vector<TrackerFrame> frames;
  for (int r = 0; r < 30; ++r) {
    TrackerFrame f;
    f.row = r;
    if (r < 15) f.people.push_back(Person(900 + 5.0 * r, 400));
    if (r >= 18) f.people.push_back(Person(815 + 5.0 * (r - 18), 400));
    frames.push_back(f);
  }
  const PeopleTracks out = TrackPeople(frames, 30);
  ASSERT_EQ(out.tracks.size(), 2u) << out.stats.BriefReport();
  EXPECT_EQ(out.tracks[0].kp2d_px.frames, 15);
  EXPECT_EQ(out.tracks[1].first_row, 18);
}

TEST(PeopleTracking, GapsUpToMaxGapContinueATrackLongerOnesStartANewOne) {
  std::vector<TrackerFrame> frames;
  for (int r = 0; r < 60; ++r) {
    TrackerFrame f;
    f.row = r;
    const bool hidden = (r >= 10 && r < 15) || (r >= 30 && r < 45);  // 5 frames, then 15
    if (!hidden) f.people.push_back(Person(300 + r, 400));
    frames.push_back(f);
  }
  TrackingOptions o;
  o.max_gap = 10;
  const PeopleTracks out = TrackPeople(frames, 60, o);
  ASSERT_EQ(out.tracks.size(), 2u);
  EXPECT_EQ(out.tracks[0].first_row, 0);
  EXPECT_EQ(out.tracks[0].end_row(), 30);
  EXPECT_FALSE(out.tracks[0].Detected(12));  // the short gap is missing rows inside the track
  EXPECT_TRUE(std::isnan(out.tracks[0].kp2d_px(12, 0, 0)));
  EXPECT_EQ(out.tracks[0].DetectedRows(), 25);
  EXPECT_EQ(out.tracks[1].first_row, 45);
  EXPECT_EQ(out.stats.frames_without_people, 20);
}

TEST(PeopleTracking, ADetectorIdThatJumpsIsCountedAndNotFollowed) {
  std::vector<TrackerFrame> frames;
  for (int r = 0; r < 20; ++r) {
    TrackerFrame f;
    f.row = r;
    // Id 7 is person A, then (row 10) the same id lands on a person 450 px away.
    f.people.push_back(Person(r < 10 ? 200 + r : 650 + r, 400, 7));
    frames.push_back(f);
  }
  const PeopleTracks out = TrackPeople(frames, 20);
  EXPECT_EQ(out.stats.source_id_jumps, 1);
  EXPECT_EQ(out.stats.source_ids_used, 9 + 9);
  ASSERT_EQ(out.tracks.size(), 2u);
  EXPECT_EQ(out.tracks[0].end_row(), 10);
  EXPECT_EQ(out.tracks[1].first_row, 10);
}

TEST(PeopleTracking, DetectorIdsWinOverAPlainNearestMatch) {
  // Two people side by side 60 px apart swap their plain nearest-neighbour
  // order by a small move; the detector's ids say who is who.
  std::vector<TrackerFrame> frames;
  for (int r = 0; r < 4; ++r) {
    TrackerFrame f;
    f.row = r;
    const double shift = r == 3 ? 70 : 0;  // row 3: both move right by 70 px
    f.people = {Person(400 + shift, 400, 1), Person(460 + shift, 400, 2)};
    frames.push_back(f);
  }
  const PeopleTracks out = TrackPeople(frames, 4);
  ASSERT_EQ(out.tracks.size(), 2u);
  EXPECT_NEAR(PelvisX(out.tracks[0], 3), 470, 1e-3);
  EXPECT_NEAR(PelvisX(out.tracks[1], 3), 530, 1e-3);
}

TEST(PeopleTracking, BadInputIsCountedNotFatal) {
  std::vector<TrackerFrame> frames;
  TrackerFrame crowd;
  crowd.row = 0;
  for (int k = 0; k < 50; ++k) crowd.people.push_back(Person(40.0 * k, 300 + 10.0 * (k % 3)));
  TrackerDetection empty = Person(0, 0);
  for (int j = 0; j < kNumJoints; ++j) empty.kp[3 * j + 2] = 0.f;
  crowd.people.push_back(empty);
  frames.push_back(crowd);
  frames.push_back({1, {}});  // nobody
  TrackingOptions o;
  o.max_people = 20;
  const PeopleTracks out = TrackPeople(frames, 5, o);
  EXPECT_EQ(out.stats.detections, 20);
  EXPECT_EQ(out.stats.detections_dropped, 30);
  EXPECT_EQ(out.stats.empty_detections, 1);
  EXPECT_EQ(out.stats.frames_without_people, 1);
  EXPECT_EQ(out.stats.single_frame_tracks, 20);
  EXPECT_EQ(out.stats.max_people_in_frame, 20);
  EXPECT_NE(out.stats.BriefReport().find("dropped"), std::string::npos);
  // Rows out of order or outside the sequence are a programming error.
  EXPECT_THROW(TrackPeople({{3, {}}, {2, {}}}, 5), std::exception);
  EXPECT_THROW(TrackPeople({{5, {}}}, 5), std::exception);
  TrackingOptions bad;
  bad.gate = 0;
  EXPECT_THROW(bad.Check(), std::exception);
}

TEST(PeopleTracking, TrackOnSequenceLaysTheTrackOnItsRows) {
  PersonTrack t;
  t.first_row = 2;
  t.kp2d_px = JointArray(3, kNumJoints, 3, 1.f);
  const JointArray a = TrackOnSequence(t, 6);
  EXPECT_EQ(a.frames, 6);
  EXPECT_EQ(a(1, 0, 2), 0.f);
  EXPECT_EQ(a(2, 0, 2), 1.f);
  EXPECT_EQ(a(4, 5, 0), 1.f);
  EXPECT_TRUE(std::isnan(a(5, 0, 0)));
}

}  // namespace
}  // namespace tripose
