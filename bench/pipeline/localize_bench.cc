// Per-query latency of every stage (median, p99) and accuracy of the localizer on a query set,
// one thread. The "paper" configuration (plain final RANSAC, no refinement) runs in the same
// process as the in-run baseline.
//
// localize_bench --model M --queries LIST --features DB_OR_DIR [--reference POSES]
//                [--focal known|unknown] [--repeats N] [--limit N]
#include <algorithm>
#include <cstdio>
#include <cstring>
#include <map>
#include <string>
#include <vector>

#include "colmap/pose_file.h"
#include "colmap/query_list.h"
#include "eval/pose_error.h"
#include "features/query_source.h"
#include "pipeline/localizer.h"
#include "util/allocator.h"
#include "util/progress.h"

namespace {

using cpfloc::LocalizationResult;

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(p * (v.size() - 1) + 0.5));
  return v[i];
}

std::vector<std::pair<std::string, double>> StageTimes(const LocalizationResult& r) {
  const auto& c = r.cascade;
  const auto& p = r.pose;
  return {{"quantization", p.quantization_ms}, {"embedding", p.embedding_ms},
          {"matching", c.matching_ms},
          {"ratio_test", c.ratio_test_ms},     {"scoring", c.scoring_ms},
          {"voting", c.voting_ms},             {"visibility (top-k)", c.visibility_ms},
          {"two_step", c.two_step_ms},         {"qsr", c.qsr_ms},
          {"auxiliary_pose", p.auxiliary_pose_ms}, {"geometry_filter", p.geometry_filter_ms},
          {"final_pose", p.final_pose_ms},     {"refinement", p.refinement_ms},
          {"total", p.total_ms}};
}

