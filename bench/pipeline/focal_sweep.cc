// Unknown-focal accuracy against the field of view (issue 17). Two modes:
//
// focal_sweep run --model M --queries LIST --features DB --reference POSES --rows ROWS.tsv
//                 --fov-deg D --features-per-query N --noise S [--prior 0.05]
//   localizes every query of one synthetic scene with the known focal, the unknown focal, and
//   the unknown focal with a focal prior of +-prior (relative, 1 sigma) at the true focal, all
//   in one process, and appends one row per (configuration, query) to ROWS.tsv.
//   With --crop-fov D2 --crops N (real photographs): each query becomes N virtual telephoto
//   views of D2 degrees horizontal field of view at its own focal (TurnedCrop: the camera
//   turned towards a 4 x 2 grid of window centres, keypoints undistorted and turned, reference
//   pose turned with it), the telephoto / cropped-video case of issue 17 on real data;
//   --fov-deg is then only the label. --params NAME=VALUE,... applies named option overrides
//   (cpfloc localize --param list) to every configuration.
//
// focal_sweep plot --rows ROWS.tsv --out DIR
//   prints a Markdown table (per FOV, feature count, noise, configuration: localized share and
//   the quartiles of position / rotation / focal error, the unknown / known median ratio, and
//   the median predicted sigma of the focal and of the depth from the refinement's covariance)
//   and writes DIR/focal_sweep_position.png (unknown / known position median ratio against the
//   FOV), DIR/focal_sweep_focal.png (focal error median) and DIR/focal_sweep_localized.png.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include "colmap/pose_file.h"
#include "colmap/query_list.h"
#include "eval/evaluation.h"
#include "geometry/camera_model.h"
#include "eval/plots.h"
#include "eval/pose_error.h"
#include "features/query_source.h"
#include "pipeline/localizer.h"
#include "pipeline/option_overrides.h"
#include "util/progress.h"

