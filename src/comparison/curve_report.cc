#include "comparison/curve_report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>

#include "eval/plots.h"
#include "model/inspect.h"

namespace cpfloc {
namespace {

std::string Format(const char* format, double value) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), format, value);
  return buffer;
}

std::string Percent(double share) { return Format("%.0f", 100.0 * share); }

std::vector<std::string> Ordered(const std::vector<CurveRecord>& records,
                                 std::string (*field)(const CurveRecord&)) {
  std::vector<std::string> values;
  for (const CurveRecord& r : records) {
    const std::string v = field(r);
    if (std::find(values.begin(), values.end(), v) == values.end()) values.push_back(v);
  }
  return values;
}

std::string MethodOf(const CurveRecord& r) { return r.method; }
std::string FocalOf(const CurveRecord& r) { return r.focal; }

const CurveRecord* Find(const std::vector<CurveRecord>& group, double value, const std::string& focal,
                        const std::string& method) {
  for (const CurveRecord& r : group) {
    if (r.setting.value == value && r.focal == focal && r.method == method) return &r;
  }
  return nullptr;
}

std::vector<double> Values(const std::vector<CurveRecord>& group) {
  std::set<double> values;
  for (const CurveRecord& r : group) values.insert(r.setting.value);
  return {values.begin(), values.end()};
}

// The hard end of a curve: the value where the best method localizes the fewest queries, then
// where the methods' mean share is lowest; on a tie the larger value.
double HardestValue(const std::vector<CurveRecord>& group, const std::string& focal) {
  double hardest = group.front().setting.value;
  std::pair<double, double> lowest{2.0, 2.0};
  for (double value : Values(group)) {
    double best = -1.0, sum = 0.0;
    int count = 0;
    for (const CurveRecord& r : group) {
      if (r.setting.value != value || r.focal != focal) continue;
      best = std::max(best, r.localized_share());
      sum += r.localized_share();
      ++count;
    }
    if (count == 0) continue;
    const std::pair<double, double> hardness{best, sum / count};
    if (hardness <= lowest) {
      lowest = hardness;
      hardest = value;
    }
  }
  return hardest;
}

std::string SafeFileName(const std::string& text) {
  std::string out = text;
  for (char& c : out) {
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '_' && c != '-' && c != '.') c = '_';
  }
  return out;
}

}  // namespace

std::vector<std::vector<CurveRecord>> GroupCurves(const std::vector<CurveRecord>& records) {
  std::vector<std::vector<CurveRecord>> groups;
  std::map<std::pair<std::string, std::string>, size_t> index;
  for (const CurveRecord& r : records) {
    const auto key = std::make_pair(r.setting.scene, r.setting.knob);
    auto it = index.find(key);
    if (it == index.end()) {
      it = index.emplace(key, groups.size()).first;
      groups.emplace_back();
    }
    groups[it->second].push_back(r);
  }
  for (auto& group : groups) {
    std::stable_sort(group.begin(), group.end(), [](const CurveRecord& a, const CurveRecord& b) {
      return a.setting.value < b.setting.value;
    });
  }
  return groups;
}

std::string RenderCurveTable(const std::vector<CurveRecord>& group) {
  if (group.empty()) return "";
  const std::vector<std::string> methods = Ordered(group, MethodOf);
  const std::vector<std::string> focals = Ordered(group, FocalOf);
  const CurveSetting& setting = group.front().setting;
  std::string out = "| " + setting.knob + " | focal |";
  std::string rule = "|---|---|";
  for (const std::string& m : methods) {
    out += " " + m + " |";
    rule += "---|";
  }
  out += "\n" + rule + "\n";
  for (const std::string& focal : focals) {
    for (double value : Values(group)) {
      std::string row = "| " + Format("%g", value) + " | " + focal + " |";
      bool any = false;
      for (const std::string& m : methods) {
        const CurveRecord* r = Find(group, value, focal, m);
        if (r == nullptr) {
          row += " |";
          continue;
        }
        any = true;
        row.append(" ").append(Percent(r->localized_share())).append(" / ").append(Percent(r->within_share())).append(" |");
      }
      if (any) out += row + "\n";
    }
  }
  // Memory of each representation (the largest over the settings: scene knobs change the map).
  std::string memory;
  for (const std::string& m : methods) {
    uint64_t bytes = 0;
    for (const CurveRecord& r : group) {
      if (r.method == m) bytes = std::max(bytes, r.model_bytes);
    }
    memory += (memory.empty() ? "" : ", ") + m + " " + FormatBytes(bytes);
  }
  const size_t queries = group.front().num_queries;
  out += "\nCells: localized % / within (0.25 m, 2°) % of " + std::to_string(queries) +
         " queries. Memory (largest map of the sweep): " + memory + ".\n";
  return out;
}

