#include "server/stream_prior.h"

#include <algorithm>

namespace cpfloc::server {

std::optional<LocationPrior> StreamPriorState::PriorFor(const std::string& model, double timestamp_s,
                                                        Clock::time_point arrival,
                                                        const PriorOptions& options) const {
  if (!last_ || last_->model != model) return std::nullopt;
  double age_s = 0;
  if (timestamp_s > 0 && last_->timestamp_s > 0) {
    age_s = timestamp_s - last_->timestamp_s;
  } else {
    age_s = std::chrono::duration<double>(arrival - last_->arrival).count();
  }
  age_s = std::max(age_s, 0.0);
  LocationPrior prior;
  prior.position = last_->centre;
  prior.radius_m = std::min(options.stream_max_radius_m,
                            options.stream_radius_m + options.stream_radius_growth_m_per_s * age_s);
  return prior;
}

void StreamPriorState::Record(const std::string& model, const std::array<double, 3>& camera_centre,
                              double timestamp_s, Clock::time_point arrival) {
  last_ = LastPose{model, camera_centre, timestamp_s, arrival};
}

}  // namespace cpfloc::server
