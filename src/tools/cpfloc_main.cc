// The cpfloc command-line tool. CLI11 is heavy to compile, so it lives in this one translation
// unit; each subcommand only fills an options struct and calls a Run* function of its library.
#include <CLI/CLI.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <csignal>
#include <cstdio>
#include <iostream>

#include "tools/commands.h"
#include "tools/compare_command.h"
#include "tools/eval_command.h"
#include "tools/import_command.h"
#include "tools/localize_command.h"
#include "tools/methods_command.h"
#include "util/progress.h"

namespace {

void AddBuildCommand(CLI::App& app, cpfloc::BuildCommandOptions& c) {
  cpfloc::BuildOptions& o = c.build;
  auto* cmd = app.add_subcommand("build", "Build a compact model from one or more COLMAP reconstructions");
  cmd->add_option("--sparse", c.sparse_dirs,
                  "COLMAP sparse model folder (text or binary); repeat with --database for a map "
                  "made of several reconstructions (the first keeps its frame)")
      ->required();
  cmd->add_option("--database", c.database_paths,
                  "COLMAP SQLite database of the map images, one per --sparse, same order")
      ->required();
  cmd->add_option("--scene-gap", o.scene_gap_m,
                  "Several reconstructions: least distance in metres between two scenes' "
                  "bounding boxes");
  cmd->add_option("--out", o.out_path, "Model file to write (atomically)")->required();
  cmd->add_option("--words", o.num_words,
                  "Vocabulary size K (0: automatic, about one word per "
                  "--descriptors-per-word descriptors, at most 10000 up to --max-words-points "
                  "points; explicit: 2 to " +
                      std::to_string(cpfloc::kMaxNumWords) + ")");
  cmd->add_option("--descriptors-per-word", o.descriptors_per_word, "Automatic K: descriptors per word");
  cmd->add_option("--max-words-points", o.max_words_points,
                  "Automatic K: above this many map points the 10000-word cap grows as "
                  "(points / this)^(2/3) (beyond the paper; 0: the paper's fixed cap)");
  cmd->add_flag("--integer-centroids", o.integer_centroids,
               "Round the trained centroids to the descriptors' uint8 grid (beyond the paper; "
               "docs/BENCHMARKS.md \"Integer centroids\")");
  cmd->add_option("--vocabulary-from", o.vocabulary_from, "Reuse the vocabulary of this model file");
  cmd->add_option("--bits", o.signature_bits, "Hamming signature bits B (64 or 128)");
  cmd->add_option("--projection-seed", o.projection_seed, "Seed of the random orthogonal projection");
  cmd->add_option("--seed", o.seed, "k-means seed");
  cmd->add_option("--max-training-descriptors", o.max_training_descriptors,
                  "k-means trains on a random sample of at most this many descriptors");
  cmd->add_option("--kmeans-iterations", o.kmeans_iterations, "Lloyd iterations per k-means level");
  cmd->add_option("--threads", o.num_threads, "Worker threads");
  std::string descriptors = "auto";
  cmd->add_option_function<std::string>(
         "--descriptors",
         [&o](const std::string& v) {
           o.descriptor_input = v == "sift"       ? cpfloc::DescriptorInput::kSift
                                : v == "rootsift" ? cpfloc::DescriptorInput::kRootSift
                                                  : cpfloc::DescriptorInput::kAuto;
         },
         "Descriptor kind in the database: auto (detect), rootsift or sift (converted)")
      ->check(CLI::IsMember({"auto", "rootsift", "sift"}));
  cmd->add_option_function<std::string>(
         "--format",
         [&o](const std::string& v) {
           o.sparse_format = v == "text"     ? cpfloc::colmap::ModelFormat::kText
                             : v == "binary" ? cpfloc::colmap::ModelFormat::kBinary
                                             : cpfloc::colmap::ModelFormat::kAuto;
         },
         "COLMAP model format: auto, text or binary")
      ->check(CLI::IsMember({"auto", "text", "binary"}));
  cmd->add_flag("--json", c.json, "Print the build report as JSON");
}

void AddSynthCommand(CLI::App& app, cpfloc::synth::SynthOptions& o, std::string& out_dir) {
  auto* cmd = app.add_subcommand(
      "synth", "Write a synthetic COLMAP reconstruction + database + queries with exact poses");
  cmd->add_option("--out", out_dir, "Output folder (must not exist or be empty)")->required();
  cmd->add_option("--points", o.num_points, "3D points (Dubrovnik-like: 1890000)");
  cmd->add_option("--images", o.num_images, "Map images (Dubrovnik-like: 6044)");
  cmd->add_option("--track-length", o.mean_track_length, "Mean track length (>= 2)");
  cmd->add_option("--queries", o.num_queries, "Query images with exact reference poses");
  cmd->add_option("--features-per-query", o.features_per_query, "Keypoints per query image");
  cmd->add_option("--width", o.image_width, "Image width in pixels");
  cmd->add_option("--height", o.image_height, "Image height in pixels");
  cmd->add_option("--focal", o.focal_length_px, "Focal length in pixels");
  cmd->add_option("--query-focal", o.query_focal_length_px,
                  "Query focal in pixels (default: --focal); a longer one moves the query back "
                  "to keep its footprint (narrow field of view)");
  cmd->add_option("--radial-k", o.radial_k, "SIMPLE_RADIAL distortion k");
  cmd->add_option_function<std::string>(
         "--camera-model",
         [&o](const std::string& v) {
           o.camera_model = v == "PINHOLE" ? cpfloc::synth::SynthCameraModel::kPinhole
                                           : cpfloc::synth::SynthCameraModel::kSimpleRadial;
         },
         "SIMPLE_RADIAL or PINHOLE")
      ->check(CLI::IsMember({"SIMPLE_RADIAL", "PINHOLE"}));
  cmd->add_option("--keypoint-noise", o.keypoint_noise_px, "Keypoint noise std-dev (px)");
  cmd->add_option("--descriptor-noise", o.descriptor_noise, "Descriptor noise (unit-L2 RootSIFT)");
  cmd->add_option("--repeated-fraction", o.repeated_structure_fraction,
                  "Fraction of points in repeated-structure groups");
  cmd->add_option("--repeated-group-size", o.repeated_group_size, "Points per repeated group");
  cmd->add_option("--repeated-prototype-noise", o.repeated_prototype_noise,
                  "Spread of a group's members around its prototype (0: identical lookalikes)");
  cmd->add_option_function<std::string>(
         "--repeated-layout",
         [&o](const std::string& v) {
           o.repeated_layout = v == "scattered" ? cpfloc::synth::RepeatedLayout::kScattered
                                                : cpfloc::synth::RepeatedLayout::kSideBySide;
         },
         "Repeated groups side-by-side (one façade, a row of windows) or scattered over the city")
      ->check(CLI::IsMember({"side-by-side", "scattered"}));
  cmd->add_option("--outlier-fraction", o.outlier_fraction, "Fraction of keypoints in no track");
  cmd->add_option("--query-outlier-fraction", o.query_outlier_fraction,
                  "The queries' own fraction of keypoints in no track (up to 0.999; default: --outlier-fraction)");
  cmd->add_option("--descriptor-source", o.descriptor_source_db,
                  "Real COLMAP database whose descriptors seed the prototypes");
  cmd->add_option("--outlier-descriptor-source", o.outlier_descriptor_source_db,
                  "Real COLMAP database (another scene) whose descriptors the keypoints in no track take");
  cmd->add_option("--seed", o.seed, "Random seed (the output is deterministic by seed)");
  cmd->add_flag("--binary", o.binary, "Write the COLMAP model as .bin instead of .txt");
  cmd->add_flag("--queries-only", o.queries_only,
                "Write only queries/: new queries (--queries, --features-per-query, --outlier-fraction) "
                "for a map written with otherwise the same options");
  cmd->add_option("--threads", o.num_threads, "Threads (0: all cores; output does not depend on it)");
  cmd->add_option_function<std::string>(
         "--trajectory",
         [&o](const std::string& v) {
           using cpfloc::synth::SynthTrajectory;
           o.trajectory = v == "vehicle" ? SynthTrajectory::kVehicle
                          : v == "phone" ? SynthTrajectory::kPhone
                                         : SynthTrajectory::kNone;
         },
         "Queries as a sequence round one block: vehicle (side camera, 10 m/s) or phone (walking, "
         "1.4 m/s); writes queries/priors.txt (GPS-like) and queries/timestamps.txt")
      ->check(CLI::IsMember({"none", "vehicle", "phone"}));
  cmd->add_option("--speed", o.trajectory_speed_mps, "Trajectory speed, m/s (0: the kind's default)");
  cmd->add_option("--fps", o.trajectory_fps, "Trajectory frame rate, frames per second");
  cmd->add_option("--prior-noise", o.prior_noise_m,
                  "Trajectory priors: GPS-like noise std-dev, metres per horizontal axis (half vertically)");
  cmd->add_option("--prior-radius", o.prior_radius_m, "Trajectory priors: radius written to priors.txt, metres");
}

void AddLocalizeCommand(CLI::App& app, cpfloc::LocalizeCommandOptions& o) {
  auto* cmd = app.add_subcommand("localize", "Localize a list of queries against a model");
  cmd->add_option("--model", o.model_path, "Model file")->required();
  cmd->add_option("--queries", o.queries_path, "Query list: name [MODEL w h params...] per line")->required();
  cmd->add_option("--features", o.features_path,
                  "COLMAP-schema database of query features, or a folder of images")->required();
  cmd->add_option("--out", o.out_path, "Results: name qw qx qy qz tx ty tz (world->camera)")->required();
  cmd->add_option("--diagnostics", o.diagnostics_path, "Per-query diagnostics as JSON lines");
  cmd->add_option("--priors", o.priors_path,
                  "Pose priors: name x y z radius_m [qw qx qy qz max_deg] per line (model frame)");
  cmd->add_flag("--no-prior-fallback", o.no_prior_fallback,
                "A query whose prior-restricted attempt fails is not retried as the global search");
  cmd->add_option("--preset", o.preset, "Parameter preset: dubrovnik, robotcar, aachen, sf0, paper (the paper exactly, docs/LOCALIZER.md)");
  cmd->add_option("--focal", o.focal, "known: the list's intrinsics; unknown: P4Pf + PFL; auto")
      ->check(CLI::IsMember({"known", "unknown", "auto"}));
  cmd->add_option("--threads", o.threads, "Queries localized in parallel");
  cmd->add_option("--coarse-probes", o.coarse_probes,
                  "Coarse vocabulary cells searched per descriptor (0: the preset's, 2; paper 4)");
  cmd->add_flag("!--no-verify-checksums", o.verify_checksums,
                "Skip the CRC-32C pass over the model at load (structure is still validated)");
  cmd->add_option("--param", o.parameters,
                  "Override one parameter, NAME=VALUE (repeatable; e.g. hamming_threshold=16; "
                  "--param list prints the names)");
  cmd->add_flag("--baseline-voting", o.baseline_voting, "Ablation: the paper's baseline voting");
  cmd->add_flag("--no-qsr", o.no_qsr, "Ablation: without quality-aware spatial reconfiguration");
  cmd->add_flag("--no-pfl", o.no_pfl, "Ablation: without the principal focal length");
  cmd->add_flag("--lo", o.local_optimization, "Beyond the paper: LO-RANSAC");
  cmd->add_flag("--no-refine", o.no_refine,
                "The paper's plain final pose (no non-linear refinement of pose and focal)");
  cmd->add_flag("--center-principal-point", o.center_principal_point,
                "Unknown focal: principal point at the image centre even when the list gives one");
  cmd->add_option("--focal-prior", o.focal_prior_px,
                  "Unknown focal: a prior on the focal in pixels, used by the refinement "
                  "(with --focal-prior-sigma)");
  cmd->add_option("--focal-prior-sigma", o.focal_prior_relative_sigma,
                  "Relative 1-sigma uncertainty of --focal-prior (0.05 = 5 %)");
  cmd->add_option("--min-focal", o.min_focal_px, "Unknown focal: smallest plausible focal, px (P4Pf)");
  cmd->add_option("--max-focal", o.max_focal_px, "Unknown focal: largest plausible focal, px (P4Pf)");
}


void AddEvalCommand(CLI::App& app, cpfloc::EvalCommandOptions& o) {
  auto* cmd = app.add_subcommand("eval", "Accuracy of localization results against reference poses");
  cmd->add_option("--results", o.results_paths, "Results file(s): name qw qx qy qz tx ty tz; repeat to compare")
      ->required();
  cmd->add_option("--label", o.labels, "Label per --results file (plots, tables)");
  cmd->add_option("--diagnostics", o.diagnostics_paths,
                  "Diagnostics JSON lines per --results file (inlier counts, latency, overlay)");
  cmd->add_option("--reference", o.reference_path, "Reference poses: name qw qx qy qz tx ty tz")->required();
  cmd->add_option("--queries", o.queries_path, "Query list: the set evaluated (default: the results' names)");
  cmd->add_option("--model", o.model_path, "Model file whose memory is reported");
  cmd->add_option("--min-inliers", o.min_inliers, "Inliers for a query to count as localized");
  cmd->add_flag("--json", o.json, "Machine-readable output");
  cmd->add_option("--plots", o.plots_dir, "Write PNG plots into this folder");
  cmd->add_option("--overlay", o.overlay_query, "Query name: match overlay PNG (needs --plots, --diagnostics, --features, --images)");
  cmd->add_option("--features", o.features_path, "Overlay: query features (database or image folder)");
  cmd->add_option("--images", o.images_dir, "Overlay: folder of the query images");
}

void AddCompareOptions(CLI::App* cmd, cpfloc::CompareCommandOptions& o, bool both_focal_modes = false) {
  cmd->add_option("--model", o.model_path, "Prebuilt compact model (else built from --sparse/--database)");
  cmd->add_option("--sparse", o.sparse_dir, "COLMAP sparse model folder");
  cmd->add_option("--database", o.database_path, "COLMAP database of the map images");
  cmd->add_option("--queries", o.queries_path, "Query list: name [MODEL w h params...]")->required();
  cmd->add_option("--features", o.features_path, "Query features database or image folder")->required();
  cmd->add_option("--reference", o.reference_path, "Reference poses of the queries")->required();
  cmd->add_option("--out-dir", o.out_dir, "Keep the model, results and diagnostics of every method here");
  cmd->add_option("--preset", o.preset, "Parameter preset: dubrovnik, robotcar, aachen, sf0, paper (the paper exactly, docs/LOCALIZER.md)");
  if (both_focal_modes) {
    cmd->add_option("--focal", o.focal, "both (known, then unknown), known, unknown or auto")
        ->check(CLI::IsMember({"both", "known", "unknown", "auto"}));
  } else {
    cmd->add_option("--focal", o.focal, "known, unknown or auto")->check(CLI::IsMember({"known", "unknown", "auto"}));
  }
  cmd->add_option("--words", o.num_words, "Vocabulary size when building (0: automatic)");
  cmd->add_flag("--json", o.json, "Machine-readable output");
}

void AddMethodsCommand(CLI::App& app, cpfloc::MethodsCommandOptions& o) {
  auto* cmd = app.add_subcommand(
      "methods", "Several method variants on the same queries, per setting: curve records and tables");
  cmd->add_option("--methods", o.method_files,
                  "File of method lines: name cpf|full_descriptors preset [NAME=VALUE ...] (repeatable)");
  cmd->add_option("--method", o.method_lines, "One method line (repeatable)");
  cmd->add_option("--model", o.model_path, "Compact model")->required();
  cmd->add_option("--sparse", o.sparse_dir, "Map reconstruction (for full_descriptors methods)");
  cmd->add_option("--database", o.database_path, "Map database (for full_descriptors methods)");
  cmd->add_option("--query-dir", o.query_dirs,
                  "Folder with queries_with_intrinsics.txt, query_features.db, reference_poses.txt (repeatable)");
  cmd->add_option("--queries", o.queries_path, "Query list (instead of --query-dir)");
  cmd->add_option("--features", o.features_path, "Query features (instead of --query-dir)");
  cmd->add_option("--reference", o.reference_path, "Reference poses (instead of --query-dir)");
  cmd->add_option("--focal", o.focal_modes, "Focal modes, e.g. --focal known unknown")
      ->check(CLI::IsMember({"known", "unknown", "auto"}));
  cmd->add_option("--scene", o.scene, "Scene label of the records");
  cmd->add_option("--knob", o.knob, "Knob label of the records");
  cmd->add_option("--values", o.values, "Knob value per --query-dir, or per degradation");
  cmd->add_option("--degrade", o.degrade, "Degrade one query set: keep_fraction or added_per_keypoint")
      ->check(CLI::IsMember({"keep_fraction", "added_per_keypoint"}));
  cmd->add_option("--keep-fraction", o.fixed_keep_fraction,
                  "Fixed share of keypoints kept while --degrade added_per_keypoint sweeps")
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--added-per-keypoint", o.fixed_added_per_keypoint,
                  "Fixed distractors per keypoint while --degrade keep_fraction sweeps")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--distractors", o.distractors_path, "Database whose descriptors the added keypoints take");
  cmd->add_option("--degradation-seed", o.degradation_seed, "Seed of the degradations");
  cmd->add_flag("--stage-analysis", o.stage_analysis,
                "Count the correct matches (by the reference pose) at every stage of the CPF methods");
  cmd->add_option("--correct-threshold", o.correct_threshold_px,
                  "Stage analysis: a match is correct within this many pixels of the reference projection");
  cmd->add_option("--records", o.records_path, "Append the curve records here (JSON lines)");
  cmd->add_option("--out-dir", o.out_dir, "Write every method's results and diagnostics here");
}

