#include "server/server_config.h"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#include "pipeline/localizer_options.h"
#include "server/access_tokens.h"
#include "server/metrics_http_server.h"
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

Status ReadTls(const YAML::Node& node, const std::string& where, TlsSettings* tls) {
  CPFLOC_RETURN_IF_ERROR(CheckKeys(node, where, {"cert_file", "key_file", "client_ca_file"}));
  CPFLOC_RETURN_IF_ERROR(Read(node, "cert_file", &tls->cert_file));
  CPFLOC_RETURN_IF_ERROR(Read(node, "key_file", &tls->key_file));
  return Read(node, "client_ca_file", &tls->client_ca_file);
}

Status ValidateTls(const TlsSettings& tls, const std::string& where) {
  if (tls.cert_file.empty() != tls.key_file.empty()) {
    return InvalidArgumentError(where + "." + (tls.cert_file.empty() ? "cert_file" : "key_file") +
                                " is missing; TLS needs both cert_file and key_file");
  }
  if (!tls.client_ca_file.empty() && !tls.enabled()) {
    return InvalidArgumentError(where + ".client_ca_file is set without " + where + ".cert_file / " +
                                where + ".key_file");
  }
  return Status::Ok();
}

Status ValidateAdminListen(const ServerConfig& config) {
  const std::string& listen = config.admin.listen;
  if (listen.rfind("unix-abstract:", 0) == 0) {
    return InvalidArgumentError("admin.listen is '" + listen +
                                "'; an abstract socket has no permissions (anyone on the host "
                                "could connect): use unix:/PATH");
  }
  if (listen.rfind("unix:", 0) == 0) {
    const std::string path = UnixSocketPath(listen);
    if (path.empty() || path.front() != '/' || path.size() >= 108) {
      return InvalidArgumentError("admin.listen is '" + listen +
                                  "'; a Unix socket needs unix:/ABSOLUTE/PATH shorter than 108 bytes");
    }
    return Status::Ok();
  }
  std::string host;
  int port = 0;
  CPFLOC_RETURN_IF_ERROR(SplitHostPort(listen, "admin.listen", &host, &port));
  if (port != 0 && listen == config.listen_address) {
    return InvalidArgumentError("admin.listen is the same address as listen ('" + listen +
                                "'); the admin plane needs its own listener");
  }
  const bool authenticated = !config.auth.tokens_file.empty() || !config.auth.tls_subjects.empty() ||
                             !config.admin.tls.client_ca_file.empty();
  if (!IsLoopbackAddress(listen) && !authenticated) {
    return InvalidArgumentError("admin.listen is '" + listen +
                                "', reachable from other hosts, without credentials: set "
                                "auth.tokens_file or admin.tls.client_ca_file, or listen on "
                                "unix:/PATH or loopback");
  }
  return Status::Ok();
}

