#include "tools/import_command.h"

#include <cstdio>

#include "importers/bundler_importer.h"
#include "importers/nvm_importer.h"

namespace cpfloc {

int RunImportCommand(const ImportCommandOptions& o) {
  if (o.bundler_dir.empty() == o.nvm_path.empty()) {
    std::fprintf(stderr, "cpfloc import: give exactly one of --bundler DIR or --nvm FILE\n");
    return 1;
  }
  const auto report = o.bundler_dir.empty() ? importers::ImportNvm(o.nvm_path, o.out_dir)
                                            : importers::ImportBundler(o.bundler_dir, o.out_dir);
  if (!report.ok()) {
    std::fprintf(stderr, "cpfloc import: %s\n", report.status().ToString().c_str());
    return 1;
  }
  std::printf("imported %zu of %zu images (registered), %zu points, %zu observations "
              "(%zu dropped) -> %s (cameras.txt images.txt points3D.txt database.db)\n",
              report->num_registered, report->num_images, report->num_points,
              report->num_observations, report->num_dropped_observations, o.out_dir.c_str());
  return 0;
}

}  // namespace cpfloc