std::string RenderStageTable(const std::vector<CurveRecord>& group, double value,
                             const std::string& focal) {
  std::string out;
  for (const CurveRecord& r : group) {
    if (r.setting.value != value || r.focal != focal || !r.stages) continue;
    if (out.empty()) {
      out = "| method |";
      std::string rule = "|---|";
      for (const std::string& stage : r.stages->stage_names) {
        out += " " + stage + " |";
        rule += "---|";
      }
      out += " keypoints with a correct match | matchable | localized |\n" + rule + "---|---|---|\n";
    }
    out += "| " + r.method + " |";
    char cell[96];
    for (size_t s = 0; s < r.stages->stage_names.size(); ++s) {
      std::snprintf(cell, sizeof(cell), " %g / %g |", r.stages->median_correct[s], r.stages->median_total[s]);
      out += cell;
    }
    char matchable[32] = "—";
    if (r.stages->num_queries_matchable >= 0) {
      std::snprintf(matchable, sizeof(matchable), "%d/%zu", r.stages->num_queries_matchable, r.num_queries);
    }
    std::snprintf(cell, sizeof(cell), " %g | %s | %zu/%zu |\n", r.stages->median_keypoints_with_correct_match,
                  matchable, r.num_localized, r.num_queries);
    out += cell;
  }
  return out;
}

std::string RenderCurveTsv(const std::vector<CurveRecord>& records) {
  std::string out =
      "scene\tknob\tvalue\tfocal\tmethod\tengine\tqueries\tlocalized\twithin_025m_2deg\t"
      "localized_share\twithin_share\tposition_q25_m\tposition_q50_m\tposition_q75_m\t"
      "rotation_q50_deg\tmedian_ms\tmodel_bytes\tdefinition\n";
  for (const CurveRecord& r : records) {
    out += r.setting.scene + "\t" + r.setting.knob + "\t" + Format("%g", r.setting.value) + "\t" +
           r.focal + "\t" + r.method + "\t" + r.engine + "\t" + std::to_string(r.num_queries) + "\t" +
           std::to_string(r.num_localized) + "\t" + std::to_string(r.num_within) + "\t" +
           Format("%.4f", r.localized_share()) + "\t" + Format("%.4f", r.within_share()) + "\t" +
           Format("%.4f", r.position_m.q25) + "\t" + Format("%.4f", r.position_m.q50) + "\t" +
           Format("%.4f", r.position_m.q75) + "\t" + Format("%.4f", r.rotation_deg.q50) + "\t" +
           Format("%.2f", r.median_ms) + "\t" + std::to_string(r.model_bytes) + "\t" +
           r.definition + "\n";
  }
  return out;
}

StatusOr<std::string> WriteCurveReport(const std::vector<CurveRecord>& records,
                                       const std::string& out_dir) {
  if (records.empty()) return InvalidArgumentError("curves: no records");
  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  if (ec) return FailedPreconditionError("cannot create '" + out_dir + "': " + ec.message());
  std::string markdown;
  for (const std::vector<CurveRecord>& group : GroupCurves(records)) {
    const CurveSetting& setting = group.front().setting;
    std::vector<eval::LinePanel> panels;
    for (const std::string& focal : Ordered(group, FocalOf)) {
      eval::LinePanel panel;
      panel.title = "focal " + focal;
      for (const std::string& method : Ordered(group, MethodOf)) {
        eval::LineSeries series;
        series.label = method;
        for (const CurveRecord& r : group) {
          if (r.focal != focal || r.method != method) continue;
          series.x.push_back(r.setting.value);
          series.y.push_back(100.0 * r.localized_share());
        }
        if (!series.x.empty()) panel.series.push_back(std::move(series));
      }
      panels.push_back(std::move(panel));
    }
    eval::LinePlotOptions plot;
    plot.title = setting.scene + ": localized share against " + setting.knob + " (" +
                 std::to_string(group.front().num_queries) + " queries)";
    plot.x_label = setting.knob;
    plot.y_label = "% localized";
    plot.x_scale = eval::AxisScale::kCategorical;
    const std::string png = SafeFileName(setting.scene + "__" + setting.knob) + ".png";
    CPFLOC_RETURN_IF_ERROR(eval::WriteLinePlot(panels, plot, out_dir + "/" + png));
    markdown += "### " + setting.scene + ": " + setting.knob + "\n\n![" + setting.knob + "](" + png + ")\n\n" +
                RenderCurveTable(group);
    for (const std::string& focal : Ordered(group, FocalOf)) {
      const double hardest = HardestValue(group, focal);
      const std::string stages = RenderStageTable(group, hardest, focal);
      if (stages.empty()) continue;
      markdown += "\nMedian correct / total matches per stage at " + setting.knob + " = " +
                  Format("%g", hardest) + ", focal " + focal + ":\n\n" + stages;
    }
    markdown += "\n";
  }
  for (const auto& [name, text] : {std::pair<std::string, std::string>{"curves.md", markdown},
                                   {"curves.tsv", RenderCurveTsv(records)}}) {
    std::ofstream out(out_dir + "/" + name);
    out << text;
    if (!out.flush()) return FailedPreconditionError("cannot write '" + out_dir + "/" + name + "'");
  }
  return markdown;
}

}  // namespace cpfloc
