// Per-query latency of every stage (median, p99) and accuracy of the localizer on a query set,
// one thread. The "paper" configuration (plain final RANSAC, no refinement) runs in the same
// process as the in-run baseline.
//
// localize_bench --model M [--model M2 ...] [--label L ...] --queries LIST --features DB_OR_DIR
//                [--reference POSES] [--focal known|unknown|known,unknown] [--repeats N]
//                [--limit N] [--json FILE] [--plot PREFIX [--plot-title TEXT]]
//                [--variant NAME=V[,NAME=V...] ...] [--keypoints N1,N2,...]
//                [--baseline-sparse DIR --baseline-database DB]
// localize_bench --replot SUMMARY.json --plot PREFIX [--plot-title TEXT]
//
// Also in the same loop: the floor of every query (work_floor.h: the least work of the method,
// by the machine's fastest kernels), reported against cpfloc's stages; each --variant (option
// overrides on top of the default, e.g. grouped_matching=0 for the code before a speed-up),
// with a check that its poses equal the default's (within 1 mm and 0.001 deg); with
// --baseline-*, the full-descriptor baseline (src/baseline) on the first model; with
// --keypoints, every query cut to that many keypoints (a fixed random subset), one case each.
// --queries / --features / --reference may be given once per --model (maps of different scenes,
// each with its own queries, measured in the same loop).
//
// Several models (e.g. one map at growing sizes, scripts/scale_benchmark.sh) are measured in the
// same run: every repeat localizes every query in every model, focal mode and configuration in
// turn, so the latency ratios between them are not skewed by the machine's load drifting. A
// summary table ends the output; --json writes it with per-query rows, --plot writes
// PREFIX.localized.png and PREFIX.latency.png (against the models' point counts, log axis).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <numeric>
#include <random>
#include <string>
#include <vector>

#include "colmap/pose_file.h"
#include "colmap/query_list.h"
#include "eval/evaluation.h"
#include "eval/plots.h"
#include "eval/pose_error.h"
#include "features/query_source.h"
#include "baseline/full_descriptor_localizer.h"
#include "baseline/full_descriptor_model.h"
#include "model/model.h"
#include "pipeline/localizer.h"
#include "pipeline/option_overrides.h"
#include "work_floor.h"
#include "util/allocator.h"
#include "util/progress.h"

namespace {

using cpfloc::LocalizationResult;

constexpr double kWithinPositionM = 0.25;
constexpr double kWithinRotationDeg = 2.0;

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(p * (v.size() - 1) + 0.5));
  return v[i];
}

// Type-7 quartiles over the finite values (the localized queries), NaN when there are none.
std::array<double, 3> Quartiles(std::vector<double> values) {
  values.erase(std::remove_if(values.begin(), values.end(), [](double v) { return !std::isfinite(v); }),
               values.end());
  std::sort(values.begin(), values.end());
  return {cpfloc::eval::Quantile(values, 0.25), cpfloc::eval::Quantile(values, 0.5),
          cpfloc::eval::Quantile(values, 0.75)};
}

std::vector<std::pair<std::string, double>> StageTimes(const LocalizationResult& r) {
  const auto& c = r.cascade;
  const auto& p = r.pose;
  std::vector<std::pair<std::string, double>> stages{
      {"quantization", p.quantization_ms}, {"embedding", p.embedding_ms},
      {"keypoints", p.keypoints_ms},       {"matching", c.matching_ms},
      {"ratio_test", c.ratio_test_ms},     {"scoring", c.scoring_ms},
      {"voting", c.voting_ms},             {"visibility (top-k)", c.visibility_ms},
      {"two_step", c.two_step_ms},         {"qsr", c.qsr_ms},
      {"auxiliary_pose", p.auxiliary_pose_ms}, {"geometry_filter", p.geometry_filter_ms},
      {"final_pose", p.final_pose_ms},     {"refinement", p.refinement_ms}};
  // The query's time outside every stage timer (per query, so that its median is not the gap
  // between the median total and the sum of the stage medians).
  double timed = 0.0;
  for (const auto& [name, ms] : stages) timed += ms;
  stages.emplace_back("other (total - stages)", p.total_ms - timed);
  stages.emplace_back("total", p.total_ms);
  return stages;
}

// The part of a model that holds the queries' own scene: the first reconstruction of a map made
// of several ("sources" in the build metadata), the whole model otherwise.
struct OwnScene {
  uint32_t num_points = 0;
  uint32_t num_images = 0;
};

OwnScene FirstSource(const cpfloc::Model& model) {
  OwnScene own{model.num_points(), model.num_images()};
  const auto metadata = nlohmann::json::parse(model.metadata_json(), nullptr, false);
  if (metadata.is_object() && metadata.contains("sources") && metadata["sources"].is_array() &&
      !metadata["sources"].empty()) {
    const auto& first = metadata["sources"][0];
    own.num_points = first.value("points", own.num_points);
    own.num_images = first.value("images", own.num_images);
  }
  return own;
}

// One query's outcome in one run (first repeat) and its latency over all repeats.
struct QueryOutcome {
  bool localized = false;
  std::string failure_reason;
  double position_m = std::numeric_limits<double>::infinity();
  double rotation_deg = std::numeric_limits<double>::infinity();
  double focal = 0;
  std::vector<double> total_ms;  // per repeat
  LocalizationResult result;     // first repeat (diagnostics)
};

