// Progress for long steps: a bar with rate and ETA on a terminal, periodic log lines otherwise.
#pragma once

#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>

namespace cpfloc {

class Progress {
 public:
  // total == 0 means unknown (shows a count and rate only).
  Progress(std::string label, uint64_t total);
  ~Progress();
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  // Thread-safe; cheap when called often (redraws at most ~10 times a second).
  void Advance(uint64_t n = 1);
  void Set(uint64_t done);
  // Prints the final line with the elapsed time. Called by the destructor if not called before.
  void Finish();

  // Disables all output (tests, library use). Process-wide.
  static void SetQuiet(bool quiet);

 private:
  void MaybeReport(bool force);

  std::string label_;
  uint64_t total_;
  uint64_t done_ = 0;
  bool finished_ = false;
  bool tty_;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_report_;
  std::mutex mutex_;
};

}  // namespace cpfloc
