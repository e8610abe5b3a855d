#include "server/server_config.h"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#include "pipeline/localizer_options.h"
#include "server/model_repository.h"

namespace cpfloc::server {
namespace {

Status InRange(const std::string& key, double value, double low, double high) {
  if (!(value >= low && value <= high)) {
    std::ostringstream m;
    m << key << " is " << value << "; must be in [" << low << ", " << high << "]";
    return InvalidArgumentError(m.str());
  }
  return Status::Ok();
}

template <typename T>
Status Read(const YAML::Node& node, const std::string& key, T* out) {
  const YAML::Node value = node[key];
  if (!value) return Status::Ok();
  try {
    *out = value.as<T>();
  } catch (const YAML::Exception& e) {
    return InvalidArgumentError("key '" + key + "' (line " + std::to_string(value.Mark().line + 1) +
                                "): cannot read '" + YAML::Dump(value) + "'");
  }
  return Status::Ok();
}

Status CheckKeys(const YAML::Node& node, const std::string& where,
                 const std::set<std::string>& known) {
  for (const auto& item : node) {
    const std::string key = item.first.as<std::string>();
    if (!known.count(key)) {
      return InvalidArgumentError(where + ": unknown key '" + key + "' (line " +
                                  std::to_string(item.first.Mark().line + 1) + ")");
    }
  }
  return Status::Ok();
}

Status ParseNode(const YAML::Node& root, ServerConfig* config) {
  if (!root.IsMap()) return InvalidArgumentError("the top level must be a mapping");
  CPFLOC_RETURN_IF_ERROR(CheckKeys(root, "top level",
                                   {"listen", "metrics_listen", "workers", "queue_limit", "limits",
                                    "shutdown_grace_seconds", "drain_timeout_seconds",
                                    "listener_stall_seconds", "retain_freed_memory_mb", "tls", "localizer", "models"}));
  CPFLOC_RETURN_IF_ERROR(Read(root, "listen", &config->listen_address));
  CPFLOC_RETURN_IF_ERROR(Read(root, "metrics_listen", &config->metrics_listen_address));
  CPFLOC_RETURN_IF_ERROR(Read(root, "workers", &config->workers));
  CPFLOC_RETURN_IF_ERROR(Read(root, "queue_limit", &config->queue_limit));
  CPFLOC_RETURN_IF_ERROR(Read(root, "shutdown_grace_seconds", &config->shutdown_grace_seconds));
  CPFLOC_RETURN_IF_ERROR(Read(root, "drain_timeout_seconds", &config->drain_timeout_seconds));
  CPFLOC_RETURN_IF_ERROR(Read(root, "listener_stall_seconds", &config->listener_stall_seconds));
  CPFLOC_RETURN_IF_ERROR(Read(root, "retain_freed_memory_mb", &config->retain_freed_memory_mb));
  if (const YAML::Node tls = root["tls"]) {
    CPFLOC_RETURN_IF_ERROR(CheckKeys(tls, "tls", {"cert_file", "key_file", "client_ca_file"}));
    CPFLOC_RETURN_IF_ERROR(Read(tls, "cert_file", &config->tls.cert_file));
    CPFLOC_RETURN_IF_ERROR(Read(tls, "key_file", &config->tls.key_file));
    CPFLOC_RETURN_IF_ERROR(Read(tls, "client_ca_file", &config->tls.client_ca_file));
  }
  if (const YAML::Node limits = root["limits"]) {
    CPFLOC_RETURN_IF_ERROR(CheckKeys(limits, "limits",
                                     {"max_features_per_request", "max_image_dimension",
                                      "max_message_bytes", "max_connections"}));
    CPFLOC_RETURN_IF_ERROR(Read(limits, "max_features_per_request", &config->max_features_per_request));
    CPFLOC_RETURN_IF_ERROR(Read(limits, "max_image_dimension", &config->max_image_dimension));
    CPFLOC_RETURN_IF_ERROR(Read(limits, "max_message_bytes", &config->max_message_bytes));
    CPFLOC_RETURN_IF_ERROR(Read(limits, "max_connections", &config->max_connections));
  }
  if (const YAML::Node localizer = root["localizer"]) {
    CPFLOC_RETURN_IF_ERROR(CheckKeys(localizer, "localizer", {"preset", "verify_checksums"}));
    CPFLOC_RETURN_IF_ERROR(Read(localizer, "preset", &config->localizer_preset));
    CPFLOC_RETURN_IF_ERROR(Read(localizer, "verify_checksums", &config->verify_checksums));
  }
  if (const YAML::Node models = root["models"]) {
    CPFLOC_RETURN_IF_ERROR(CheckKeys(models, "models", {"repository", "list"}));
    CPFLOC_RETURN_IF_ERROR(Read(models, "repository", &config->model_repository));
    if (const YAML::Node list = models["list"]) {
      if (!list.IsSequence()) return InvalidArgumentError("models.list must be a sequence");
      for (size_t i = 0; i < list.size(); ++i) {
        const std::string where = "models.list[" + std::to_string(i) + "]";
        CPFLOC_RETURN_IF_ERROR(CheckKeys(list[i], where, {"name", "path", "version"}));
        ModelSpec spec{"", "1", ""};
        CPFLOC_RETURN_IF_ERROR(Read(list[i], "name", &spec.name).WithContext(where));
        CPFLOC_RETURN_IF_ERROR(Read(list[i], "path", &spec.path).WithContext(where));
        CPFLOC_RETURN_IF_ERROR(Read(list[i], "version", &spec.version).WithContext(where));
        if (spec.path.empty()) return InvalidArgumentError(where + ".path is missing");
        config->models.push_back(spec);
      }
    }
  }
  return Status::Ok();
}

}  // namespace

Status ServerConfig::Validate() const {
  if (listen_address.empty()) return InvalidArgumentError("listen is empty; expected HOST:PORT");
  CPFLOC_RETURN_IF_ERROR(InRange("workers", workers, 1, 256));
  CPFLOC_RETURN_IF_ERROR(InRange("queue_limit", queue_limit, 0, 100000));
  CPFLOC_RETURN_IF_ERROR(InRange("limits.max_features_per_request", max_features_per_request, 1, 1000000));
  CPFLOC_RETURN_IF_ERROR(InRange("limits.max_image_dimension", max_image_dimension, 1, 1000000));
  CPFLOC_RETURN_IF_ERROR(InRange("limits.max_message_bytes", max_message_bytes, 1024, 1 << 30));
  CPFLOC_RETURN_IF_ERROR(InRange("shutdown_grace_seconds", shutdown_grace_seconds, 0, 3600));
  CPFLOC_RETURN_IF_ERROR(InRange("drain_timeout_seconds", drain_timeout_seconds, 0, 3600));
  CPFLOC_RETURN_IF_ERROR(InRange("listener_stall_seconds", listener_stall_seconds, 0.5, 600));
  CPFLOC_RETURN_IF_ERROR(InRange("limits.max_connections", max_connections, 0, 1000000));
  CPFLOC_RETURN_IF_ERROR(InRange("retain_freed_memory_mb", retain_freed_memory_mb, 0, 1024));
  if (tls.cert_file.empty() != tls.key_file.empty()) {
    return InvalidArgumentError(std::string("tls.") + (tls.cert_file.empty() ? "cert_file" : "key_file") +
                                " is missing; TLS needs both cert_file and key_file");
  }
  if (!tls.client_ca_file.empty() && !tls.enabled()) {
    return InvalidArgumentError("tls.client_ca_file is set without tls.cert_file / tls.key_file");
  }
  auto preset = LocalizerOptions::Preset(localizer_preset);
  if (!preset.ok()) return preset.status().WithContext("localizer.preset");
  std::set<std::string> names;
  for (const ModelSpec& spec : models) {
    if (!IsValidModelName(spec.name)) {
      return InvalidArgumentError("model name '" + spec.name +
                                  "' must be 1-128 characters of [A-Za-z0-9_.-]");
    }
    if (!names.insert(spec.name).second) {
      return InvalidArgumentError("model '" + spec.name + "' is listed twice");
    }
  }
  return Status::Ok();
}

StatusOr<ServerConfig> ParseServerConfig(const std::string& yaml_text, const std::string& origin) {
  ServerConfig config;
  try {
    const YAML::Node root = YAML::Load(yaml_text);
    if (root.IsNull()) return InvalidArgumentError(origin + ": the file is empty");
    CPFLOC_RETURN_IF_ERROR(ParseNode(root, &config).WithContext(origin));
  } catch (const YAML::Exception& e) {
    return InvalidArgumentError(origin + ": YAML error: " + e.what());
  }
  CPFLOC_RETURN_IF_ERROR(config.Validate().WithContext(origin));
  return config;
}

StatusOr<ServerConfig> LoadServerConfig(const std::string& path) {
  std::ifstream in(path);
  if (!in) return NotFoundError("config file '" + path + "' cannot be read");
  std::stringstream text;
  text << in.rdbuf();
  CPFLOC_ASSIGN_OR_RETURN(ServerConfig config, ParseServerConfig(text.str(), path));
  config.config_path = path;
  return config;
}

StatusOr<std::vector<ModelSpec>> ResolveModels(const ServerConfig& config) {
  std::vector<ModelSpec> specs;
  if (!config.model_repository.empty()) {
    CPFLOC_ASSIGN_OR_RETURN(specs, ScanModelRepository(config.model_repository));
  }
  std::set<std::string> names;
  for (const ModelSpec& spec : specs) names.insert(spec.name);
  for (const ModelSpec& spec : config.models) {
    if (!names.insert(spec.name).second) {
      return InvalidArgumentError("model '" + spec.name +
                                  "' is both in the repository and in models.list");
    }
    specs.push_back(spec);
  }
  return specs;
}

StatusOr<ModelSpec> ParseModelFlag(const std::string& flag) {
  const size_t eq = flag.find('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 == flag.size()) {
    return InvalidArgumentError("--model is '" + flag + "'; expected NAME=PATH");
  }
  ModelSpec spec{flag.substr(0, eq), "1", flag.substr(eq + 1)};
  if (!IsValidModelName(spec.name)) {
    return InvalidArgumentError("--model name '" + spec.name +
                                "' must be 1-128 characters of [A-Za-z0-9_.-]");
  }
  return spec;
}

}  // namespace cpfloc::server
