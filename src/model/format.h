// On-disk layout of a compact cpfloc model (format version 3; versions 1 and 2 are read too). docs/MODEL_FORMAT.md is the
// user-facing description; this comment is the contract the writer and the loader share.
//
// The file is little-endian and is used in place through a read-only memory mapping, so every
// array is stored exactly as the request path reads it (no decoding, no copies at open).
//
//   offset 0   FileHeader (64 bytes)
//   offset 64  section table: section_count x SectionEntry (48 bytes each)
//   then       the sections, each starting at a multiple of 64 bytes (zero padding between);
//              nothing else: the file ends where the last section ends
//
// FileHeader (64 bytes):
//   0  char[8]  magic "CPFLOCMD"
//   8  uint32   format_version (3); any layout change bumps it. A reader accepts every version
//               in [kMinReadableFormatVersion, kFormatVersion] (1 to 3 here) and refuses others
//   12 uint32   header_size (64)
//   16 uint32   section_count
//   20 uint32   section_entry_size (48)
//   24 uint64   file_size: the exact size of the file in bytes (detects truncation)
//   32 uint64   section_table_offset (64)
//   40 uint32   section_table_crc: CRC-32C of the section_count x 48 table bytes
//   44 uint32   flags (0; no bit is defined in versions 1-3, any set bit is refused)
//   48 byte[12] reserved (0)
//   60 uint32   header_crc: CRC-32C of header bytes [0, 60)
//
// SectionEntry (48 bytes):
//   0  uint32   tag: fourcc, the four ASCII characters in file order (e.g. "IPID")
//   4  uint32   element_type (ElementType below)
//   8  uint32   element_size in bytes (must match the type; records: sizeof the record)
//   12 uint32   crc: CRC-32C of the section's byte_size bytes (padding excluded)
//   16 uint64   element_count
//   24 uint64   offset from the start of the file (multiple of 64)
//   32 uint64   byte_size = element_count x element_size
//   40 uint64   reserved (0)
//
// Sections (each at most once, in any order; an unknown tag is an error). Counts refer to the
// PARM record. The per-section rule (SectionSpec::optional): a required section must be present
// in every version; an optional one (marked "optional, since vN") may be missing, and when
// present it is validated as completely as a required one. A new section is added as optional
// so that files of earlier versions keep loading; the writer always writes every section of
// its version. Version 1 = the required sections below; version 2 adds ICTR + ISPX (present
// together or not at all); version 3 stores a centroid set whose values are all integers in
// [0, 255] (a vocabulary trained with integer centroids) as u8 instead of f32, the same values.
//   PARM params               record ParamsRecord x 1: counts, B, projection seed, origin
//   VCOC coarse_centroids     f32, or u8 since v3 when every value is an integer in [0, 255];
//                             num_coarse x 128
//   VCWO coarse_word_offsets  u32 num_coarse + 1 (0 ... num_words, non-decreasing)
//   VWRD word_centroids       f32, or u8 since v3 (as VCOC); num_words x 128
//   HPRJ projection           f32 B x 128, row-major
//   HTHR thresholds           f32 num_words x B
//   IWOF word_entry_offsets   u32 num_words + 1 (0 ... num_entries, non-decreasing)
//   IPID entry_point_ids      u32 num_entries, each < num_points
//   ISIG entry_signatures     u64 num_entries x B / 64
//   PXYZ point_offsets_xyz    f32 num_points x 3 (world position = origin + offset)
//   PCID point_colmap_ids     u32 when every id fits, else u64; num_points
//   VPOF point_image_offsets  u32 num_points + 1 (0 ... num_observations, non-decreasing)
//   VIMG point_image_ids      u16 when num_images <= 65,535, else u32; num_observations,
//                             each < num_images
//   VINP image_num_points     u32 num_images (|P^d|)
//   IMGR image_records        record ImageRecord x num_images
//   IMGN image_names          u8 blob; each record names [name_offset, name_offset + name_size)
//   CAMR camera_records       record CameraRecord x num_cameras
//   CAMP camera_params        f64 blob; each record names [params_offset, + num_params)
//   META metadata_json        u8, UTF-8 JSON object (build options and provenance)
//   ICTR image_centres        f32 num_images x 3: camera centres minus origin (optional, since v2)
//   ISPX image_kd_order       u32 num_images: image ids as an implicit k-d tree over ICTR
//                             (model/image_centre_index.h; optional, since v2)
#pragma once

