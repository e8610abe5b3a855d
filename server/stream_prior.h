// LocalizeStream's per-stream state (issue 15): the last localized frame's camera centre becomes
// the next frame's prior, with a radius grown with the time since that frame. A frame with its
// own prior uses that one; reset_stream_prior forgets the state first.
//
// The time base: a frame's timestamp_s when it has one (the capture clock), else the server's
// arrival time. The age of the last pose is measured on timestamps when both frames carry one,
// on arrival times otherwise (never negative).
#pragma once

#include <array>
#include <chrono>
#include <optional>
#include <string>

#include "pipeline/localizer_options.h"
#include "pipeline/location_prior.h"

namespace cpfloc::server {

class StreamPriorState {
 public:
  using Clock = std::chrono::steady_clock;

  void Reset() { last_.reset(); }

  // The prior for a frame of `model` at `timestamp_s` (0: none) arriving at `arrival`, or
  // nothing when the stream has no localized frame of that model yet.
  std::optional<LocationPrior> PriorFor(const std::string& model, double timestamp_s,
                                        Clock::time_point arrival,
                                        const PriorOptions& options) const;

  // After a localized frame: its camera centre (world frame) and its times.
  void Record(const std::string& model, const std::array<double, 3>& camera_centre,
              double timestamp_s, Clock::time_point arrival);

 private:
  struct LastPose {
    std::string model;
    std::array<double, 3> centre{};
    double timestamp_s = 0;
    Clock::time_point arrival;
  };
  std::optional<LastPose> last_;
};

}  // namespace cpfloc::server