enum class RunKind { kLocalizer, kBaseline, kFloor };

struct Run {
  std::string label;  // the model's
  size_t model = 0;
  size_t case_index = 0;
  std::string focal;
  std::string config;
  RunKind kind = RunKind::kLocalizer;
  cpfloc::LocalizerOptions options;
  std::unique_ptr<cpfloc::Localizer> localizer;
  std::unique_ptr<cpfloc::FullDescriptorLocalizer> baseline;
  std::shared_ptr<cpfloc::bench::WorkFloor> floor;
  std::vector<cpfloc::bench::FloorQuery> floor_queries;
  std::map<std::string, std::vector<double>> times;
  std::vector<std::string> stage_order;
  std::vector<QueryOutcome> queries;
};

// A model and its query set (all keypoints, or every query cut to `keypoints`).
struct Case {
  size_t model = 0;
  size_t keypoints = 0;  // 0: as loaded
  std::string label;
  std::vector<cpfloc::Query> queries;
  size_t query_set = 0;
};

// The query with `keypoints` of its features (a fixed random subset, in their original order).
cpfloc::Query CutKeypoints(const cpfloc::Query& q, size_t keypoints) {
  const size_t n = q.keypoints_xy.size() / 2;
  if (keypoints >= n) return q;
  std::vector<uint32_t> order(n);
  std::iota(order.begin(), order.end(), 0u);
  std::mt19937 random(12345);
  std::shuffle(order.begin(), order.end(), random);
  order.resize(keypoints);
  std::sort(order.begin(), order.end());
  cpfloc::Query out = q;
  out.keypoints_xy.clear();
  out.descriptors.clear();
  for (uint32_t i : order) {
    out.keypoints_xy.insert(out.keypoints_xy.end(), q.keypoints_xy.begin() + 2 * i, q.keypoints_xy.begin() + 2 * i + 2);
    out.descriptors.insert(out.descriptors.end(), q.descriptors.begin() + 128 * size_t{i},
                           q.descriptors.begin() + 128 * size_t{i} + 128);
  }
  return out;
}

// Poses of `run` against `reference` (same case and focal), query by query: how many agree in
// outcome and, for the localized, the largest position and rotation difference.
struct PoseAgreement {
  size_t same_outcome = 0;
  size_t both_localized = 0;
  double max_position_m = 0;
  double max_rotation_deg = 0;
  bool identical(double position_m, double rotation_deg) const {
    return max_position_m <= position_m && max_rotation_deg <= rotation_deg;
  }
};

PoseAgreement ComparePoses(const Run& run, const Run& reference) {
  PoseAgreement a;
  for (size_t i = 0; i < run.queries.size(); ++i) {
    const LocalizationResult& x = run.queries[i].result;
    const LocalizationResult& y = reference.queries[i].result;
    if (x.success != y.success) continue;
    ++a.same_outcome;
    if (!x.success) continue;
    ++a.both_localized;
    const auto e = cpfloc::ComputePoseError(x.cam_from_world_rotation, x.cam_from_world_translation,
                                            y.cam_from_world_rotation, y.cam_from_world_translation);
    a.max_position_m = std::max(a.max_position_m, e.position_m);
    a.max_rotation_deg = std::max(a.max_rotation_deg, e.rotation_deg);
  }
  return a;
}

struct LoadedModel {
  std::string path;
  std::string label;
  std::shared_ptr<const cpfloc::Model> model;
  OwnScene own;
};

int Usage() {
  std::fprintf(stderr,
               "usage: localize_bench --model M [--model M2 ...] [--label L ...] --queries LIST "
               "--features DB_OR_DIR [--reference POSES] [--focal known|unknown|known,unknown] "
               "[--repeats N] [--limit N] [--json FILE] [--plot PREFIX [--plot-title TEXT]]\n"
               "       localize_bench --replot SUMMARY.json --plot PREFIX [--plot-title TEXT]\n");
  return 2;
}

std::vector<std::string> SplitCommas(const std::string& text) {
  std::vector<std::string> parts;
  size_t begin = 0;
  while (begin <= text.size()) {
    const size_t end = std::min(text.find(',', begin), text.size());
    if (end > begin) parts.push_back(text.substr(begin, end - begin));
    begin = end + 1;
  }
  return parts;
}

