#include "synth/synth_options.h"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>

namespace cpfloc::synth {
namespace {

TEST(SynthOptionsTest, DefaultsAreValid) { EXPECT_TRUE(SynthOptions().Validate().ok()); }

TEST(SynthOptionsTest, DubrovnikScaleIsValid) {
  SynthOptions options;
  options.num_points = 1890000;
  options.num_images = 6044;
  options.features_per_query = 5000;
  EXPECT_TRUE(options.Validate().ok());
}

// Each bad value must fail with a message naming the field and the offending value.
void ExpectRejected(const SynthOptions& options, const std::string& field, const std::string& value) {
  const Status status = options.Validate();
  ASSERT_FALSE(status.ok()) << field;
  EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find(field), std::string::npos) << status.message();
  EXPECT_NE(status.message().find(value), std::string::npos) << status.message();
}

TEST(SynthOptionsTest, RejectsBadFieldsByName) {
  SynthOptions o;
  o.num_points = 0;
  ExpectRejected(o, "num_points", "0");
  o = {};
  o.num_images = 1;
  ExpectRejected(o, "num_images", "1");
  o = {};
  o.query_focal_length_px = 50.0;
  ExpectRejected(o, "query_focal_length_px", "50");
  o = {};
  o.mean_track_length = 1.5;
  ExpectRejected(o, "mean_track_length", "1.5");
  o = {};
  o.num_images = 4;
  o.mean_track_length = 5;  // cannot exceed the number of images
  ExpectRejected(o, "mean_track_length", "5");
  o = {};
  o.image_width = 10;
  ExpectRejected(o, "image_width", "10");
  o = {};
  o.focal_length_px = std::numeric_limits<double>::quiet_NaN();
  ExpectRejected(o, "focal_length_px", "nan");
  o = {};
  o.keypoint_noise_px = -1;
  ExpectRejected(o, "keypoint_noise_px", "-1");
  o = {};
  o.descriptor_noise = 0.5;
  ExpectRejected(o, "descriptor_noise", "0.5");
  o = {};
  o.repeated_structure_fraction = 1.5;
  ExpectRejected(o, "repeated_structure_fraction", "1.5");
  o = {};
  o.repeated_group_size = 1;
  ExpectRejected(o, "repeated_group_size", "1");
  o = {};
  o.outlier_fraction = 0.99;
  ExpectRejected(o, "outlier_fraction", "0.99");
  o = {};
  o.features_per_query = 0;
  ExpectRejected(o, "features_per_query", "0");
  o = {};
  o.max_view_distance_m = 5;
  ExpectRejected(o, "max_view_distance_m", "5");
  o = {};
  o.camera_model = SynthCameraModel::kPinhole;  // default k = -0.01 makes no sense there
  ExpectRejected(o, "radial_k", "PINHOLE");
  o.radial_k = 0.0;
  EXPECT_TRUE(o.Validate().ok());
}

TEST(SynthOptionsTest, JsonNamesEveryKnobAndTheSeed) {
  SynthOptions options;
  options.seed = 4242;
  const std::string json = SynthOptionsToJson(options);
  EXPECT_NE(json.find("\"seed\": 4242"), std::string::npos) << json;
  EXPECT_NE(json.find("\"num_points\": 20000"), std::string::npos) << json;
  EXPECT_NE(json.find("\"camera_model\": \"SIMPLE_RADIAL\""), std::string::npos) << json;
  EXPECT_NE(json.find("\"outlier_fraction\""), std::string::npos) << json;
}

}  // namespace
}  // namespace cpfloc::synth
