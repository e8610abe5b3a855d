#include "client/model_admin_tool.h"

#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "client/localization_client.h"

namespace cpfloc::client {
namespace {

using Verb = ModelAdminToolOptions::Verb;

const char* VerbName(Verb verb) {
  switch (verb) {
    case Verb::kLoad: return "load";
    case Verb::kUnload: return "unload";
    case Verb::kReload: return "reload";
    case Verb::kModels: return "models";
  }
  return "?";
}

int Fail(Verb verb, const Status& status) {
  std::fprintf(stderr, "cpfloc-client %s: %s\n", VerbName(verb), status.ToString().c_str());
  return 1;
}

void PrintModel(const ModelInfo& m, bool json) {
  if (json) {
    std::printf("%s\n", ModelInfoToJson(m).dump(2).c_str());
    return;
  }
  std::printf("%s  version %s  %s  %u points  %u images  %.1f MB%s%s%s%s\n", m.name.c_str(),
              m.version.c_str(), m.state.c_str(), m.num_points, m.num_images,
              static_cast<double>(m.file_bytes) / 1e6, m.path.empty() ? "" : "  ", m.path.c_str(),
              m.error.empty() ? "" : "  error: ", m.error.c_str());
}

Status CheckOptions(const ModelAdminToolOptions& o) {
  if (o.verb == Verb::kModels) return Status::Ok();
  if (!o.connection.admin) {
    return InvalidArgumentError(std::string(VerbName(o.verb)) +
                                " needs --admin ADDR: the server serves ModelAdmin on its admin "
                                "listener only (--admin-listen)");
  }
  if (o.name.empty()) return InvalidArgumentError("give the model NAME");
  if (o.verb == Verb::kLoad && o.path.empty()) return InvalidArgumentError("give the model file PATH");
  if (!std::isfinite(o.drain_timeout_seconds) || o.drain_timeout_seconds < 0 ||
      o.drain_timeout_seconds > 3600) {
    return InvalidArgumentError("--drain-timeout is " + std::to_string(o.drain_timeout_seconds) +
                                " s; must be in [0, 3600]");
  }
  return Status::Ok();
}

}  // namespace

int RunModelAdminTool(const ModelAdminToolOptions& o) {
  if (const Status valid = CheckOptions(o); !valid.ok()) return Fail(o.verb, valid);
  auto client = LocalizationClient::Create(o.connection);
  if (!client.ok()) return Fail(o.verb, client.status());
  switch (o.verb) {
    case Verb::kLoad:
    case Verb::kReload: {
      auto loaded = o.verb == Verb::kLoad ? (*client)->LoadModel(o.name, o.path, o.version)
                                          : (*client)->ReloadModel(o.name, o.path, o.version);
      if (!loaded.ok()) return Fail(o.verb, loaded.status());
      PrintModel(*loaded, o.json);
      return 0;
    }
    case Verb::kUnload: {
      const auto drain_ms = static_cast<uint32_t>(std::lround(o.drain_timeout_seconds * 1000.0));
      auto drained = (*client)->UnloadModel(o.name, drain_ms);
      if (!drained.ok()) return Fail(o.verb, drained.status());
      if (o.json) {
        std::printf("%s\n", nlohmann::json{{"name", o.name}, {"drained", *drained}}.dump(2).c_str());
      } else {
        std::printf("%s: unloaded%s\n", o.name.c_str(),
                    *drained ? "" : " (requests were still in flight at the drain timeout)");
      }
      return 0;
    }
    case Verb::kModels: {
      auto models = (*client)->ListModels();
      if (!models.ok()) return Fail(o.verb, models.status());
      if (o.json) {
        nlohmann::json list = nlohmann::json::array();
        for (const auto& m : *models) list.push_back(ModelInfoToJson(m));
        std::printf("%s\n", list.dump(2).c_str());
      } else {
        for (const auto& m : *models) PrintModel(m, false);
      }
      return 0;
    }
  }
  return 1;
}

}  // namespace cpfloc::client
