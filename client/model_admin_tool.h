// `cpfloc-client load | unload | reload --admin ADDR NAME ...` and `cpfloc-client models`: the
// server's set of models. load / unload / reload speak cpfloc.v1.ModelAdmin, which the server
// serves only on its admin listener (--admin-listen); models lists through either listener
// (the host paths only through the admin one, or with an admin-role token).
#pragma once

#include <cstdint>
#include <string>

#include "client/connection_options.h"

namespace cpfloc::client {

struct ModelAdminToolOptions {
  enum class Verb { kLoad, kUnload, kReload, kModels };
  Verb verb = Verb::kModels;
  ConnectionOptions connection;  // connection.admin for load / unload / reload
  std::string name;              // the model (not for kModels)
  std::string path;              // kLoad: required; kReload: empty = the same file again
  std::string version;           // empty: "1" for kLoad, the current label for kReload
  double drain_timeout_seconds = 0.0;  // kUnload; 0 = the server's default
  bool json = false;
};

// Exit codes: 0 done; 1 an error (message on stderr naming the call, the model and the server).
int RunModelAdminTool(const ModelAdminToolOptions& options);

}  // namespace cpfloc::client
