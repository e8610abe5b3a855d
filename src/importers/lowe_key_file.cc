#include "importers/lowe_key_file.h"

#include <cmath>
#include <fstream>
#include <sstream>

namespace cpfloc::importers {

StatusOr<LoweKeypoints> ReadLoweKeyFile(const std::string& path) {
  std::ifstream file(path);
  if (!file) return NotFoundError("cannot open key file '" + path + "'");
  long long count = -1, length = -1;
  if (!(file >> count >> length) || count < 0) {
    return InvalidArgumentError("key file '" + path + "': header is not 'N 128'");
  }
  if (length != 128) {
    return InvalidArgumentError("key file '" + path + "': descriptor length " +
                                std::to_string(length) + ", only 128 (SIFT) is supported");
  }
  if (count > 10'000'000) {
    return InvalidArgumentError("key file '" + path + "': " + std::to_string(count) +
                                " keypoints, the limit is 10000000");
  }
  LoweKeypoints keys;
  keys.xy.reserve(2 * count);
  keys.descriptors.reserve(128 * count);
  for (long long i = 0; i < count; ++i) {
    double row, col, scale, orientation;
    const std::string where = "key file '" + path + "', keypoint " + std::to_string(i);
    if (!(file >> row >> col >> scale >> orientation)) {
      return InvalidArgumentError(where + ": missing or malformed 'row col scale orientation'");
    }
    if (!std::isfinite(row) || !std::isfinite(col) || !std::isfinite(scale) || !std::isfinite(orientation)) {
      return InvalidArgumentError(where + ": non-finite position, scale or orientation");
    }
    keys.xy.push_back(static_cast<float>(col + 0.5));
    keys.xy.push_back(static_cast<float>(row + 0.5));
    keys.scale.push_back(static_cast<float>(scale));
    keys.orientation.push_back(static_cast<float>(orientation));
    for (int k = 0; k < 128; ++k) {
      long long value;
      if (!(file >> value)) {
        return InvalidArgumentError(where + ": descriptor value " + std::to_string(k) + " missing or malformed");
      }
      if (value < 0 || value > 255) {
        return InvalidArgumentError(where + ": descriptor value " + std::to_string(value) +
                                    " outside 0..255");
      }
      keys.descriptors.push_back(static_cast<uint8_t>(value));
    }
  }
  return keys;
}

Status WriteLoweKeyFile(const LoweKeypoints& keys, const std::string& path) {
  std::ofstream file(path);
  if (!file) return FailedPreconditionError("cannot write key file '" + path + "'");
  file.precision(9);
  file << keys.size() << " 128\n";
  for (size_t i = 0; i < keys.size(); ++i) {
    file << (keys.xy[2 * i + 1] - 0.5) << " " << (keys.xy[2 * i] - 0.5) << " " << keys.scale[i]
         << " " << keys.orientation[i];
    for (int k = 0; k < 128; ++k) {
      file << (k % 20 == 0 ? "\n " : " ") << static_cast<int>(keys.descriptors[i * 128 + k]);
    }
    file << "\n";
  }
  if (!file.flush()) return FailedPreconditionError("cannot write key file '" + path + "'");
  return Status::Ok();
}

}  // namespace cpfloc::importers
