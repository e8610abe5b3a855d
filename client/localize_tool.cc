#include "client/localize_tool.h"

#include <cstdio>
#include <filesystem>
#include <sstream>
#include <unordered_map>

#include "client/localization_client.h"
#include "pipeline/prior_file.h"

namespace cpfloc::client {

namespace {

int Fail(const std::string& message) {
  std::fprintf(stderr, "cpfloc-client localize: %s\n", message.c_str());
  return 1;
}

uint64_t Count(const nlohmann::json& diagnostics, const char* field) {
  const auto it = diagnostics.find(field);
  return it != diagnostics.end() && it->is_number() ? it->get<uint64_t>() : 0;
}

double Number(const nlohmann::json& diagnostics, const char* field) {
  const auto it = diagnostics.find(field);
  return it != diagnostics.end() && it->is_number() ? it->get<double>() : 0.0;
}

}  // namespace

std::string FormatResult(const std::string& input, const RemoteResult& r) {
  std::ostringstream out;
  out.setf(std::ios::fixed);
  out.precision(6);
  if (r.success) {
    out << input << ": localized, " << r.num_inliers << " inliers (model " << r.model << " version "
        << r.model_version << ")\n";
    const auto& q = r.cam_from_world_rotation;
    const auto& t = r.cam_from_world_translation;
    out << "  cam_from_world  q (w x y z) = " << q.w() << " " << q.x() << " " << q.y() << " " << q.z() << "\n";
    out << "                  t (x y z)   = " << t.x() << " " << t.y() << " " << t.z() << "\n";
    out << "  camera centre   " << r.camera_center.x() << " " << r.camera_center.y() << " " << r.camera_center.z()
        << "\n";
    out.precision(1);
    const bool focal_known = r.diagnostics.value("focal_known", false);
    out << "  focal length    " << r.focal_length << " px (" << (focal_known ? "given" : "estimated");
    if (r.focal_stddev_px > 0) out << ", +- " << r.focal_stddev_px << " px";
    out << ")\n";
    if (r.depth_stddev_m > 0) {
      out.precision(3);
      out << "  depth sigma     " << r.depth_stddev_m << " m along the optical axis\n";
      out.precision(1);
    }
  } else {
    out << input << ": not localized: " << r.failure_reason << " (model " << r.model << " version "
        << r.model_version << ")\n";
  }
  const auto& d = r.diagnostics;
  out << "  cascade         " << Count(d, "num_query_descriptors") << " features -> " << Count(d, "num_matches")
      << " matches -> " << Count(d, "num_ratio_test_passed") << " after ratio test -> " << Count(d, "num_pool")
      << " pool (" << Count(d, "num_feature_confident") << " FC) -> " << Count(d, "num_images_ranked")
      << " images -> " << Count(d, "num_selected") << " selected -> " << Count(d, "auxiliary_inliers")
      << " auxiliary inliers -> " << Count(d, "num_geometry_filtered") << " geometry-filtered -> "
      << Count(d, "final_inliers") << " final inliers\n";
  out.precision(1);
  out << "  time            " << r.latency_ms << " ms round trip; server " << r.server_total_ms << " ms (queue "
      << r.server_queue_wait_ms << ", compute " << r.server_compute_ms << ", pipeline "
      << Number(d, "pipeline_total_ms") << ")";
  if (r.attempts > 1) out << "; " << r.attempts << " attempts";
  out << "\n";
  return out.str();
}

int RunLocalizeTool(LocalizeToolOptions o) {
  if (o.images.empty()) return Fail("no IMAGE given");
  auto camera = CameraFromFlags(o.camera_model, o.camera_params);
  if (!camera.ok()) return Fail(camera.status().ToString());
  o.inputs.camera = *camera;
  auto inputs = QueryInputs::Open(o.inputs);
  if (!inputs.ok()) return Fail(inputs.status().ToString());
  auto client = LocalizationClient::Create(o.connection);
  if (!client.ok()) return Fail(client.status().ToString());
  std::unordered_map<std::string, LocationPrior> priors;
  if (!o.priors_path.empty()) {
    auto read = ReadPriorFile(o.priors_path);
    if (!read.ok()) return Fail(read.status().ToString());
    priors = std::move(read).value();
  }

  int exit_code = 0;
  for (size_t i = 0; i < o.images.size(); ++i) {
    const std::string& input = o.images[i];
    auto error = [&](const Status& status) {
      if (o.json) std::printf("%s\n", nlohmann::json{{"image", input}, {"error", status.ToString()}}.dump().c_str());
      std::fprintf(stderr, "cpfloc-client localize: %s\n", status.ToString().c_str());
      exit_code = 1;
    };
    auto query = (*inputs)->Load(input);
    if (!query.ok()) {
      error(query.status());
      continue;
    }
    auto prior = priors.find(input);
    if (prior == priors.end()) prior = priors.find(std::filesystem::path(input).filename().string());
    if (prior != priors.end()) query->prior = prior->second;
    auto result = (*client)->Localize(query->view(), o.request, std::to_string(i));
    if (!result.ok()) {
      error(result.status());
      // Nothing else will get through a server that is unreachable or lacks the model.
      if (result.status().code() == StatusCode::kUnavailable || result.status().code() == StatusCode::kNotFound) break;
      continue;
    }
    if (!result->success && exit_code == 0) exit_code = 2;
    if (o.json) {
      nlohmann::json line{{"image", input}};
      line.update(RemoteResultToJson(*result));
      std::printf("%s\n", line.dump().c_str());
    } else {
      std::printf("%s", FormatResult(input, *result).c_str());
    }
    std::fflush(stdout);
  }
  return exit_code;
}

}  // namespace cpfloc::client
