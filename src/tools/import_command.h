// `cpfloc import`: a Bundler (Dubrovnik) or NVM (Aachen) reconstruction with Lowe .key features
// as a COLMAP text model + feature database, which `cpfloc build` reads.
#pragma once

#include <string>

namespace cpfloc {

struct ImportCommandOptions {
  std::string bundler_dir;
  std::string nvm_path;
  std::string out_dir;
};

int RunImportCommand(const ImportCommandOptions& options);

}  // namespace cpfloc
