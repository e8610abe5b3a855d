// Helpers shared by the libFuzzer targets: the input written to a scratch file (readers that take
// paths) and an input split into several files (a COLMAP model is three files).
#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>
#include <string_view>
#include <vector>

namespace cpfloc::fuzz {

// A scratch folder per process under /dev/shm (RAM), so that the file round trip stays cheap.
inline const std::string& ScratchDir() {
  static const std::string dir = [] {
    std::string base = "/dev/shm";
    if (access(base.c_str(), W_OK) != 0) base = "/tmp";
    std::string d = base + "/cpfloc-fuzz-" + std::to_string(getpid());
    std::string command = "mkdir -p '" + d + "'";
    if (std::system(command.c_str()) != 0) std::abort();
    return d;
  }();
  return dir;
}

inline void WriteFile(const std::string& path, std::string_view bytes) {
  FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) std::abort();
  if (!bytes.empty() && std::fwrite(bytes.data(), 1, bytes.size(), f) != bytes.size()) std::abort();
  std::fclose(f);
}

// The container the seed writer uses for several files in one input: per part a 4-byte
// little-endian length, then the bytes. A length past the end takes what is left, so every
// input splits into exactly `parts` parts (missing ones empty).
inline std::vector<std::string_view> SplitParts(const uint8_t* data, size_t size, size_t parts) {
  std::vector<std::string_view> out;
  size_t offset = 0;
  for (size_t p = 0; p < parts; ++p) {
    uint32_t length = 0;
    if (offset + 4 <= size) {
      std::memcpy(&length, data + offset, 4);
      offset += 4;
    } else {
      offset = size;
    }
    const size_t take = std::min<size_t>(length, size - offset);
    out.emplace_back(reinterpret_cast<const char*>(data + offset), take);
    offset += take;
  }
  return out;
}

// A COLMAP model folder from one input: cameras, images and points3D (`extension` ".txt" or
// ".bin") as the three parts, written under the scratch folder `name`; returns the folder.
inline std::string WriteColmapModel(const uint8_t* data, size_t size, const std::string& name,
                                    const std::string& extension) {
  const auto parts = SplitParts(data, size, 3);
  const std::string dir = ScratchDir() + "/" + name;
  static const bool made = std::system(("mkdir -p '" + ScratchDir() + "/text' '" + ScratchDir() + "/binary'").c_str()) == 0;
  if (!made) std::abort();
  WriteFile(dir + "/cameras" + extension, parts[0]);
  WriteFile(dir + "/images" + extension, parts[1]);
  WriteFile(dir + "/points3D" + extension, parts[2]);
  return dir;
}

inline std::string JoinParts(const std::vector<std::string>& parts) {
  std::string out;
  for (const std::string& part : parts) {
    const uint32_t length = static_cast<uint32_t>(part.size());
    out.append(reinterpret_cast<const char*>(&length), 4);
    out += part;
  }
  return out;
}

}  // namespace cpfloc::fuzz
