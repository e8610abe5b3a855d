// Writes the seed corpora of the fuzz targets from the real castle data set, small enough that
// the fuzzers run fast:
//   fuzz_seeds DATASET OUT   (DATASET = .../strecha_castle_p30; OUT/<target>/ is filled)
// localize_request: the castle queries as the client serializes them (all keypoints, and the
// first 64 / 512); colmap_text / colmap_binary: a consistent 3-image, <= 300-point subset of the
// castle map; feature_database: 2 images x 40 features; model_file: a model built from that
// subset (16 words; float and integer centroids), and OUT/castle.cpfm, the castle model
// localize_request_fuzz serves;
// query_list / pose_file / server_config: the real files.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "build/model_builder.h"
#include "client/request_conversion.h"
#include "colmap/database.h"
#include "colmap/query_list.h"
#include "colmap/reconstruction_io.h"
#include "features/query_source.h"
#include "fuzz/fuzz_input.h"

namespace fs = std::filesystem;
using namespace cpfloc;

namespace {

std::string ReadAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

void Write(const fs::path& path, const std::string& bytes) {
  fs::create_directories(path.parent_path());
  std::ofstream(path, std::ios::binary) << bytes;
}

int Fail(const Status& status) {
  std::fprintf(stderr, "fuzz_seeds: %s\n", status.ToString().c_str());
  return 1;
}

// The first `num_images` images, each cut to its first `max_points2d` keypoints, and the points
// seen by at least two of them (at most `max_points`).
colmap::Reconstruction Subset(const colmap::Reconstruction& full, size_t num_images, size_t max_points2d,
                              size_t max_points) {
  colmap::Reconstruction out;
  for (const auto& [id, image] : full.images) {
    if (out.images.size() == num_images) break;
    colmap::Image cut = image;
    if (cut.points2D.size() > max_points2d) cut.points2D.resize(max_points2d);
    for (auto& p : cut.points2D) p.point3D_id = -1;
    out.images[id] = cut;
    out.cameras[image.camera_id] = full.cameras.at(image.camera_id);
  }
  for (const auto& [id, point] : full.points3D) {
    if (out.points3D.size() == max_points) break;
    colmap::Point3D kept = point;
    kept.track.clear();
    std::set<uint32_t> images;
    for (const auto& element : point.track) {
      auto image = out.images.find(element.image_id);
      if (image == out.images.end() || element.point2D_idx >= image->second.points2D.size()) continue;
      if (image->second.points2D[element.point2D_idx].point3D_id != -1) continue;
      kept.track.push_back(element);
      images.insert(element.image_id);
    }
    if (images.size() < 2) continue;
    for (const auto& element : kept.track) {
      out.images[element.image_id].points2D[element.point2D_idx].point3D_id = static_cast<int64_t>(id);
    }
    out.points3D[id] = kept;
  }
  return out;
}

Status WriteDatabaseSubset(const colmap::FeatureDatabase& full, const colmap::Reconstruction& subset,
                           size_t max_features, const std::string& path) {
  fs::remove(path);
  CPFLOC_ASSIGN_OR_RETURN(auto db, colmap::FeatureDatabase::Create(path));
  for (const auto& [id, camera] : subset.cameras) CPFLOC_RETURN_IF_ERROR(db->WriteCamera(camera));
  for (const auto& [id, image] : subset.images) {
    CPFLOC_RETURN_IF_ERROR(db->WriteImage({id, image.name, image.camera_id}));
    CPFLOC_ASSIGN_OR_RETURN(colmap::Keypoints keypoints, full.ReadKeypoints(id));
    CPFLOC_ASSIGN_OR_RETURN(colmap::Descriptors descriptors, full.ReadDescriptors(id));
    const uint32_t n = static_cast<uint32_t>(std::min<size_t>(max_features, keypoints.num_keypoints));
    keypoints.data.resize(static_cast<size_t>(n) * keypoints.cols);
    keypoints.num_keypoints = n;
    descriptors.data.resize(static_cast<size_t>(n) * 128);
    descriptors.num_descriptors = n;
    CPFLOC_RETURN_IF_ERROR(db->WriteKeypoints(id, keypoints));
    CPFLOC_RETURN_IF_ERROR(db->WriteDescriptors(id, descriptors));
  }
  return Status::Ok();
}

std::string ColmapParts(const std::string& dir, const char* extension) {
  return fuzz::JoinParts({ReadAll(dir + "/cameras" + extension), ReadAll(dir + "/images" + extension),
                          ReadAll(dir + "/points3D" + extension)});
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: fuzz_seeds DATASET OUT\n");
    return 2;
  }
  const std::string dataset = argv[1];
  const fs::path out = argv[2];
  const std::string scratch = (out / "scratch").string();
  fs::create_directories(scratch);

