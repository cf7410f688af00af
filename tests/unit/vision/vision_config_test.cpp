// The vision node's configuration: the schema's defaults are the core's, the shipped file
// documents every setting at its default, enums map, and a bad value stops the node with the
// file position (exit 2).
#include "vision_config.h"

#include <google/protobuf/descriptor.h>
#include <gtest/gtest.h>

#include "flowindi/runtime/config.h"
#include "test_support.h"

namespace flowindi::vision {
namespace {

using flowindi::config::VisionConfig;

// Every field of every settings message (not node) is set in the file.
void ExpectEveryFieldSet(const google::protobuf::Message& root) {
  const auto* descriptor = root.GetDescriptor();
  const auto* reflection = root.GetReflection();
  for (int i = 0; i < descriptor->field_count(); ++i) {
    const auto* field = descriptor->field(i);
    if (field->name() == "node") continue;
    ASSERT_EQ(field->type(), google::protobuf::FieldDescriptor::TYPE_MESSAGE) << field->name();
    EXPECT_TRUE(reflection->HasField(root, field)) << field->name();
    const auto& sub = reflection->GetMessage(root, field);
    for (int j = 0; j < sub.GetDescriptor()->field_count(); ++j) {
      const auto* leaf = sub.GetDescriptor()->field(j);
      EXPECT_TRUE(sub.GetReflection()->HasField(sub, leaf)) << field->name() << "." << leaf->name();
    }
  }
}

TEST(VisionConfig, SchemaDefaultsAreTheCoresDefaults) {
  EXPECT_TRUE(ToParams(VisionConfig()) == VisionParams());
  const VisionNodeSettings settings = ToNodeSettings(VisionConfig());
  EXPECT_EQ(settings.imu_wait_s, VisionNodeSettings().imu_wait_s);
  EXPECT_EQ(settings.imu_history, VisionNodeSettings().imu_history);
  EXPECT_NO_THROW(ToParams(VisionConfig()).Validate());
}

TEST(VisionConfig, TheShippedFileSetsEverySettingToItsDefault) {
  const auto file = runtime::LoadConfigFile<VisionConfig>(flowindi::testing::SourceDir() +
                                                          "/deploy/config/vision.pbtxt");
  ExpectEveryFieldSet(file.message);
  EXPECT_TRUE(ToParams(file.message) == VisionParams());
}

TEST(VisionConfig, TheTerrainFileDiffersFromTheDefaultsByTheSlopeCorrectionAndItsFitOnly) {
  const auto file = runtime::LoadConfigFile<VisionConfig>(flowindi::testing::SourceDir() +
                                                          "/deploy/config/vision_terrain.pbtxt");
  ExpectEveryFieldSet(file.message);
  VisionParams params = ToParams(file.message);
  EXPECT_DOUBLE_EQ(params.divergence.slope_compensation, 1.0);
  EXPECT_NO_THROW(params.Validate());
  EXPECT_EQ(params.divergence.fit, DivergenceFit::kRobustAffine);
  params.divergence.slope_compensation = 0.0;
  params.divergence.fit = VisionParams().divergence.fit;
  EXPECT_TRUE(params == VisionParams());
}

TEST(VisionConfig, EnumsAndValuesMap) {
  VisionConfig config;
  config.mutable_flow()->set_lateral_statistic(VisionConfig::MEAN);
  config.mutable_divergence()->set_statistic(VisionConfig::MEDIAN);
  config.mutable_derotation()->set_source(flowindi::config::VisionDerotation::ATTITUDE);
  config.mutable_derotation()->set_frame(flowindi::config::VisionDerotation::PREVIOUS_CAMERA);
  config.mutable_derotation()->set_require_imu(false);
  config.mutable_detection()->set_target_corners(100);
  config.mutable_tracking()->set_window_px(15);
  config.mutable_divergence()->set_fit(flowindi::config::VisionDivergence::ROBUST_AFFINE);
  const VisionParams p = ToParams(config);
  EXPECT_EQ(p.flow.lateral_statistic, FlowStatistic::kMean);
  EXPECT_EQ(p.divergence.statistic, FlowStatistic::kMedian);
  EXPECT_EQ(p.derotation.source, RotationSource::kAttitude);
  EXPECT_EQ(p.derotation.frame, DerotationFrame::kPreviousCamera);
  EXPECT_FALSE(p.derotation.require_rotation);
  EXPECT_EQ(p.detection.target_corners, 100u);
  EXPECT_EQ(p.tracking.window_px, 15u);
  EXPECT_EQ(p.divergence.fit, DivergenceFit::kRobustAffine);
  config.mutable_divergence()->set_fit(flowindi::config::VisionDivergence::PAIRS);
  EXPECT_EQ(ToParams(config).divergence.fit, DivergenceFit::kPairs);
}

TEST(VisionConfig, ABadValueStopsTheNodeNamingItsPosition) {
  // GIVEN a config whose third line sets an even LK window
  flowindi::testing::TempDir dir;
  const std::string path = dir.WriteFile("vision.pbtxt", "# bad\ntracking {\n  window_px: 12\n}\n");
  // WHEN the node starts with it
  const auto result = flowindi::testing::RunCommand(flowindi::testing::Binary("flowindi_vision"),
                                                    {"--config", path});
  // THEN it refuses with exit 2, naming the field, the rule and the position
  EXPECT_EQ(result.exit_status, 2);
  EXPECT_NE(result.err.find("vision.tracking.window_px must be odd and in [5, 41], got 12 at " +
                            path + ":3:3"),
            std::string::npos)
      << result.err;
  // AND a value out of its range, in another section
  const std::string path2 = dir.WriteFile("vision2.pbtxt", "detection {\n  target_corners: 2\n}\n");
  const auto result2 = flowindi::testing::RunCommand(flowindi::testing::Binary("flowindi_vision"),
                                                     {"--config", path2});
  EXPECT_EQ(result2.exit_status, 2);
  EXPECT_NE(result2.err.find("vision.detection.target_corners must be in [4, 500], got 2 at " +
                             path2 + ":2:3"),
            std::string::npos)
      << result2.err;
}

}  // namespace
}  // namespace flowindi::vision
