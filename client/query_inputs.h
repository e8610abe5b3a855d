// What `cpfloc-client localize` sends for each argument: an image file (OpenCV SIFT -> RootSIFT)
// or an image name in a COLMAP-schema feature database, with intrinsics from the flags or from
// an hloc query list naming the image.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "colmap/query_list.h"
#include "features/query_source.h"
#include "pipeline/query.h"
#include "util/status.h"

namespace cpfloc::client {

// --camera-model / --camera-params as a camera of unknown size (width = height = 0). nullopt
// when neither is given; InvalidArgument naming the flag for an unknown model, a model the API
// does not take, or the wrong number of parameters.
StatusOr<std::optional<colmap::Camera>> CameraFromFlags(const std::string& model_name,
                                                        const std::vector<double>& params);

struct QueryInputOptions {
  std::string features_path;  // COLMAP database: the inputs are image names in it
  std::string queries_path;   // optional hloc list: image size and intrinsics by name
  std::optional<colmap::Camera> camera;  // intrinsics from the flags; win over the list's
  SiftExtractionOptions sift;
};

class QueryInputs {
 public:
  static StatusOr<std::unique_ptr<QueryInputs>> Open(const QueryInputOptions& options);
  // An image path (or, with a database, an image name). Errors name the input.
  StatusOr<Query> Load(const std::string& input) const;

 private:
  QueryInputs() = default;
  // The list's entry for an image, matched by the whole string or its file name.
  const colmap::QueryEntry* FindEntry(const std::string& input) const;

  QueryInputOptions options_;
  std::unique_ptr<QuerySource> database_;
  std::vector<colmap::QueryEntry> entries_;
  std::unordered_map<std::string, size_t> entry_by_name_;
};

}  // namespace cpfloc::client
