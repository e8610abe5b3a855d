// The subcommands of the cpfloc tool, apart from their command-line parsing (cpfloc_main.cc).
// Each returns the process exit code and prints errors as "cpfloc <command>: <message>".
#pragma once

#include <string>
#include <vector>

#include "build/build_options.h"
#include "synth/synth_options.h"

namespace cpfloc {

// `cpfloc build`: the i-th --sparse pairs with the i-th --database.
struct BuildCommandOptions {
  BuildOptions build;  // everything but the reconstructions' paths
  std::vector<std::string> sparse_dirs;
  std::vector<std::string> database_paths;
  bool json = false;
};

int RunBuildCommand(const BuildCommandOptions& command);
int RunInspectCommand(const std::string& model_path, bool json, bool verify_checksums);
int RunSynthCommand(const synth::SynthOptions& options, const std::string& out_dir);

}  // namespace cpfloc
