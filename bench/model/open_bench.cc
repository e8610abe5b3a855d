// Writes a Dubrovnik-scale synthetic model (1.89 M points, ~5.5 M (point, word) entries, 9.45 M
// observations, 10k words, 6,044 images; random data) and times Model::Open with and without
// checksums, printing the file size and the bytes per entry / per observation.
//
//   open_bench [--path /tmp/cpfloc_open_bench.cpfloc] [--repeats 9] [--bits 64] [--keep]
#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "model/inspect.h"
#include "model/model.h"
#include "model/model_writer.h"
#include "util/timer.h"

namespace {

using cpfloc::ModelContent;

constexpr uint32_t kNumPoints = 1'890'000;
constexpr uint64_t kNumEntries = 5'500'000;
constexpr uint64_t kNumObservations = 9'450'000;
constexpr uint32_t kNumCoarse = 100;
constexpr uint32_t kNumWords = 10'000;
constexpr uint32_t kNumImages = 6'044;

ModelContent MakeDubrovnikScaleContent(uint32_t bits) {
  std::mt19937_64 rng(2019);
  std::uniform_real_distribution<float> unit(-1.0f, 1.0f);
  ModelContent content;
  constexpr int kDim = ModelContent::kDescriptorDim;
  content.num_words = kNumWords;
  content.coarse_centroids.resize(size_t{kNumCoarse} * kDim);
  for (float& v : content.coarse_centroids) v = unit(rng);
  for (uint32_t c = 0; c <= kNumCoarse; ++c) {
    content.coarse_word_offsets.push_back(c * (kNumWords / kNumCoarse));
  }
  content.word_centroids.resize(size_t{kNumWords} * kDim);
  for (float& v : content.word_centroids) v = unit(rng);
  content.signature_bits = bits;
  content.projection.resize(size_t{bits} * kDim);
  for (float& v : content.projection) v = unit(rng);
  content.thresholds.resize(size_t{kNumWords} * bits);
  for (float& v : content.thresholds) v = unit(rng);

  // Entries: random (point, word) pairs, grouped by word with a counting sort.
  std::vector<uint32_t> entry_words(kNumEntries);
  std::vector<uint32_t> entry_points(kNumEntries);
  for (uint64_t e = 0; e < kNumEntries; ++e) {
    entry_words[e] = static_cast<uint32_t>(rng() % kNumWords);
    entry_points[e] = static_cast<uint32_t>(e < kNumPoints ? e : rng() % kNumPoints);
  }
  content.word_entry_offsets.assign(kNumWords + 1, 0);
  for (const uint32_t w : entry_words) ++content.word_entry_offsets[w + 1];
  for (uint32_t w = 0; w < kNumWords; ++w) {
    content.word_entry_offsets[w + 1] += content.word_entry_offsets[w];
  }
  std::vector<uint32_t> cursor(content.word_entry_offsets.begin(),
                               content.word_entry_offsets.end() - 1);
  content.entry_point_ids.resize(kNumEntries);
  for (uint64_t e = 0; e < kNumEntries; ++e) {
    content.entry_point_ids[cursor[entry_words[e]]++] = entry_points[e];
  }
  content.entry_signatures.resize(kNumEntries * (bits / 64));
  for (uint64_t& s : content.entry_signatures) s = rng();

  content.origin = {6.5e5, 4.7e6, 30.0};
  content.point_offsets_xyz.resize(size_t{kNumPoints} * 3);
  for (float& v : content.point_offsets_xyz) v = 500.0f * unit(rng);
  content.point_colmap_ids.resize(kNumPoints);
  for (uint32_t p = 0; p < kNumPoints; ++p) content.point_colmap_ids[p] = 1 + 2 * uint64_t{p};

  // Visibility: 5 images per point on average (9.45 M / 1.89 M).
  content.point_image_offsets.resize(kNumPoints + 1);
  for (uint32_t p = 0; p <= kNumPoints; ++p) {
    content.point_image_offsets[p] = static_cast<uint32_t>(kNumObservations * p / kNumPoints);
  }
  content.point_image_ids.resize(kNumObservations);
  std::vector<uint32_t> seen(kNumImages, 0);
  for (uint32_t& image : content.point_image_ids) {
    image = static_cast<uint32_t>(rng() % kNumImages);
    ++seen[image];
  }

  cpfloc::ModelCameraInfo camera;
  camera.model_id = 2;
  camera.width = 1600;
  camera.height = 1200;
  camera.params = {1500, 800, 600, 0.01};
  content.cameras.push_back(camera);
  for (uint32_t i = 0; i < kNumImages; ++i) {
    cpfloc::ModelImageInfo image;
    image.name = "dubrovnik/db/image_" + std::to_string(100000 + i) + ".jpg";
    image.colmap_image_id = i + 1;
    image.num_points_seen = seen[i];
    content.images.push_back(image);
  }
  content.metadata_json = R"({"tool":"open_bench","synthetic":true})";
  return content;
}

double Median(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  return values[values.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  std::string path = "/tmp/cpfloc_open_bench.cpfloc";
  int repeats = 9;
  uint32_t bits = 64;
  bool keep = false;
  bool existing = false;  // --open: time an existing model instead of a generated one
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--path" && i + 1 < argc) path = argv[++i];
    else if (arg == "--repeats" && i + 1 < argc) repeats = std::max(1, std::atoi(argv[++i]));
    else if (arg == "--bits" && i + 1 < argc) bits = static_cast<uint32_t>(std::atoi(argv[++i]));
    else if (arg == "--keep") keep = true;
    else if (arg == "--open" && i + 1 < argc) { path = argv[++i]; existing = true; keep = true; }
    else {
      std::fprintf(stderr, "usage: %s [--path P] [--repeats N] [--bits 64|128] [--keep] | --open MODEL [--repeats N]\n", argv[0]);
      return 2;
    }
  }

  cpfloc::Timer timer;
  if (!existing) {
  const ModelContent content = MakeDubrovnikScaleContent(bits);
  std::printf("generated synthetic content in %.0f ms\n", timer.ElapsedMs());
  timer.Restart();
  if (const cpfloc::Status status = cpfloc::WriteModel(content, path); !status.ok()) {
    std::fprintf(stderr, "%s\n", status.ToString().c_str());
    return 1;
  }
  std::printf("wrote %s in %.0f ms (validation, write, fsync)\n", path.c_str(), timer.ElapsedMs());
  }

  // Without checksums, with them, and without checksums or the image -> point index derived at
  // open (the difference to the first is what the index costs).
  for (const auto& [verify, point_index] : {std::pair{false, true}, std::pair{true, true}, std::pair{false, false}}) {
    std::vector<double> times;
    cpfloc::ModelOpenOptions open_options;
    open_options.verify_checksums = verify;
    open_options.build_image_point_index = point_index;
    for (int r = 0; r < repeats + 1; ++r) {
      timer.Restart();
      auto model = cpfloc::Model::Open(path, open_options);
      const double ms = timer.ElapsedMs();
      if (!model.ok()) {
        std::fprintf(stderr, "%s\n", model.status().ToString().c_str());
        return 1;
      }
      if (r > 0) times.push_back(ms);  // the first run pages the file in
    }
    std::printf("Open %-38s median %7.2f ms  (min %.2f, max %.2f, %d repeats, warm page cache)\n",
                verify ? "with checksums:" : point_index ? "without checksums:" : "without checksums or point index:",
                Median(times),
                *std::min_element(times.begin(), times.end()),
                *std::max_element(times.begin(), times.end()), repeats);
  }

  cpfloc::ModelOpenOptions inspect_options;
  inspect_options.verify_checksums = false;
  auto model = cpfloc::Model::Open(path, inspect_options);
  const cpfloc::InspectReport report = cpfloc::BuildInspectReport(**model);
  std::printf("\n%s", cpfloc::RenderInspectText(report).c_str());
  std::printf("\nfile size %.4f GB (%.1f MiB)\n", report.file_size / 1e9,
              report.file_size / 1048576.0);
  for (const cpfloc::InspectGroupRow& group : report.groups) {
    if (group.name == "inverted file" || group.name == "visibility" || group.name == "points") {
      std::printf("%-14s %.3f bytes per %s\n", group.name.c_str(), group.bytes_per_unit,
                  group.unit.c_str());
    }
  }
  if (!keep) std::filesystem::remove(path);
  return 0;
}
