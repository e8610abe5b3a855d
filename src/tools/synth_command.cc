#include <cstdio>

#include "synth/synth_writer.h"
#include "tools/commands.h"

namespace cpfloc {

int RunSynthCommand(const synth::SynthOptions& options, const std::string& out_dir) {
  const Status status = synth::RunSynth(options, out_dir);
  if (!status.ok()) {
    std::fprintf(stderr, "cpfloc synth: %s\n", status.ToString().c_str());
    return 1;
  }
  std::printf("wrote synthetic dataset to %s (see %s/SYNTH.md)\n", out_dir.c_str(), out_dir.c_str());
  return 0;
}

}  // namespace cpfloc
