#include "matching/inverted_file_matcher.h"

#include <gtest/gtest.h>

#include <bit>
#include <random>

#include "matching/view_fixtures.h"

namespace cpfloc {
namespace {

using testing::InvertedFileFixture;
using testing::LowBits;

struct Expected {
  uint32_t query, point, h;
};

MatchingOptions Scan(bool group_by_word, bool allow_simd) {
  MatchingOptions options;
  options.group_by_word = group_by_word;
  options.allow_simd = allow_simd;
  return options;
}

// The same matches in the same order (query, point, distance).
void ExpectSameMatches(const std::vector<Match>& got, const std::vector<Match>& want) {
  ASSERT_EQ(got.size(), want.size());
  for (size_t k = 0; k < got.size(); ++k) {
    ASSERT_EQ(got[k].query_index, want[k].query_index) << k;
    ASSERT_EQ(got[k].point_id, want[k].point_id) << k;
    ASSERT_EQ(got[k].hamming_distance, want[k].hamming_distance) << k;
  }
}

void ExpectMatches(const std::vector<Match>& got, const std::vector<Expected>& want) {
  ASSERT_EQ(got.size(), want.size());
  for (size_t i = 0; i < want.size(); ++i) {
    EXPECT_EQ(got[i].query_index, want[i].query) << "match " << i;
    EXPECT_EQ(got[i].point_id, want[i].point) << "match " << i;
    EXPECT_EQ(got[i].hamming_distance, want[i].h) << "match " << i;
  }
}

TEST(MatchAgainstInvertedFile, KeepsEntriesOfTheQueryWordWithinThreshold) {
  // Word 0: p0 (h 0 to a zero signature), p1 (19 bits), p2 (20 bits). Word 1: p0 again (3 bits).
  InvertedFileFixture ivf({{{0, {LowBits(0)}}, {1, {LowBits(19)}}, {2, {LowBits(20)}}},
                           {{0, {LowBits(3)}}}},
                          1);
  // q0 = 0 in word 0: h = 0, 19, 20 -> p0, p1 (tau 19 inclusive).
  // q1 = 0 in word 1: p0 with h = 3 (p0 reached through its second word).
  // q2 = lowest 5 bits in word 0: h(p0) = 5, h(p1) = 19 - 5 = 14, h(p2) = 15.
  const std::vector<uint32_t> words = {0, 1, 0};
  const std::vector<uint64_t> signatures = {0, 0, LowBits(5)};
  MatchingScratch scratch;
  std::vector<Match> matches;
  ASSERT_TRUE(MatchAgainstInvertedFile(ivf.view, words, signatures, 19, scratch, matches).ok());
  ExpectMatches(matches, {{0, 0, 0}, {0, 1, 19}, {1, 0, 3}, {2, 0, 5}, {2, 1, 14}, {2, 2, 15}});

  // tau = 0 keeps exact matches only.
  ASSERT_TRUE(MatchAgainstInvertedFile(ivf.view, words, signatures, 0, scratch, matches).ok());
  ExpectMatches(matches, {{0, 0, 0}});
}

TEST(MatchAgainstInvertedFile, DuplicatedPointInAWordKeepsTheSmallerDistance) {
  // A malformed word listing p7 twice (6 and 2 bits) and p3 once (4 bits): (q0, p7) is kept once,
  // with h = 2; output ordered by point.
  InvertedFileFixture ivf({{{7, {LowBits(6)}}, {3, {LowBits(4)}}, {7, {LowBits(2)}}}}, 1);
  MatchingScratch scratch;
  std::vector<Match> matches;
  ASSERT_TRUE(MatchAgainstInvertedFile(ivf.view, std::vector<uint32_t>{0},
                                       std::vector<uint64_t>{0}, 19, scratch, matches)
                  .ok());
  ExpectMatches(matches, {{0, 3, 4}, {0, 7, 2}});
}

TEST(MatchAgainstInvertedFile, SumsDistanceOverAll128Bits) {
  // B = 128: h = popcount of both halves. {10, 30} -> 40 > 32; {10, 20} -> 30 <= 32;
  // {0, 32} -> 32 (boundary, kept).
  InvertedFileFixture ivf(
      {{{0, {LowBits(10), LowBits(30)}}, {1, {LowBits(10), LowBits(20)}}, {2, {0, LowBits(32)}}}},
      2);
  MatchingScratch scratch;
  std::vector<Match> matches;
  ASSERT_TRUE(MatchAgainstInvertedFile(ivf.view, std::vector<uint32_t>{0},
                                       std::vector<uint64_t>{0, 0}, 32, scratch, matches)
                  .ok());
  ExpectMatches(matches, {{0, 1, 30}, {0, 2, 32}});
}

TEST(MatchAgainstInvertedFile, GenericSignatureWidth) {
  // Three uint64 per signature: 1 + 2 + 3 = 6 bits.
  InvertedFileFixture ivf({{{4, {LowBits(1), LowBits(2), LowBits(3)}}}}, 3);
  MatchingScratch scratch;
  std::vector<Match> matches;
  ASSERT_TRUE(MatchAgainstInvertedFile(ivf.view, std::vector<uint32_t>{0},
                                       std::vector<uint64_t>{0, 0, 0}, 6, scratch, matches)
                  .ok());
  ExpectMatches(matches, {{0, 4, 6}});
}

TEST(MatchAgainstInvertedFile, EmptyWordsAndEmptyQuery) {
  InvertedFileFixture ivf({{}, {{5, {0}}}}, 1);
  MatchingScratch scratch;
  std::vector<Match> matches = {Match{}};
  ASSERT_TRUE(MatchAgainstInvertedFile(ivf.view, std::vector<uint32_t>{0},
                                       std::vector<uint64_t>{0}, 19, scratch, matches)
                  .ok());
  EXPECT_TRUE(matches.empty());
  ASSERT_TRUE(MatchAgainstInvertedFile(ivf.view, {}, {}, 19, scratch, matches).ok());
  EXPECT_TRUE(matches.empty());
}

TEST(MatchAgainstInvertedFile, RejectsBadInput) {
  InvertedFileFixture ivf({{{0, {0}}}}, 1);
  MatchingScratch scratch;
  std::vector<Match> matches;
  Status s = MatchAgainstInvertedFile(ivf.view, std::vector<uint32_t>{1},
                                      std::vector<uint64_t>{0}, 19, scratch, matches);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("word 1 >= num_words 1"), std::string::npos) << s.message();

