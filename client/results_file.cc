#include "client/results_file.h"

#include <cstdio>
#include <fstream>
#include <iomanip>

namespace cpfloc::client {

Status WriteResultsFile(const std::vector<QueryOutcome>& outcomes, const std::string& path) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp);
    if (!out) return FailedPreconditionError("cannot write results file '" + path + "'");
    out << std::setprecision(17);
    for (const QueryOutcome& outcome : outcomes) {
      if (!outcome.error.ok()) {
        out << "# FAILED " << outcome.name << ": " << outcome.error.ToString() << "\n";
      } else if (!outcome.result.success) {
        out << "# FAILED " << outcome.name << ": " << outcome.result.failure_reason << "\n";
      } else {
        const auto& q = outcome.result.cam_from_world_rotation;
        const auto& t = outcome.result.cam_from_world_translation;
        out << outcome.name << " " << q.w() << " " << q.x() << " " << q.y() << " " << q.z() << " " << t.x()
            << " " << t.y() << " " << t.z() << "\n";
      }
    }
    if (!out.flush()) return FailedPreconditionError("cannot write results file '" + path + "'");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    return FailedPreconditionError("cannot move '" + tmp + "' to results file '" + path + "'");
  }
  return Status::Ok();
}

Status WriteDiagnosticsFile(const std::vector<QueryOutcome>& outcomes, const std::string& path) {
  std::ofstream out(path);
  if (!out) return FailedPreconditionError("cannot write diagnostics file '" + path + "'");
  for (const QueryOutcome& outcome : outcomes) {
    nlohmann::json line;
    line["name"] = outcome.name;
    if (!outcome.error.ok()) {
      line["success"] = false;
      line["error"] = outcome.error.ToString();
    } else {
      line.update(RemoteResultToJson(outcome.result));
      // The keys `cpfloc eval --diagnostics` reads, as `cpfloc localize --diagnostics` names them.
      if (!outcome.result.inlier_keypoint_indices.empty()) {
        line["inlier_query_indices"] = outcome.result.inlier_keypoint_indices;
      }
      line["timings_ms"] = {{"total", outcome.result.latency_ms},
                            {"server_total", outcome.result.server_total_ms},
                            {"server_queue_wait", outcome.result.server_queue_wait_ms}};
    }
    out << line.dump() << "\n";
  }
  if (!out.flush()) return FailedPreconditionError("cannot write diagnostics file '" + path + "'");
  return Status::Ok();
}

}  // namespace cpfloc::client
