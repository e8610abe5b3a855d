// `cpfloc-client localize`: images (or feature-database entries) through the server; prints the
// pose, inliers and the pipeline's diagnostics, human-readable or as JSON lines.
#pragma once

#include <string>
#include <vector>

#include "client/connection_options.h"
#include "client/query_inputs.h"
#include "client/remote_result.h"

namespace cpfloc::client {

struct LocalizeToolOptions {
  ConnectionOptions connection;
  RequestSettings request;
  QueryInputOptions inputs;
  std::string camera_model;           // --camera-model
  std::vector<double> camera_params;  // --camera-params
  std::vector<std::string> images;    // paths, or names in --features
  bool json = false;
  std::string priors_path;  // optional: name x y z radius_m [...]; name = the argument or its file name
};

// Exit codes: 0 every image localized; 2 answered but some not localized; 1 an error (bad
// input, unknown model, unreachable server), with a message on stderr.
int RunLocalizeTool(LocalizeToolOptions options);

// The human-readable block `localize` prints for one answer.
std::string FormatResult(const std::string& input, const RemoteResult& result);

}  // namespace cpfloc::client