void PrintRun(const Run& run, size_t num_queries, bool with_reference, double baseline_median) {
  size_t localized = 0, within = 0;
  std::vector<double> positions, rotations, focals;
  for (const QueryOutcome& q : run.queries) {
    if (q.localized) ++localized;
    if (q.localized && std::isfinite(q.position_m)) {
      positions.push_back(q.position_m);
      rotations.push_back(q.rotation_deg);
      if (q.position_m <= kWithinPositionM && q.rotation_deg <= kWithinRotationDeg) ++within;
    }
    focals.push_back(q.focal);
  }
  const double total_median = Percentile(run.times.at("total"), 0.5);
  std::printf("\n== %s: localized %zu/%zu", run.config.c_str(), localized, num_queries);
  if (with_reference) {
    std::printf(", within (0.25 m, 2 deg) %zu/%zu, position error median %.2f cm / max %.2f cm, "
                "rotation median %.3f deg / max %.3f deg",
                within, num_queries, 100 * Percentile(positions, 0.5),
                100 * Percentile(positions, 1.0), Percentile(rotations, 0.5),
                Percentile(rotations, 1.0));
  }
  std::printf("\n   focal median %.2f px, min %.2f, max %.2f\n", Percentile(focals, 0.5),
              Percentile(focals, 0.0), Percentile(focals, 1.0));
  std::printf("   %-20s %10s %10s %8s\n", "stage", "median ms", "p99 ms", "share");
  for (const auto& stage : run.stage_order) {
    const double median = Percentile(run.times.at(stage), 0.5);
    std::printf("   %-20s %10.3f %10.3f %7.1f%%\n", stage.c_str(), median,
                Percentile(run.times.at(stage), 0.99), total_median > 0 ? 100.0 * median / total_median : 0.0);
  }
  std::printf("   total median / paper-config median: %.2f\n", total_median / baseline_median);
}

// Medians over the queries of the per-stage counts, to see where a larger map loses the
// correct matches; "own" counts refer to the queries' own scene (OwnScene).
nlohmann::json StageCounts(const Run& run, const OwnScene& own) {
  std::vector<double> matches, ratio, pool, images_ranked, visibility_pool, selected, aux, filtered,
      final_inliers, own_inliers_share;
  size_t top_image_own = 0, with_top_image = 0;
  for (const QueryOutcome& q : run.queries) {
    const auto& c = q.result.cascade;
    const auto& p = q.result.pose;
    matches.push_back(c.num_matches);
    ratio.push_back(c.num_ratio_test_passed);
    pool.push_back(c.num_pool);
    images_ranked.push_back(c.num_images_ranked);
    visibility_pool.push_back(c.num_visibility_pool);
    selected.push_back(c.num_selected);
    aux.push_back(p.auxiliary_inliers);
    filtered.push_back(p.num_geometry_filtered);
    final_inliers.push_back(p.final_inliers);
    if (!c.top_k_images.empty()) {
      ++with_top_image;
      if (c.top_k_images.front().image_id < own.num_images) ++top_image_own;
    }
    if (!q.result.inlier_point_ids.empty()) {
      const size_t in_own = std::count_if(q.result.inlier_point_ids.begin(), q.result.inlier_point_ids.end(),
                                          [&](uint32_t id) { return id < own.num_points; });
      own_inliers_share.push_back(static_cast<double>(in_own) / q.result.inlier_point_ids.size());
    }
  }
  return {{"matches", Percentile(matches, 0.5)},
          {"ratio_test_passed", Percentile(ratio, 0.5)},
          {"pool", Percentile(pool, 0.5)},
          {"images_ranked", Percentile(images_ranked, 0.5)},
          {"visibility_pool", Percentile(visibility_pool, 0.5)},
          {"qsr_selected", Percentile(selected, 0.5)},
          {"auxiliary_inliers", Percentile(aux, 0.5)},
          {"geometry_filtered", Percentile(filtered, 0.5)},
          {"final_inliers", Percentile(final_inliers, 0.5)},
          {"top_image_in_own_scene", with_top_image == 0 ? 0.0 : double(top_image_own) / with_top_image},
          {"final_inliers_in_own_scene", own_inliers_share.empty() ? 0.0 : Percentile(own_inliers_share, 0.5)}};
}

nlohmann::json Summary(const Run& run, const LoadedModel& m, size_t num_queries) {
  size_t localized = 0, within = 0;
  std::vector<double> positions, rotations;
  nlohmann::json per_query = nlohmann::json::array();
  for (const QueryOutcome& q : run.queries) {
    if (q.localized) ++localized;
    if (q.localized && q.position_m <= kWithinPositionM && q.rotation_deg <= kWithinRotationDeg) ++within;
    positions.push_back(q.localized ? q.position_m : std::numeric_limits<double>::infinity());
    rotations.push_back(q.localized ? q.rotation_deg : std::numeric_limits<double>::infinity());
    const auto& c = q.result.cascade;
    nlohmann::json row = {{"localized", q.localized},
                          {"median_ms", Percentile(q.total_ms, 0.5)},
                          {"ratio_test_passed", c.num_ratio_test_passed},
                          {"visibility_pool", c.num_visibility_pool},
                          {"qsr_selected", c.num_selected},
                          {"auxiliary_inliers", q.result.pose.auxiliary_inliers},
                          {"final_inliers", q.result.pose.final_inliers},
                          {"top_image_in_own_scene",
                           !c.top_k_images.empty() && c.top_k_images.front().image_id < m.own.num_images}};
    if (std::isfinite(q.position_m)) {
      row["position_m"] = q.position_m;
      row["rotation_deg"] = q.rotation_deg;
    }
    if (!q.localized) row["failure"] = q.failure_reason;
    per_query.push_back(std::move(row));
  }
  const auto pq = Quartiles(positions), rq = Quartiles(rotations);
  auto finite_or_null = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); };
  return {{"label", m.label},
          {"model", m.path},
          {"points", m.model->num_points()},
          {"images", m.model->num_images()},
          {"entries", m.model->num_entries()},
          {"bytes", m.model->file_size()},
          {"focal", run.focal},
          {"config", run.config},
          {"queries", num_queries},
          {"localized", localized},
          {"within_25cm_2deg", within},
          {"position_quartiles_m", {finite_or_null(pq[0]), finite_or_null(pq[1]), finite_or_null(pq[2])}},
          {"rotation_quartiles_deg", {finite_or_null(rq[0]), finite_or_null(rq[1]), finite_or_null(rq[2])}},
          {"median_ms", Percentile(run.times.at("total"), 0.5)},
          {"p99_ms", Percentile(run.times.at("total"), 0.99)},
          {"stage_counts_median", StageCounts(run, m.own)},
          {"per_query", std::move(per_query)}};
}

