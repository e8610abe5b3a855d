#include "util/progress.h"

#include <spdlog/spdlog.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>

namespace cpfloc {
namespace {
std::atomic<bool> g_quiet{false};

std::string FormatDuration(double seconds) {
  if (seconds < 0 || seconds > 1e7) return "--:--";
  const long s = static_cast<long>(seconds + 0.5);
  char buf[32];
  if (s >= 3600) std::snprintf(buf, sizeof(buf), "%ld:%02ld:%02ld", s / 3600, (s / 60) % 60, s % 60);
  else std::snprintf(buf, sizeof(buf), "%02ld:%02ld", s / 60, s % 60);
  return buf;
}
}  // namespace

void Progress::SetQuiet(bool quiet) { g_quiet = quiet; }

Progress::Progress(std::string label, uint64_t total)
    : label_(std::move(label)), total_(total), tty_(isatty(STDERR_FILENO) != 0) {
  start_ = last_report_ = std::chrono::steady_clock::now();
  if (!g_quiet && !tty_) spdlog::info("{}: started ({} items)", label_, total_);
}

Progress::~Progress() { Finish(); }

void Progress::Advance(uint64_t n) {
  std::lock_guard<std::mutex> lock(mutex_);
  done_ += n;
  MaybeReport(false);
}

void Progress::Set(uint64_t done) {
  std::lock_guard<std::mutex> lock(mutex_);
  done_ = done;
  MaybeReport(false);
}

void Progress::Finish() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (finished_) return;
  finished_ = true;
  if (g_quiet) return;
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  if (tty_) {
    std::fprintf(stderr, "\r\033[K%s: %llu done in %s\n", label_.c_str(),
                 static_cast<unsigned long long>(done_), FormatDuration(elapsed).c_str());
  } else {
    spdlog::info("{}: {} done in {:.1f} s", label_, done_, elapsed);
  }
}

void Progress::MaybeReport(bool force) {
  if (g_quiet || finished_) return;
  const auto now = std::chrono::steady_clock::now();
  const double since_last = std::chrono::duration<double>(now - last_report_).count();
  // Terminals redraw often; logs get a line every 5 s so CI output stays readable.
  if (!force && since_last < (tty_ ? 0.1 : 5.0)) return;
  last_report_ = now;
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const double rate = elapsed > 0 ? done_ / elapsed : 0.0;
  const double fraction = total_ > 0 ? static_cast<double>(done_) / total_ : 0.0;
  const double eta = (rate > 0 && total_ > 0) ? (total_ - std::min(done_, total_)) / rate : -1;
  if (tty_) {
    constexpr int kWidth = 30;
    const int filled = static_cast<int>(fraction * kWidth);
    std::string bar(static_cast<size_t>(std::min(filled, kWidth)), '#');
    bar.resize(kWidth, '.');
    if (total_ > 0) {
      std::fprintf(stderr, "\r\033[K%s [%s] %5.1f%% %llu/%llu  %.0f/s  ETA %s", label_.c_str(),
                   bar.c_str(), 100.0 * fraction, static_cast<unsigned long long>(done_),
                   static_cast<unsigned long long>(total_), rate, FormatDuration(eta).c_str());
    } else {
      std::fprintf(stderr, "\r\033[K%s %llu  %.0f/s  %s", label_.c_str(),
                   static_cast<unsigned long long>(done_), rate, FormatDuration(elapsed).c_str());
    }
    std::fflush(stderr);
  } else {
    spdlog::info("{}: {}/{} ({:.1f}%), {:.0f}/s, ETA {}", label_, done_, total_, 100.0 * fraction,
                 rate, FormatDuration(eta));
  }
}

}  // namespace cpfloc
