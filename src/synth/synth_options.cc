#include "synth/synth_options.h"

#include <cmath>
#include <sstream>

#include <nlohmann/json.hpp>

namespace cpfloc::synth {
namespace {

std::string Describe(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

Status RangeError(const char* field, double value, double lo, double hi) {
  return InvalidArgumentError("SynthOptions." + std::string(field) + " = " + Describe(value) +
                              " is outside [" + Describe(lo) + ", " + Describe(hi) + "]");
}

// Closed range check that also rejects NaN.
bool InRange(double value, double lo, double hi) { return value >= lo && value <= hi; }

}  // namespace

const char* SynthCameraModelName(SynthCameraModel model) {
  return model == SynthCameraModel::kPinhole ? "PINHOLE" : "SIMPLE_RADIAL";
}

const char* RepeatedLayoutName(RepeatedLayout layout) {
  return layout == RepeatedLayout::kScattered ? "scattered" : "side-by-side";
}

Status SynthOptions::Validate() const {
  // Limits keep the generator within memory (about 1 KB per point all told) and the geometry
  // meaningful; they are far above Dubrovnik's 1.89 M points / 6,044 images.
  if (!InRange(static_cast<double>(num_points), 1, 50e6)) {
    return RangeError("num_points", static_cast<double>(num_points), 1, 50e6);
  }
  if (!InRange(num_images, 2, 200000)) return RangeError("num_images", num_images, 2, 200000);
  const double max_track = std::min(50.0, static_cast<double>(num_images));
  if (!InRange(mean_track_length, 2.0, max_track)) {
    return RangeError("mean_track_length", mean_track_length, 2.0, max_track);
  }
  if (!InRange(num_queries, 0, 100000)) return RangeError("num_queries", num_queries, 0, 100000);
  if (!InRange(image_width, 64, 20000)) return RangeError("image_width", image_width, 64, 20000);
  if (!InRange(image_height, 64, 20000)) return RangeError("image_height", image_height, 64, 20000);
  // Between a 160-degree and a 2-degree horizontal field of view.
  const double max_side = std::max(image_width, image_height);
  if (!InRange(focal_length_px, 0.1 * max_side, 30.0 * max_side)) {
    return RangeError("focal_length_px", focal_length_px, 0.1 * max_side, 30.0 * max_side);
  }
  if (query_focal_length_px != 0.0 &&
      !InRange(query_focal_length_px, 0.1 * max_side, 30.0 * max_side)) {
    return RangeError("query_focal_length_px", query_focal_length_px, 0.1 * max_side,
                      30.0 * max_side);
  }
  if (!InRange(radial_k, -0.2, 0.2)) return RangeError("radial_k", radial_k, -0.2, 0.2);
  if (camera_model == SynthCameraModel::kPinhole && radial_k != 0.0) {
    return InvalidArgumentError("SynthOptions.radial_k = " + Describe(radial_k) +
                                " must be 0 with camera_model PINHOLE (it has no distortion)");
  }
  if (!InRange(keypoint_noise_px, 0.0, 10.0)) {
    return RangeError("keypoint_noise_px", keypoint_noise_px, 0.0, 10.0);
  }
  if (!InRange(descriptor_noise, 0.0, 0.2)) {
    return RangeError("descriptor_noise", descriptor_noise, 0.0, 0.2);
  }
  if (!InRange(repeated_structure_fraction, 0.0, 1.0)) {
    return RangeError("repeated_structure_fraction", repeated_structure_fraction, 0.0, 1.0);
  }
  if (!InRange(repeated_group_size, 2, 1000)) {
    return RangeError("repeated_group_size", repeated_group_size, 2, 1000);
  }
  if (!InRange(repeated_prototype_noise, 0.0, 0.2)) {
    return RangeError("repeated_prototype_noise", repeated_prototype_noise, 0.0, 0.2);
  }
  if (!InRange(outlier_fraction, 0.0, 0.95)) {
    return RangeError("outlier_fraction", outlier_fraction, 0.0, 0.95);
  }
  if (query_outlier_fraction >= 0.0 && !InRange(query_outlier_fraction, 0.0, 0.999)) {
    return RangeError("query_outlier_fraction", query_outlier_fraction, 0.0, 0.999);
  }
  if (!InRange(features_per_query, 1, 1000000)) {
    return RangeError("features_per_query", features_per_query, 1, 1000000);
  }
  if (!InRange(cameras_per_facade_metre, 0.01, 10.0)) {
    return RangeError("cameras_per_facade_metre", cameras_per_facade_metre, 0.01, 10.0);
  }
  if (!InRange(max_view_distance_m, 10.0, 1000.0)) {
    return RangeError("max_view_distance_m", max_view_distance_m, 10.0, 1000.0);
  }
  if (!InRange(num_threads, 0, 1024)) return RangeError("num_threads", num_threads, 0, 1024);
  if (!InRange(trajectory_speed_mps, 0.0, 100.0)) {
    return RangeError("trajectory_speed_mps", trajectory_speed_mps, 0.0, 100.0);
  }
  if (!InRange(trajectory_fps, 0.1, 100.0)) return RangeError("trajectory_fps", trajectory_fps, 0.1, 100.0);
  if (!InRange(prior_noise_m, 0.0, 1000.0)) return RangeError("prior_noise_m", prior_noise_m, 0.0, 1000.0);
  if (!InRange(prior_radius_m, 0.1, 1e6)) return RangeError("prior_radius_m", prior_radius_m, 0.1, 1e6);
  return Status::Ok();
}

const char* SynthTrajectoryName(SynthTrajectory trajectory) {
  switch (trajectory) {
    case SynthTrajectory::kNone: return "none";
    case SynthTrajectory::kVehicle: return "vehicle";
    case SynthTrajectory::kPhone: return "phone";
  }
  return "none";
}

std::string SynthOptionsToJson(const SynthOptions& o) {
  nlohmann::ordered_json j;
  j["num_points"] = o.num_points;
  j["num_images"] = o.num_images;
  j["mean_track_length"] = o.mean_track_length;
  j["num_queries"] = o.num_queries;
  j["camera_model"] = SynthCameraModelName(o.camera_model);
  j["image_width"] = o.image_width;
  j["image_height"] = o.image_height;
  j["focal_length_px"] = o.focal_length_px;
  j["radial_k"] = o.radial_k;
  j["query_focal_length_px"] = o.query_focal_length_px;
  j["keypoint_noise_px"] = o.keypoint_noise_px;
  j["descriptor_noise"] = o.descriptor_noise;
  j["repeated_structure_fraction"] = o.repeated_structure_fraction;
  j["repeated_group_size"] = o.repeated_group_size;
  j["repeated_prototype_noise"] = o.repeated_prototype_noise;
  j["repeated_layout"] = RepeatedLayoutName(o.repeated_layout);
  j["outlier_fraction"] = o.outlier_fraction;
  j["query_outlier_fraction"] = o.EffectiveQueryOutlierFraction();
  j["features_per_query"] = o.features_per_query;
  j["cameras_per_facade_metre"] = o.cameras_per_facade_metre;
  j["max_view_distance_m"] = o.max_view_distance_m;
  j["descriptor_source_db"] = o.descriptor_source_db;
  j["outlier_descriptor_source_db"] = o.outlier_descriptor_source_db;
  j["seed"] = o.seed;
  j["binary"] = o.binary;
  j["queries_only"] = o.queries_only;
  j["trajectory"] = SynthTrajectoryName(o.trajectory);
  if (o.trajectory != SynthTrajectory::kNone) {
    j["trajectory_speed_mps"] = o.EffectiveTrajectorySpeed();
    j["trajectory_fps"] = o.trajectory_fps;
    j["prior_noise_m"] = o.prior_noise_m;
    j["prior_radius_m"] = o.prior_radius_m;
  }
  return j.dump(2) + "\n";
}

}  // namespace cpfloc::synth
