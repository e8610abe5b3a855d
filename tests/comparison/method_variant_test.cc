#include "comparison/method_variant.h"

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

namespace cpfloc {
namespace {

TEST(MethodVariantTest, ParsesNameEnginePresetAndOverridesInOrder) {
  auto variant = ParseMethodVariant("  probes4   cpf  aachen coarse_probes=4 hamming_threshold=12 hamming_threshold=14 ");
  ASSERT_TRUE(variant.ok()) << variant.status().ToString();
  EXPECT_EQ(variant->name, "probes4");
  EXPECT_EQ(variant->engine, MethodEngine::kCpf);
  EXPECT_EQ(variant->preset, "aachen");
  auto resolved = ResolveMethodOptions(*variant, FocalMode::kUnknown);
  ASSERT_TRUE(resolved.ok()) << resolved.status().ToString();
  EXPECT_EQ(resolved->localizer.coarse_probes, 4u);
  EXPECT_EQ(resolved->localizer.cascade.hamming_threshold, 14u);  // the last override wins
  EXPECT_EQ(resolved->localizer.cascade.top_k1, 50u);             // the aachen preset
  EXPECT_EQ(resolved->localizer.focal_mode, FocalMode::kUnknown);
  EXPECT_EQ(FormatMethodVariant(*variant), "probes4 cpf aachen coarse_probes=4 hamming_threshold=12 hamming_threshold=14");
}

TEST(MethodVariantTest, BaselineRatioBelongsToFullDescriptorsOnly) {
  auto full = ParseMethodVariant("fd full_descriptors dubrovnik baseline_ratio=0.7 final_inlier_threshold_px=3");
  ASSERT_TRUE(full.ok()) << full.status().ToString();
  auto resolved = ResolveMethodOptions(*full, FocalMode::kKnown);
  ASSERT_TRUE(resolved.ok());
  EXPECT_DOUBLE_EQ(resolved->baseline_ratio, 0.7);
  EXPECT_DOUBLE_EQ(resolved->localizer.pose.final_inlier_threshold_px, 3.0);
  const auto on_cpf = ParseMethodVariant("x cpf dubrovnik baseline_ratio=0.7");
  ASSERT_FALSE(on_cpf.ok());
  EXPECT_NE(on_cpf.status().message().find("full_descriptors only"), std::string::npos);
  const auto out_of_range = ParseMethodVariant("fd full_descriptors dubrovnik baseline_ratio=1.5");
  ASSERT_FALSE(out_of_range.ok());
  EXPECT_NE(out_of_range.status().message().find("(0, 1]"), std::string::npos);
}

TEST(MethodVariantTest, BadLinesNameTheProblem) {
  struct Case {
    const char* line;
    const char* message;
  } cases[] = {
      {"full cpf", "at least"},
      {"fu/ll cpf dubrovnik", "may only hold"},
      {"full gpu dubrovnik", "engine is 'gpu'"},
      {"full cpf paris", "paris"},
      {"full cpf dubrovnik no_such_option=1", "no_such_option"},
      {"full cpf dubrovnik hamming_threshold=abc", "hamming_threshold"},
      {"full cpf dubrovnik hamming_threshold", "name=value"},
      {"full cpf dubrovnik top_k=0", "top_k"},  // caught by Validate
  };
  for (const Case& c : cases) {
    const auto variant = ParseMethodVariant(c.line);
    ASSERT_FALSE(variant.ok()) << c.line;
    EXPECT_NE(variant.status().message().find(c.message), std::string::npos)
        << c.line << " -> " << variant.status().ToString();
  }
}

TEST(MethodVariantTest, FileSkipsCommentsAndRefusesDuplicates) {
  auto variants = ParseMethodVariants("# header\n\nfull cpf dubrovnik  # trailing comment\n"
                                      "paper cpf dubrovnik refine_final_pose=false\n",
                                      "methods.txt");
  ASSERT_TRUE(variants.ok()) << variants.status().ToString();
  ASSERT_EQ(variants->size(), 2u);
  EXPECT_EQ((*variants)[1].overrides, std::vector<std::string>{"refine_final_pose=false"});
  const auto twice = ParseMethodVariants("a cpf dubrovnik\na cpf dubrovnik top_k=10\n", "m.txt");
  ASSERT_FALSE(twice.ok());
  EXPECT_NE(twice.status().message().find("m.txt:2"), std::string::npos) << twice.status().ToString();
  const auto bad = ParseMethodVariants("a cpf dubrovnik\n\nb cpf dubrovnik top_k=x\n", "m.txt");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("m.txt:3"), std::string::npos) << bad.status().ToString();
  EXPECT_FALSE(ParseMethodVariants("# nothing\n", "m.txt").ok());
}

TEST(MethodVariantTest, Table6VariantsSwitchWhatTheyName) {
  const std::vector<MethodVariant> variants = Table6Variants();
  ASSERT_EQ(variants.size(), 4u);
  std::vector<LocalizerOptions> options;
  for (const MethodVariant& v : variants) {
    auto resolved = ResolveMethodOptions(v, FocalMode::kUnknown);
    ASSERT_TRUE(resolved.ok()) << v.name;
    options.push_back(resolved->localizer);
  }
  EXPECT_TRUE(options[0].cascade.baseline_voting);
  EXPECT_FALSE(options[1].cascade.spatial_reconfiguration);
  EXPECT_FALSE(options[2].pose.principal_focal_length);
  EXPECT_EQ(variants[3].name, "full");
  EXPECT_FALSE(options[3].cascade.baseline_voting);
  EXPECT_TRUE(options[3].cascade.spatial_reconfiguration);
  EXPECT_TRUE(options[3].pose.principal_focal_length);
}

// A methods file under configs/ of the source tree, parsed; and the names of its methods.
void ReadShippedMethods(const std::string& file, std::vector<MethodVariant>* variants,
                        std::vector<std::string>* names) {
  const char* source = std::getenv("CPFLOC_SOURCE_DIR");
  ASSERT_NE(source, nullptr);
  auto read = ReadMethodVariants(std::string(source) + "/configs/" + file);
  ASSERT_TRUE(read.ok()) << file << ": " << read.status().ToString();
  *variants = std::move(read).value();
  names->clear();
  for (const MethodVariant& v : *variants) names->push_back(v.name);
}

// The shipped methods file of scripts/hard_benchmarks.sh parses and holds the methods the
// breaking-point curves are about.
TEST(MethodVariantTest, ShippedHardBenchmarkMethodsParse) {
  std::vector<MethodVariant> variants;
  std::vector<std::string> names;
  ASSERT_NO_FATAL_FAILURE(ReadShippedMethods("hard_benchmark_methods.txt", &variants, &names));
  for (const char* wanted : {"full", "without_qsr", "without_pfl", "baseline_voting", "paper_plain",
                             "full_descriptors"}) {
    EXPECT_NE(std::find(names.begin(), names.end(), wanted), names.end()) << wanted;
  }
  for (const MethodVariant& v : variants) {
    if (v.name != "paper_plain") continue;
    auto resolved = ResolveMethodOptions(v, FocalMode::kKnown);
    ASSERT_TRUE(resolved.ok());
    EXPECT_FALSE(resolved->localizer.pose.refine_final_pose);
    EXPECT_EQ(resolved->localizer.pose.ransac_confidence, 1.0);
    EXPECT_FALSE(resolved->localizer.pose.local_optimization);
  }
}

// The methods files of scripts/density_sweep.sh parse; the seed file varies only the RANSAC seed,
// six seeds of each method, so that density_table.py's sum over a method's seeds is a sum over
// identical configurations.
TEST(MethodVariantTest, ShippedDensitySweepMethodsParse) {
  std::vector<MethodVariant> variants;
  std::vector<std::string> names;
  ASSERT_NO_FATAL_FAILURE(ReadShippedMethods("density_methods.txt", &variants, &names));
  EXPECT_EQ(names, (std::vector<std::string>{"full", "paper", "full_descriptors"}));

  ASSERT_NO_FATAL_FAILURE(ReadShippedMethods("density_seed_methods.txt", &variants, &names));
  ASSERT_EQ(variants.size(), 12u);
  std::map<uint64_t, int> seen;
  for (const MethodVariant& v : variants) {
    auto resolved = ResolveMethodOptions(v, FocalMode::kUnknown);
    ASSERT_TRUE(resolved.ok()) << v.name << ": " << resolved.status().ToString();
    const uint64_t seed = resolved->localizer.pose.ransac_seed;
    EXPECT_EQ(v.name.substr(v.name.size() - 3), "_s" + std::to_string(seed)) << v.name;
    ++seen[seed];
  }
  for (uint64_t seed = 1; seed <= 6; ++seed) EXPECT_EQ(seen[seed], 2) << "seed " << seed;
}

}  // namespace
}  // namespace cpfloc
