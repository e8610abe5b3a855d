// deploy/kubernetes: every manifest parses, and the invariants that would break a rollout hold —
// probes present and on real ports of the server's config, grace period covering the drain,
// selectors matching labels, the server config accepted by the server's own parser, and the
// proxy routing each model to the shard whose pods mount it.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>

#include <unistd.h>

#include "server/metrics_http_server.h"
#include "server/server_config.h"

namespace cpfloc::server {
namespace {

namespace fs = std::filesystem;

const fs::path kKubernetes = fs::path(CPFLOC_SOURCE_TREE) / "deploy" / "kubernetes";
const fs::path kHaproxy = fs::path(CPFLOC_SOURCE_TREE) / "deploy" / "haproxy";

std::string ReadText(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

struct Manifest {
  std::string file;
  YAML::Node node;
  std::string kind() const { return node["kind"].as<std::string>(); }
  std::string name() const { return node["metadata"]["name"].as<std::string>(); }
};

class Manifests : public ::testing::Test {
 protected:
  void SetUp() override {
    for (const auto& entry : fs::directory_iterator(kKubernetes)) {
      if (entry.path().extension() != ".yaml" || entry.path().filename() == "kustomization.yaml") continue;
      files_.insert(entry.path().filename().string());
      for (const YAML::Node& document : YAML::LoadAllFromFile(entry.path().string())) {
        if (!document.IsNull()) all_.push_back({entry.path().filename().string(), document});
      }
    }
  }

  std::vector<Manifest> OfKind(const std::string& kind) const {
    std::vector<Manifest> out;
    for (const Manifest& m : all_) {
      if (m.kind() == kind) out.push_back(m);
    }
    return out;
  }
  const Manifest* Find(const std::string& kind, const std::string& name) const {
    for (const Manifest& m : all_) {
      if (m.kind() == kind && m.name() == name) return &m;
    }
    return nullptr;
  }
  // The server config of the ConfigMap the cpfloc-server containers mount.
  ServerConfig ServerConfigOf(const std::string& config_map) const {
    const Manifest* map = Find("ConfigMap", config_map);
    EXPECT_NE(map, nullptr) << config_map;
    if (map == nullptr) return {};
    auto config = ParseServerConfig(map->node["data"]["server.yaml"].as<std::string>(), config_map);
    EXPECT_TRUE(config.ok()) << config.status().ToString();
    return config.ok() ? *config : ServerConfig();
  }

  std::set<std::string> files_;
  std::vector<Manifest> all_;
};

// selector ⊆ labels.
bool Selects(const YAML::Node& selector, const YAML::Node& labels) {
  if (!selector.IsMap() || selector.size() == 0 || !labels.IsMap()) return false;
  for (const auto& pair : selector) {
    const YAML::Node label = labels[pair.first.as<std::string>()];
    if (!label || label.as<std::string>() != pair.second.as<std::string>()) return false;
  }
  return true;
}

int PortOf(const std::string& address) {
  std::string host;
  int port = -1;
  EXPECT_TRUE(SplitHostPort(address, "address", &host, &port).ok()) << address;
  return port;
}

// A probe's port (a number or a container port's name) as a number; -1 when it names no port.
int ProbePort(const YAML::Node& port, const YAML::Node& container) {
  if (port.IsScalar() && std::regex_match(port.as<std::string>(), std::regex("[0-9]+"))) return port.as<int>();
  for (const auto& p : container["ports"]) {
    if (p["name"] && p["name"].as<std::string>() == port.as<std::string>()) return p["containerPort"].as<int>();
  }
  return -1;
}

uint64_t Bytes(const std::string& quantity) {
  static const std::map<std::string, uint64_t> kUnits = {
      {"", 1}, {"Ki", 1ull << 10}, {"Mi", 1ull << 20}, {"Gi", 1ull << 30}, {"K", 1000}, {"M", 1000000}, {"G", 1000000000}};
  std::smatch match;
  if (!std::regex_match(quantity, match, std::regex("([0-9]+)([KMG]i?)?"))) return 0;
  return std::stoull(match[1]) * kUnits.at(match[2]);
}

TEST_F(Manifests, EveryManifestParsesAndIsApplied) {
  ASSERT_FALSE(all_.empty());
  for (const Manifest& m : all_) {
    EXPECT_TRUE(m.node["apiVersion"] && m.node["kind"] && m.node["metadata"]["name"]) << m.file;
  }
  // kustomization.yaml applies every file, and only files that exist.
  const YAML::Node kustomization = YAML::LoadFile((kKubernetes / "kustomization.yaml").string());
  std::set<std::string> listed;
  for (const auto& resource : kustomization["resources"]) listed.insert(resource.as<std::string>());
  EXPECT_EQ(listed, files_);
}

TEST_F(Manifests, ServerDeploymentsProbeRealPortsAndOutliveTheDrain) {
  const auto deployments = OfKind("Deployment");
  size_t servers = 0;
  for (const Manifest& d : deployments) {
    const YAML::Node pod = d.node["spec"]["template"];
    EXPECT_TRUE(Selects(d.node["spec"]["selector"]["matchLabels"], pod["metadata"]["labels"])) << d.name();
    for (const auto& container : pod["spec"]["containers"]) {
      EXPECT_TRUE(container["readinessProbe"]) << d.name() << ": no readiness probe";
      EXPECT_TRUE(container["livenessProbe"]) << d.name() << ": no liveness probe";
      if (container["name"].as<std::string>() != "cpfloc-server") continue;
      ++servers;
      // The config the container reads: --config FILE inside a mount of the server ConfigMap.
      std::string config_file;
      const YAML::Node args = container["args"];
      for (size_t i = 0; i + 1 < args.size(); ++i) {
        if (args[i].as<std::string>() == "--config") config_file = args[i + 1].as<std::string>();
      }
      ASSERT_FALSE(config_file.empty()) << d.name() << ": cpfloc-server without --config";
      std::string config_map;
      for (const auto& mount : container["volumeMounts"]) {
        if (fs::path(config_file).parent_path() != fs::path(mount["mountPath"].as<std::string>())) continue;
        for (const auto& volume : pod["spec"]["volumes"]) {
          if (volume["name"].as<std::string>() == mount["name"].as<std::string>() && volume["configMap"]) {
            config_map = volume["configMap"]["name"].as<std::string>();
          }
        }
      }
      ASSERT_FALSE(config_map.empty()) << d.name() << ": " << config_file << " is not in a mounted ConfigMap";
      EXPECT_EQ(fs::path(config_file).filename(), "server.yaml");
      const ServerConfig config = ServerConfigOf(config_map);
      ASSERT_FALSE(config.metrics_listen_address.empty()) << "the probes need metrics_listen";
      const int metrics_port = PortOf(config.metrics_listen_address);
      const int grpc_port = PortOf(config.listen_address);
      EXPECT_EQ(config.listen_address.rfind("0.0.0.0:", 0), 0u) << "the kubelet and HAProxy reach the pod IP";
      EXPECT_EQ(config.metrics_listen_address.rfind("0.0.0.0:", 0), 0u);
      for (const char* probe : {"startupProbe", "livenessProbe", "readinessProbe"}) {
        const YAML::Node p = container[probe];
        ASSERT_TRUE(p) << d.name() << ": no " << probe;
        if (p["httpGet"]) {
          EXPECT_EQ(ProbePort(p["httpGet"]["port"], container), metrics_port) << d.name() << " " << probe;
          const std::string path = p["httpGet"]["path"].as<std::string>();
          EXPECT_EQ(path, std::string(probe) == "readinessProbe" ? "/readyz" : "/healthz") << d.name() << " " << probe;
        } else {
          ASSERT_TRUE(p["grpc"]) << d.name() << " " << probe << ": neither httpGet nor grpc";
          EXPECT_EQ(ProbePort(p["grpc"]["port"], container), grpc_port) << d.name() << " " << probe;
        }
      }
      // SIGTERM comes after preStop; the pod is killed terminationGracePeriodSeconds after the
      // start of preStop: the drain must fit in what is left.
      double pre_stop_seconds = 0;
      if (const YAML::Node command = container["lifecycle"]["preStop"]["exec"]["command"]) {
        ASSERT_EQ(command[0].as<std::string>(), "sleep");
        pre_stop_seconds = command[1].as<double>();
      }
      const double grace = pod["spec"]["terminationGracePeriodSeconds"].as<double>(30.0);
      EXPECT_GE(grace, pre_stop_seconds + config.shutdown_grace_seconds)
          << d.name() << ": terminationGracePeriodSeconds " << grace << " < preStop " << pre_stop_seconds
          << " s + shutdown_grace_seconds " << config.shutdown_grace_seconds;
      // Models: read-only, inside the repository the config serves.
      ASSERT_FALSE(config.model_repository.empty());
      size_t model_mounts = 0;
      for (const auto& mount : container["volumeMounts"]) {
        const std::string path = mount["mountPath"].as<std::string>();
        if (path.rfind(config.model_repository + "/", 0) != 0) continue;
        ++model_mounts;
        EXPECT_TRUE(mount["readOnly"] && mount["readOnly"].as<bool>()) << d.name() << " " << path;
      }
      EXPECT_GT(model_mounts, 0u) << d.name() << ": mounts no model under " << config.model_repository;
      // Sized: requests for the scheduler and the HPA (CPU), a memory limit above the request.
      const YAML::Node resources = container["resources"];
      ASSERT_TRUE(resources["requests"]["cpu"] && resources["requests"]["memory"]) << d.name();
      ASSERT_TRUE(resources["limits"]["memory"]) << d.name();
      EXPECT_GE(Bytes(resources["limits"]["memory"].as<std::string>()),
                Bytes(resources["requests"]["memory"].as<std::string>()) + (uint64_t{config.retain_freed_memory_mb} << 20))
          << d.name() << ": the limit must leave room for retain_freed_memory_mb";
      EXPECT_EQ(d.node["spec"]["strategy"]["rollingUpdate"]["maxUnavailable"].as<int>(-1), 0) << d.name();
    }
  }
  EXPECT_GE(servers, 2u) << "a Deployment per shard";
}

TEST_F(Manifests, ServicesBudgetsAndAutoscalersMatchTheirDeployments) {
  const auto deployments = OfKind("Deployment");
  auto selected = [&](const YAML::Node& selector) -> const Manifest* {
    for (const Manifest& d : deployments) {
      if (Selects(selector, d.node["spec"]["template"]["metadata"]["labels"])) return &d;
    }
    return nullptr;
  };
  std::set<std::string> with_service, with_budget, with_autoscaler;
  for (const Manifest& s : OfKind("Service")) {
    const Manifest* d = selected(s.node["spec"]["selector"]);
    ASSERT_NE(d, nullptr) << "Service " << s.name() << " selects no Deployment's pods";
    with_service.insert(d->name());
    const YAML::Node container = d->node["spec"]["template"]["spec"]["containers"][0];
    for (const auto& port : s.node["spec"]["ports"]) {
      EXPECT_GT(ProbePort(port["targetPort"], container), 0) << "Service " << s.name() << " targets a missing port";
    }
  }
  for (const Manifest& b : OfKind("PodDisruptionBudget")) {
    const Manifest* d = selected(b.node["spec"]["selector"]["matchLabels"]);
    ASSERT_NE(d, nullptr) << "PodDisruptionBudget " << b.name() << " selects no pods";
    with_budget.insert(d->name());
  }
  for (const Manifest& h : OfKind("HorizontalPodAutoscaler")) {
    const YAML::Node target = h.node["spec"]["scaleTargetRef"];
    const Manifest* d = Find(target["kind"].as<std::string>(), target["name"].as<std::string>());
    ASSERT_NE(d, nullptr) << "HorizontalPodAutoscaler " << h.name() << " scales nothing";
    with_autoscaler.insert(d->name());
    EXPECT_EQ(h.node["spec"]["metrics"][0]["resource"]["name"].as<std::string>(), "cpu");
    // maxUnavailable 1 of a single replica would take the shard down on every node drain.
    EXPECT_GE(h.node["spec"]["minReplicas"].as<int>(), 2) << h.name();
  }
  for (const Manifest& d : deployments) {
    // A spread constraint whose selector misses the pods spreads nothing (and is not an error).
    for (const auto& spread : d.node["spec"]["template"]["spec"]["topologySpreadConstraints"]) {
      EXPECT_TRUE(Selects(spread["labelSelector"]["matchLabels"], d.node["spec"]["template"]["metadata"]["labels"]))
          << d.name() << ": topologySpreadConstraints select other pods";
    }
    if (d.node["spec"]["template"]["spec"]["containers"][0]["name"].as<std::string>() == "cpfloc-server") {
      EXPECT_TRUE(d.node["spec"]["template"]["spec"]["topologySpreadConstraints"].IsSequence())
          << d.name() << ": replicas of a shard are not spread over nodes";
    }
    EXPECT_TRUE(with_service.count(d.name())) << d.name() << " has no Service";
    EXPECT_TRUE(with_budget.count(d.name())) << d.name() << " has no PodDisruptionBudget";
    if (d.node["spec"]["template"]["spec"]["containers"][0]["name"].as<std::string>() == "cpfloc-server") {
      EXPECT_TRUE(with_autoscaler.count(d.name())) << d.name() << " has no HorizontalPodAutoscaler";
    }
  }
}

// The part of haproxy.cfg shared by the local and the Kubernetes proxy: from `global` to the
// first shard backend, without the `resolvers` section (DNS discovery, Kubernetes only).
std::string SharedRouting(const std::string& config) {
  const size_t start = config.find("\nglobal\n");
  const size_t end = config.find("\nbackend shard_");
  if (start == std::string::npos || end == std::string::npos) return "";
  std::string shared = config.substr(start, end - start);
  const size_t resolvers = shared.find("\nresolvers ");
  if (resolvers != std::string::npos) {
    const size_t next = shared.find("\n\n", resolvers + 1);
    shared.erase(resolvers, next == std::string::npos ? std::string::npos : next + 1 - resolvers);
  }
  return shared;
}

std::map<std::string, std::string> ReadModelsMap(const std::string& text) {
  std::map<std::string, std::string> out;
  std::istringstream lines(text);
  std::string line;
  while (std::getline(lines, line)) {
    std::istringstream words(line);
    std::string model, backend;
    if (words >> model >> backend && model[0] != '#') out[model] = backend;
  }
  return out;
}

TEST_F(Manifests, TheProxyRoutesEveryModelToTheShardThatMountsIt) {
  const Manifest* proxy = Find("ConfigMap", "cpfloc-haproxy");
  ASSERT_NE(proxy, nullptr);
  const std::string config = proxy->node["data"]["haproxy.cfg"].as<std::string>();
  const std::string models_map = proxy->node["data"]["models.map"].as<std::string>();
  const std::string tested = ReadText(kHaproxy / "haproxy.cfg");
  ASSERT_FALSE(SharedRouting(tested).empty());
  EXPECT_EQ(SharedRouting(config), SharedRouting(tested)) << "the Kubernetes proxy must route like the tested one";
  EXPECT_EQ(models_map, ReadText(kHaproxy / "models.map"));
  // The proxy keeps its freed 1 MB buffers (haproxy.cfg: glibc's variables, read at start).
  const Manifest* deployment = Find("Deployment", "cpfloc-proxy");
  ASSERT_NE(deployment, nullptr);
  std::set<std::string> env;
  for (const auto& var : deployment->node["spec"]["template"]["spec"]["containers"][0]["env"]) {
    env.insert(var["name"].as<std::string>());
  }
  EXPECT_TRUE(env.count("MALLOC_TRIM_THRESHOLD_") && env.count("MALLOC_MMAP_THRESHOLD_"));
  const std::string lua = proxy->node["data"]["grpc_status.lua"].as<std::string>();
  EXPECT_EQ(lua, ReadText(kHaproxy / "grpc_status.lua"));

  const ServerConfig server = ServerConfigOf("cpfloc-server-config");
  const auto routes = ReadModelsMap(models_map);
  ASSERT_FALSE(routes.empty());
  // backend NAME ... server-template PREFIX N SERVICE.NAMESPACE.svc.cluster.local:PORT
  //   check-proto h1 port CHECK   (the health check: HTTP/1 GET /readyz on the metrics port)
  const std::regex backend_re("\nbackend (shard_[A-Za-z0-9_]+)[^\n]*\n\\s+server-template \\S+ [0-9]+ "
                              "([a-z0-9-]+)\\.([a-z0-9-]+)\\.svc\\.cluster\\.local:([0-9]+) check-proto h1 port ([0-9]+)");
  std::map<std::string, std::string> service_of_backend;
  for (std::sregex_iterator it(config.begin(), config.end(), backend_re), end; it != end; ++it) {
    const std::smatch& m = *it;
    service_of_backend[m[1]] = m[2];
    const Manifest* service = Find("Service", m[2]);
    ASSERT_NE(service, nullptr) << "backend " << m[1] << " resolves a Service that does not exist: " << m[2];
    EXPECT_EQ(service->node["spec"]["clusterIP"].as<std::string>(""), "None")
        << m[2] << " must be headless: HAProxy balances each call over the pods, not kube-proxy per connection";
    EXPECT_EQ(std::stoi(m[4]), PortOf(server.listen_address)) << m[1];
    EXPECT_EQ(std::stoi(m[5]), PortOf(server.metrics_listen_address)) << m[1] << ": health checks go to /readyz";
  }
  for (const auto& [model, backend] : routes) {
    ASSERT_TRUE(service_of_backend.count(backend)) << model << " routes to " << backend << ", which has no servers";
    // The shard's pods mount that model under the repository.
    const Manifest* service = Find("Service", service_of_backend[backend]);
    bool mounted = false;
    for (const Manifest& d : OfKind("Deployment")) {
      if (!Selects(service->node["spec"]["selector"], d.node["spec"]["template"]["metadata"]["labels"])) continue;
      for (const auto& mount : d.node["spec"]["template"]["spec"]["containers"][0]["volumeMounts"]) {
        mounted = mounted || mount["mountPath"].as<std::string>() == server.model_repository + "/" + model;
      }
    }
    EXPECT_TRUE(mounted) << "model " << model << " routes to " << backend << " whose pods do not mount it";
  }
  // HAProxy itself accepts the file, when it is installed (the cluster test runs it for real).
  if (std::system("haproxy -v > /dev/null 2>&1") != 0) {
    GTEST_SKIP() << "haproxy is not installed: `haproxy -c` of the ConfigMap not run";
  }
  const fs::path dir = fs::temp_directory_path() / ("cpfloc-haproxy-check-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::ofstream(dir / "haproxy.cfg") << config;
  std::ofstream(dir / "models.map") << models_map;
  std::ofstream(dir / "grpc_status.lua") << lua;
  const std::string command = "CPFLOC_PROXY_DIR=" + dir.string() + " haproxy -c -q -f " + (dir / "haproxy.cfg").string();
  EXPECT_EQ(std::system(command.c_str()), 0) << command;
  fs::remove_all(dir);
}

}  // namespace
}  // namespace cpfloc::server