#include <bit>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

namespace cpfloc::model_format {

static_assert(std::endian::native == std::endian::little,
              "the model file is little-endian and mapped in place");

inline constexpr char kMagic[8] = {'C', 'P', 'F', 'L', 'O', 'C', 'M', 'D'};
inline constexpr uint32_t kFormatVersion = 3;
// The oldest version this build reads (its files lack the optional sections of later versions).
inline constexpr uint32_t kMinReadableFormatVersion = 1;
inline constexpr uint32_t kHeaderSize = 64;
inline constexpr uint32_t kSectionEntrySize = 48;
inline constexpr uint64_t kSectionAlignment = 64;
inline constexpr uint32_t kDescriptorDim = 128;
// FileHeader::flags bits this version knows: none. A file with any other bit set is refused.
inline constexpr uint32_t kKnownHeaderFlags = 0;

enum class ElementType : uint32_t {
  kUint8 = 1,
  kUint16 = 2,
  kUint32 = 3,
  kUint64 = 4,
  kFloat32 = 5,
  kFloat64 = 6,
  kRecord = 7,  // fixed-size struct; element_size says which size
};

struct FileHeader {
  char magic[8];
  uint32_t format_version;
  uint32_t header_size;
  uint32_t section_count;
  uint32_t section_entry_size;
  uint64_t file_size;
  uint64_t section_table_offset;
  uint32_t section_table_crc;
  uint32_t flags;
  uint8_t reserved[12];
  uint32_t header_crc;
};
static_assert(sizeof(FileHeader) == kHeaderSize);
static_assert(offsetof(FileHeader, header_crc) == 60);
inline constexpr size_t kHeaderCrcCoverage = offsetof(FileHeader, header_crc);

struct SectionEntry {
  uint32_t tag;
  uint32_t element_type;
  uint32_t element_size;
  uint32_t crc;
  uint64_t element_count;
  uint64_t offset;
  uint64_t byte_size;
  uint64_t reserved;
};
static_assert(sizeof(SectionEntry) == kSectionEntrySize);

struct ParamsRecord {
  uint32_t num_words;
  uint32_t num_coarse;
  uint32_t signature_bits;
  uint32_t num_points;
  uint32_t num_images;
  uint32_t num_cameras;
  uint64_t num_entries;
  uint64_t num_observations;
  uint64_t projection_seed;
  double origin[3];
  uint32_t descriptor_dim;  // 128
  uint32_t reserved;
};
static_assert(sizeof(ParamsRecord) == 80);

struct ImageRecord {
  uint64_t name_offset;  // into IMGN
  uint32_t name_size;
  uint32_t colmap_image_id;
  uint32_t camera_index;  // < num_cameras
  uint32_t reserved;
  double cam_from_world_rotation[4];     // qw qx qy qz
  double cam_from_world_translation[3];
};
static_assert(sizeof(ImageRecord) == 80);

struct CameraRecord {
  uint32_t colmap_camera_id;
  int32_t model_id;  // colmap::CameraModelId
  uint32_t width;
  uint32_t height;
  uint64_t params_offset;  // element index into CAMP
  uint32_t num_params;
  uint32_t reserved;
};
static_assert(sizeof(CameraRecord) == 32);

constexpr uint32_t MakeTag(const char (&s)[5]) {
  return static_cast<uint32_t>(static_cast<uint8_t>(s[0])) |
         static_cast<uint32_t>(static_cast<uint8_t>(s[1])) << 8 |
         static_cast<uint32_t>(static_cast<uint8_t>(s[2])) << 16 |
         static_cast<uint32_t>(static_cast<uint8_t>(s[3])) << 24;
}

// Section identities, in the order the writer lays them out.
enum class SectionId : int {
  kParams,
  kCoarseCentroids,
  kCoarseWordOffsets,
  kWordCentroids,
  kProjection,
  kThresholds,
  kWordEntryOffsets,
  kEntryPointIds,
  kEntrySignatures,
  kPointOffsetsXyz,
  kPointColmapIds,
  kPointImageOffsets,
  kPointImageIds,
  kImageNumPoints,
  kImageRecords,
  kImageNames,
  kCameraRecords,
  kCameraParams,
  kMetadataJson,
  kImageCentres,
  kImageKdOrder,
  kCount,
};
inline constexpr int kNumSections = static_cast<int>(SectionId::kCount);

struct SectionSpec {
  SectionId id;
  uint32_t tag;
  const char* tag_text;
  const char* name;  // the ModelContent field it stores
  ElementType type;
  ElementType alternative_type;  // a second accepted width (same as `type` when none)
  uint32_t record_size;          // for kRecord
  bool optional = false;         // may be missing (files of earlier versions lack it)
  uint32_t since_version = 1;    // the first format version that writes it
  uint32_t alternative_since_version = 1;  // the first version that may use alternative_type
};

inline constexpr SectionSpec kSectionSpecs[kNumSections] = {
    {SectionId::kParams, MakeTag("PARM"), "PARM", "params", ElementType::kRecord,
     ElementType::kRecord, sizeof(ParamsRecord)},
    {SectionId::kCoarseCentroids, MakeTag("VCOC"), "VCOC", "coarse_centroids",
     ElementType::kFloat32, ElementType::kUint8, 0, /*optional=*/false, /*since_version=*/1,
     /*alternative_since_version=*/3},
    {SectionId::kCoarseWordOffsets, MakeTag("VCWO"), "VCWO", "coarse_word_offsets",
     ElementType::kUint32, ElementType::kUint32, 0},
    {SectionId::kWordCentroids, MakeTag("VWRD"), "VWRD", "word_centroids", ElementType::kFloat32,
     ElementType::kUint8, 0, /*optional=*/false, /*since_version=*/1,
     /*alternative_since_version=*/3},
    {SectionId::kProjection, MakeTag("HPRJ"), "HPRJ", "projection", ElementType::kFloat32,
     ElementType::kFloat32, 0},
    {SectionId::kThresholds, MakeTag("HTHR"), "HTHR", "thresholds", ElementType::kFloat32,
     ElementType::kFloat32, 0},
    {SectionId::kWordEntryOffsets, MakeTag("IWOF"), "IWOF", "word_entry_offsets",
     ElementType::kUint32, ElementType::kUint32, 0},
    {SectionId::kEntryPointIds, MakeTag("IPID"), "IPID", "entry_point_ids", ElementType::kUint32,
     ElementType::kUint32, 0},
    {SectionId::kEntrySignatures, MakeTag("ISIG"), "ISIG", "entry_signatures",
     ElementType::kUint64, ElementType::kUint64, 0},
    {SectionId::kPointOffsetsXyz, MakeTag("PXYZ"), "PXYZ", "point_offsets_xyz",
     ElementType::kFloat32, ElementType::kFloat32, 0},
    {SectionId::kPointColmapIds, MakeTag("PCID"), "PCID", "point_colmap_ids",
     ElementType::kUint32, ElementType::kUint64, 0},
    {SectionId::kPointImageOffsets, MakeTag("VPOF"), "VPOF", "point_image_offsets",
     ElementType::kUint32, ElementType::kUint32, 0},
    {SectionId::kPointImageIds, MakeTag("VIMG"), "VIMG", "point_image_ids", ElementType::kUint16,
     ElementType::kUint32, 0},
    {SectionId::kImageNumPoints, MakeTag("VINP"), "VINP", "image_num_points",
     ElementType::kUint32, ElementType::kUint32, 0},
    {SectionId::kImageRecords, MakeTag("IMGR"), "IMGR", "image_records", ElementType::kRecord,
     ElementType::kRecord, sizeof(ImageRecord)},
    {SectionId::kImageNames, MakeTag("IMGN"), "IMGN", "image_names", ElementType::kUint8,
     ElementType::kUint8, 0},
    {SectionId::kCameraRecords, MakeTag("CAMR"), "CAMR", "camera_records", ElementType::kRecord,
     ElementType::kRecord, sizeof(CameraRecord)},
    {SectionId::kCameraParams, MakeTag("CAMP"), "CAMP", "camera_params", ElementType::kFloat64,
     ElementType::kFloat64, 0},
    {SectionId::kMetadataJson, MakeTag("META"), "META", "metadata_json", ElementType::kUint8,
     ElementType::kUint8, 0},
    {SectionId::kImageCentres, MakeTag("ICTR"), "ICTR", "image_centres", ElementType::kFloat32,
     ElementType::kFloat32, 0, /*optional=*/true, /*since_version=*/2},
    {SectionId::kImageKdOrder, MakeTag("ISPX"), "ISPX", "image_kd_order", ElementType::kUint32,
     ElementType::kUint32, 0, /*optional=*/true, /*since_version=*/2},
};

inline const SectionSpec& Spec(SectionId id) { return kSectionSpecs[static_cast<int>(id)]; }

// nullptr for an unknown tag.
inline const SectionSpec* FindSpecByTag(uint32_t tag) {
  for (const SectionSpec& spec : kSectionSpecs) {
    if (spec.tag == tag) return &spec;
  }
  return nullptr;
}
inline const SectionSpec* FindSpecByName(std::string_view name) {
  for (const SectionSpec& spec : kSectionSpecs) {
    if (name == spec.name) return &spec;
  }
  return nullptr;
}

// Element size of a scalar type; 0 for kRecord and unknown values.
inline uint32_t ScalarSize(ElementType type) {
  switch (type) {
    case ElementType::kUint8: return 1;
    case ElementType::kUint16: return 2;
    case ElementType::kUint32: return 4;
    case ElementType::kUint64: return 8;
    case ElementType::kFloat32: return 4;
    case ElementType::kFloat64: return 8;
    case ElementType::kRecord: return 0;
  }
  return 0;
}

inline const char* ElementTypeName(ElementType type) {
  switch (type) {
    case ElementType::kUint8: return "u8";
    case ElementType::kUint16: return "u16";
    case ElementType::kUint32: return "u32";
    case ElementType::kUint64: return "u64";
    case ElementType::kFloat32: return "f32";
    case ElementType::kFloat64: return "f64";
    case ElementType::kRecord: return "record";
  }
  return "unknown";
}

// A tag as text for messages: its four characters when printable, else hex.
inline std::string TagText(uint32_t tag) {
  std::string text;
  bool printable = true;
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((tag >> (8 * i)) & 0xff);
    if (c < 0x20 || c > 0x7e) printable = false;
    text.push_back(c);
  }
  if (printable) return text;
  static constexpr char kHex[] = "0123456789abcdef";
  std::string hex = "0x";
  for (int i = 7; i >= 0; --i) hex.push_back(kHex[(tag >> (4 * i)) & 0xf]);
  return hex;
}

// "section 'IPID' (entry_point_ids)", the prefix of every message about a section.
inline std::string SectionLabel(const SectionSpec& spec) {
  return std::string("section '") + spec.tag_text + "' (" + spec.name + ")";
}

inline uint64_t AlignUp(uint64_t value) {
  return (value + kSectionAlignment - 1) / kSectionAlignment * kSectionAlignment;
}

}  // namespace cpfloc::model_format