void PrintSummaryTable(const std::vector<nlohmann::json>& rows) {
  std::printf("\n== summary (cpfloc default; latency ratio against the first model, same focal)\n");
  std::printf("   %-22s %9s %10s %-7s %9s %9s %-26s %8s %8s %6s %9s %9s %6s\n", "map", "points",
              "bytes", "focal", "localized", "within", "position q25/q50/q75 (m)", "median", "p99",
              "ratio", "top image", "rt-passed", "final");
  std::map<std::string, double> first_median;
  for (const auto& row : rows) {
    const std::string focal = row["focal"];
    const double median = row["median_ms"];
    if (!first_median.count(focal)) first_median[focal] = median;
    char quartiles[64];
    auto q = [&](int i) {
      const auto& v = row["position_quartiles_m"][i];
      return v.is_null() ? std::nan("") : v.get<double>();
    };
    std::snprintf(quartiles, sizeof(quartiles), "%.3f / %.3f / %.3f", q(0), q(1), q(2));
    const auto& counts = row["stage_counts_median"];
    std::printf("   %-22s %9u %10llu %-7s %5zu/%-3zu %5zu/%-3zu %-26s %8.2f %8.2f %6.2f %8.0f%% %9.0f %6.0f\n",
                row["label"].get<std::string>().c_str(), row["points"].get<uint32_t>(),
                static_cast<unsigned long long>(row["bytes"].get<uint64_t>()), focal.c_str(),
                row["localized"].get<size_t>(), row["queries"].get<size_t>(),
                row["within_25cm_2deg"].get<size_t>(), row["queries"].get<size_t>(), quartiles,
                median, row["p99_ms"].get<double>(), median / first_median[focal],
                100 * counts["top_image_in_own_scene"].get<double>(),
                counts["ratio_test_passed"].get<double>(), counts["final_inliers"].get<double>());
  }
}

