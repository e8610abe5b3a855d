// Kept apart from descriptor_source.cc because it is the only part that needs the database.
#include <memory>

#include "colmap/database.h"
#include "synth/descriptor_source.h"
#include "util/descriptor.h"

namespace cpfloc::synth {

StatusOr<DescriptorSource> LoadDescriptorSource(const std::string& database_path, uint64_t seed) {
  CPFLOC_ASSIGN_OR_RETURN(std::unique_ptr<colmap::FeatureDatabase> database,
                          colmap::FeatureDatabase::OpenReadOnly(database_path));
  CPFLOC_ASSIGN_OR_RETURN(std::vector<colmap::DatabaseImage> images, database->ReadImages());
  std::vector<uint8_t> all;
  for (const colmap::DatabaseImage& image : images) {
    CPFLOC_ASSIGN_OR_RETURN(colmap::Descriptors descriptors,
                            database->ReadDescriptors(image.image_id));
    all.insert(all.end(), descriptors.data.begin(), descriptors.data.end());
  }
  const size_t count = all.size() / kDescriptorDim;
  if (count == 0) {
    return InvalidArgumentError("descriptor source database " + database_path +
                                " holds no descriptors (SynthOptions.descriptor_source_db)");
  }
  if (DetectDescriptorKind(all, std::min<size_t>(count, 2000)) == DescriptorKind::kSift) {
    for (size_t i = 0; i < count; ++i) {
      SiftToRootSift(all.data() + i * kDescriptorDim, all.data() + i * kDescriptorDim);
    }
  }
  return DescriptorSource(std::move(all), seed);
}

}  // namespace cpfloc::synth
