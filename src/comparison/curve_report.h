// Breaking-point curves from curve records: per (scene, knob) a PNG of the localized share
// against the knob (one curve per method, one panel per focal mode) and a markdown table; the
// hardest setting's per-stage correct-match counts; every record as TSV.
#pragma once

#include <string>
#include <vector>

#include "comparison/curve_record.h"
#include "util/status.h"

namespace cpfloc {

// Records grouped by (scene, knob), in first-seen order; within a group sorted by value.
std::vector<std::vector<CurveRecord>> GroupCurves(const std::vector<CurveRecord>& records);

// One markdown table of a group: a row per (value, focal), a column per method, cells
// "localized % / within (0.25 m, 2 deg) %"; then the memory of each method's representation.
std::string RenderCurveTable(const std::vector<CurveRecord>& group);
// Per-stage medians "correct / total" of the CPF methods at one value and focal mode of a group
// (records without stage analysis are left out); "" when there are none.
std::string RenderStageTable(const std::vector<CurveRecord>& group, double value,
                             const std::string& focal);
// Every field of every record, one line each, with a header.
std::string RenderCurveTsv(const std::vector<CurveRecord>& records);

// Writes <out_dir>/<scene>__<knob>.png per group, <out_dir>/curves.md (the tables, and the
// stage table at each group's largest value and both focal modes) and <out_dir>/curves.tsv.
// Returns the markdown.
StatusOr<std::string> WriteCurveReport(const std::vector<CurveRecord>& records,
                                       const std::string& out_dir);

}  // namespace cpfloc
