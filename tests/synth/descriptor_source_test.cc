#include "synth/descriptor_source.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "test_support/datasets.h"
#include "util/descriptor.h"

namespace cpfloc::synth {
namespace {

double L2(const uint8_t* a, const uint8_t* b) {
  double sum = 0.0;
  for (int i = 0; i < 128; ++i) sum += (double(a[i]) - b[i]) * (double(a[i]) - b[i]);
  return std::sqrt(sum);
}

double Norm(const uint8_t* a) {
  double sum = 0.0;
  for (int i = 0; i < 128; ++i) sum += double(a[i]) * a[i];
  return std::sqrt(sum);
}

TEST(DescriptorSourceTest, GeneratedVectorsAreRootSift) {
  Rng rng(7);
  std::vector<uint8_t> all(200 * 128);
  for (int d = 0; d < 200; ++d) {
    GenerateRootSiftLike(rng, all.data() + d * 128);
    // RootSIFT has unit L2 norm before the x512 quantisation.
    EXPECT_NEAR(Norm(all.data() + d * 128), 512.0, 6.0);
  }
  EXPECT_EQ(DetectDescriptorKind(all, 200), DescriptorKind::kRootSift);
  // Distinct draws are far apart, like random real pairs (castle: mean 425).
  double mean = 0.0;
  for (int d = 1; d < 200; ++d) mean += L2(all.data() + (d - 1) * 128, all.data() + d * 128) / 199;
  EXPECT_GT(mean, 250.0);
}

TEST(DescriptorSourceTest, PerturbationScalesWithSigma) {
  Rng rng(3);
  uint8_t prototype[128], out[128];
  GenerateRootSiftLike(rng, prototype);
  PerturbDescriptor(prototype, 0.0, rng, out);
  EXPECT_LT(L2(prototype, out), 6.0);  // re-quantisation only
  double small = 0.0, large = 0.0;
  for (int i = 0; i < 50; ++i) {
    PerturbDescriptor(prototype, 0.01, rng, out);
    small += L2(prototype, out) / 50;
    EXPECT_NEAR(Norm(out), 512.0, 6.0);
    PerturbDescriptor(prototype, 0.03, rng, out);
    large += L2(prototype, out) / 50;
  }
  EXPECT_GT(small, 20.0);
  EXPECT_GT(large, 2.0 * small);
}

TEST(DescriptorSourceTest, VariantsArePermutationsAndDistinct) {
  Rng rng(11);
  uint8_t in[128];
  GenerateRootSiftLike(rng, in);
  std::vector<uint8_t> sorted_in(in, in + 128);
  std::sort(sorted_in.begin(), sorted_in.end());
  uint8_t variants[8][128];
  for (int v = 0; v < 8; ++v) {
    TransformDescriptor(in, v, variants[v]);
    std::vector<uint8_t> sorted_out(variants[v], variants[v] + 128);
    std::sort(sorted_out.begin(), sorted_out.end());
    EXPECT_EQ(sorted_out, sorted_in) << "variant " << v;
  }
  EXPECT_TRUE(std::equal(in, in + 128, variants[0]));
  for (int a = 0; a < 8; ++a) {
    for (int b = a + 1; b < 8; ++b) EXPECT_GT(L2(variants[a], variants[b]), 50.0) << a << " " << b;
  }
}

TEST(DescriptorSourceTest, RealSourceVisitsEveryDescriptorOnce) {
  Rng rng(5);
  std::vector<uint8_t> real(10 * 128);
  for (int d = 0; d < 10; ++d) GenerateRootSiftLike(rng, real.data() + d * 128);
  const DescriptorSource source(real, 99);
  EXPECT_TRUE(source.uses_real_descriptors());
  EXPECT_EQ(source.distinct_prototypes(), 80u);
  std::vector<std::vector<uint8_t>> seen;
  for (uint64_t i = 0; i < 10; ++i) {
    uint8_t out[128];
    source.Prototype(i, 1, out);
    seen.emplace_back(out, out + 128);
  }
  std::vector<std::vector<uint8_t>> expected;
  for (int d = 0; d < 10; ++d) expected.emplace_back(real.begin() + d * 128, real.begin() + (d + 1) * 128);
  std::sort(seen.begin(), seen.end());
  std::sort(expected.begin(), expected.end());
  EXPECT_EQ(seen, expected);
  // Beyond 8x the pool, repeats get extra noise instead of duplicating a prototype.
  uint8_t first[128], repeat[128];
  source.Prototype(0, 1, first);
  source.Prototype(80, 1, repeat);
  EXPECT_GT(L2(first, repeat), 20.0);
}

TEST(DescriptorSourceTest, LoadsTheCastleDatabase) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  auto source = LoadDescriptorSource(dataset + "/map/database.db", 1);
  ASSERT_TRUE(source.ok()) << source.status().ToString();
  EXPECT_EQ(source->num_real_descriptors(), 144540u);  // README: 144,540 keypoints
  uint8_t prototype[128];
  source->Prototype(12345, 1, prototype);
  EXPECT_NEAR(Norm(prototype), 512.0, 6.0);
}

TEST(DescriptorSourceTest, MissingDatabaseIsAnError) {
  auto source = LoadDescriptorSource("/nonexistent/database.db", 1);
  EXPECT_FALSE(source.ok());
}

}  // namespace
}  // namespace cpfloc::synth