  s = MatchAgainstInvertedFile(ivf.view, std::vector<uint32_t>{0, 0}, std::vector<uint64_t>{0},
                               19, scratch, matches);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("expected 2"), std::string::npos) << s.message();

  InvertedFileView broken = ivf.view;
  broken.words_per_signature = 0;
  s = MatchAgainstInvertedFile(broken, {}, {}, 19, scratch, matches);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
}

// Random lists (some long, some empty, a duplicated point), many descriptors per word, kNoWord
// rows and signatures near tau: every scan (per descriptor, grouped portable, grouped with the
// AVX-512 kernel where the CPU has it) must return the same matches in the same order.
TEST(MatchAgainstInvertedFile, EveryScanGivesTheSameMatches) {
  for (const uint32_t words_per_signature : {1u, 2u, 3u}) {
    std::mt19937_64 random(7 + words_per_signature);
    const uint32_t num_words = 40;
    std::vector<std::vector<InvertedFileFixture::Entry>> lists(num_words);
    const uint32_t tau = 27 * words_per_signature;
    auto signature_near = [&](const std::vector<uint64_t>& base) {
      std::vector<uint64_t> s = base;
      // Flip about tau bits in total, so that about half of the entries pass.
      for (uint32_t f = 0; f < tau; ++f) s[random() % s.size()] ^= uint64_t{1} << (random() % 64);
      return s;
    };
    std::vector<uint64_t> base(words_per_signature, 0);
    for (uint32_t w = 0; w < num_words; ++w) {
      const uint32_t length = w % 7 == 0 ? 0 : (w % 5 == 0 ? 301 : static_cast<uint32_t>(random() % 37));
      for (uint32_t e = 0; e < length; ++e) {
        lists[w].push_back({static_cast<uint32_t>(random() % 5000), signature_near(base)});
      }
      if (length > 2) lists[w].push_back({lists[w][1].point_id, signature_near(base)});  // duplicate
    }
    InvertedFileFixture ivf(lists, words_per_signature);
    std::vector<uint32_t> words;
    std::vector<uint64_t> signatures;
    for (uint32_t i = 0; i < 700; ++i) {
      words.push_back(i % 11 == 0 ? kNoWord : static_cast<uint32_t>(random() % num_words));
      for (uint64_t v : signature_near(base)) signatures.push_back(v);
    }
    MatchingScratch scratch;
    std::vector<Match> reference, got;
    ASSERT_TRUE(MatchAgainstInvertedFile(ivf.view, words, signatures, tau, scratch, reference,
                                         Scan(false, false))
                    .ok());
    ASSERT_GT(reference.size(), 1000u);
    for (const bool simd : {false, true}) {
      ASSERT_TRUE(MatchAgainstInvertedFile(ivf.view, words, signatures, tau, scratch, got,
                                           Scan(true, simd))
                      .ok());
      SCOPED_TRACE(::testing::Message() << "B = " << 64 * words_per_signature << " simd " << simd);
      ExpectSameMatches(got, reference);
    }
  }
  std::printf("AVX-512 VPOPCNTQ scan %s on this CPU\n", CpuHasAvx512Popcount() ? "tested" : "not available");
}

