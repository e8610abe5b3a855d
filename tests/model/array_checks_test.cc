#include "model/array_checks.h"

#include <gtest/gtest.h>

#include <limits>
#include <string>
#include <vector>

namespace cpfloc::array_checks {
namespace {

TEST(ArrayChecks, MaxAndFirstAtLeast) {
  std::vector<uint32_t> ids(1000);
  for (uint32_t i = 0; i < ids.size(); ++i) ids[i] = i % 37;
  EXPECT_EQ(MaxValue(std::span<const uint32_t>(ids)), 36u);
  EXPECT_EQ(FirstAtLeast(std::span<const uint32_t>(ids), 37), ids.size());
  ids[613] = 37;
  EXPECT_EQ(FirstAtLeast(std::span<const uint32_t>(ids), 37), 613u);
  EXPECT_EQ(MaxValue(std::span<const uint32_t>()), 0u);

  std::vector<uint16_t> ids16 = {3, 65535, 2};
  EXPECT_EQ(MaxValue(std::span<const uint16_t>(ids16)), 65535);
  EXPECT_EQ(FirstAtLeast(std::span<const uint16_t>(ids16), 65535), 1u);
  EXPECT_EQ(FirstAtLeast(std::span<const uint16_t>(ids16), 70000), 3u);
}

TEST(ArrayChecks, FirstDecrease) {
  std::vector<uint32_t> offsets = {0, 0, 3, 3, 9, 12};
  EXPECT_EQ(FirstDecrease(offsets), offsets.size());
  offsets[3] = 2;
  EXPECT_EQ(FirstDecrease(offsets), 2u);  // offsets[3] < offsets[2]
  EXPECT_EQ(FirstDecrease(std::span<const uint32_t>()), 0u);
}

TEST(ArrayChecks, FirstNonFinite) {
  std::vector<float> values(300, 1.5f);
  values[7] = -std::numeric_limits<float>::max();
  values[8] = std::numeric_limits<float>::denorm_min();
  EXPECT_EQ(FirstNonFinite(std::span<const float>(values)), values.size());
  values[250] = -std::numeric_limits<float>::infinity();
  values[260] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(FirstNonFinite(std::span<const float>(values)), 250u);
  const std::vector<double> doubles = {1, std::numeric_limits<double>::quiet_NaN()};
  EXPECT_EQ(FirstNonFinite(std::span<const double>(doubles)), 1u);
}

TEST(ArrayChecks, AllBytes) {
  std::vector<float> values(300);
  for (size_t i = 0; i < values.size(); ++i) values[i] = static_cast<float>(i % 256);
  EXPECT_TRUE(AllBytes(values));
  EXPECT_TRUE(AllBytes(std::span<const float>()));
  for (const float bad : {255.5f, 256.0f, -1.0f, 0.25f, std::numeric_limits<float>::quiet_NaN(),
                          std::numeric_limits<float>::infinity()}) {
    std::vector<float> copy = values;
    copy[123] = bad;
    EXPECT_FALSE(AllBytes(copy)) << bad;
  }
}

TEST(ArrayChecks, Utf8) {
  auto first_invalid = [](const std::string& s) {
    return FirstInvalidUtf8(std::span<const char>(s.data(), s.size()));
  };
  EXPECT_EQ(first_invalid("plain ascii"), 11u);
  EXPECT_EQ(first_invalid("Dubrovnik \xc3\x84 \xe2\x82\xac \xf0\x9f\x98\x80"), 21u);
  EXPECT_EQ(first_invalid("ab\xff"), 2u);             // never valid
  EXPECT_EQ(first_invalid("a\xc3"), 1u);              // truncated sequence
  EXPECT_EQ(first_invalid("a\xc0\xaf"), 1u);          // overlong '/'
  EXPECT_EQ(first_invalid("\xed\xa0\x80"), 0u);       // surrogate U+D800
  EXPECT_EQ(first_invalid("x\xf4\x90\x80\x80"), 1u);  // above U+10FFFF
  EXPECT_EQ(first_invalid("\x80"), 0u);               // lone continuation byte
}

}  // namespace
}  // namespace cpfloc::array_checks
