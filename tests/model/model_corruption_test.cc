// A damaged, truncated or foreign file is refused with a message naming what is wrong; never a
// crash. Structural problems are caught even without checksums.
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <functional>
#include <limits>

#include "model/format.h"
#include "model/model.h"
#include "model/model_fixtures.h"
#include "model/model_writer.h"
#include "test_support/datasets.h"
#include "util/crc32c.h"

namespace cpfloc {
namespace {

namespace fmt = model_format;
using testing::ReadFileBytes;
using testing::WriteFileBytes;

// "section 'IPID'", or "'IPID'" without a prefix.
std::string QuotedTag(const std::string& tag, const char* prefix = "") {
  std::string text(prefix);
  text.append(1, '\'').append(tag).append(1, '\'');
  return text;
}

class ModelCorruptionTest : public ::testing::Test {
 public:
  void SetUp() override {
    dir_ = cpfloc::testing::MakeTempDir("cpfloc-model-corruption");
    good_path_ = dir_ + "/good.cpfloc";
    content_ = testing::MakeFixtureContent({.num_points = 80, .seed = 11});
    ASSERT_TRUE(WriteModel(content_, good_path_).ok());
    good_ = ReadFileBytes(good_path_);
    auto model = Model::Open(good_path_);
    ASSERT_TRUE(model.ok()) << model.status().ToString();
    sections_ = (*model)->sections();
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  // Writes `bytes` to a fresh file and opens it.
  StatusOr<std::shared_ptr<const Model>> OpenBytes(const std::vector<char>& bytes,
                                                   bool verify_checksums) {
    const std::string path = dir_ + "/damaged-" + std::to_string(counter_++);
    WriteFileBytes(path, bytes);
    return Model::Open(path, {.verify_checksums = verify_checksums});
  }

  const ModelSectionInfo& SectionByTag(const std::string& tag) const {
    for (const ModelSectionInfo& s : sections_) {
      if (s.tag == tag) return s;
    }
    throw std::runtime_error("no section " + tag);
  }

  fmt::SectionEntry* TableEntry(std::vector<char>& bytes, size_t index) {
    return reinterpret_cast<fmt::SectionEntry*>(bytes.data() + fmt::kHeaderSize +
                                                index * fmt::kSectionEntrySize);
  }

  // `bytes` claiming another format version, resealed.
  void SetVersion(std::vector<char>& bytes, uint32_t version) {
    std::memcpy(bytes.data() + offsetof(fmt::FileHeader, format_version), &version, 4);
    Reseal(bytes);
  }

  // After patching: recompute the CRCs of every section, the table and the header, so the
  // file is consistent again except for what the patch broke semantically.
  void Reseal(std::vector<char>& bytes) {
    fmt::FileHeader header;
    std::memcpy(&header, bytes.data(), sizeof(header));
    for (uint32_t i = 0; i < header.section_count; ++i) {
      fmt::SectionEntry* entry = TableEntry(bytes, i);
      if (entry->offset <= bytes.size() && entry->byte_size <= bytes.size() - entry->offset) {
        entry->crc = Crc32c(bytes.data() + entry->offset, entry->byte_size);
      }
    }
    header.section_table_crc =
        Crc32c(bytes.data() + fmt::kHeaderSize, uint64_t{header.section_count} * fmt::kSectionEntrySize);
    header.header_crc = Crc32c(&header, fmt::kHeaderCrcCoverage);
    std::memcpy(bytes.data(), &header, sizeof(header));
  }

  template <typename T>
  void Poke(std::vector<char>& bytes, const std::string& tag, uint64_t element, T value) {
    const ModelSectionInfo& s = SectionByTag(tag);
    ASSERT_LT(element, s.count);
    std::memcpy(bytes.data() + s.offset + element * sizeof(T), &value, sizeof(T));
  }

  std::string dir_, good_path_;
  ModelContent content_;
  std::vector<char> good_;
  std::vector<ModelSectionInfo> sections_;
  int counter_ = 0;
};

TEST_F(ModelCorruptionTest, FlippedByteInEachSectionIsRefusedNamingTheSection) {
  ASSERT_EQ(sections_.size(), static_cast<size_t>(fmt::kNumSections));
  for (const ModelSectionInfo& section : sections_) {
    SCOPED_TRACE(section.tag);
    ASSERT_GT(section.bytes, 0u);
    std::vector<char> bytes = good_;
    bytes[section.offset + section.bytes / 2] ^= 0x20;
    auto opened = OpenBytes(bytes, /*verify_checksums=*/true);
    ASSERT_FALSE(opened.ok());
    EXPECT_EQ(opened.status().code(), StatusCode::kDataLoss);
    EXPECT_NE(opened.status().message().find(QuotedTag(section.tag, "section ")), std::string::npos)
        << opened.status().message();
    EXPECT_NE(opened.status().message().find("checksum"), std::string::npos)
        << opened.status().message();
  }
}

TEST_F(ModelCorruptionTest, WithoutChecksumsAFlippedSignatureBitGoesUnnoticed) {
  // Why checksums are on by default: a signature bit is not structure.
  std::vector<char> bytes = good_;
  bytes[SectionByTag("ISIG").offset + 3] ^= 0x01;
  EXPECT_TRUE(OpenBytes(bytes, /*verify_checksums=*/false).ok());
  EXPECT_FALSE(OpenBytes(bytes, /*verify_checksums=*/true).ok());
}

TEST_F(ModelCorruptionTest, TruncationAtEachSectionBoundaryIsRefused) {
  for (const ModelSectionInfo& section : sections_) {
    SCOPED_TRACE(section.tag);
    for (const uint64_t cut : {section.offset, section.offset + section.bytes - 1}) {
      std::vector<char> bytes(good_.begin(), good_.begin() + static_cast<ptrdiff_t>(cut));
      for (const bool verify : {true, false}) {
        auto opened = OpenBytes(bytes, verify);
        ASSERT_FALSE(opened.ok()) << "cut at " << cut;
        const std::string& message = opened.status().message();
        EXPECT_NE(message.find("truncated"), std::string::npos) << message;
        EXPECT_NE(message.find(QuotedTag(section.tag)), std::string::npos) << message;
      }
    }
  }
  // Inside the header and the section table.
  for (const size_t cut : {size_t{0}, size_t{10}, size_t{63}, size_t{64 + 48 * 3}}) {
    std::vector<char> bytes(good_.begin(), good_.begin() + static_cast<ptrdiff_t>(cut));
    auto opened = OpenBytes(bytes, false);
    ASSERT_FALSE(opened.ok());
    if (cut > 0) {
      EXPECT_NE(opened.status().message().find("truncated"), std::string::npos)
          << opened.status().message();
    }
  }
}

TEST_F(ModelCorruptionTest, TrailingBytesAreRefused) {
  std::vector<char> bytes = good_;
  bytes.push_back(0);
  auto opened = OpenBytes(bytes, false);
  ASSERT_FALSE(opened.ok());
  EXPECT_NE(opened.status().message().find("trailing"), std::string::npos);
}

// A header whose file_size (and file) claim far more than the sections hold: a 10 GiB file
// that is a small model plus a sparse tail of zeros would otherwise be mapped and served.
TEST_F(ModelCorruptionTest, AHeaderClaimingMoreThanTheSectionsHoldIsRefused) {
  const std::string path = dir_ + "/liar.cpfloc";
  std::vector<char> bytes = good_;
  const uint64_t claimed = uint64_t{10} << 30;
  std::memcpy(bytes.data() + offsetof(fmt::FileHeader, file_size), &claimed, sizeof(claimed));
  Reseal(bytes);
  WriteFileBytes(path, bytes);
  std::filesystem::resize_file(path, claimed);  // sparse: no 10 GiB written
  auto opened = Model::Open(path, {.verify_checksums = true});
  ASSERT_FALSE(opened.ok());
  EXPECT_EQ(opened.status().code(), StatusCode::kDataLoss);
  EXPECT_NE(opened.status().message().find("bytes [" + std::to_string(good_.size()) + ", " +
                                           std::to_string(claimed) + ") belong to no section"),
            std::string::npos)
      << opened.status().message();
  std::filesystem::remove(path);

  // The same lie inside: a gap of unclaimed bytes between two sections.
  std::vector<char> gap = good_;
  size_t last = 0;
  for (uint32_t i = 0; i < sections_.size(); ++i) {
    const fmt::SectionEntry* entry = TableEntry(gap, i);
    if (entry->byte_size > 0 && entry->offset > TableEntry(gap, last)->offset) last = i;
  }
  const uint64_t old_offset = TableEntry(gap, last)->offset, moved = old_offset + 4096;
  const uint64_t last_bytes = TableEntry(gap, last)->byte_size;
  gap.resize(gap.size() + 4096, 0);  // (entry pointers into `gap` are stale from here on)
  std::memmove(gap.data() + moved, gap.data() + old_offset, last_bytes);
  std::memset(gap.data() + old_offset, 0, std::min<uint64_t>(4096, last_bytes));
  TableEntry(gap, last)->offset = moved;
  const uint64_t size = gap.size();
  std::memcpy(gap.data() + offsetof(fmt::FileHeader, file_size), &size, sizeof(size));
  Reseal(gap);
  auto gapped = OpenBytes(gap, true);
  ASSERT_FALSE(gapped.ok());
  EXPECT_NE(gapped.status().message().find("belong to no section (only padding"), std::string::npos)
      << gapped.status().message();
}

TEST_F(ModelCorruptionTest, UnknownHeaderFlagsAreRefused) {
  std::vector<char> bytes = good_;
  const uint32_t flags = 0x4;
  std::memcpy(bytes.data() + offsetof(fmt::FileHeader, flags), &flags, sizeof(flags));
  Reseal(bytes);
  auto opened = OpenBytes(bytes, true);
  ASSERT_FALSE(opened.ok());
  EXPECT_EQ(opened.status().code(), StatusCode::kDataLoss);
  EXPECT_NE(opened.status().message().find("flags are 0x00000004; format version 3 defines none"),
            std::string::npos)
      << opened.status().message();
}

// u8 centroids are defined since version 3: a file claiming an older version that holds them is
// refused, naming the section, the type and both versions.
TEST_F(ModelCorruptionTest, ByteCentroidsInAVersion2FileAreRefused) {
  const std::string path = dir_ + "/integral.cpfloc";
  ASSERT_TRUE(WriteModel(testing::MakeFixtureContent({.integer_centroids = true}), path).ok());
  std::vector<char> bytes = ReadFileBytes(path);
  SetVersion(bytes, 2);
  auto opened = OpenBytes(bytes, true);
  ASSERT_FALSE(opened.ok());
  EXPECT_EQ(opened.status().code(), StatusCode::kDataLoss);
  EXPECT_NE(opened.status().message().find(
                "'VCOC' (coarse_centroids): element type u8 is defined since format version 3; "
                "this file is version 2"),
            std::string::npos)
      << opened.status().message();
}

TEST_F(ModelCorruptionTest, WrongMagicIsRefused) {
  std::vector<char> bytes = good_;
  bytes[3] = 'X';
  auto opened = OpenBytes(bytes, false);
  ASSERT_FALSE(opened.ok());
  EXPECT_NE(opened.status().message().find("not a cpfloc model"), std::string::npos)
      << opened.status().message();
}

TEST_F(ModelCorruptionTest, OtherFormatVersionIsRefusedNamingBothVersions) {
  std::vector<char> bytes = good_;
  SetVersion(bytes, 7);
  auto opened = OpenBytes(bytes, true);
  ASSERT_FALSE(opened.ok());
  EXPECT_EQ(opened.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(opened.status().message().find("format version 7"), std::string::npos)
      << opened.status().message();
  EXPECT_NE(opened.status().message().find("reads format versions 1 to 3"), std::string::npos)
      << opened.status().message();
}

TEST_F(ModelCorruptionTest, BadHeaderChecksumIsRefused) {
  std::vector<char> bytes = good_;
  bytes[offsetof(fmt::FileHeader, reserved) + 2] ^= 0x10;
  auto opened = OpenBytes(bytes, false);
  ASSERT_FALSE(opened.ok());
  EXPECT_NE(opened.status().message().find("header checksum"), std::string::npos)
      << opened.status().message();
}

TEST_F(ModelCorruptionTest, BadSectionTableChecksumIsRefused) {
  std::vector<char> bytes = good_;
  bytes[fmt::kHeaderSize + 48 * 5 + 20] ^= 0x01;  // an element count
  auto opened = OpenBytes(bytes, false);
  ASSERT_FALSE(opened.ok());
  EXPECT_NE(opened.status().message().find("section table checksum"), std::string::npos)
      << opened.status().message();
}

TEST_F(ModelCorruptionTest, UnknownAndMissingTagsAreNamed) {
  {
    std::vector<char> bytes = good_;
    TableEntry(bytes, 4)->tag = fmt::MakeTag("ZZZZ");
    Reseal(bytes);
    auto opened = OpenBytes(bytes, true);
    ASSERT_FALSE(opened.ok());
    EXPECT_NE(opened.status().message().find("unknown section tag 'ZZZZ'"), std::string::npos)
        << opened.status().message();
  }
  {
    // Drop the last table entry of a version-1 file (META, required): its bytes become
    // unreferenced trailing data, so also shorten file_size accordingly.
    WriteModelOptions version1;
    version1.format_version = 1;
    ASSERT_TRUE(WriteModel(content_, dir_ + "/v1.cpfloc", version1).ok());
    std::vector<char> bytes = ReadFileBytes(dir_ + "/v1.cpfloc");
    fmt::FileHeader header;
    std::memcpy(&header, bytes.data(), sizeof(header));
    const fmt::SectionEntry last = *TableEntry(bytes, header.section_count - 1);
    ASSERT_EQ(last.tag, fmt::MakeTag("META"));
    header.section_count -= 1;
    header.file_size = last.offset;
    std::memcpy(bytes.data(), &header, sizeof(header));
    bytes.resize(last.offset);
    Reseal(bytes);
    auto opened = OpenBytes(bytes, true);
    ASSERT_FALSE(opened.ok());
    EXPECT_NE(opened.status().message().find("missing required section 'META'"),
              std::string::npos)
        << opened.status().message();
  }
  {
    std::vector<char> bytes = good_;
    TableEntry(bytes, 3)->tag = TableEntry(bytes, 2)->tag;
    Reseal(bytes);
    auto opened = OpenBytes(bytes, true);
    ASSERT_FALSE(opened.ok());
    EXPECT_NE(opened.status().message().find("twice"), std::string::npos)
        << opened.status().message();
  }
}

TEST_F(ModelCorruptionTest, BadTableEntriesAreRefused) {
  struct Case {
    const char* what;
    void (*patch)(fmt::SectionEntry&);
    const char* expected;
  };
  const Case cases[] = {
      {"misaligned", [](fmt::SectionEntry& e) { e.offset += 4; }, "not a multiple of 64"},
      {"past the end", [](fmt::SectionEntry& e) { e.offset += 1ull << 40; }, "outside"},
      {"huge count",
       [](fmt::SectionEntry& e) {
         e.element_count = ~0ull / 2;
         e.byte_size = e.element_count * e.element_size;
       },
       "byte size"},
      {"wrong type", [](fmt::SectionEntry& e) { e.element_type = 6; }, "element type"},
      {"wrong element size", [](fmt::SectionEntry& e) { e.element_size = 2; }, "element size"},
      {"bytes vs count", [](fmt::SectionEntry& e) { e.byte_size += 4; }, "byte size"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.what);
    std::vector<char> bytes = good_;
    fmt::SectionEntry* entry = TableEntry(bytes, 7);  // IPID
    ASSERT_EQ(entry->tag, fmt::MakeTag("IPID"));
    c.patch(*entry);
    Reseal(bytes);
    auto opened = OpenBytes(bytes, false);
    ASSERT_FALSE(opened.ok());
    EXPECT_NE(opened.status().message().find(c.expected), std::string::npos)
        << opened.status().message();
  }
  {
    // Two sections over the same bytes.
    std::vector<char> bytes = good_;
    TableEntry(bytes, 8)->offset = TableEntry(bytes, 7)->offset;
    Reseal(bytes);
    auto opened = OpenBytes(bytes, false);
    ASSERT_FALSE(opened.ok());
    EXPECT_NE(opened.status().message().find("overlaps"), std::string::npos)
        << opened.status().message();
  }
}

// Structurally valid files (all CRCs fixed up) whose content is out of range.
TEST_F(ModelCorruptionTest, OutOfRangeContentIsCaughtWithoutChecksums) {
  struct Case {
    const char* what;
    std::function<void(ModelCorruptionTest&, std::vector<char>&)> patch;
    std::vector<std::string> expected;
  };
  const uint32_t num_points = content_.num_points();
  const uint32_t num_images = static_cast<uint32_t>(content_.images.size());
  const std::vector<Case> cases = {
      {"entry point id",
       [&](ModelCorruptionTest& t, std::vector<char>& b) {
         t.Poke<uint32_t>(b, "IPID", 5, num_points);
       },
       {"'IPID'", "element 5", "num_points = " + std::to_string(num_points)}},
      {"image id",
       [&](ModelCorruptionTest& t, std::vector<char>& b) {
         t.Poke<uint16_t>(b, "VIMG", 9, static_cast<uint16_t>(num_images + 3));
       },
       {"'VIMG'", "element 9", "num_images = " + std::to_string(num_images)}},
      {"word offsets decrease",
       [&](ModelCorruptionTest& t, std::vector<char>& b) { t.Poke<uint32_t>(b, "IWOF", 3, 1u << 30); },
       {"'IWOF'", "non-decreasing"}},
      {"word offsets end",
       [&](ModelCorruptionTest& t, std::vector<char>& b) {
         t.Poke<uint32_t>(b, "IWOF", content_.num_words,
                          static_cast<uint32_t>(content_.num_entries() + 5));
       },
       {"'IWOF'", "last element"}},
      {"visibility offsets start",
       [&](ModelCorruptionTest& t, std::vector<char>& b) { t.Poke<uint32_t>(b, "VPOF", 0, 1); },
       {"'VPOF'", "element 0"}},
      {"coarse word offsets",
       [&](ModelCorruptionTest& t, std::vector<char>& b) { t.Poke<uint32_t>(b, "VCWO", 2, 9999); },
       {"'VCWO'"}},
      {"NaN threshold",
       [&](ModelCorruptionTest& t, std::vector<char>& b) {
         t.Poke<float>(b, "HTHR", 17, std::numeric_limits<float>::quiet_NaN());
       },
       {"'HTHR'", "element 17", "finite"}},
      {"infinite point",
       [&](ModelCorruptionTest& t, std::vector<char>& b) {
         t.Poke<float>(b, "PXYZ", 4, std::numeric_limits<float>::infinity());
       },
       {"'PXYZ'", "element 4"}},
      {"camera index",
       [&](ModelCorruptionTest& t, std::vector<char>& b) {
         const uint64_t at = t.SectionByTag("IMGR").offset + 2 * sizeof(fmt::ImageRecord) +
                             offsetof(fmt::ImageRecord, camera_index);
         const uint32_t bad = 99;
         std::memcpy(b.data() + at, &bad, 4);
       },
       {"'IMGR'", "image 2", "camera_index is 99"}},
      {"image name outside blob",
       [&](ModelCorruptionTest& t, std::vector<char>& b) {
         const uint64_t at = t.SectionByTag("IMGR").offset + 1 * sizeof(fmt::ImageRecord) +
                             offsetof(fmt::ImageRecord, name_offset);
         const uint64_t bad = 1ull << 62;
         std::memcpy(b.data() + at, &bad, 8);
       },
       {"'IMGR'", "image 1", "outside section 'IMGN'"}},
      {"camera params outside blob",
       [&](ModelCorruptionTest& t, std::vector<char>& b) {
         const uint64_t at = t.SectionByTag("CAMR").offset + offsetof(fmt::CameraRecord, num_params);
         const uint32_t bad = 1000;
         std::memcpy(b.data() + at, &bad, 4);
       },
       {"'CAMR'", "camera 0", "outside section 'CAMP'"}},
      {"camera model",
       [&](ModelCorruptionTest& t, std::vector<char>& b) {
         const uint64_t at = t.SectionByTag("CAMR").offset + sizeof(fmt::CameraRecord) +
                             offsetof(fmt::CameraRecord, model_id);
         const int32_t bad = 42;
         std::memcpy(b.data() + at, &bad, 4);
       },
       {"'CAMR'", "camera 1", "model_id 42"}},
      {"signature bits",
       [&](ModelCorruptionTest& t, std::vector<char>& b) {
         const uint64_t at = t.SectionByTag("PARM").offset + offsetof(fmt::ParamsRecord, signature_bits);
         const uint32_t bad = 96;
         std::memcpy(b.data() + at, &bad, 4);
       },
       {"'PARM'", "signature_bits", "96"}},
      {"num_points vs arrays",
       [&](ModelCorruptionTest& t, std::vector<char>& b) {
         const uint64_t at = t.SectionByTag("PARM").offset + offsetof(fmt::ParamsRecord, num_points);
         const uint32_t bad = num_points + 1;
         std::memcpy(b.data() + at, &bad, 4);
       },
       {"num_points"}},
      {"metadata not JSON",
       [&](ModelCorruptionTest& t, std::vector<char>& b) {
         b[t.SectionByTag("META").offset] = '[';
       },
       {"'META'", "JSON"}},
      {"metadata not UTF-8",
       [&](ModelCorruptionTest& t, std::vector<char>& b) {
         b[t.SectionByTag("META").offset + 3] = static_cast<char>(0xff);
       },
       {"'META'", "UTF-8"}},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.what);
    std::vector<char> bytes = good_;
    c.patch(*this, bytes);
    Reseal(bytes);
    for (const bool verify : {false, true}) {
      auto opened = OpenBytes(bytes, verify);
      ASSERT_FALSE(opened.ok());
      EXPECT_EQ(opened.status().code(), StatusCode::kDataLoss);
      for (const std::string& part : c.expected) {
        EXPECT_NE(opened.status().message().find(part), std::string::npos)
            << "expected '" << part << "' in: " << opened.status().message();
      }
    }
  }
}

TEST_F(ModelCorruptionTest, MissingOrForeignFilesAreRefused) {
  auto missing = Model::Open(dir_ + "/nope.cpfloc");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);