// One panel per focal mode: localized and within (0.25 m, 2 deg) shares; median and p99 latency
// with the largest stages and the floor (log axes). x is the map's points, or the keypoints per
// query when the rows are --keypoints cases.
int WritePlots(const std::vector<nlohmann::json>& rows, const std::string& prefix,
               const std::string& queries_label) {
  std::vector<cpfloc::eval::LinePanel> shares, latencies;
  bool by_keypoints = !rows.empty();
  for (const auto& row : rows) by_keypoints = by_keypoints && row.value("keypoints", 0) > 0;
  const char* const kPlotStages[] = {"quantization", "embedding", "matching", "voting",
                                     "visibility (top-k)", "refinement"};
  double max_ms = 0, min_ms = 1e9;
  for (const auto& row : rows) {
    const std::string title = row["focal"].get<std::string>() + " focal";
    auto panel = [&](std::vector<cpfloc::eval::LinePanel>& panels) -> cpfloc::eval::LinePanel& {
      for (auto& p : panels) {
        if (p.title == title) return p;
      }
      panels.push_back({title, {}});
      return panels.back();
    };
    auto add = [](cpfloc::eval::LinePanel& p, size_t s, const std::string& label, double x, double y) {
      if (p.series.size() <= s) p.series.resize(s + 1);
      p.series[s].label = label;
      p.series[s].x.push_back(x);
      p.series[s].y.push_back(y);
    };
    const double x = by_keypoints ? row["keypoints"].get<double>() : row["points"].get<double>();
    const double queries = std::max<double>(1, row["queries"].get<double>());
    add(panel(shares), 0, "localized", x, 100.0 * row["localized"].get<double>() / queries);
    add(panel(shares), 1, "within (0.25 m, 2 deg)", x,
        100.0 * row["within_25cm_2deg"].get<double>() / queries);
    add(panel(latencies), 0, "median", x, row["median_ms"].get<double>());
    add(panel(latencies), 1, "p99", x, row["p99_ms"].get<double>());
    size_t s = 2;
    if (row.contains("floor")) add(panel(latencies), s++, "floor", x, row["floor"]["total"]["floor_ms"].get<double>());
    if (row.contains("stage_median_ms")) {
      for (const char* stage : kPlotStages) {
        const double ms = std::max(1e-3, row["stage_median_ms"].value(stage, 0.0));
        add(panel(latencies), s++, stage, x, ms);
        min_ms = std::min(min_ms, ms);
      }
    }
    max_ms = std::max(max_ms, row["p99_ms"].get<double>());
    min_ms = std::min(min_ms, row["median_ms"].get<double>());
  }
  cpfloc::eval::LinePlotOptions options;
  options.x_scale = cpfloc::eval::AxisScale::kLog;
  options.x_label = by_keypoints ? "keypoints per query" : "map points";
  options.title = queries_label + (by_keypoints ? ": localized share vs keypoints" : ": localized share vs map size");
  options.y_label = "% of queries";
  auto status = cpfloc::eval::WriteLinePlot(shares, options, prefix + ".localized.png");
  if (!status.ok()) { std::fprintf(stderr, "%s\n", status.ToString().c_str()); return 1; }
  options.title = queries_label + (by_keypoints ? ": latency vs keypoints, 1 thread" : ": latency vs map size, 1 thread");
  options.y_label = "ms per query (median; stages: median)";
  options.y_scale = cpfloc::eval::AxisScale::kLog;
  options.y_min = std::pow(10.0, std::floor(std::log10(std::max(1e-3, min_ms))));
  options.y_max = std::pow(10.0, std::ceil(std::log10(std::max(1.0, max_ms))));
  status = cpfloc::eval::WriteLinePlot(latencies, options, prefix + ".latency.png");
  if (!status.ok()) { std::fprintf(stderr, "%s\n", status.ToString().c_str()); return 1; }
  std::printf("plots: %s.localized.png, %s.latency.png\n", prefix.c_str(), prefix.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::map<std::string, std::string> args{{"--focal", "known"}, {"--repeats", "3"}, {"--limit", "0"}};
  std::vector<std::string> model_paths, labels, variants, query_lists, feature_sources, reference_files;
  if (argc % 2 == 0) return Usage();
  for (int i = 1; i + 1 < argc; i += 2) {
    if (std::strcmp(argv[i], "--model") == 0) model_paths.push_back(argv[i + 1]);
    else if (std::strcmp(argv[i], "--label") == 0) labels.push_back(argv[i + 1]);
    else if (std::strcmp(argv[i], "--variant") == 0) variants.push_back(argv[i + 1]);
    else if (std::strcmp(argv[i], "--queries") == 0) query_lists.push_back(argv[i + 1]);
    else if (std::strcmp(argv[i], "--features") == 0) feature_sources.push_back(argv[i + 1]);
    else if (std::strcmp(argv[i], "--reference") == 0) reference_files.push_back(argv[i + 1]);
    else args[argv[i]] = argv[i + 1];
  }
  // Re-draw the plots of an earlier --json summary (no localization).
  if (args.count("--replot")) {
    std::ifstream file(args["--replot"]);
    const auto summary = nlohmann::json::parse(file, nullptr, false);
    if (summary.is_discarded() || !summary.contains("runs") || !args.count("--plot")) {
      std::fprintf(stderr, "--replot needs a localize_bench --json file and --plot PREFIX\n");
      return 2;
    }
    const std::vector<nlohmann::json> rows(summary["runs"].begin(), summary["runs"].end());
    return WritePlots(rows, args["--plot"],
                      args.count("--plot-title") ? args["--plot-title"] : summary.value("queries", ""));
  }
  if (model_paths.empty() || query_lists.empty() || feature_sources.size() != query_lists.size() ||
      (!reference_files.empty() && reference_files.size() != query_lists.size())) {
    return Usage();
  }
  if (query_lists.size() != 1 && query_lists.size() != model_paths.size()) {
    std::fprintf(stderr, "--queries given %zu times for %zu --model; give one, or one per model\n",
                 query_lists.size(), model_paths.size());
    return 2;
  }
  args["--queries"] = query_lists[0];
  if (!labels.empty() && labels.size() != model_paths.size()) {
    std::fprintf(stderr, "--label given %zu times for %zu --model; give one per model or none\n",
                 labels.size(), model_paths.size());
    return 2;
  }
  const std::vector<std::string> focals = SplitCommas(args["--focal"]);
  for (const auto& focal : focals) {
    if (focal != "known" && focal != "unknown") {
      std::fprintf(stderr, "--focal '%s': use known, unknown or known,unknown\n", focal.c_str());
      return 2;
    }
  }
  if (focals.empty()) return Usage();
  cpfloc::Progress::SetQuiet(true);
  // As cpfloc-server does (retain_freed_memory_mb), so that the two are compared alike.
  (void)cpfloc::RetainFreedMemory(size_t{256} << 20);
  std::vector<LoadedModel> models;
  for (size_t m = 0; m < model_paths.size(); ++m) {
    auto model = cpfloc::Model::Open(model_paths[m], cpfloc::ModelOpenOptions{false});
    if (!model.ok()) { std::fprintf(stderr, "%s\n", model.status().ToString().c_str()); return 1; }
    LoadedModel loaded{model_paths[m], labels.empty() ? model_paths[m] : labels[m], std::move(model).value(), {}};
    loaded.own = FirstSource(*loaded.model);
    models.push_back(std::move(loaded));
  }
  // One query set for every model, or one per model (then each model is localized with its own).
  struct QuerySet {
    std::vector<std::string> names;
    std::vector<cpfloc::Query> queries;
    std::map<std::string, cpfloc::colmap::NamedPose> reference;
  };
  const size_t limit = std::stoul(args["--limit"]);
  const int repeats = std::max(1, std::stoi(args["--repeats"]));
  std::vector<QuerySet> query_sets;
  for (size_t s = 0; s < query_lists.size(); ++s) {
    QuerySet set;
    auto queries = cpfloc::colmap::ReadQueryList(query_lists[s]);
    if (!queries.ok()) { std::fprintf(stderr, "%s\n", queries.status().ToString().c_str()); return 1; }
    auto source = cpfloc::QuerySource::Open(feature_sources[s]);
    if (!source.ok()) { std::fprintf(stderr, "%s\n", source.status().ToString().c_str()); return 1; }
    if (!reference_files.empty()) {
      auto poses = cpfloc::colmap::ReadPoseFile(reference_files[s]);
      if (!poses.ok()) { std::fprintf(stderr, "%s\n", poses.status().ToString().c_str()); return 1; }
      for (auto& p : *poses) set.reference[p.name] = p;
    }
    if (limit > 0 && queries->size() > limit) queries->resize(limit);
    for (const auto& entry : *queries) {
      auto q = (*source)->Load(entry);
      if (!q.ok()) { std::fprintf(stderr, "%s\n", q.status().ToString().c_str()); return 1; }
      set.names.push_back(entry.name);
      set.queries.push_back(std::move(q).value());
    }
    query_sets.push_back(std::move(set));
  }
  std::vector<size_t> keypoint_counts{0};
  if (args.count("--keypoints")) {
    keypoint_counts.clear();
    for (const auto& k : SplitCommas(args["--keypoints"])) keypoint_counts.push_back(std::stoul(k));
  }
  std::vector<Case> cases;
  for (size_t m = 0; m < models.size(); ++m) {
    const size_t set = query_sets.size() == 1 ? 0 : m;
    for (size_t k : keypoint_counts) {
      Case c{m, k, models[m].label, {}, set};
      if (k > 0) c.label += " @" + std::to_string(k) + " kp";
      for (const auto& q : query_sets[set].queries) c.queries.push_back(k > 0 ? CutKeypoints(q, k) : q);
      cases.push_back(std::move(c));
    }
  }

  // The full-descriptor baseline of the first model, built from its reconstruction.
  std::shared_ptr<const cpfloc::FullDescriptorModel> baseline_model;
  if (args.count("--baseline-sparse") != args.count("--baseline-database")) {
    std::fprintf(stderr, "--baseline-sparse and --baseline-database go together\n");
    return 2;
  }
  if (args.count("--baseline-sparse")) {
    auto content = cpfloc::ReadModelContent(*models[0].model);
    if (!content.ok()) { std::fprintf(stderr, "%s\n", content.status().ToString().c_str()); return 1; }
    cpfloc::BuildOptions build;
    build.sparse_dir = args["--baseline-sparse"];
    build.database_path = args["--baseline-database"];
    auto full = cpfloc::BuildFullDescriptorModel(build, *content);
    if (!full.ok()) { std::fprintf(stderr, "%s\n", full.status().ToString().c_str()); return 1; }
    baseline_model = std::make_shared<const cpfloc::FullDescriptorModel>(std::move(full).value());
  }

  // Every (case, focal mode, configuration), measured in turn within each repeat.
  std::vector<Run> runs;
  std::vector<std::pair<size_t, size_t>> groups;  // [begin, end) of runs per (case, focal)
  for (size_t c = 0; c < cases.size(); ++c) {
    const size_t m = cases[c].model;
    for (const std::string& focal : focals) {
      const size_t group_begin = runs.size();
      cpfloc::LocalizerOptions full;
      full.focal_mode = focal == "unknown" ? cpfloc::FocalMode::kUnknown : cpfloc::FocalMode::kKnown;
      cpfloc::LocalizerOptions paper = full;
      paper.pose.refine_final_pose = false;
      std::vector<std::pair<std::string, cpfloc::LocalizerOptions>> configs{
          {"paper (no refinement)", paper}, {"cpfloc default", full}};
      for (const std::string& variant : variants) {
        cpfloc::LocalizerOptions options = full;
        for (const std::string& assignment : SplitCommas(variant)) {
          const auto status = cpfloc::ApplyOptionOverride(assignment, &options);
          if (!status.ok()) { std::fprintf(stderr, "--variant: %s\n", status.ToString().c_str()); return 2; }
        }
        configs.emplace_back("variant " + variant, options);
      }
      auto new_run = [&](const std::string& name, RunKind kind) -> Run& {
        Run& run = runs.emplace_back();
        run.label = cases[c].label;
        run.model = m;
        run.case_index = c;
        run.focal = focal;
        run.config = name;
        run.kind = kind;
        run.queries.resize(cases[c].queries.size());
        return run;
      };
      for (auto& [name, options] : configs) {
        auto localizer = cpfloc::Localizer::Create(models[m].model, options);
        if (!localizer.ok()) { std::fprintf(stderr, "%s\n", localizer.status().ToString().c_str()); return 1; }
        Run& run = new_run(name, RunKind::kLocalizer);
        run.options = options;
        run.localizer = std::move(localizer).value();
      }
      if (baseline_model != nullptr && m == 0) {
        cpfloc::FullDescriptorOptions options;
        options.localizer = full;
        auto localizer = cpfloc::FullDescriptorLocalizer::Create(baseline_model, options);
        if (!localizer.ok()) { std::fprintf(stderr, "%s\n", localizer.status().ToString().c_str()); return 1; }
        Run& run = new_run("full-descriptor baseline", RunKind::kBaseline);
        run.options = full;
        run.baseline = std::move(localizer).value();
      }
      auto floor = cpfloc::bench::WorkFloor::Create(*models[m].model, full.coarse_probes,
                                                    full.cascade.effective_hamming_threshold());
      if (!floor.ok()) { std::fprintf(stderr, "%s\n", floor.status().ToString().c_str()); return 1; }
      Run& run = new_run("floor", RunKind::kFloor);
      run.floor = std::make_shared<cpfloc::bench::WorkFloor>(std::move(floor).value());
      for (const auto& q : cases[c].queries) {
        auto prepared = run.floor->Prepare(q.view());
        if (!prepared.ok()) { std::fprintf(stderr, "%s\n", prepared.status().ToString().c_str()); return 1; }
        run.floor_queries.push_back(std::move(prepared).value());
      }
      groups.emplace_back(group_begin, runs.size());
    }
  }
  for (int rep = 0; rep < repeats; ++rep) {
    for (Run& run : runs) {
      const std::vector<cpfloc::Query>& case_queries = cases[run.case_index].queries;
      for (size_t i = 0; i < case_queries.size(); ++i) {
        if (run.kind == RunKind::kFloor) {
          const auto floor = run.floor->Measure(run.floor_queries[i]);
          const std::pair<const char*, double> stages[] = {{"quantization", floor.quantization_ms},
                                                           {"matching", floor.matching_ms},
                                                           {"total", floor.quantization_ms + floor.matching_ms}};
          for (const auto& [stage, ms] : stages) {
            if (run.times[stage].empty() && rep == 0 && i == 0) run.stage_order.push_back(stage);
            run.times[stage].push_back(ms);
          }
          run.queries[i].total_ms.push_back(floor.quantization_ms + floor.matching_ms);
          run.queries[i].localized = floor.hits > 0;
          continue;
        }
        auto result = run.kind == RunKind::kBaseline ? run.baseline->Localize(case_queries[i].view())
                                                     : run.localizer->Localize(case_queries[i].view());
        if (!result.ok()) { std::fprintf(stderr, "%s\n", result.status().ToString().c_str()); return 1; }
        for (const auto& [stage, ms] : StageTimes(*result)) {
          if (run.times[stage].empty() && rep == 0 && i == 0) run.stage_order.push_back(stage);
          run.times[stage].push_back(ms);
        }
        QueryOutcome& outcome = run.queries[i];
        outcome.total_ms.push_back(result->pose.total_ms);
        if (rep != 0) continue;
        outcome.localized = result->success;
        outcome.failure_reason = result->failure_reason;
        outcome.focal = result->focal_length;
        const auto& reference = query_sets[cases[run.case_index].query_set].reference;
        const auto ref = reference.find(query_sets[cases[run.case_index].query_set].names[i]);
        if (result->success && ref != reference.end()) {
          const auto e = cpfloc::ComputePoseError(result->cam_from_world_rotation, result->cam_from_world_translation,
                                                  ref->second.cam_from_world_rotation,
                                                  ref->second.cam_from_world_translation);
          outcome.position_m = e.position_m;
          outcome.rotation_deg = e.rotation_deg;
        }
        outcome.result = std::move(result).value();
      }
    }
  }

  std::vector<nlohmann::json> summary;
  bool all_identical = true;
  for (size_t g = 0; g < groups.size(); ++g) {
    const auto [begin, end] = groups[g];
    const Case& c = cases[runs[begin].case_index];
    const LoadedModel& m = models[c.model];
    const size_t num_queries = c.queries.size();
    std::printf("%smodel %s: %u points, %u images, %u words; %zu queries x %d repeats, focal %s%s\n",
                g == 0 ? "" : "\n", m.path.c_str(), m.model->num_points(), m.model->num_images(),
                m.model->num_words(), num_queries, repeats, runs[begin].focal.c_str(),
                c.keypoints > 0 ? (", " + std::to_string(c.keypoints) + " keypoints per query").c_str() : "");
    const double paper_median = Percentile(runs[begin].times.at("total"), 0.5);
    const Run& def = runs[begin + 1];
    const Run* floor = nullptr;
    const Run* baseline = nullptr;
    for (size_t k = begin; k < end; ++k) {
      if (runs[k].kind == RunKind::kFloor) { floor = &runs[k]; continue; }
      if (runs[k].kind == RunKind::kBaseline) baseline = &runs[k];
      PrintRun(runs[k], num_queries, !query_sets[c.query_set].reference.empty(), paper_median);
      if (k >= begin + 2 && runs[k].kind == RunKind::kLocalizer) {
        const PoseAgreement a = ComparePoses(runs[k], def);
        const bool identical = a.same_outcome == num_queries && a.identical(1e-3, 1e-3);
        all_identical = all_identical && identical;
        std::printf("   poses against cpfloc default: %s (same outcome %zu/%zu, both localized %zu, max "
                    "difference %.4f mm / %.5f deg); total median / default median: %.3f\n",
                    identical ? "IDENTICAL (within 1 mm, 0.001 deg)" : "DIFFERENT", a.same_outcome,
                    num_queries, a.both_localized, 1000 * a.max_position_m, a.max_rotation_deg,
                    Percentile(runs[k].times.at("total"), 0.5) / Percentile(def.times.at("total"), 0.5));
      }
    }
    nlohmann::json row = Summary(def, m, num_queries);
    row["label"] = c.label;
    for (const auto& stage : def.stage_order) row["stage_median_ms"][stage] = Percentile(def.times.at(stage), 0.5);
    row["keypoints"] = c.keypoints;
    const double def_median = Percentile(def.times.at("total"), 0.5);
    if (baseline != nullptr) {
      const double b = Percentile(baseline->times.at("total"), 0.5);
      std::printf("\n   cpfloc default / full-descriptor baseline, total medians: %.3f / %.3f ms = %.3f\n",
                  def_median, b, def_median / b);
      std::vector<double> ratios;  // per query, best repeat of each
      for (size_t i = 0; i < num_queries; ++i) {
        double x = std::numeric_limits<double>::infinity(), y = x;
        for (size_t k = i; k < def.times.at("total").size(); k += num_queries) {
          x = std::min(x, def.times.at("total")[k]);
          y = std::min(y, baseline->times.at("total")[k]);
        }
        ratios.push_back(x / y);
      }
      std::printf("   per query, best repeat of each: median ratio %.3f\n", Percentile(ratios, 0.5));
      row["baseline_best_ratio"] = Percentile(ratios, 0.5);
      row["baseline_median_ms"] = b;
    }
    if (floor != nullptr) {
      const auto& f = *floor->floor;
      uint64_t entries = 0, pairs = 0;
      std::vector<double> entries_per_query;
      for (const auto& q : floor->floor_queries) {
        entries += q.entries;
        pairs += q.pairs;
        entries_per_query.push_back(static_cast<double>(q.entries));
      }
      const double match_floor = Percentile(floor->times.at("matching"), 0.5);
      const double gbps = Percentile(entries_per_query, 0.5) * f.signature_bytes() / (match_floor * 1e6);
      std::printf("\n== floor (%s quantization: %u int8 dots of 128 per descriptor; %s matching: "
                  "median %.0f distinct entries = %.2f MB streamed and %.0f pairs per query, "
                  "%.1f GB/s at the median)\n",
                  f.quantization_kernel(), f.dots_per_descriptor(), f.matching_kernel(),
                  Percentile(entries_per_query, 0.5), Percentile(entries_per_query, 0.5) * f.signature_bytes() / 1e6,
                  static_cast<double>(pairs) / std::max<size_t>(1, num_queries), gbps);
      // Medians over all (query, repeat) samples, and medians over the queries of each query's
      // best repeat (which filters out the time slices a loaded machine gives to others).
      auto best_of_repeats = [&](const Run& run, const std::string& stage) {
        const std::vector<double>& all = run.times.at(stage);
        std::vector<double> best(num_queries, std::numeric_limits<double>::infinity());
        for (size_t k = 0; k < all.size(); ++k) best[k % num_queries] = std::min(best[k % num_queries], all[k]);
        return Percentile(best, 0.5);
      };
      std::printf("   %-14s %10s %10s %8s   %12s %12s %8s\n", "stage", "floor ms", "cpfloc ms", "ratio",
                  "floor best", "cpfloc best", "ratio");
      nlohmann::json floor_row;
      for (const std::string stage : {"quantization", "matching", "total"}) {
        const double fm = Percentile(floor->times.at(stage), 0.5);
        const double cm = Percentile(def.times.at(stage), 0.5);
        const double fb = best_of_repeats(*floor, stage), cb = best_of_repeats(def, stage);
        std::printf("   %-14s %10.3f %10.3f %8.2f   %12.3f %12.3f %8.2f\n", stage.c_str(), fm, cm, cm / fm,
                    fb, cb, cb / fb);
        floor_row[stage] = {{"floor_ms", fm}, {"cpfloc_ms", cm}, {"floor_best_ms", fb}, {"cpfloc_best_ms", cb}};
      }
      row["floor"] = floor_row;
      (void)entries;
    }
    summary.push_back(std::move(row));
  }
  if (!variants.empty()) {
    std::printf("\n== variant pose check: %s\n", all_identical ? "every variant IDENTICAL to the default"
                                                               : "SOME VARIANT DIFFERS from the default");
  }
  if (summary.size() > 1) PrintSummaryTable(summary);
  if (args.count("--json")) {
    nlohmann::json out = {{"queries", args["--queries"]}, {"repeats", repeats}, {"runs", summary}};
    std::ofstream file(args["--json"]);
    file << out.dump(1) << "\n";
    if (!file) { std::fprintf(stderr, "cannot write %s\n", args["--json"].c_str()); return 1; }
  }
  if (args.count("--plot")) {
    const std::string label = args.count("--plot-title") ? args["--plot-title"] : args["--queries"];
    if (WritePlots(summary, args["--plot"], label) != 0) return 1;
  }
  return all_identical ? 0 : 3;
}
