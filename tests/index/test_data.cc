#include "index/test_data.h"

#include <sqlite3.h>

#include <limits>

namespace cpfloc::testing {

double ExactSquaredDistance(const uint8_t* descriptor, const float* centroid) {
  double sum = 0.0;
  for (int d = 0; d < 128; ++d) {
    const double diff = static_cast<double>(descriptor[d]) - static_cast<double>(centroid[d]);
    sum += diff * diff;
  }
  return sum;
}

uint32_t BruteForceNearestWord(const VocabularyView& vocabulary, const uint8_t* descriptor,
                               double* distance) {
  uint32_t best = 0;
  double best_distance = std::numeric_limits<double>::infinity();
  for (uint32_t w = 0; w < vocabulary.num_words; ++w) {
    const double d = ExactSquaredDistance(descriptor, vocabulary.word_centroids.data() + w * 128);
    if (d < best_distance) {
      best_distance = d;
      best = w;
    }
  }
  if (distance != nullptr) *distance = best_distance;
  return best;
}

double DistanceTolerance(const uint8_t* descriptor, const float* centroid) {
  double norms = 0.0;
  for (int d = 0; d < 128; ++d) {
    norms += static_cast<double>(descriptor[d]) * descriptor[d] +
             static_cast<double>(centroid[d]) * centroid[d];
  }
  return 2e-5 * norms;
}

std::vector<uint8_t> ReadAllDescriptors(const std::string& database_path, std::string* error) {
  std::vector<uint8_t> out;
  sqlite3* db = nullptr;
  const std::string uri = "file:" + database_path + "?mode=ro";
  if (sqlite3_open_v2(uri.c_str(), &db, SQLITE_OPEN_READONLY | SQLITE_OPEN_URI, nullptr) !=
      SQLITE_OK) {
    *error = "cannot open " + database_path;
    sqlite3_close(db);
    return out;
  }
  sqlite3_stmt* statement = nullptr;
  const char* sql = "SELECT rows, cols, data FROM descriptors ORDER BY image_id";
  if (sqlite3_prepare_v2(db, sql, -1, &statement, nullptr) != SQLITE_OK) {
    *error = std::string("prepare failed: ") + sqlite3_errmsg(db);
    sqlite3_close(db);
    return out;
  }
  while (sqlite3_step(statement) == SQLITE_ROW) {
    const int rows = sqlite3_column_int(statement, 0);
    const int cols = sqlite3_column_int(statement, 1);
    const auto* data = static_cast<const uint8_t*>(sqlite3_column_blob(statement, 2));
    const int bytes = sqlite3_column_bytes(statement, 2);
    if (cols != 128 || bytes != rows * cols) {
      *error = "unexpected descriptor blob in " + database_path;
      out.clear();
      break;
    }
    out.insert(out.end(), data, data + bytes);
  }
  sqlite3_finalize(statement);
  sqlite3_close(db);
  return out;
}

bool ReadCastleDescriptors(const std::string& dataset, CastleDescriptors* out, std::string* error) {
  out->map = ReadAllDescriptors(dataset + "/map/database.db", error);
  if (out->map.empty()) return false;
  out->queries = ReadAllDescriptors(dataset + "/queries/query_features.db", error);
  return !out->queries.empty();
}

}  // namespace cpfloc::testing
