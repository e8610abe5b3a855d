// The castle-P30 map built once per test process, its query sets, and pose-error helpers for
// the localizer's end-to-end tests (tests/pipeline, tests/features).
#pragma once

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "colmap/query_list.h"
#include "model/model.h"
#include "pipeline/localization_result.h"
#include "pipeline/localizer.h"
#include "pipeline/query.h"

namespace cpfloc::testing {

inline constexpr const char* kCastleDataset = "strecha_castle_p30";
inline constexpr const char* kCastleP19Dataset = "strecha_castle_p19_on_p30";
inline constexpr const char* kFountainDataset = "strecha_fountain_p11";
inline constexpr const char* kSouthBuildingDataset = "south_building";

// A model built on first use (cached per test binary, see castle_test_data.cc). Fails the
// calling test (ADD_FAILURE) and returns nullptr when the build or the open fails.
struct MapModel {
  std::string path;  // the model file
  std::shared_ptr<const Model> model;
};
using CastleModel = MapModel;
// The castle-P30 model.
const CastleModel* GetCastleModel(const std::string& castle_dir);
// Build options a test pins where its bars were measured on another build than the default.
struct MapBuildOverrides {
  uint32_t descriptors_per_word = 0;  // 0: BuildOptions' default
};
// The model of the `map/` folders of `dataset_dirs`, one reconstruction each (the first keeps
// its frame, default scene gap), under the cache name `name` (one name per set of overrides).
const MapModel* GetMapModel(const std::string& name, const std::vector<std::string>& dataset_dirs,
                            const MapBuildOverrides& overrides = {});

// One query of a set: its list entry and its features loaded through QuerySource.
struct NamedQuery {
  colmap::QueryEntry entry;
  Query query;
};
// Reads `dataset_dir`/queries/queries_with_intrinsics.txt and loads every query from
// `features_path` (the query DB by default). Empty + ADD_FAILURE on error.
std::vector<NamedQuery> LoadQuerySet(const std::string& dataset_dir,
                                     const std::string& features_path = "");

// name -> reference cam_from_world from `dataset_dir`/queries/reference_poses.txt.
struct ReferencePose {
  Eigen::Quaterniond cam_from_world_rotation;
  Eigen::Vector3d cam_from_world_translation;
};
std::map<std::string, ReferencePose> LoadReferencePoses(const std::string& dataset_dir);

struct PoseError {
  double position_m = 0;  // distance between the camera centres
  double rotation_deg = 0;  // angle of R_est R_ref^T (quaternion sign handled)
};
PoseError ComputePoseError(const Eigen::Quaterniond& rotation, const Eigen::Vector3d& translation,
                           const ReferencePose& reference);
PoseError ComputePoseError(const LocalizationResult& result, const ReferencePose& reference);

double Median(std::vector<double> values);

// Localizes every query of `queries` with `localizer` and `options`; per query the result (or
// an ADD_FAILURE for an error status).
std::vector<LocalizationResult> LocalizeAll(const Localizer& localizer,
                                            const std::vector<NamedQuery>& queries,
                                            const LocalizerOptions& options);

// Per-query errors against the references (a query that did not localize gets +inf), printed
// as a table under `label`. Returns the errors in query order.
std::vector<PoseError> EvaluateAndPrint(const std::string& label,
                                        const std::vector<NamedQuery>& queries,
                                        const std::vector<LocalizationResult>& results,
                                        const std::map<std::string, ReferencePose>& references);

// Fixture: the castle model, a Localizer with default options, the castle queries and their
// references. Skips (or fails under CI) when the dataset is missing.
class CastleTest : public ::testing::Test {
 protected:
  void SetUp() override;

  std::string castle_dir_;
  const CastleModel* castle_ = nullptr;
  std::unique_ptr<Localizer> localizer_;
  std::vector<NamedQuery> queries_;
  std::map<std::string, ReferencePose> references_;
};

}  // namespace cpfloc::testing