namespace {

constexpr const char* kHeader =
    "fov_deg\tfeatures\tnoise\tconfig\tquery\tlocalized\tinliers\tposition_m\trotation_deg\t"
    "focal_rel_err\tfocal_sigma_rel\tdepth_sigma_m\tpfl_rel_err\n";

int Fail(const std::string& message) {
  std::fprintf(stderr, "focal_sweep: %s\n", message.c_str());
  return 1;
}

int Usage() {
  std::fprintf(stderr,
               "usage: focal_sweep run --model M --queries LIST --features DB --reference POSES "
               "--rows ROWS.tsv --fov-deg D --features-per-query N --noise S [--prior 0.05] "
               "[--crop-fov D2 --crops N] [--params a=1,b=2]\n"
               "       focal_sweep plot --rows ROWS.tsv --out DIR\n");
  return 2;
}

// A virtual telephoto view of a real query: the camera turned (about its centre) to look at
// window centre `index` of `count` (a 4 x 2 grid over the image), a pinhole camera with the
// query's focal, a horizontal field of view of `fov_deg` and its principal point at the centre.
// Keypoints are undistorted, turned and kept where they land inside; the reference pose turns
// with the camera. A crop of a photograph is this view up to the (exact) rotation homography.
struct VirtualView {
  cpfloc::Query query;
  Eigen::Quaterniond cam_from_world_rotation;
  Eigen::Vector3d cam_from_world_translation;
};

cpfloc::StatusOr<VirtualView> TurnedCrop(const cpfloc::Query& query,
                                         const cpfloc::colmap::NamedPose& reference,
                                         double fov_deg, int index, int count) {
  CPFLOC_ASSIGN_OR_RETURN(const cpfloc::CameraModel camera,
                          cpfloc::CameraModel::Create(query.intrinsics->colmap_model_id,
                                                      static_cast<int>(query.image_width),
                                                      static_cast<int>(query.image_height),
                                                      query.intrinsics->params));
  const double focal = camera.mean_focal();
  const double width = std::round(2.0 * focal * std::tan(0.5 * fov_deg * M_PI / 180.0));
  const double height = std::round(width * query.image_height / query.image_width);
  const int columns = std::max(1, (count + 1) / 2), rows = count > 1 ? 2 : 1;
  const Eigen::Vector2d centre((index % columns + 0.5) * query.image_width / columns,
                               (index / columns + 0.5) * query.image_height / rows);
  // The query cameras of the shared sets undistort every in-image pixel; value() throws otherwise.
  const Eigen::Vector3d axis = camera.ImageToNormalized(centre).value().homogeneous().normalized();
  const Eigen::Matrix3d turn =
      Eigen::Quaterniond::FromTwoVectors(axis, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  VirtualView view;
  view.query.image_width = static_cast<uint32_t>(width);
  view.query.image_height = static_cast<uint32_t>(height);
  for (size_t i = 0; i < query.keypoints_xy.size() / 2; ++i) {
    const Eigen::Vector2d pixel(query.keypoints_xy[2 * i], query.keypoints_xy[2 * i + 1]);
    const auto normalized = camera.ImageToNormalized(pixel);
    if (!normalized) continue;  // outside the distortion model's valid range
    const Eigen::Vector3d ray = turn * normalized->homogeneous();
    if (!(ray.z() > 0.0)) continue;
    const Eigen::Vector2d turned = focal * ray.head<2>() / ray.z() + Eigen::Vector2d(0.5 * width, 0.5 * height);
    if (turned.x() < 0.0 || turned.y() < 0.0 || turned.x() > width || turned.y() > height) continue;
    view.query.keypoints_xy.insert(view.query.keypoints_xy.end(),
                                   {static_cast<float>(turned.x()), static_cast<float>(turned.y())});
    view.query.descriptors.insert(view.query.descriptors.end(), query.descriptors.begin() + 128 * i,
                                  query.descriptors.begin() + 128 * (i + 1));
  }
  view.query.intrinsics = cpfloc::QueryIntrinsics{0, {focal, 0.5 * width, 0.5 * height}};  // SIMPLE_PINHOLE
  view.cam_from_world_rotation = Eigen::Quaterniond(turn) * reference.cam_from_world_rotation;
  view.cam_from_world_translation = turn * reference.cam_from_world_translation;
  return view;
}

int Run(std::map<std::string, std::string>& args) {
  for (const char* required : {"--model", "--queries", "--features", "--reference", "--rows",
                               "--fov-deg", "--features-per-query", "--noise"}) {
    if (!args.count(required)) return Usage();
  }
  auto model = cpfloc::Model::Open(args["--model"], cpfloc::ModelOpenOptions{false});
  if (!model.ok()) return Fail(model.status().ToString());
  auto queries = cpfloc::colmap::ReadQueryList(args["--queries"]);
  if (!queries.ok()) return Fail(queries.status().ToString());
  auto source = cpfloc::QuerySource::Open(args["--features"]);
  if (!source.ok()) return Fail(source.status().ToString());
  auto poses = cpfloc::colmap::ReadPoseFile(args["--reference"]);
  if (!poses.ok()) return Fail(poses.status().ToString());
  std::map<std::string, cpfloc::colmap::NamedPose> reference;
  for (auto& p : *poses) reference[p.name] = p;
  const double prior = args.count("--prior") ? std::stod(args["--prior"]) : 0.05;
  const double crop_fov = args.count("--crop-fov") ? std::stod(args["--crop-fov"]) : 0.0;
  const int crops = crop_fov > 0.0 ? std::max(1, std::stoi(args.count("--crops") ? args["--crops"] : "8")) : 1;

  struct Config {
    std::string name;
    cpfloc::LocalizerOptions options;
    bool with_prior = false;
    bool with_range = false;
  };
  std::vector<Config> configs(4);
  configs[0].name = "known";
  configs[0].options.focal_mode = cpfloc::FocalMode::kKnown;
  configs[1].name = "unknown";
  configs[1].options.focal_mode = cpfloc::FocalMode::kUnknown;
  char prior_name[64];
  std::snprintf(prior_name, sizeof(prior_name), "unknown+prior%g%%", 100 * prior);
  configs[2].name = prior_name;
  configs[2].options.focal_mode = cpfloc::FocalMode::kUnknown;
  configs[2].with_prior = true;
  // A focal range of +-2 % around the truth (P4Pf only): what a tight range does, and how much
  // of the unknown-focal error is the start the PFL focal gives the final stages.
  configs[3].name = "unknown+range2%";
  configs[3].options.focal_mode = cpfloc::FocalMode::kUnknown;
  configs[3].with_range = true;

  // --params a=1,b=2: named overrides (pipeline/option_overrides.h) for every configuration.
  if (args.count("--params")) {
    std::istringstream list(args["--params"]);
    for (std::string assignment; std::getline(list, assignment, ',');) {
      for (Config& config : configs) {
        const cpfloc::Status status = cpfloc::ApplyOptionOverride(assignment, &config.options);
        if (!status.ok()) return Fail(status.ToString());
      }
    }
  }
  std::vector<std::unique_ptr<cpfloc::Localizer>> localizers;
  for (const Config& config : configs) {
    auto localizer = cpfloc::Localizer::Create(*model, config.options);
    if (!localizer.ok()) return Fail(localizer.status().ToString());
    localizers.push_back(std::move(localizer).value());
  }
  const bool new_file = !std::ifstream(args["--rows"]).good();
  std::ofstream rows(args["--rows"], std::ios::app);
  if (!rows) return Fail("cannot append to " + args["--rows"]);
  if (new_file) rows << kHeader;
  // Every configuration on one view, interleaved (they see the same machine state); a row each.
  const auto localize_view = [&](const cpfloc::QueryView& view, const cpfloc::colmap::NamedPose& truth,
                                 const std::string& name) -> cpfloc::Status {
    // The true focal (PINHOLE-like models: the mean of fx and fy, as the localizer uses).
    const auto& params = view.intrinsics->params;
    const int id = view.intrinsics->colmap_model_id;
    const double true_focal = (id == 1 || id == 4 || id == 6) ? 0.5 * (params[0] + params[1]) : params[0];
    for (size_t c = 0; c < configs.size(); ++c) {
      cpfloc::LocalizerOptions options = configs[c].options;
      if (configs[c].with_prior) {
        options.pose.focal_prior_px = true_focal;
        options.pose.focal_prior_relative_sigma = prior;
      }
      if (configs[c].with_range) {
        options.pose.min_focal_px = 0.98 * true_focal;
        options.pose.max_focal_px = 1.02 * true_focal;
      }
      auto result = localizers[c]->Localize(view, options);
      if (!result.ok()) return result.status();
      double position = INFINITY, rotation = INFINITY, focal_error = NAN;
      if (result->success) {
        const auto e = cpfloc::ComputePoseError(
            result->cam_from_world_rotation, result->cam_from_world_translation,
            truth.cam_from_world_rotation, truth.cam_from_world_translation);
        position = e.position_m;
        rotation = e.rotation_deg;
        focal_error = std::abs(result->focal_length - true_focal) / true_focal;
      }
      const double pfl_error = configs[c].name == "known" || !result->success
                                   ? NAN
                                   : std::abs(result->pose.principal_focal_length - true_focal) / true_focal;
      char line[512];
      std::snprintf(line, sizeof(line), "%s\t%s\t%s\t%s\t%s\t%d\t%zu\t%.9g\t%.9g\t%.9g\t%.9g\t%.9g\t%.9g\n",
                    args["--fov-deg"].c_str(), args["--features-per-query"].c_str(),
                    args["--noise"].c_str(), configs[c].name.c_str(), name.c_str(),
                    result->success ? 1 : 0, result->num_inliers, position, rotation, focal_error,
                    result->focal_stddev_px / true_focal, result->depth_stddev_m, pfl_error);
      rows << line;
    }
    return cpfloc::Status::Ok();
  };
  cpfloc::Progress progress("focal_sweep " + args["--fov-deg"] + " deg", queries->size());
  for (const auto& entry : *queries) {
    auto query = (*source)->Load(entry);
    if (!query.ok()) return Fail(query.status().ToString());
    const auto ref = reference.find(entry.name);
    if (ref == reference.end()) return Fail("no reference pose for " + entry.name);
    if (!entry.camera) return Fail(entry.name + ": the sweep needs the true intrinsics");
    if (crop_fov <= 0.0) {
      const cpfloc::Status status = localize_view(query->view(), ref->second, entry.name);
      if (!status.ok()) return Fail(status.ToString());
    }
    for (int crop = 0; crop_fov > 0.0 && crop < crops; ++crop) {
      auto turned = TurnedCrop(*query, ref->second, crop_fov, crop, crops);
      if (!turned.ok()) return Fail(turned.status().ToString());
      if (turned->query.keypoints_xy.empty()) continue;
      cpfloc::colmap::NamedPose truth = ref->second;
      truth.cam_from_world_rotation = turned->cam_from_world_rotation;
      truth.cam_from_world_translation = turned->cam_from_world_translation;
      const cpfloc::Status status =
          localize_view(turned->query.view(), truth, entry.name + "#" + std::to_string(crop));
      if (!status.ok()) return Fail(status.ToString());
    }
    progress.Advance();
  }
  progress.Finish();
  return rows.good() ? 0 : Fail("write error on " + args["--rows"]);
}

struct Row {
  double fov = 0;
  int features = 0;
  double noise = 0;
  std::string config;
  bool localized = false;
  double inliers = 0, position = 0, rotation = 0, focal = 0, focal_sigma = 0, depth_sigma = 0;
  double pfl = 0;
};

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return cpfloc::eval::Quantile(v, 0.5);
}

// The median of `values` times `scale` with `unit`, or "-" for none.
std::string Format(const std::vector<double>& values, double scale, const char* unit) {
  if (values.empty()) return "-";
  char text[64];
  std::snprintf(text, sizeof(text), "%.3g%s", scale * Median(values), unit);
  return text;
}

int Plot(std::map<std::string, std::string>& args) {
  if (!args.count("--rows") || !args.count("--out")) return Usage();
  std::ifstream in(args["--rows"]);
  if (!in) return Fail("cannot read " + args["--rows"]);
  std::string line;
  std::getline(in, line);  // header
  // (features, noise) -> config -> fov -> rows
  std::map<std::pair<int, double>, std::map<std::string, std::map<double, std::vector<Row>>>> groups;
  size_t line_number = 1;
  while (std::getline(in, line)) {
    ++line_number;
    if (line.empty()) continue;
    // strtod, not operator>>: the rows hold inf and nan.
    std::vector<std::string> fields;
    std::istringstream split(line);
    for (std::string field; std::getline(split, field, '\t');) fields.push_back(field);
    if (fields.size() == 13 && fields[0] == "fov_deg") continue;  // a header appended by a later run
    if (fields.size() != 13) {
      return Fail(args["--rows"] + ":" + std::to_string(line_number) + ": malformed row");
    }
    Row r;
    const auto number = [&](int i) { return std::strtod(fields[i].c_str(), nullptr); };
    r.fov = number(0);
    r.features = static_cast<int>(number(1));
    r.noise = number(2);
    r.config = fields[3];
    const int localized = static_cast<int>(number(5));
    r.inliers = number(6);
    r.position = number(7);
    r.rotation = number(8);
    r.focal = number(9);
    r.focal_sigma = number(10);
    r.depth_sigma = number(11);
    r.pfl = number(12);
    r.localized = localized != 0;
    groups[{r.features, r.noise}][r.config][r.fov].push_back(r);
  }
  if (groups.empty()) return Fail(args["--rows"] + " has no rows");

  std::printf("| features | noise px | FOV | config | localized | inliers (median) | position q25 / q50 / q75 | "
              "rotation median | focal error q25 / q50 / q75 | position median / known | "
              "predicted sigma f (median) | focal error / its sigma (median; 0.67 at the bound) | "
              "predicted sigma depth (median) | PFL focal error (median) |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  std::vector<cpfloc::eval::LinePanel> position_panels, focal_panels, localized_panels;
  for (const auto& [key, configs] : groups) {
    char title[96];
    std::snprintf(title, sizeof(title), "%d features, noise %g px", key.first, key.second);
    cpfloc::eval::LinePanel position_panel{title, {}}, focal_panel{title, {}}, localized_panel{title, {}};
    std::map<double, double> known_median;
    if (configs.count("known")) {
      for (const auto& [fov, rows] : configs.at("known")) {
        std::vector<double> p;
        for (const Row& r : rows) p.push_back(r.localized ? r.position : INFINITY);
        known_median[fov] = Median(p);
      }
    }
    for (const auto& [config, by_fov] : configs) {
      cpfloc::eval::LineSeries ratio{config, {}, {}}, focal{config, {}, {}}, share{config, {}, {}};
      for (auto it = by_fov.rbegin(); it != by_fov.rend(); ++it) {  // wide to narrow
        const double fov = it->first;
        const std::vector<Row>& rows = it->second;
        std::vector<double> p, rot, f, inl, fs, ds, z, pfl;
        size_t localized = 0;
        for (const Row& r : rows) {
          localized += r.localized;
          p.push_back(r.localized ? r.position : INFINITY);
          if (r.localized) {
            rot.push_back(r.rotation);
            f.push_back(r.focal);
            inl.push_back(r.inliers);
            if (r.focal_sigma > 0) fs.push_back(r.focal_sigma);
            if (r.focal_sigma > 0 && config != "known") z.push_back(r.focal / r.focal_sigma);
            if (std::isfinite(r.pfl)) pfl.push_back(r.pfl);
            if (r.depth_sigma > 0) ds.push_back(r.depth_sigma);
          }
        }
        std::sort(p.begin(), p.end());
        std::sort(f.begin(), f.end());
        const double ratio_value = known_median.count(fov) ? Median(p) / known_median[fov] : NAN;
        char focal_quartiles[96] = "-";
        if (config != "known" && !f.empty()) {
          std::snprintf(focal_quartiles, sizeof(focal_quartiles), "%.2f / %.2f / %.2f %%",
                        100 * cpfloc::eval::Quantile(f, 0.25), 100 * cpfloc::eval::Quantile(f, 0.5),
                        100 * cpfloc::eval::Quantile(f, 0.75));
        }
        std::printf("| %d | %g | %.1f° | %s | %zu/%zu | %.0f | %.2f / %.2f / %.2f cm | %.3f° | %s | "
                    "%.2f | %s | %s | %s | %s |\n",
                    key.first, key.second, fov, config.c_str(), localized, rows.size(), Median(inl),
                    100 * cpfloc::eval::Quantile(p, 0.25), 100 * cpfloc::eval::Quantile(p, 0.5),
                    100 * cpfloc::eval::Quantile(p, 0.75), Median(rot), focal_quartiles,
                    ratio_value,
                    Format(fs, 100, " %").c_str(), Format(z, 1, "").c_str(),
                    Format(ds, 100, " cm").c_str(), Format(pfl, 100, " %").c_str());
        ratio.x.push_back(fov);
        ratio.y.push_back(std::isfinite(ratio_value) ? std::min(ratio_value, 20.0) : NAN);
        focal.x.push_back(fov);
        focal.y.push_back(config == "known" || f.empty() ? NAN
                                                         : std::min(100 * Median(f), 20.0));
        share.x.push_back(fov);
        share.y.push_back(100.0 * localized / std::max<size_t>(1, rows.size()));
      }
      position_panel.series.push_back(ratio);
      if (config != "known") focal_panel.series.push_back(focal);
      localized_panel.series.push_back(share);
    }
    position_panels.push_back(position_panel);
    focal_panels.push_back(focal_panel);
    localized_panels.push_back(localized_panel);
  }
  cpfloc::eval::LinePlotOptions options;
  options.x_scale = cpfloc::eval::AxisScale::kCategorical;
  options.x_label = "horizontal field of view (deg)";
  options.title = "Position error median / known-focal median (clipped at 20)";
  options.y_label = "ratio";
  options.y_min = 0.0;
  options.y_max = 20.0;
  const std::string out = args["--out"];
  for (const auto& [panels, name, title, label, y_max] :
       {std::tuple{&position_panels, "position", options.title, "ratio", 20.0},
        std::tuple{&focal_panels, "focal", std::string("Focal error median (%, clipped at 20)"), "%", 20.0},
        std::tuple{&localized_panels, "localized", std::string("Localized queries (%)"), "%", 100.0}}) {
    options.title = title;
    options.y_label = label;
    options.y_max = y_max;
    const std::string path = out + "/focal_sweep_" + name + ".png";
    const cpfloc::Status status = cpfloc::eval::WriteLinePlot(*panels, options, path);
    if (!status.ok()) return Fail(status.ToString());
    std::fprintf(stderr, "wrote %s\n", path.c_str());
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || argc % 2 != 0) return Usage();
  const std::string mode = argv[1];
  std::map<std::string, std::string> args;
  for (int i = 2; i + 1 < argc; i += 2) args[argv[i]] = argv[i + 1];
  if (mode == "run") return Run(args);
  if (mode == "plot") return Plot(args);
  return Usage();
}