  // COLMAP models: a consistent subset, written in both formats.
  auto full = colmap::ReadReconstruction(dataset + "/map");
  if (!full.ok()) return Fail(full.status());
  const colmap::Reconstruction subset = Subset(*full, 3, 400, 300);
  for (const auto& [format, extension] : {std::pair{"text", ".txt"}, std::pair{"binary", ".bin"}}) {
    const std::string dir = scratch + "/" + format;
    const Status written = std::string(format) == "text" ? colmap::WriteReconstructionText(subset, dir)
                                                         : colmap::WriteReconstructionBinary(subset, dir);
    if (!written.ok()) return Fail(written);
    Write(out / (std::string("colmap_") + format) / "castle_subset", ColmapParts(dir, extension));
  }

  // Feature databases: the subset's features (for the model) and a tiny one (the seed).
  auto database = colmap::FeatureDatabase::OpenReadOnly(dataset + "/map/database.db");
  if (!database.ok()) return Fail(database.status());
  const std::string build_db = scratch + "/build.db";
  if (Status s = WriteDatabaseSubset(**database, subset, 400, build_db); !s.ok()) return Fail(s);
  const colmap::Reconstruction two_images = Subset(*full, 2, 40, 40);
  const std::string tiny_db = scratch + "/tiny.db";
  if (Status s = WriteDatabaseSubset(**database, two_images, 40, tiny_db); !s.ok()) return Fail(s);
  Write(out / "feature_database" / "castle_2x40.db", ReadAll(tiny_db));

  // A model of the subset.
  BuildOptions build;
  build.sparse_dir = scratch + "/text";
  build.database_path = build_db;
  build.out_path = scratch + "/subset.cpfm";
  build.num_words = 16;
  build.min_words = 16;
  build.num_threads = 1;
  auto built = BuildModel(build);
  if (!built.ok()) return Fail(built.status());
  Write(out / "model_file" / "castle_subset.cpfm", ReadAll(build.out_path));
  // The same with integer centroids: the u8 centroid sections of format 3.
  build.integer_centroids = true;
  build.out_path = scratch + "/subset_integer.cpfm";
  built = BuildModel(build);
  if (!built.ok()) return Fail(built.status());
  Write(out / "model_file" / "castle_subset_integer.cpfm", ReadAll(build.out_path));

  // The whole castle model, which localize_request_fuzz serves (not a seed).
  BuildOptions castle;
  castle.sparse_dir = dataset + "/map";
  castle.database_path = dataset + "/map/database.db";
  castle.out_path = (out / "castle.cpfm").string();
  if (auto castle_built = BuildModel(castle); !castle_built.ok()) return Fail(castle_built.status());

  // Requests: the castle queries as the client sends them.
  auto queries = colmap::ReadQueryList(dataset + "/queries/queries_with_intrinsics.txt");
  if (!queries.ok()) return Fail(queries.status());
  auto source = QuerySource::Open(dataset + "/queries/query_features.db");
  if (!source.ok()) return Fail(source.status());
  size_t written_requests = 0;
  for (const auto& entry : *queries) {
    auto query = (*source)->Load(entry);
    if (!query.ok()) return Fail(query.status());
    for (const size_t keep : {size_t{64}, size_t{512}, size_t{0}}) {
      if (keep == 0 && written_requests > 3) continue;  // two full-size requests are enough
      Query cut = *query;
      if (keep != 0 && cut.keypoints_xy.size() / 2 > keep) {
        cut.keypoints_xy.resize(2 * keep);
        cut.descriptors.resize(128 * keep);
      }
      client::RequestSettings settings;
      settings.model = "castle";
      settings.return_inliers = (written_requests % 2) == 0;
      auto request = client::MakeLocalizeRequest(cut.view(), settings, entry.name);
      if (!request.ok()) return Fail(request.status());
      Write(out / "localize_request" / (entry.name + "_" + std::to_string(keep)), request->SerializeAsString());
      ++written_requests;
    }
  }

  // Small text inputs: the real files.
  Write(out / "query_list" / "queries_with_intrinsics.txt", ReadAll(dataset + "/queries/queries_with_intrinsics.txt"));
  Write(out / "query_list" / "query_list.txt", ReadAll(dataset + "/queries/query_list.txt"));
  Write(out / "pose_file" / "reference_poses.txt", ReadAll(dataset + "/queries/reference_poses.txt"));
  Write(out / "pose_file" / "strecha_gt_poses.txt", ReadAll(dataset + "/queries/strecha_gt_poses.txt"));
  const char* source_dir = std::getenv("CPFLOC_SOURCE_DIR");
  const std::string root = source_dir != nullptr ? source_dir : ".";
  Write(out / "server_config" / "server.yaml", ReadAll(root + "/configs/server.yaml"));
  fs::remove_all(scratch);
  std::printf("fuzz_seeds: wrote %zu requests and the file seeds under %s\n", written_requests, out.c_str());
  return 0;
}
