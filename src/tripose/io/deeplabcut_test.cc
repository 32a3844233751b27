#include "tripose/io/deeplabcut.h"

#include <cmath>

#include <gtest/gtest.h>

#include "tripose/core/error.h"
#include "tripose/core/error_testing.h"
#include "tripose/core/fs.h"
#include "tripose/core/skeleton.h"

namespace tripose {
namespace {

const std::string kFixtures = std::string(TRIPOSE_SOURCE_DIR) + "/tests/fixtures/import";

TEST(DeepLabCut, SingleAnimalCsvReadsCoco17ByNameAndIgnoresOtherParts) {
  const DeepLabCutCsv d = ParseDeepLabCutCsv(ReadFile(kFixtures + "/deeplabcut_single.csv"), "single.csv");
  ASSERT_EQ(d.results.frames.size(), 6u);
  EXPECT_TRUE(d.has_likelihood);
  EXPECT_EQ(d.ignored_bodyparts, std::vector<std::string>{"stick"});
  const DetectionFrame& f3 = d.results.frames[3];
  EXPECT_EQ(f3.frame_number, 3);
  ASSERT_EQ(f3.people.size(), 1u);
  const std::vector<float>& kp = f3.people[0].kp;
  ASSERT_EQ(kp.size(), 51u);
  // COCO-17 index 5 = left shoulder at (560 + 4 * 3, 380); 9 = left wrist, missing in frame 3.
  EXPECT_FLOAT_EQ(kp[3 * 5], 572.f);
  EXPECT_FLOAT_EQ(kp[3 * 5 + 1], 380.f);
  EXPECT_FLOAT_EQ(kp[3 * 5 + 2], 0.9f);
  EXPECT_EQ(kp[3 * 9 + 2], 0.f);
  EXPECT_FLOAT_EQ(kp[2], 0.6f);  // the nose's likelihood
  const KeypointTrack t = ReadDeepLabCut(kFixtures + "/deeplabcut_single.csv");
  EXPECT_EQ(t.kp2d_px.frames, 6);
  EXPECT_EQ(t.frame_numbers.front(), 0);
}

TEST(DeepLabCut, MultiAnimalCsvGivesOnePersonPerIndividualWithItsId) {
  const DeepLabCutCsv d = ParseDeepLabCutCsv(ReadFile(kFixtures + "/deeplabcut_multi.csv"), "multi.csv");
  EXPECT_EQ(d.individuals, (std::vector<std::string>{"person1", "person2"}));
  EXPECT_EQ(d.ignored_bodyparts, std::vector<std::string>{"ball"});
  ASSERT_EQ(d.results.frames.size(), 6u);
  EXPECT_EQ(d.results.frames[0].frame_number, 10);  // from img0010.png
  EXPECT_EQ(d.results.frames[5].frame_number, 15);
  EXPECT_EQ(d.results.frames[0].people.size(), 2u);
  EXPECT_EQ(d.results.frames[2].people.size(), 1u);  // person2 unseen
  EXPECT_EQ(d.results.frames[2].people[0].source_id, 0);
  EXPECT_EQ(d.results.frames[3].people[1].source_id, 1);
  EXPECT_FLOAT_EQ(d.results.frames[3].people[1].kp[0] - d.results.frames[3].people[0].kp[0], 350.f);
}

TEST(DeepLabCut, LabelledDataWithoutLikelihoodAndThreeIndexColumns) {
  const std::string csv =
      "scorer,,,me,me,me,me\n"
      "bodyparts,,,LeftShoulder,LeftShoulder,Right-Hip,Right-Hip\n"
      "coords,,,x,y,x,y\n"
      "labeled-data,cam2,img007.png,10,20,30,40\n"
      "labeled-data,cam2,img003.png,,,31,41\n";
  const DeepLabCutCsv d = ParseDeepLabCutCsv(csv, "labels.csv");
  EXPECT_FALSE(d.has_likelihood);
  ASSERT_EQ(d.results.frames.size(), 2u);
  EXPECT_EQ(d.results.frames[0].frame_number, 3);
  const std::vector<float>& kp = d.results.frames[1].people[0].kp;
  EXPECT_FLOAT_EQ(kp[3 * 5], 10.f);       // LShoulder
  EXPECT_FLOAT_EQ(kp[3 * 5 + 2], 1.f);    // no likelihood: present = 1
  EXPECT_FLOAT_EQ(kp[3 * 12 + 1], 40.f);  // RHip
  EXPECT_EQ(d.results.frames[0].people[0].kp[3 * 5 + 2], 0.f);
}

TEST(DeepLabCut, BadFilesAreErrorsThatSayWhere) {
  auto err = [](const std::string& csv) { return testing::ErrorOf([&] { (void)ParseDeepLabCutCsv(csv, "b.csv"); }); };
  const std::string head = "scorer,m,m,m\nbodyparts,nose,nose,nose\ncoords,x,y,likelihood\n";
  EXPECT_NE(err("frame,x\n1,2\n").find("not a DeepLabCut CSV header row"), std::string::npos);
  EXPECT_NE(err("scorer,m\n").find("no bodyparts and coords"), std::string::npos);
  EXPECT_NE(err(head).find("without data rows"), std::string::npos);
  EXPECT_NE(err(head + "0,1,2\n").find("line 4 has 3 cells"), std::string::npos);
  EXPECT_NE(err(head + "0,1,abc,0.5\n").find("line 4, column 3"), std::string::npos);
  EXPECT_NE(err(head + "0,1,inf,0.5\n").find("not a finite number"), std::string::npos);
  EXPECT_NE(err(head + "0,1,2,1.5\n").find("likelihood 1.5"), std::string::npos);
  EXPECT_NE(err(head + "4,1,2,0.5\n4,1,2,0.5\n").find("frame 4 appears twice"), std::string::npos);
  EXPECT_NE(err("scorer,m,m,m\nbodyparts,tail,tail,tail\ncoords,x,y,likelihood\n0,1,2,0.5\n").find("no DeepLabCut body part is a COCO-17"),
            std::string::npos);
  KeypointResultsOptions o;
  o.format = "halpe26";
  EXPECT_NE(testing::ErrorOf([&] { (void)ReadDeepLabCut(kFixtures + "/deeplabcut_single.csv", o); }).find("COCO-17"),
            std::string::npos);
}

}  // namespace
}  // namespace tripose
