// Helpers of the build tests: small synthetic COLMAP maps written to temp dirs, an independent
// recomputation of what a model built from given inputs must hold, and running the cpfloc CLI.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "colmap/database.h"
#include "colmap/reconstruction.h"
#include "model/model_content.h"
#include "util/status.h"

namespace cpfloc::build_testing {

// A map as the builder sees it: a reconstruction and, per image id, the descriptors of its
// points2D (RootSIFT, COLMAP uint8 quantisation).
struct Scene {
  colmap::Reconstruction reconstruction;
  std::map<uint32_t, std::vector<uint8_t>> descriptors;  // image id -> num points2D x 128
};

struct SceneOptions {
  uint32_t num_images = 6;
  uint32_t num_points = 300;
  uint32_t untriangulated_per_image = 20;  // keypoints in no track
  uint64_t seed = 7;
  // Added to every point: georeferenced-like coordinates exercise the double origin.
  double coordinate_offset[3] = {512345.0, 4123456.0, 250.0};
};

// Points tracked in 2-4 images (sometimes twice in the same image), each observation's
// descriptor a noisy copy of its point's prototype, so several observations of a point often
// share a word. Image ids are 1 + 2 i (not dense) and camera id 3.
Scene MakeScene(const SceneOptions& options = {});

// COLMAP uint8 RootSIFT -> COLMAP uint8 L2 SIFT (square, L2-normalise, x512, round, clamp 255),
// the descriptor COLMAP stores with --descriptor_normalization l2.
std::vector<uint8_t> RootSiftToL2Sift(const std::vector<uint8_t>& root_sift);

enum class SparseFormat { kText, kBinary };

struct WrittenScene {
  std::string sparse_dir;
  std::string database_path;
};

// Writes dir/sparse (text or binary) and dir/database.db. Descriptors are written as given
// (`descriptors` overrides scene.descriptors when non-null). Fails the calling test on error.
WrittenScene WriteScene(const Scene& scene, const std::string& dir,
                        SparseFormat format = SparseFormat::kText,
                        const std::map<uint32_t, std::vector<uint8_t>>* descriptors = nullptr);

// Writes a database holding the reconstruction's cameras and images with these descriptors.
void WriteDatabase(const colmap::Reconstruction& reconstruction,
                   const std::map<uint32_t, std::vector<uint8_t>>& descriptors,
                   const std::string& path);

// Reads every image's descriptors from a database (image id -> rows x 128).
std::map<uint32_t, std::vector<uint8_t>> ReadAllDescriptors(const colmap::FeatureDatabase& db,
                                                            const colmap::Reconstruction& r);

// Checks `content` against an independent recomputation from the inputs: images, cameras,
// points (origin + offset), visibility (distinct images per point), |P^d| per image, and every
// inverted-file entry: one per (point, word) over the words the quantizer (with
// `coarse_probes`) assigns to the point's observations, its signature the one of the rounded
// integer mean descriptor. Thresholds are checked to be medians of their word's entries.
// `descriptors` are the RootSIFT descriptors the builder must have used. Reports failures
// through gtest; returns the number of entries checked.
uint64_t ExpectContentMatchesInputs(const ModelContent& content,
                                    const colmap::Reconstruction& reconstruction,
                                    const std::map<uint32_t, std::vector<uint8_t>>& descriptors,
                                    uint32_t coarse_probes);

// Reads a model file back into arrays (checksums verified). Fails the calling test on error.
ModelContent ReadModelFile(const std::string& path);

// Every array of two contents equal (metadata_json not compared).
void ExpectSameArrays(const ModelContent& a, const ModelContent& b);

// Result of running the cpfloc binary.
struct CommandResult {
  int exit_code = -1;  // -1: did not exit normally
  std::string output;  // stdout and stderr together
};

// Runs `cpfloc <arguments>` (arguments are passed through the shell; quote paths with Quote).
CommandResult RunCpfloc(const std::string& arguments);
std::string Quote(const std::string& text);

// Names of the entries of a directory (sorted).
std::vector<std::string> ListDirectory(const std::string& dir);
// Whole file as bytes ("" when it cannot be read).
std::string ReadFileBytes(const std::string& path);

}  // namespace cpfloc::build_testing