void AddCurvesCommand(CLI::App& app, cpfloc::CurvesCommandOptions& o) {
  auto* cmd = app.add_subcommand("curves", "Breaking-point curves from curve records: PNG per knob, tables, TSV");
  cmd->add_option("--records", o.records_paths, "Curve records of `cpfloc methods` (repeatable)")->required();
  cmd->add_option("--out-dir", o.out_dir, "Folder for the PNGs, curves.md and curves.tsv")->required();
}

void AddImportCommand(CLI::App& app, cpfloc::ImportCommandOptions& o) {
  auto* cmd = app.add_subcommand("import", "Convert a Bundler or NVM reconstruction to COLMAP text + database");
  auto* bundler = cmd->add_option("--bundler", o.bundler_dir, "Folder with bundle.out (or bundle/bundle.out), list.txt, Lowe .key files");
  auto* nvm = cmd->add_option("--nvm", o.nvm_path, "NVM_V3 file; Lowe .key files beside the images");
  bundler->excludes(nvm);
  cmd->add_option("--out", o.out_dir, "Output folder: cameras.txt images.txt points3D.txt database.db")->required();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cpfloc: memory-efficient image-based localization (cascaded parallel filtering)"};
  app.set_version_flag("--version", std::string("cpfloc ") + CPFLOC_VERSION_STRING);
  app.require_subcommand(1);
  app.fallthrough();  // global flags (-v, -q) are accepted after the subcommand too
  bool verbose = false, quiet = false;
  app.add_flag("-v,--verbose", verbose, "Debug logging");
  app.add_flag("-q,--quiet", quiet, "Only warnings and errors; no progress output");

  cpfloc::BuildCommandOptions build_options;
  AddBuildCommand(app, build_options);

  std::string inspect_path;
  bool inspect_json = false, inspect_verify = false;
  auto* inspect = app.add_subcommand("inspect", "Counts and memory breakdown of a model file");
  inspect->add_option("model", inspect_path, "Model file")->required();
  inspect->add_flag("--json", inspect_json, "Machine-readable output");
  inspect->add_flag("--verify", inspect_verify, "Also verify every section's checksum");


  cpfloc::synth::SynthOptions synth_options;
  std::string synth_out;
  AddSynthCommand(app, synth_options, synth_out);

  cpfloc::LocalizeCommandOptions localize_options;
  AddLocalizeCommand(app, localize_options);

  cpfloc::EvalCommandOptions eval_options;
  AddEvalCommand(app, eval_options);

  cpfloc::CompareCommandOptions compare_options;
  auto* compare = app.add_subcommand(
      "compare", "CPF beside the full-descriptor baseline: memory and accuracy on the same queries");
  AddCompareOptions(compare, compare_options);
  compare->add_option("--ratio", compare_options.ratio, "Baseline: Lowe's ratio within the word");
  cpfloc::CompareCommandOptions ablation_options;
  auto* ablation = app.add_subcommand(
      "ablation", "Baseline voting, without QSR, without PFL and the full method on the same queries");
  AddCompareOptions(ablation, ablation_options);

  cpfloc::CompareCommandOptions deviations_options;
  deviations_options.focal = "both";
  auto* deviations = app.add_subcommand(
      "deviations", "Each deviation of the default from the paper switched back alone, and the paper preset, "
                    "on the same queries in both focal modes");
  AddCompareOptions(deviations, deviations_options, /*both_focal_modes=*/true);

  cpfloc::ImportCommandOptions import_options;
  AddImportCommand(app, import_options);

  cpfloc::MethodsCommandOptions methods_options;
  AddMethodsCommand(app, methods_options);
  cpfloc::CurvesCommandOptions curves_options;
  AddCurvesCommand(app, curves_options);

  CLI11_PARSE(app, argc, argv);
  // Past a file-size limit (RLIMIT_FSIZE) a write fails with EFBIG and the command reports it
  // (removing its temporary file) instead of being killed by SIGXFSZ.
  std::signal(SIGXFSZ, SIG_IGN);
  // Logs go to stderr: stdout holds only the command's output (with --json, only the JSON).
  spdlog::set_default_logger(spdlog::stderr_color_mt("cpfloc"));
  spdlog::set_level(verbose ? spdlog::level::debug : quiet ? spdlog::level::warn : spdlog::level::info);
  if (quiet) cpfloc::Progress::SetQuiet(true);

  if (app.got_subcommand("build")) return cpfloc::RunBuildCommand(build_options);
  if (app.got_subcommand("inspect")) return cpfloc::RunInspectCommand(inspect_path, inspect_json, inspect_verify);
  if (app.got_subcommand("localize")) return cpfloc::RunLocalizeCommand(localize_options);
  if (app.got_subcommand("eval")) return cpfloc::RunEvalCommand(eval_options);
  if (app.got_subcommand("compare")) return cpfloc::RunCompareCommand(compare_options);
  if (app.got_subcommand("ablation")) return cpfloc::RunAblationCommand(ablation_options);
  if (app.got_subcommand("deviations")) return cpfloc::RunDeviationsCommand(deviations_options);
  if (app.got_subcommand("import")) return cpfloc::RunImportCommand(import_options);
  if (app.got_subcommand("methods")) return cpfloc::RunMethodsCommand(methods_options);
  if (app.got_subcommand("curves")) return cpfloc::RunCurvesCommand(curves_options);
  if (app.got_subcommand("synth")) return cpfloc::RunSynthCommand(synth_options, synth_out);
  return 2;
}
