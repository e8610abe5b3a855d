// Wall-clock stopwatch for stage timings, and the calling thread's CPU clock.
#pragma once

#include <time.h>

#include <chrono>

namespace cpfloc {

class Timer {
 public:
  Timer() : start_(std::chrono::steady_clock::now()) {}
  void Restart() { start_ = std::chrono::steady_clock::now(); }
  double ElapsedMs() const {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start_)
        .count();
  }
  double ElapsedSeconds() const { return ElapsedMs() / 1000.0; }

 private:
  std::chrono::steady_clock::time_point start_;
};

// CPU time the calling thread has used, ms: its own work, apart from any time it waited for a
// core (a wall-clock interval on a shared core includes that wait).
inline double ThreadCpuMs() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec * 1e3 + t.tv_nsec * 1e-6;
}

}  // namespace cpfloc
