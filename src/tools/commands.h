// The subcommands of the cpfloc tool, apart from their command-line parsing (cpfloc_main.cc).
// Each returns the process exit code and prints errors as "cpfloc <command>: <message>".
#pragma once

#include <string>

#include "build/build_options.h"
#include "synth/synth_options.h"

namespace cpfloc {

int RunBuildCommand(const BuildOptions& options, bool json);
int RunInspectCommand(const std::string& model_path, bool json, bool verify_checksums);
int RunSynthCommand(const synth::SynthOptions& options, const std::string& out_dir);

}  // namespace cpfloc
