#include "server/model_loader.h"

#include <sys/stat.h>

#include <chrono>
#include <filesystem>
#include <system_error>

#include "util/timer.h"

namespace cpfloc::server {

int64_t FileModificationTimeNs(const std::string& path) {
  std::error_code error;
  const auto time = std::filesystem::last_write_time(path, error);
  if (error) return 0;
  return std::chrono::duration_cast<std::chrono::nanoseconds>(time.time_since_epoch()).count();
}

FileIdentity IdentifyFile(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return {};
  return {static_cast<uint64_t>(st.st_dev), static_cast<uint64_t>(st.st_ino)};
}

StatusOr<std::shared_ptr<const LoadedModel>> ModelLoader::Load(const ModelSpec& spec) const {
  const std::string context = "model '" + spec.name + "' version '" + spec.version + "'";
  std::error_code error;
  if (!std::filesystem::is_regular_file(spec.path, error)) {
    return NotFoundError(context + ": file '" + spec.path + "' does not exist or is not a file");
  }
  Timer timer;
  auto loaded = std::make_shared<LoadedModel>();
  loaded->spec = spec;
  loaded->file_mtime_ns = FileModificationTimeNs(spec.path);
  loaded->file_identity = IdentifyFile(spec.path);
  auto model = Model::Open(spec.path, options_.open);
  if (!model.ok()) return model.status().WithContext(context);
  loaded->model = std::move(model).value();

  LocalizerOptions localizer_options = options_.localizer;
  localizer_options.cascade.signature_bits = loaded->model->signature_bits();
  auto localizer = Localizer::Create(loaded->model, localizer_options);
  if (!localizer.ok()) return localizer.status().WithContext(context);
  loaded->localizer = std::move(localizer).value();
  loaded->load_ms = timer.ElapsedMs();
  loaded->loaded_unix_ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                               std::chrono::system_clock::now().time_since_epoch())
                               .count();
  return std::shared_ptr<const LoadedModel>(std::move(loaded));
}

}  // namespace cpfloc::server
