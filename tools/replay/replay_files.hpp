#pragma once
/// The files `rhpos replay` writes and every column of them with its unit: replay writes its CSV
/// headers from this table, `rhpos replay --help` prints it, and a test checks that docs/formats.md
/// lists the same files and columns and that a replay's files carry exactly these headers.

#include <string>
#include <vector>

namespace rhpos::replay {

struct Column {
  const char* name;
  const char* unit;     ///< "s", "m", "deg", "-" for a count, a code or a name
  const char* meaning;
};

struct ReplayFile {
  const char* name;     ///< "poses.csv"
  const char* content;  ///< one line: what a row is
  std::vector<Column> columns;  ///< empty: not a CSV (summary.json)
};

/// poses.csv, outputs.csv, fixes.csv, frames.csv, ins.csv, guidance.csv, summary.json: in the order replay
/// writes them.
const std::vector<ReplayFile>& replay_files();
const ReplayFile& replay_file(const std::string& name);
/// The header line of a CSV file of the table, without the newline.
std::string csv_header(const ReplayFile& f);
/// Every file with its columns, units and meanings, as `rhpos replay --help` shows it.
std::string replay_files_text();

}  // namespace rhpos::replay
