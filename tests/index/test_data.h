// Shared helpers of the index tests: synthetic clustered descriptors, exact distances, and the
// castle map / query descriptors read straight from COLMAP's SQLite databases.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "model/views.h"

namespace cpfloc::testing {

// Squared L2 distance in double between a uint8 descriptor and a float centroid.
double ExactSquaredDistance(const uint8_t* descriptor, const float* centroid);

// Index of the exactly nearest word (double precision, all words), and its distance.
uint32_t BruteForceNearestWord(const VocabularyView& vocabulary, const uint8_t* descriptor,
                               double* distance = nullptr);

// Float-rounding allowance for comparing a float score against the exact distance: the kernels
// sum 128 products in float, so the error is below 128 * 2^-24 * (|x|^2 + |c|^2) per term
// family; 2e-5 * (|x|^2 + |c|^2) bounds it.
double DistanceTolerance(const uint8_t* descriptor, const float* centroid);

// All descriptors (rows x 128 uint8) of a COLMAP database, images in id order; empty on failure
// (with `error` set).
std::vector<uint8_t> ReadAllDescriptors(const std::string& database_path, std::string* error);

// The castle dataset's map and query descriptors (DATASET/map/database.db and
// DATASET/queries/query_features.db); false (with `error` set) when either cannot be read.
struct CastleDescriptors {
  std::vector<uint8_t> map;
  std::vector<uint8_t> queries;
};
bool ReadCastleDescriptors(const std::string& dataset, CastleDescriptors* out, std::string* error);

}  // namespace cpfloc::testing