int Usage() {
  std::fprintf(stderr,
               "usage: localize_bench --model M --queries LIST --features DB_OR_DIR "
               "[--reference POSES] [--focal known|unknown] [--repeats N] [--limit N]\n");
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  std::map<std::string, std::string> args{{"--focal", "known"}, {"--repeats", "3"}, {"--limit", "0"}};
  for (int i = 1; i + 1 < argc; i += 2) args[argv[i]] = argv[i + 1];
  if (argc % 2 == 0 || !args.count("--model") || !args.count("--queries") || !args.count("--features")) {
    return Usage();
  }
  cpfloc::Progress::SetQuiet(true);
  // As cpfloc-server does (retain_freed_memory_mb), so that the two are compared alike.
  (void)cpfloc::RetainFreedMemory(size_t{256} << 20);
  auto model = cpfloc::Model::Open(args["--model"], cpfloc::ModelOpenOptions{false});
  if (!model.ok()) { std::fprintf(stderr, "%s\n", model.status().ToString().c_str()); return 1; }
  auto queries = cpfloc::colmap::ReadQueryList(args["--queries"]);
  if (!queries.ok()) { std::fprintf(stderr, "%s\n", queries.status().ToString().c_str()); return 1; }
  auto source = cpfloc::QuerySource::Open(args["--features"]);
  if (!source.ok()) { std::fprintf(stderr, "%s\n", source.status().ToString().c_str()); return 1; }
  std::map<std::string, cpfloc::colmap::NamedPose> reference;
  if (args.count("--reference")) {
    auto poses = cpfloc::colmap::ReadPoseFile(args["--reference"]);
    if (!poses.ok()) { std::fprintf(stderr, "%s\n", poses.status().ToString().c_str()); return 1; }
    for (auto& p : *poses) reference[p.name] = p;
  }
  const size_t limit = std::stoul(args["--limit"]);
  const int repeats = std::max(1, std::stoi(args["--repeats"]));
  if (limit > 0 && queries->size() > limit) queries->resize(limit);

  std::vector<cpfloc::Query> loaded;
  for (const auto& entry : *queries) {
    auto q = (*source)->Load(entry);
    if (!q.ok()) { std::fprintf(stderr, "%s\n", q.status().ToString().c_str()); return 1; }
    loaded.push_back(std::move(q).value());
  }

  struct Config { std::string name; cpfloc::LocalizerOptions options; };
  cpfloc::LocalizerOptions full;
  full.focal_mode = args["--focal"] == "unknown" ? cpfloc::FocalMode::kUnknown : cpfloc::FocalMode::kKnown;
  cpfloc::LocalizerOptions paper = full;
  paper.pose.refine_final_pose = false;
  std::printf("model %s: %u points, %u images, %u words; %zu queries x %d repeats, focal %s\n",
              args["--model"].c_str(), (*model)->num_points(), (*model)->num_images(),
              (*model)->num_words(), loaded.size(), repeats, args["--focal"].c_str());
  double baseline_total_median = 0.0;
  for (const Config& config : {Config{"paper (no refinement)", paper}, Config{"cpfloc default", full}}) {
    auto localizer = cpfloc::Localizer::Create(*model, config.options);
    if (!localizer.ok()) { std::fprintf(stderr, "%s\n", localizer.status().ToString().c_str()); return 1; }
    std::map<std::string, std::vector<double>> times;
    std::vector<std::string> stage_order;
    std::vector<double> position_errors, rotation_errors, focals;
    size_t localized = 0, within = 0;
    for (int rep = 0; rep < repeats; ++rep) {
      for (size_t i = 0; i < loaded.size(); ++i) {
        auto result = (*localizer)->Localize(loaded[i].view());
        if (!result.ok()) { std::fprintf(stderr, "%s\n", result.status().ToString().c_str()); return 1; }
        for (const auto& [stage, ms] : StageTimes(*result)) {
          if (times[stage].empty() && rep == 0 && i == 0) stage_order.push_back(stage);
          times[stage].push_back(ms);
        }
        if (rep != 0) continue;
        if (result->success) ++localized;
        const auto ref = reference.find((*queries)[i].name);
        if (result->success && ref != reference.end()) {
          const auto e = cpfloc::ComputePoseError(result->cam_from_world_rotation, result->cam_from_world_translation,
                                                  ref->second.cam_from_world_rotation,
                                                  ref->second.cam_from_world_translation);
          position_errors.push_back(e.position_m);
          rotation_errors.push_back(e.rotation_deg);
          if (e.position_m <= 0.25 && e.rotation_deg <= 2.0) ++within;
        }
        focals.push_back(result->focal_length);
      }
    }
    const double total_median = Percentile(times["total"], 0.5);
    if (baseline_total_median == 0.0) baseline_total_median = total_median;
    std::printf("\n== %s: localized %zu/%zu", config.name.c_str(), localized, loaded.size());
    if (!reference.empty()) {
      std::printf(", within (0.25 m, 2 deg) %zu/%zu, position error median %.2f cm / max %.2f cm, "
                  "rotation median %.3f deg / max %.3f deg",
                  within, loaded.size(), 100 * Percentile(position_errors, 0.5),
                  100 * Percentile(position_errors, 1.0), Percentile(rotation_errors, 0.5),
                  Percentile(rotation_errors, 1.0));
    }
    std::printf("\n   focal median %.2f px, min %.2f, max %.2f\n", Percentile(focals, 0.5),
                Percentile(focals, 0.0), Percentile(focals, 1.0));
    std::printf("   %-20s %10s %10s %8s\n", "stage", "median ms", "p99 ms", "share");
    for (const auto& stage : stage_order) {
      const double median = Percentile(times[stage], 0.5);
      std::printf("   %-20s %10.3f %10.3f %7.1f%%\n", stage.c_str(), median,
                  Percentile(times[stage], 0.99), total_median > 0 ? 100.0 * median / total_median : 0.0);
    }
    std::printf("   total median / paper-config median: %.2f\n", total_median / baseline_total_median);
  }
  return 0;
}
