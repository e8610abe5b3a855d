// The priors file of `cpfloc localize --priors` and `cpfloc-client ... --priors` (issue 15): one
// query per line, `name x y z radius_m [qw qx qy qz max_deg]` (position in the model's world
// frame, metres; the optional rotation is cam_from_world with its tolerance in degrees).
// '#' starts a comment line; blank lines are skipped. Queries without a line get no prior.
#pragma once

#include <string>
#include <unordered_map>

#include "pipeline/location_prior.h"
#include "util/status.h"

namespace cpfloc {

// InvalidArgument naming the file, the line and the field: a wrong field count, a value that is
// not a number, a duplicate name, or a prior ValidateLocationPrior refuses.
StatusOr<std::unordered_map<std::string, LocationPrior>> ReadPriorFile(const std::string& path);

}  // namespace cpfloc
