#include "server/model_loader.h"

#include <sys/stat.h>

#include <chrono>
#include <filesystem>
#include <system_error>

#include "util/mapped_file.h"
#include "util/timer.h"
#include "util/untrusted_text.h"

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
  // Messages name the file without its folders: they reach clients, the host's layout must not.
  const std::string file_name = EchoUntrusted(std::filesystem::path(spec.path).filename().string());
  Timer timer;
  // One open; every check below and the mapping use this descriptor.
  auto opened = spec.origin == ModelOrigin::kAdmin
                    ? options_.admin_roots.OpenInside(spec.path, file_name)
                    : ReadOnlyFile::Open(spec.path, file_name);
  if (!opened.ok()) return opened.status().WithContext(context);
  ReadOnlyFile file = std::move(opened).value();
  if (!file.is_regular()) {
    return FailedPreconditionError(context + ": '" + file_name + "' is " + file.kind() +
                                   ", not a regular file");
  }
  auto loaded = std::make_shared<LoadedModel>();
  loaded->spec = spec;
  loaded->file_mtime_ns = file.modification_time_ns();
  loaded->file_identity = {file.device(), file.inode()};
  if (options_.budget) {
    auto reserved = options_.budget->Reserve(file.size(), "'" + file_name + "'");
    if (!reserved.ok()) return reserved.status().WithContext(context);
    loaded->mapped_bytes = std::move(reserved).value();
  }
  auto mapped = MappedFile::Map(std::move(file));
  if (!mapped.ok()) return mapped.status().WithContext(context);
  auto model = Model::Open(std::move(mapped).value(), options_.open);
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