  auto directory = Model::Open(dir_);
  EXPECT_FALSE(directory.ok());

  std::vector<char> text(500, 'a');
  EXPECT_FALSE(OpenBytes(text, true).ok());
}

// Format version 2's optional image-centre index (ICTR + ISPX) is validated like any section.
TEST_F(ModelCorruptionTest, BrokenImageCentreIndexIsRefusedNamingIt) {
  const ModelSectionInfo& order = SectionByTag("ISPX");
  ASSERT_GE(order.count, 3u);
  std::vector<char> swapped = good_;
  // Swapping the root with the first element breaks the k-d order (or repeats nothing but
  // misplaces a centre); an out-of-range id is refused outright.
  uint32_t first = 0, root = 0;
  std::memcpy(&first, swapped.data() + order.offset, 4);
  std::memcpy(&root, swapped.data() + order.offset + 4 * (order.count / 2), 4);
  Poke<uint32_t>(swapped, "ISPX", 0, root);
  Poke<uint32_t>(swapped, "ISPX", order.count / 2, first);
  Reseal(swapped);
  auto opened = OpenBytes(swapped, true);
  ASSERT_FALSE(opened.ok());
  EXPECT_EQ(opened.status().code(), StatusCode::kDataLoss);
  EXPECT_NE(opened.status().message().find("'ISPX'"), std::string::npos) << opened.status().message();
  EXPECT_NE(opened.status().message().find("k-d order"), std::string::npos) << opened.status().message();

  std::vector<char> out_of_range = good_;
  Poke<uint32_t>(out_of_range, "ISPX", 1, static_cast<uint32_t>(order.count));
  Reseal(out_of_range);
  opened = OpenBytes(out_of_range, true);
  ASSERT_FALSE(opened.ok());
  EXPECT_NE(opened.status().message().find("is >= the"), std::string::npos) << opened.status().message();

  std::vector<char> not_finite = good_;
  Poke<float>(not_finite, "ICTR", 4, std::numeric_limits<float>::quiet_NaN());
  Reseal(not_finite);
  opened = OpenBytes(not_finite, true);
  ASSERT_FALSE(opened.ok());
  EXPECT_NE(opened.status().message().find("centre of image 1 is not finite"), std::string::npos)
      << opened.status().message();
}

}  // namespace
}  // namespace cpfloc
