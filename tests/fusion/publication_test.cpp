// The publication policy (fusion/localizer/publication.hpp): what the outputs carry, and when, on a clock the
// test drives.
#include "fusion/localizer/publication.hpp"

#include <gtest/gtest.h>

namespace {

using namespace rhpos::fusion;

constexpr int64_t kMs = 1'000'000;

FusedPose valid_pose(double t_s) {
  FusedPose p;
  p.t_s = t_s;
  p.x_m = 3.0;
  p.status = kStatusFusedValid | kStatusInsOk | kStatusLidarFixFresh;
  p.fix_age_s = 0.1;
  return p;
}

PublicationParams params() { return {.ins_timeout_s = 0.05, .ins_rate_hz = 200}; }

TEST(Publication, NothingGoesOutBeforeTheFirstPose) {
  Publication pub(params(), 41);
  EXPECT_FALSE(pub.any());
  EXPECT_FALSE(pub.on_idle(10'000 * kMs));
  EXPECT_FALSE(pub.wants_fix_pose(0)) << "a fix before any INS pose: the localizer's LiDAR-only pose goes out";
}

TEST(Publication, EveryNewPoseGoesOutWithTheNextSequence) {
  Publication pub(params(), 41);
  pub.on_new_pose(valid_pose(1.0), 1000 * kMs, false);
  EXPECT_EQ(pub.published().sequence, 42u) << "the heartbeat goes on from the base";
  EXPECT_EQ(pub.published().status, valid_pose(1.0).status);
  pub.on_new_pose(valid_pose(1.005), 1005 * kMs, false);
  EXPECT_EQ(pub.published().sequence, 43u);
  EXPECT_DOUBLE_EQ(pub.published().t_s, 1.005);
}

TEST(Publication, AFixPoseGoesOutOnlyWhileTheInsTalks) {
  Publication pub(params(), 0);
  pub.on_new_pose(valid_pose(1.0), 1000 * kMs, false);
  EXPECT_TRUE(pub.wants_fix_pose(1050 * kMs)) << "50 ms: the INS timeout, still talking";
  EXPECT_FALSE(pub.wants_fix_pose(1051 * kMs));
  pub.on_fix_pose(valid_pose(1.02), 1020 * kMs, false);
  EXPECT_EQ(pub.published().sequence, 2u);
  EXPECT_TRUE(pub.wants_fix_pose(1050 * kMs)) << "a fix pose is not an INS pose: the silence counts from the INS";
}

TEST(Publication, ASilentInputIsRepublishedStaleAtTheInsRate) {
  Publication pub(params(), 0);
  pub.on_new_pose(valid_pose(1.0), 1000 * kMs, false);
  EXPECT_FALSE(pub.on_idle(1050 * kMs)) << "within the INS timeout nothing is republished";
  EXPECT_EQ(pub.next_stale_ns(), 1050 * kMs + 1);
  ASSERT_TRUE(pub.on_idle(1051 * kMs));
  const FusedPose& stale = pub.published();
  EXPECT_EQ(stale.sequence, 2u) << "the heartbeat advances";
  EXPECT_EQ(stale.status & (kStatusFusedValid | kStatusInsOk | kStatusLidarFixFresh | kStatusLidarOnly), 0u);
  EXPECT_NE(stale.status & kStatusDegraded, 0u);
  EXPECT_NEAR(stale.fix_age_s, 0.1 + 0.051, 1e-9) << "the fix age grows with the silence";
  EXPECT_DOUBLE_EQ(stale.x_m, 3.0);
  EXPECT_FALSE(pub.on_idle(1055 * kMs)) << "one INS period (5 ms) between stale copies";
  ASSERT_TRUE(pub.on_idle(1056 * kMs));
  EXPECT_EQ(pub.published().sequence, 3u);
  EXPECT_NEAR(pub.published().fix_age_s, 0.1 + 0.056, 1e-9) << "each copy from the last real pose, not the last copy";
  // The inputs come back: a fresh pose, valid again.
  pub.on_new_pose(valid_pose(1.06), 1060 * kMs, false);
  EXPECT_EQ(pub.published().sequence, 4u);
  EXPECT_NE(pub.published().status & kStatusFusedValid, 0u);
  EXPECT_FALSE(pub.on_idle(1070 * kMs));
}

TEST(Publication, APoseInDisputeIsNeverValid) {
  Publication pub(params(), 0);
  pub.on_new_pose(valid_pose(1.0), 1000 * kMs, true);
  EXPECT_EQ(pub.published().status & kStatusFusedValid, 0u);
  EXPECT_NE(pub.published().status & kStatusDegraded, 0u);
  pub.on_fix_pose(valid_pose(1.01), 1010 * kMs, true);
  EXPECT_EQ(pub.published().status & kStatusFusedValid, 0u);
  pub.on_new_pose(valid_pose(1.02), 1020 * kMs, false);
  EXPECT_NE(pub.published().status & kStatusFusedValid, 0u) << "the dispute over, the filter's word stands";
}

TEST(Publication, APoseDescribingAnOldMomentIsNeverValid) {
  // The paper rig's INS timeout (0.5 s): a fix read 0.3 s into an INS silence is applied to the last
  // sample, so the pose it gives describes the machine 0.3 s ago. The controller has no pose time.
  Publication pub({.ins_timeout_s = 0.5, .ins_rate_hz = 100, .valid_max_age_s = 0.05}, 0);
  pub.on_new_pose(valid_pose(1.0), 1000 * kMs, false);
  EXPECT_NE(pub.published().status & kStatusFusedValid, 0u) << "a pose that goes out as it is made";
  ASSERT_TRUE(pub.wants_fix_pose(1300 * kMs));
  pub.on_fix_pose(valid_pose(1.0), 1300 * kMs, false);
  EXPECT_EQ(pub.published().status & kStatusFusedValid, 0u) << "0.3 s old: not valid";
  EXPECT_EQ(pub.published().status & kStatusInsOk, 0u) << "nor are the INS samples arriving as they should";
  EXPECT_NE(pub.published().status & kStatusDegraded, 0u);
  EXPECT_EQ(pub.aged(), 1u);
  pub.on_fix_pose(valid_pose(1.251), 1300 * kMs, false);
  EXPECT_NE(pub.published().status & kStatusFusedValid, 0u) << "49 ms old: valid";
  pub.on_new_pose(valid_pose(1.2489), 1300 * kMs, false);
  EXPECT_EQ(pub.published().status & kStatusFusedValid, 0u) << "51.1 ms old";
  EXPECT_EQ(pub.aged(), 2u);
  FusedPose not_valid = valid_pose(1.0);
  not_valid.status = kStatusDegraded | kStatusInsOk;
  pub.on_new_pose(not_valid, 1400 * kMs, false);
  EXPECT_EQ(pub.aged(), 2u) << "only poses the filter called valid are counted";
}

}  // namespace
