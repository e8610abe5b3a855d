#include "build/map_observations.h"

#include <algorithm>
#include <mutex>
#include <numeric>
#include <thread>
#include <unordered_map>

#include "util/descriptor.h"
#include "util/progress.h"

namespace cpfloc {
namespace {

constexpr int kDim = kDescriptorDim;

// Runs f(begin, end) over [0, count) split into `threads` contiguous chunks.
template <typename F>
void ParallelChunks(size_t count, int threads, F&& f) {
  threads = std::max(1, std::min<int>(threads, static_cast<int>(count / 1024) + 1));
  if (threads == 1) {
    f(size_t{0}, count);
    return;
  }
  std::vector<std::thread> workers;
  const size_t chunk = (count + threads - 1) / threads;
  for (int t = 0; t < threads; ++t) {
    const size_t begin = std::min(count, t * chunk), end = std::min(count, begin + chunk);
    workers.emplace_back([&f, begin, end] { f(begin, end); });
  }
  for (auto& w : workers) w.join();
}

}  // namespace

StatusOr<MapObservations> GatherMapObservations(const colmap::Reconstruction& reconstruction,
                                                const colmap::FeatureDatabase& database,
                                                const std::string& sparse_dir) {
  MapObservations obs;
  CPFLOC_RETURN_IF_ERROR(AppendMapObservations(reconstruction, database, sparse_dir, 0, 0, &obs));
  return obs;
}

Status AppendMapObservations(const colmap::Reconstruction& reconstruction,
                             const colmap::FeatureDatabase& database, const std::string& sparse_dir,
                             uint32_t first_point, uint32_t first_image, MapObservations* out) {
  std::unordered_map<uint32_t, uint32_t> image_index;
  for (const auto& [image_id, image] : reconstruction.images) {
    image_index.emplace(image_id, static_cast<uint32_t>(image_index.size()));
  }
  size_t track_elements = 0;
  for (const auto& [point_id, point3d] : reconstruction.points3D) track_elements += point3d.track.size();
  MapObservations& obs = *out;
  const size_t first_observation = obs.size();
  // Exact reservations: a map made of several reconstructions grows these arrays once per
  // reconstruction, and the descriptors are most of the build's memory.
  obs.point_index.reserve(first_observation + track_elements);
  obs.image_index.reserve(first_observation + track_elements);
  // Observations grouped per image so each image's descriptor blob is read once.
  struct PerImage {
    std::vector<std::pair<uint32_t, size_t>> point2d_and_observation;
  };
  std::vector<PerImage> per_image(image_index.size());
  uint32_t point = first_point;
  for (const auto& [point_id, point3d] : reconstruction.points3D) {
    if (point3d.track.empty()) {
      return InvalidArgumentError("point3D " + std::to_string(point_id) + " in " + sparse_dir +
                                  " has an empty track");
    }
    for (const auto& element : point3d.track) {
      const auto it = image_index.find(element.image_id);
      if (it == image_index.end()) {
        return InvalidArgumentError("point3D " + std::to_string(point_id) + " in " + sparse_dir +
                                    " is observed by unknown image id " +
                                    std::to_string(element.image_id));
      }
      per_image[it->second].point2d_and_observation.emplace_back(element.point2D_idx,
                                                                 obs.point_index.size());
      obs.point_index.push_back(point);
      obs.image_index.push_back(first_image + it->second);
    }
    ++point;
  }
  obs.descriptors.reserve(obs.size() * kDim);
  obs.descriptors.resize(obs.size() * kDim);

  std::vector<uint32_t> image_ids(image_index.size());
  for (const auto& [id, index] : image_index) image_ids[index] = id;
  Progress progress("reading descriptors", per_image.size());
  for (size_t i = 0; i < per_image.size(); ++i) {
    progress.Advance();
    if (per_image[i].point2d_and_observation.empty()) continue;
    CPFLOC_ASSIGN_OR_RETURN(const colmap::Descriptors descriptors,
                            database.ReadDescriptors(image_ids[i]));
    for (const auto& [point2d, observation] : per_image[i].point2d_and_observation) {
      if (point2d >= descriptors.num_descriptors) {
        return InvalidArgumentError(
            "image id " + std::to_string(image_ids[i]) + ": point2D index " +
            std::to_string(point2d) + " of a track in " + sparse_dir + " is beyond the " +
            std::to_string(descriptors.num_descriptors) + " descriptors in database " +
            database.path());
      }
      std::copy_n(descriptors.data.data() + static_cast<size_t>(point2d) * kDim, kDim,
                  obs.descriptors.data() + observation * kDim);
    }
  }
  return Status::Ok();
}

// Integer mean descriptors per (point, word) entry; entries ordered by word, then point.

std::string ConvertToRootSift(DescriptorInput input, MapObservations* observations,
                              size_t first_observation) {
  DescriptorKind kind = DescriptorKind::kRootSift;
  if (input == DescriptorInput::kSift) kind = DescriptorKind::kSift;
  const size_t count = observations->size() - std::min(first_observation, observations->size());
  if (input == DescriptorInput::kAuto) {
    kind = DetectDescriptorKind(
        std::span<const uint8_t>(observations->descriptors.data() + first_observation * kDim,
                                 count * kDim),
        std::min<size_t>(count, 20000));
  }
  if (kind == DescriptorKind::kRootSift) return "rootsift";
  uint8_t converted[kDim];
  for (size_t i = first_observation; i < observations->size(); ++i) {
    uint8_t* d = observations->descriptors.data() + i * kDim;
    SiftToRootSift(d, converted);
    std::copy_n(converted, kDim, d);
  }
  return "sift (converted to rootsift)";
}

StatusOr<std::vector<uint32_t>> AssignObservationsToWords(const Quantizer& quantizer,
                                                          const MapObservations& obs,
                                                          int num_threads) {
  std::vector<uint32_t> words(obs.size());
  Progress progress("assigning descriptors to words", obs.size());
  Status failure;
  std::mutex failure_mutex;
  ParallelChunks(obs.size(), num_threads, [&](size_t begin, size_t end) {
    QuantizerScratch scratch;
    constexpr size_t kBatch = 4096;
    for (size_t b = begin; b < end; b += kBatch) {
      const size_t n = std::min(kBatch, end - b);
      Status s = quantizer.AssignBatch(
          std::span<const uint8_t>(obs.descriptors.data() + b * kDim, n * kDim), n,
          std::span<uint32_t>(words.data() + b, n), &scratch);
      if (!s.ok()) {
        std::lock_guard<std::mutex> lock(failure_mutex);
        failure = s;
        return;
      }
      progress.Advance(n);
    }
  });
  CPFLOC_RETURN_IF_ERROR(failure);
  return words;
}

struct Entries {
  std::vector<uint32_t> word_offsets;  // num_words + 1
  std::vector<uint32_t> point_ids;
  std::vector<uint32_t> words;         // per entry, for the median thresholds
  std::vector<uint8_t> mean_descriptors;
};

PointWordEntries MakePointWordEntries(const MapObservations& obs,
                                      const std::vector<uint32_t>& word_of_observation,
                                      uint32_t num_words) {
  std::vector<uint32_t> order(obs.size());
  std::iota(order.begin(), order.end(), 0u);
  std::sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) {
    if (word_of_observation[a] != word_of_observation[b])
      return word_of_observation[a] < word_of_observation[b];
    if (obs.point_index[a] != obs.point_index[b]) return obs.point_index[a] < obs.point_index[b];
    return a < b;
  });
  PointWordEntries entries;
  entries.word_offsets.assign(num_words + 1, 0);
  uint32_t sums[kDim];
  for (size_t i = 0; i < order.size();) {
    const uint32_t word = word_of_observation[order[i]];
    const uint32_t point = obs.point_index[order[i]];
    std::fill(std::begin(sums), std::end(sums), 0u);
    size_t j = i;
    for (; j < order.size() && word_of_observation[order[j]] == word &&
           obs.point_index[order[j]] == point;
         ++j) {
      const uint8_t* d = obs.descriptors.data() + static_cast<size_t>(order[j]) * kDim;
      for (int k = 0; k < kDim; ++k) sums[k] += d[k];
    }
    const uint32_t n = static_cast<uint32_t>(j - i);
    for (int k = 0; k < kDim; ++k) {
      entries.mean_descriptors.push_back(static_cast<uint8_t>((sums[k] + n / 2) / n));  // rounded
    }
    entries.point_ids.push_back(point);
    entries.words.push_back(word);
    ++entries.word_offsets[word + 1];
    i = j;
  }
  for (uint32_t w = 0; w < num_words; ++w) entries.word_offsets[w + 1] += entries.word_offsets[w];
  return entries;
}


}  // namespace cpfloc
