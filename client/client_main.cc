// cpfloc-client: talks to cpfloc-server. CLI11 is included here only; each subcommand fills an
// options struct and calls its Run*Tool function.
#include <CLI/CLI.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <cstdio>

#include "client/load_tool.h"
#include "client/localization_client.h"
#include "client/localize_tool.h"
#include "client/model_admin_tool.h"
#include "client/replay_tool.h"
#include "util/allocator.h"
#include "util/progress.h"

namespace {

using namespace cpfloc::client;

// kOptional where --admin ADDR may replace --server (checked after parsing); kNone for the
// verbs that only speak to the admin listener.
enum class ServerFlag { kRequired, kOptional, kNone };

void AddConnectionOptions(CLI::App* cmd, ConnectionOptions& c, ServerFlag server_flag = ServerFlag::kRequired) {
  if (server_flag != ServerFlag::kNone) {
    auto* server = cmd->add_option("--server", c.target,
                                   "Server address: HOST:PORT or any gRPC target (dns:///host:port, ipv4:1.2.3.4:5, unix:/path)");
    if (server_flag == ServerFlag::kRequired) server->required();
  }
  cmd->add_option("--token-file", c.token_file,
                  "File whose first line is the bearer token (servers with --auth-tokens)");
  cmd->add_option("--deadline", c.deadline_seconds, "Deadline of each attempt, seconds")->capture_default_str();
  cmd->add_option("--attempts", c.max_attempts, "Attempts per request (retries UNAVAILABLE and RESOURCE_EXHAUSTED)")
      ->capture_default_str();
  cmd->add_option("--backoff", c.initial_backoff_seconds, "Wait before the first retry, seconds (doubles each retry)")
      ->capture_default_str();
  cmd->add_option("--max-backoff", c.max_backoff_seconds, "Longest wait between retries, seconds")
      ->capture_default_str();
  cmd->add_flag("--tls", c.tls, "Use TLS with the system's root certificates");
  cmd->add_option("--tls-ca", c.tls_ca_file, "PEM file of root certificates (implies --tls)");
  cmd->add_option("--tls-cert", c.tls_cert_file, "PEM client certificate for mutual TLS (with --tls-key; implies --tls)");
  cmd->add_option("--tls-key", c.tls_key_file, "PEM private key of --tls-cert");
  cmd->add_option("--tls-server-name", c.tls_server_name,
                  "Check the server's certificate against this name instead of the target's host (implies --tls)");
}

void AddRequestOptions(CLI::App* cmd, RequestSettings& r) {
  cmd->add_option("--model-version", r.model_version, "Model version (default: the one being served)");
  cmd->add_option("--focal-mode", r.focal_mode, "Override: auto (intrinsics when given), known or unknown (P4Pf)")
      ->check(CLI::IsMember({"auto", "known", "unknown"}));
  cmd->add_option_function<uint32_t>("--min-inliers", [&r](const uint32_t& v) { r.min_inliers = v; },
                                     "Override: final inliers needed to call a query localized");
  cmd->add_option_function<uint64_t>("--ransac-seed", [&r](const uint64_t& v) { r.ransac_seed = v; },
                                     "Override: RANSAC seed");
  cmd->add_option_function<double>("--focal-prior", [&r](const double& v) { r.focal_prior_px = v; },
                                   "Unknown focal: a focal prior in pixels for the refinement "
                                   "(with --focal-prior-sigma)");
  cmd->add_option_function<double>("--focal-prior-sigma",
                                   [&r](const double& v) { r.focal_prior_relative_sigma = v; },
                                   "Relative 1-sigma uncertainty of --focal-prior (0.05 = 5 %)");
  cmd->add_option_function<double>("--min-focal", [&r](const double& v) { r.min_focal_px = v; },
                                   "Unknown focal: smallest plausible focal in pixels (P4Pf)");
  cmd->add_option_function<double>("--max-focal", [&r](const double& v) { r.max_focal_px = v; },
                                   "Unknown focal: largest plausible focal in pixels (P4Pf)");
}

void AddSiftOptions(CLI::App* cmd, cpfloc::SiftExtractionOptions& s) {
  cmd->add_option("--max-features", s.max_features, "SIFT from images: strongest keypoints kept (0: all)")
      ->capture_default_str();
  cmd->add_option("--max-image-size", s.max_image_size, "SIFT from images: downscale so max(w, h) <= this (0: keep)")
      ->capture_default_str();
}

// A verb that speaks only to the admin listener: --admin ADDR NAME, the connection flags, --json.
CLI::App* AddAdminVerb(CLI::App* app, const char* name, const char* description, ModelAdminToolOptions::Verb verb,
                       ModelAdminToolOptions& options) {
  options.verb = verb;
  options.connection.admin = true;
  auto* cmd = app->add_subcommand(name, description);
  AddConnectionOptions(cmd, options.connection, ServerFlag::kNone);
  cmd->add_option("--admin", options.connection.target, "The server's admin address")->required();
  cmd->add_option("NAME", options.name, "The model")->required();
  cmd->add_flag("--json", options.json, "Print as JSON");
  return cmd;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cpfloc-client: localize images, replay query sets and load-test a cpfloc-server"};
  app.require_subcommand(1);
  bool quiet = false;
  app.add_flag("--quiet", quiet, "No progress output");

  LocalizeToolOptions localize;
  auto* localize_cmd = app.add_subcommand("localize", "Localize images (or feature-database entries) and print the poses");
  AddConnectionOptions(localize_cmd, localize.connection);
  localize_cmd->add_option("--model", localize.request.model, "Model name on the server")->required();
  AddRequestOptions(localize_cmd, localize.request);
  AddSiftOptions(localize_cmd, localize.inputs.sift);
  localize_cmd->add_option("--features", localize.inputs.features_path,
                           "COLMAP-schema feature database; the IMAGE arguments are image names in it");
  localize_cmd->add_option("--queries", localize.inputs.queries_path,
                           "hloc query list giving image sizes and intrinsics by image name");
  localize_cmd->add_option("--camera-model", localize.camera_model,
                           "Intrinsics: SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL or OPENCV");
  localize_cmd->add_option("--camera-params", localize.camera_params, "Intrinsics in COLMAP's order (f,cx,cy,k ...)")
      ->delimiter(',');
  localize_cmd->add_flag("--return-inliers", localize.request.return_inliers, "Ask for the inlier indices");
  localize_cmd->add_flag("--json", localize.json, "One JSON object per image on stdout");
  localize_cmd->add_option("--priors", localize.priors_path,
                           "Pose priors: name x y z radius_m [qw qx qy qz max_deg] per line (by image file name)");
  localize_cmd->add_option("IMAGE", localize.images, "Image files (or names with --features)")->required();

  ReplayToolOptions replay;
  auto* replay_cmd = app.add_subcommand("replay", "Run a query list through the server; results in the benchmark format");
  AddConnectionOptions(replay_cmd, replay.connection);
  replay_cmd->add_option("--model", replay.request.model, "Model name on the server")->required();
  AddRequestOptions(replay_cmd, replay.request);
  AddSiftOptions(replay_cmd, replay.sift);
  replay_cmd->add_option("--queries", replay.queries_path, "hloc query list: name [MODEL w h params...]")
      ->required();
  auto* features_opt = replay_cmd->add_option("--features", replay.features_path, "COLMAP-schema feature database");
  auto* images_opt = replay_cmd->add_option("--images", replay.images_dir, "Folder of the query images (SIFT here)");
  features_opt->excludes(images_opt);
  replay_cmd->add_option("--out", replay.out_path, "Results: name qw qx qy qz tx ty tz")->required();
  replay_cmd->add_option("--diagnostics", replay.diagnostics_path, "JSON lines, one per query");
  replay_cmd->add_option("--concurrency", replay.concurrency, "Requests in flight")->capture_default_str();
  replay_cmd->add_flag("--return-inliers", replay.request.return_inliers,
                       "Ask for the inlier indices (kept in --diagnostics, for eval's match overlay)");
  replay_cmd->add_flag("--no-intrinsics", replay.ignore_intrinsics, "Send no intrinsics (focal estimated)");
  replay_cmd->add_option("--priors", replay.priors_path,
                         "Pose priors: name x y z radius_m [qw qx qy qz max_deg] per line (model frame)");
  replay_cmd->add_flag("--stream", replay.stream,
                       "Send the list in order over one LocalizeStream (each localized frame is the next one's prior)");
  replay_cmd->add_option("--timestamps", replay.timestamps_path,
                         "With --stream: name seconds per line, the frames' capture times");

  // `load` is two verbs: the load test (--server ...), and with --admin ADDR NAME PATH the
  // admin verb that loads a model into the server.
  LoadToolOptions load;
  ModelAdminToolOptions admin_load;
  admin_load.verb = ModelAdminToolOptions::Verb::kLoad;
  std::vector<std::string> admin_load_args;
  auto* load_cmd = app.add_subcommand(
      "load", "Load-test (closed loop --max or open loop --rate, for --duration); with --admin ADDR NAME PATH: "
              "load a model into the server");
  AddConnectionOptions(load_cmd, load.connection, ServerFlag::kOptional);
  auto* load_admin_opt = load_cmd->add_option("--admin", admin_load.connection.target,
                                              "The server's admin address: load model NAME from file PATH");
  load_cmd->add_option("NAME_PATH", admin_load_args, "With --admin: the model NAME and its file PATH")
      ->expected(0, 2);
  load_cmd->add_option("--version", admin_load.version, "With --admin: the version label (default 1)");
  load_cmd->add_option("--model", load.models, "Model name(s); requests alternate between them");
  AddRequestOptions(load_cmd, load.request);
  AddSiftOptions(load_cmd, load.sift);
  load_cmd->add_option("--queries", load.queries_path, "hloc query list (cycled)");
  load_cmd->add_option("--features", load.features_path, "COLMAP-schema feature database or folder of images");
  load_cmd->add_option("--concurrency", load.concurrency, "Requests in flight at most")->capture_default_str();
  bool max_rate = false;
  auto* rate_opt = load_cmd->add_option("--rate", load.rate, "Open loop: requests per second");
  auto* max_opt = load_cmd->add_flag("--max", max_rate, "Closed loop (the default): each slot sends again as soon as answered");
  rate_opt->excludes(max_opt);
  load_cmd->add_option("--duration", load.duration_seconds, "Seconds of load")->capture_default_str();
  load_cmd->add_flag("--stream", load.stream,
                     "Each slot sends its requests on one LocalizeStream (in order, as a vehicle does) instead of unary calls");
  load_cmd->add_flag("--json", load.json, "Print the report as JSON");
  load_cmd->add_option("--report", load.report_path, "Also write the JSON report to this file");

  ModelAdminToolOptions models;
  auto* models_cmd = app.add_subcommand("models", "List the models the server hosts (with their paths through --admin)");
  AddConnectionOptions(models_cmd, models.connection, ServerFlag::kOptional);
  std::string models_admin;
  auto* models_admin_opt = models_cmd->add_option("--admin", models_admin, "List through the admin address instead");
  models_cmd->get_option("--server")->excludes(models_admin_opt);
  models_cmd->add_flag("--json", models.json, "Print as JSON");

  ModelAdminToolOptions unload;
  auto* unload_cmd = AddAdminVerb(&app, "unload", "Stop serving a model (--admin ADDR NAME)",
                                  ModelAdminToolOptions::Verb::kUnload, unload);
  unload_cmd->add_option("--drain-timeout", unload.drain_timeout_seconds,
                         "Seconds to wait for requests in flight (0: the server's default)");

  ModelAdminToolOptions reload;
  auto* reload_cmd = AddAdminVerb(&app, "reload", "Open a new version of a model and switch to it (--admin ADDR NAME)",
                                  ModelAdminToolOptions::Verb::kReload, reload);
  reload_cmd->add_option("--path", reload.path, "The new file (default: the same file again)");
  reload_cmd->add_option("--version", reload.version, "The new version label (default: keep it)");

  CLI11_PARSE(app, argc, argv);
  // stdout carries results (and JSON); progress and logs go to stderr.
  spdlog::set_default_logger(spdlog::stderr_color_mt("cpfloc-client"));
  cpfloc::Progress::SetQuiet(quiet);
  // Requests of ~1 MB are built and sent again and again: keep their buffers mapped.
  (void)cpfloc::RetainFreedMemory(size_t{256} << 20);

  if (localize_cmd->parsed()) return RunLocalizeTool(localize);
  if (replay_cmd->parsed()) return RunReplayTool(replay);
  if (load_cmd->parsed() && load_admin_opt->count() > 0) {
    if (admin_load_args.size() != 2 || !load.models.empty() || !load.queries_path.empty() ||
        !load.features_path.empty() || !load.connection.target.empty()) {
      std::fprintf(stderr, "cpfloc-client load --admin ADDR NAME PATH [--version V]: give the model NAME and "
                           "its file PATH, and none of the load test's --server / --model / --queries / --features\n");
      return 1;
    }
    const std::string admin_target = admin_load.connection.target;
    admin_load.connection = load.connection;
    admin_load.connection.target = admin_target;
    admin_load.connection.admin = true;
    admin_load.name = admin_load_args[0];
    admin_load.path = admin_load_args[1];
    admin_load.json = load.json;
    return RunModelAdminTool(admin_load);
  }
  if (load_cmd->parsed()) {
    if (!admin_load_args.empty() || load.models.empty() || load.queries_path.empty() ||
        load.features_path.empty()) {
      std::fprintf(stderr, "cpfloc-client load: a load test needs --server, --model, --queries and --features "
                           "(or --admin ADDR NAME PATH to load a model into the server)\n");
      return 1;
    }
    // Neither flag: closed loop, as with --max.
    if (load_cmd->count("--rate") > 0 && load.rate <= 0.0) {
      std::fprintf(stderr, "cpfloc-client load: --rate is %g; give R > 0 requests/s, or --max\n", load.rate);
      return 1;
    }
    return RunLoadTool(load);
  }
  if (models_cmd->parsed()) {
    if (!models_admin.empty()) {
      models.connection.target = models_admin;
      models.connection.admin = true;
    }
    return RunModelAdminTool(models);
  }
  if (unload_cmd->parsed()) return RunModelAdminTool(unload);
  if (reload_cmd->parsed()) return RunModelAdminTool(reload);
  return 1;
}
