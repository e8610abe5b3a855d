#include "matching/inverted_file_matcher.h"

#include <gtest/gtest.h>

#include "matching/view_fixtures.h"

namespace cpfloc {
namespace {

using testing::InvertedFileFixture;
using testing::LowBits;

struct Expected {
  uint32_t query, point, h;
};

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

}  // namespace
}  // namespace cpfloc
