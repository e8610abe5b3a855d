// Where a query's features come from: a COLMAP-schema feature database (looked up by image
// name) or a folder of images (OpenCV SIFT -> RootSIFT).
#pragma once

#include <memory>
#include <mutex>
#include <string>
#include <unordered_map>

#include "colmap/database.h"
#include "colmap/query_list.h"
#include "features/sift_extractor.h"
#include "pipeline/query.h"
#include "util/status.h"

namespace cpfloc {

class QuerySource {
 public:
  // A path ending in ".db" (or any regular file) is a database; a directory is an image folder.
  static StatusOr<std::unique_ptr<QuerySource>> Open(const std::string& path,
                                                     const SiftExtractionOptions& sift = {});

  // The query's features, its image size (from the list's camera, else from the image / the
  // database camera) and its intrinsics when the list gives them. NotFound naming the image when
  // the source has no such image. Thread-safe for image folders; database reads are serialised.
  StatusOr<Query> Load(const colmap::QueryEntry& entry) const;

 private:
  QuerySource() = default;
  std::string path_;
  SiftExtractionOptions sift_;
  std::unique_ptr<colmap::FeatureDatabase> database_;
  std::unordered_map<std::string, colmap::DatabaseImage> images_by_name_;
  std::unordered_map<uint32_t, colmap::Camera> cameras_by_id_;
  mutable std::mutex database_mutex_;
};

}  // namespace cpfloc