// A pose prior's region (MatchingOptions::region_points): beyond region_threshold only region
// points' hits come out, exactly the unfiltered matches with the others removed, in every scan;
// with region_at_every_distance only region points' at all. Both count the map's hits at tau.
TEST(MatchAgainstInvertedFile, RegionFilterDropsOnlyHitsBeyondItsThresholdOutsideTheRegion) {
  std::mt19937_64 random(11);
  const uint32_t num_words = 30, num_points = 3000, tau = 20, wide = 28;
  std::vector<std::vector<InvertedFileFixture::Entry>> lists(num_words);
  auto signature = [&] {
    uint64_t s = 0;
    for (int f = 0; f < 26; ++f) s ^= uint64_t{1} << (random() % 64);
    return s;
  };
  for (uint32_t w = 0; w < num_words; ++w) {
    const uint32_t length = w % 6 == 0 ? 0 : static_cast<uint32_t>(random() % 200);
    for (uint32_t e = 0; e < length; ++e) lists[w].push_back({static_cast<uint32_t>(random() % num_points), {signature()}});
    if (length > 2) lists[w].push_back({lists[w][0].point_id, {signature()}});  // duplicate
  }
  const InvertedFileFixture ivf(lists, 1);
  std::vector<uint32_t> words;
  std::vector<uint64_t> signatures;
  for (uint32_t i = 0; i < 600; ++i) {
    words.push_back(static_cast<uint32_t>(random() % num_words));
    signatures.push_back(signature());
  }
  // Every third point is in the region; points >= 2944 lie beyond the bits (outside).
  std::vector<uint64_t> region(2944 / 64, 0);
  for (uint32_t p = 0; p < 2944; p += 3) region[p >> 6] |= uint64_t{1} << (p & 63);
  auto in_region = [&](uint32_t p) { return p < 2944 && p % 3 == 0; };

  MatchingScratch scratch;
  std::vector<Match> reference, got;
  ASSERT_TRUE(MatchAgainstInvertedFile(ivf.view, words, signatures, wide, scratch, reference).ok());
  const size_t unfiltered = reference.size();
  size_t within_tau = 0;  // raw hits: a duplicated entry counts twice
  for (size_t i = 0; i < words.size(); ++i) {
    for (const auto& entry : lists[words[i]]) {
      within_tau += std::popcount(entry.signature[0] ^ signatures[i]) <= static_cast<int>(tau) ? 1 : 0;
    }
  }
  std::vector<Match> region_only = reference;
  std::erase_if(region_only, [&](const Match& m) { return !in_region(m.point_id); });
  ASSERT_GT(region_only.size(), 50u);
  std::erase_if(reference, [&](const Match& m) { return m.hamming_distance > tau && !in_region(m.point_id); });
  ASSERT_GT(reference.size(), 200u);
  ASSERT_LT(reference.size(), unfiltered);  // the filter has something to drop
  size_t beyond_tau = 0;
  for (const Match& m : reference) beyond_tau += m.hamming_distance > tau ? 1 : 0;
  ASSERT_GT(beyond_tau, 20u);  // ... and something to keep
  for (const bool grouped : {false, true}) {
    for (const bool simd : {false, true}) {
      for (const uint32_t threads : {1u, 2u}) {
        MatchingOptions options = Scan(grouped, simd);
        options.num_threads = threads;
        options.region_points = region;
        options.region_threshold = tau;
        ASSERT_TRUE(MatchAgainstInvertedFile(ivf.view, words, signatures, wide, scratch, got, options).ok());
        SCOPED_TRACE(::testing::Message() << "grouped " << grouped << " simd " << simd << " threads " << threads);
        ExpectSameMatches(got, reference);
        // The whole map's hits within tau, before the filter.
        EXPECT_EQ(scratch.num_within_region_threshold, within_tau) << grouped << simd << threads;
        // Region at every distance: only region points, the same count reported.
        options.region_at_every_distance = true;
        ASSERT_TRUE(MatchAgainstInvertedFile(ivf.view, words, signatures, wide, scratch, got, options).ok());
        ExpectSameMatches(got, region_only);
        EXPECT_EQ(scratch.num_within_region_threshold, within_tau);
      }
    }
  }
}

}  // namespace
}  // namespace cpfloc
