#include "pipeline/prior_file.h"

#include <charconv>
#include <fstream>
#include <sstream>
#include <vector>

namespace cpfloc {

StatusOr<std::unordered_map<std::string, LocationPrior>> ReadPriorFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) return NotFoundError("cannot open priors file '" + path + "'");
  std::unordered_map<std::string, LocationPrior> priors;
  std::string line;
  size_t line_number = 0;
  while (std::getline(in, line)) {
    ++line_number;
    const std::string where = path + ":" + std::to_string(line_number);
    std::istringstream fields(line);
    std::string name;
    if (!(fields >> name) || name[0] == '#') continue;
    std::vector<double> values;
    std::string token;
    while (fields >> token) {
      double value = 0;
      const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
      if (ec != std::errc() || end != token.data() + token.size()) {
        return InvalidArgumentError(where + ": '" + token + "' is not a number");
      }
      values.push_back(value);
    }
    if (values.size() != 4 && values.size() != 9) {
      return InvalidArgumentError(where + ": " + std::to_string(values.size()) +
                                  " values after the name; expected 4 (x y z radius_m) or 9 "
                                  "(x y z radius_m qw qx qy qz max_deg)");
    }
    LocationPrior prior;
    prior.position = {values[0], values[1], values[2]};
    prior.radius_m = values[3];
    if (values.size() == 9) {
      prior.cam_from_world_rotation = std::array<double, 4>{values[4], values[5], values[6], values[7]};
      prior.max_angle_deg = values[8];
    }
    CPFLOC_RETURN_IF_ERROR(ValidateLocationPrior(prior, where + ": prior"));
    if (!priors.emplace(name, prior).second) {
      return InvalidArgumentError(where + ": a second prior for '" + name + "'");
    }
  }
  return priors;
}

}  // namespace cpfloc
