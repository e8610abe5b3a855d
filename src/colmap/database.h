// The COLMAP SQLite feature database (schema of COLMAP 3.8): cameras, images, keypoints,
// descriptors. Read-only access for `cpfloc build` / `localize`; a writer for `cpfloc synth`.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "colmap/reconstruction.h"
#include "util/status.h"

struct sqlite3;

namespace cpfloc::colmap {

struct DatabaseImage {
  uint32_t image_id = 0;
  std::string name;
  uint32_t camera_id = 0;
};

// Keypoints as stored: `num_keypoints` rows of `cols` floats (2, 4 or 6; x y first).
struct Keypoints {
  uint32_t num_keypoints = 0;
  uint32_t cols = 0;
  std::vector<float> data;  // num_keypoints x cols
  float x(uint32_t i) const { return data[static_cast<size_t>(i) * cols]; }
  float y(uint32_t i) const { return data[static_cast<size_t>(i) * cols + 1]; }
};

// Descriptors as stored: num_descriptors x 128 uint8.
struct Descriptors {
  uint32_t num_descriptors = 0;
  std::vector<uint8_t> data;
};

class FeatureDatabase {
 public:
  // Opens an existing database read-only (file:PATH?mode=ro; never writes, works in read-only dirs).
  static StatusOr<std::unique_ptr<FeatureDatabase>> OpenReadOnly(const std::string& path);
  // Creates a new database with COLMAP 3.8's schema; fails if the file exists.
  static StatusOr<std::unique_ptr<FeatureDatabase>> Create(const std::string& path);
  ~FeatureDatabase();
  FeatureDatabase(const FeatureDatabase&) = delete;
  FeatureDatabase& operator=(const FeatureDatabase&) = delete;

  const std::string& path() const { return path_; }

  StatusOr<std::vector<Camera>> ReadCameras() const;
  StatusOr<std::vector<DatabaseImage>> ReadImages() const;
  // Errors name the file, the table and the image id (missing row, wrong cols, blob size).
  StatusOr<Keypoints> ReadKeypoints(uint32_t image_id) const;
  StatusOr<Descriptors> ReadDescriptors(uint32_t image_id) const;

  // Writers (only on a database from Create()). Ids are given explicitly.
  // prior_focal_length is written as 1: cameras written here carry known intrinsics.
  Status WriteCamera(const Camera& camera);
  Status WriteCamera(const Camera& camera, bool prior_focal_length);
  Status WriteImage(const DatabaseImage& image);
  Status WriteKeypoints(uint32_t image_id, const Keypoints& keypoints);
  Status WriteDescriptors(uint32_t image_id, const Descriptors& descriptors);
  Status BeginTransaction();
  Status CommitTransaction();
  // Discards the writes since BeginTransaction (also done on destruction of an open transaction).
  Status RollbackTransaction();

  // Image ids that have a keypoints / descriptors row (sorted).
  StatusOr<std::vector<uint32_t>> ReadKeypointImageIds() const;
  StatusOr<std::vector<uint32_t>> ReadDescriptorImageIds() const;

 private:
  FeatureDatabase(std::string path, sqlite3* db) : path_(std::move(path)), db_(db) {}
  Status Execute(const char* sql, const std::string& what);
  Status RequireWritable(const char* operation) const;
  StatusOr<std::vector<uint32_t>> ReadImageIds(const char* table) const;
  std::string path_;
  sqlite3* db_;
  bool writable_ = false;
  bool in_transaction_ = false;
};

}  // namespace cpfloc::colmap