Status ParseNode(const YAML::Node& root, ServerConfig* config) {
  if (!root.IsMap()) return InvalidArgumentError("the top level must be a mapping");
  CPFLOC_RETURN_IF_ERROR(CheckKeys(root, "top level",
                                   {"listen", "metrics_listen", "workers", "queue_limit", "intra_query_threads", "limits",
                                    "shutdown_grace_seconds", "drain_timeout_seconds",
                                    "listener_stall_seconds", "retain_freed_memory_mb", "heap_trim_interval_seconds", "tls", "localizer", "models",
                                    "admin", "auth", "metrics", "reflection"}));
  CPFLOC_RETURN_IF_ERROR(Read(root, "reflection", &config->reflection));
  if (const YAML::Node admin = root["admin"]) {
    CPFLOC_RETURN_IF_ERROR(CheckKeys(admin, "admin", {"listen", "allowed_roots", "tls"}));
    CPFLOC_RETURN_IF_ERROR(Read(admin, "listen", &config->admin.listen));
    CPFLOC_RETURN_IF_ERROR(Read(admin, "allowed_roots", &config->admin.allowed_roots));
    if (const YAML::Node tls = admin["tls"]) {
      CPFLOC_RETURN_IF_ERROR(ReadTls(tls, "admin.tls", &config->admin.tls));
    }
  }
  if (const YAML::Node auth = root["auth"]) {
    CPFLOC_RETURN_IF_ERROR(CheckKeys(auth, "auth", {"tokens_file", "tls_subjects", "max_in_flight_per_client"}));
    CPFLOC_RETURN_IF_ERROR(Read(auth, "tokens_file", &config->auth.tokens_file));
    CPFLOC_RETURN_IF_ERROR(Read(auth, "max_in_flight_per_client", &config->auth.max_in_flight_per_client));
    if (const YAML::Node subjects = auth["tls_subjects"]) {
      if (!subjects.IsSequence()) return InvalidArgumentError("auth.tls_subjects must be a sequence");
      for (size_t i = 0; i < subjects.size(); ++i) {
        const std::string where = "auth.tls_subjects[" + std::to_string(i) + "]";
        CPFLOC_RETURN_IF_ERROR(CheckKeys(subjects[i], where, {"subject", "role"}));
        TlsSubjectRole mapping;
        CPFLOC_RETURN_IF_ERROR(Read(subjects[i], "subject", &mapping.subject).WithContext(where));
        CPFLOC_RETURN_IF_ERROR(Read(subjects[i], "role", &mapping.role).WithContext(where));
        config->auth.tls_subjects.push_back(mapping);
      }
    }
  }
  if (const YAML::Node metrics = root["metrics"]) {
    CPFLOC_RETURN_IF_ERROR(CheckKeys(metrics, "metrics", {"token_file"}));
    CPFLOC_RETURN_IF_ERROR(Read(metrics, "token_file", &config->metrics_token_file));
  }
  CPFLOC_RETURN_IF_ERROR(Read(root, "listen", &config->listen_address));
  CPFLOC_RETURN_IF_ERROR(Read(root, "metrics_listen", &config->metrics_listen_address));
  CPFLOC_RETURN_IF_ERROR(Read(root, "workers", &config->workers));
  CPFLOC_RETURN_IF_ERROR(Read(root, "queue_limit", &config->queue_limit));
  CPFLOC_RETURN_IF_ERROR(Read(root, "intra_query_threads", &config->intra_query_threads));
  CPFLOC_RETURN_IF_ERROR(Read(root, "shutdown_grace_seconds", &config->shutdown_grace_seconds));
  CPFLOC_RETURN_IF_ERROR(Read(root, "drain_timeout_seconds", &config->drain_timeout_seconds));
  CPFLOC_RETURN_IF_ERROR(Read(root, "listener_stall_seconds", &config->listener_stall_seconds));
  CPFLOC_RETURN_IF_ERROR(Read(root, "retain_freed_memory_mb", &config->retain_freed_memory_mb));
  CPFLOC_RETURN_IF_ERROR(Read(root, "heap_trim_interval_seconds", &config->heap_trim_interval_seconds));
  if (const YAML::Node tls = root["tls"]) CPFLOC_RETURN_IF_ERROR(ReadTls(tls, "tls", &config->tls));
  if (const YAML::Node limits = root["limits"]) {
    CPFLOC_RETURN_IF_ERROR(CheckKeys(limits, "limits",
                                     {"max_features_per_request", "max_image_dimension",
                                      "max_message_bytes", "max_models", "max_mapped_bytes",
                                      "max_failed_models", "max_connections"}));
    CPFLOC_RETURN_IF_ERROR(Read(limits, "max_models", &config->max_models));
    CPFLOC_RETURN_IF_ERROR(Read(limits, "max_mapped_bytes", &config->max_mapped_bytes));
    CPFLOC_RETURN_IF_ERROR(Read(limits, "max_failed_models", &config->max_failed_models));
    CPFLOC_RETURN_IF_ERROR(Read(limits, "max_features_per_request", &config->max_features_per_request));
    CPFLOC_RETURN_IF_ERROR(Read(limits, "max_image_dimension", &config->max_image_dimension));
    CPFLOC_RETURN_IF_ERROR(Read(limits, "max_message_bytes", &config->max_message_bytes));
    CPFLOC_RETURN_IF_ERROR(Read(limits, "max_connections", &config->max_connections));
  }
  if (const YAML::Node localizer = root["localizer"]) {
    CPFLOC_RETURN_IF_ERROR(CheckKeys(localizer, "localizer",
                                     {"preset", "verify_checksums", "prior_fallback", "prior_hamming_slack",
                                      "prior_slack_on_failure_only", "prior_region_matching", "stream_radius_m", "stream_radius_growth_m_per_s", "stream_max_radius_m"}));
    CPFLOC_RETURN_IF_ERROR(Read(localizer, "preset", &config->localizer_preset));
    CPFLOC_RETURN_IF_ERROR(Read(localizer, "prior_fallback", &config->prior.fallback_to_global));
    CPFLOC_RETURN_IF_ERROR(Read(localizer, "prior_hamming_slack", &config->prior.hamming_slack));
    CPFLOC_RETURN_IF_ERROR(Read(localizer, "prior_region_matching", &config->prior.region_matching));
    CPFLOC_RETURN_IF_ERROR(Read(localizer, "prior_slack_on_failure_only",
                                &config->prior.slack_on_failure_only));
    CPFLOC_RETURN_IF_ERROR(Read(localizer, "stream_radius_m", &config->prior.stream_radius_m));
    CPFLOC_RETURN_IF_ERROR(Read(localizer, "stream_radius_growth_m_per_s",
                                &config->prior.stream_radius_growth_m_per_s));
    CPFLOC_RETURN_IF_ERROR(Read(localizer, "stream_max_radius_m", &config->prior.stream_max_radius_m));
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
  CPFLOC_RETURN_IF_ERROR(InRange("intra_query_threads", intra_query_threads, 1, kMaxIntraQueryThreads));
  CPFLOC_RETURN_IF_ERROR(InRange("limits.max_features_per_request", max_features_per_request, 1, 1000000));
  CPFLOC_RETURN_IF_ERROR(InRange("limits.max_image_dimension", max_image_dimension, 1, 1000000));
  CPFLOC_RETURN_IF_ERROR(InRange("limits.max_message_bytes", max_message_bytes, 1024, 1 << 30));
  CPFLOC_RETURN_IF_ERROR(InRange("shutdown_grace_seconds", shutdown_grace_seconds, 0, 3600));
  CPFLOC_RETURN_IF_ERROR(InRange("drain_timeout_seconds", drain_timeout_seconds, 0, 3600));
  CPFLOC_RETURN_IF_ERROR(InRange("listener_stall_seconds", listener_stall_seconds, 0.5, 600));
  CPFLOC_RETURN_IF_ERROR(InRange("limits.max_connections", max_connections, 0, 1000000));
  CPFLOC_RETURN_IF_ERROR(InRange("retain_freed_memory_mb", retain_freed_memory_mb, 0, 1024));
  CPFLOC_RETURN_IF_ERROR(InRange("heap_trim_interval_seconds", heap_trim_interval_seconds, 0, 3600));
  CPFLOC_RETURN_IF_ERROR(InRange("limits.max_models", max_models, 1, 100000));
  CPFLOC_RETURN_IF_ERROR(InRange("limits.max_mapped_bytes", static_cast<double>(max_mapped_bytes),
                                 1 << 20, static_cast<double>(uint64_t{1} << 50)));
  CPFLOC_RETURN_IF_ERROR(InRange("limits.max_failed_models", max_failed_models, 0, 10000));
  CPFLOC_RETURN_IF_ERROR(InRange("auth.max_in_flight_per_client", auth.max_in_flight_per_client, 0, 100000));
  CPFLOC_RETURN_IF_ERROR(ValidateTls(tls, "tls"));
  CPFLOC_RETURN_IF_ERROR(ValidateTls(admin.tls, "admin.tls"));
  if (!admin.listen.empty()) CPFLOC_RETURN_IF_ERROR(ValidateAdminListen(*this));
  for (const std::string& root : admin.allowed_roots) {
    if (root.empty() || root.front() != '/') {
      return InvalidArgumentError("admin.allowed_roots: '" + root + "' is not an absolute path");
    }
  }
  std::set<std::string> subjects;
  for (const TlsSubjectRole& mapping : auth.tls_subjects) {
    if (mapping.subject.empty()) return InvalidArgumentError("auth.tls_subjects: a subject is empty");
    CPFLOC_RETURN_IF_ERROR(ParseRole("auth.tls_subjects role of '" + mapping.subject + "'", mapping.role).status());
    if (!subjects.insert(mapping.subject).second) {
      return InvalidArgumentError("auth.tls_subjects: '" + mapping.subject + "' is listed twice");
    }
  }
  if (!auth.tls_subjects.empty() && tls.client_ca_file.empty() && admin.tls.client_ca_file.empty()) {
    return InvalidArgumentError("auth.tls_subjects needs mutual TLS: set tls.client_ca_file or "
                                "admin.tls.client_ca_file");
  }
  auto preset = LocalizerOptions::Preset(localizer_preset);
  if (!preset.ok()) return preset.status().WithContext("localizer.preset");
  CPFLOC_RETURN_IF_ERROR(prior.Validate().WithContext("localizer"));
  std::set<std::string> names;
  for (const ModelSpec& spec : models) {
    CPFLOC_RETURN_IF_ERROR(CheckModelName("model name", spec.name));
    CPFLOC_RETURN_IF_ERROR(CheckVersionLabel("model '" + spec.name + "' version", spec.version));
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
  CPFLOC_RETURN_IF_ERROR(CheckModelName("--model name", spec.name));
  return spec;
}

bool IsLoopbackAddress(const std::string& address) {
  std::string host;
  int port = 0;
  if (!SplitHostPort(address, "address", &host, &port).ok()) return false;
  return host == "localhost" || host == "::1" || host.rfind("127.", 0) == 0;
}

std::vector<std::string> ServerConfig::AdminRoots() const {
  if (!admin.allowed_roots.empty()) return admin.allowed_roots;
  if (!model_repository.empty()) return {model_repository};
  return {};
}

std::string UnixSocketPath(const std::string& address) {
  if (address.rfind("unix:", 0) != 0) return "";
  std::string path = address.substr(5);
  // unix:///abs/path is the URI form of unix:/abs/path.
  if (path.rfind("//", 0) == 0) path = path.substr(2);
  return path;
}

}  // namespace cpfloc::server
