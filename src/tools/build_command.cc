#include <cstdio>
#include <nlohmann/json.hpp>

#include "build/model_builder.h"
#include "model/inspect.h"
#include "model/model.h"
#include "tools/commands.h"

namespace cpfloc {

int RunBuildCommand(const BuildCommandOptions& command) {
  BuildOptions options = command.build;
  const bool json = command.json;
  if (const Status paired = SetReconstructionPairs(command.sparse_dirs, command.database_paths, &options);
      !paired.ok()) {
    std::fprintf(stderr, "cpfloc build: %s\n", paired.ToString().c_str());
    return 1;
  }
  const StatusOr<BuildReport> report = BuildModel(options);
  if (!report.ok()) {
    std::fprintf(stderr, "cpfloc build: %s\n", report.status().ToString().c_str());
    return 1;
  }
  const BuildReport& r = *report;
  if (json) {
    nlohmann::json j = {{"model", options.out_path},
                        {"points", r.num_points},
                        {"images", r.num_images},
                        {"observations", r.num_observations},
                        {"entries", r.num_entries},
                        {"words", r.num_words},
                        {"descriptors", r.descriptor_kind},
                        {"vocabulary", r.vocabulary_source},
                        {"seconds", {{"reading", r.seconds_reading},
                                     {"vocabulary", r.seconds_vocabulary},
                                     {"assignment", r.seconds_assignment},
                                     {"embedding", r.seconds_embedding},
                                     {"writing", r.seconds_writing},
                                     {"total", r.seconds_total}}}};
    j["sources"] = nlohmann::json::array();
    for (const BuildSourceReport& source : r.sources) j["sources"].push_back(SourceReportJson(source));
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    std::printf(
        "built %s\n  points %u, images %u, observations %llu, entries %llu\n"
        "  descriptors: %s\n  vocabulary: %s\n"
        "  time: reading %.2f s, vocabulary %.2f s, assignment %.2f s, embedding %.2f s, "
        "writing %.2f s, total %.2f s\n",
        options.out_path.c_str(), r.num_points, r.num_images,
        static_cast<unsigned long long>(r.num_observations),
        static_cast<unsigned long long>(r.num_entries), r.descriptor_kind.c_str(),
        r.vocabulary_source.c_str(), r.seconds_reading, r.seconds_vocabulary,
        r.seconds_assignment, r.seconds_embedding, r.seconds_writing, r.seconds_total);
    if (r.sources.size() > 1) {
      std::printf("  reconstructions:\n");
      for (size_t k = 0; k < r.sources.size(); ++k) {
        const BuildSourceReport& source = r.sources[k];
        std::printf("    %zu. %s: %u points, %u images, offset (%.3f, %.3f, %.3f) m, positions "
                    "within %.3f mm\n",
                    k + 1, source.sparse_dir.c_str(), source.num_points, source.num_images,
                    source.offset[0], source.offset[1], source.offset[2],
                    1000 * source.max_position_error_m);
      }
    }
  }
  return 0;
}

int RunInspectCommand(const std::string& model_path, bool json, bool verify_checksums) {
  ModelOpenOptions open_options;
  open_options.verify_checksums = verify_checksums;
  const auto model = Model::Open(model_path, open_options);
  if (!model.ok()) {
    std::fprintf(stderr, "cpfloc inspect: %s\n", model.status().ToString().c_str());
    return 1;
  }
  const InspectReport report = BuildInspectReport(**model);
  if (json) std::printf("%s\n", RenderInspectJson(report).dump(2).c_str());
  else std::printf("%s", RenderInspectText(report).c_str());
  return 0;
}

}  // namespace cpfloc
