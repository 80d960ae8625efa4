#pragma once

/// @file
/// Our versioned model file: human-readable JSON holding the FIS, its input ranges and the
/// training provenance (data hash, epochs, errors). Numbers are written with enough digits to
/// read back bit-exactly; files are replaced atomically.
///
/// Format "cubreach-anfis-model", version 1:
///   { "format": "cubreach-anfis-model", "version": 1, "name": …, "order": 0|1,
///     "inputs": [ { "name", "range": [min, max],
///                   "mfs": [ { "name", "type": "gbell"|"gauss", "params": [...] } ] } ],
///     "output": { "name", "range": [min, max] },
///     "rules": [ { "antecedent": [k_1 … k_n] (1-based MF per input, 0 = any),
///                  "consequent": [p_1 … p_n, r] or [r], "name" } ],
///     "provenance": { … } }

#include <filesystem>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "control/anfis/model.h"

namespace cubreach::anfis {

inline constexpr std::string_view kModelFormat = "cubreach-anfis-model";
inline constexpr int kModelFormatVersion = 1;

/// How a model came to be. Every field is optional in the file.
struct Provenance {
  std::string created_by{"cubreach"};
  std::string created_utc;      ///< ISO 8601
  std::string structure;        ///< e.g. "grid 2 gbell", "cluster 0.5", "import x.fis"
  std::string train_data;       ///< source name (path)
  std::string train_data_hash;  ///< Dataset::Hash()
  int train_samples{0};
  std::string check_data;
  std::string check_data_hash;
  int check_samples{0};
  int epochs_requested{0};
  int epochs_run{0};
  double initial_step{0.0};
  double error_goal{0.0};
  /// Epoch the stored parameters come from (1-based; 0 = untrained).
  int chosen_epoch{0};
  std::string chosen_by;           ///< "training error" or "checking error"
  std::vector<double> train_rmse;  ///< per epoch
  std::vector<double> check_rmse;  ///< per epoch
  std::vector<double> step_sizes;  ///< per epoch
  std::vector<std::string> notes;  ///< warnings raised while building or training
};

struct ModelFile {
  Model model;
  Provenance provenance;
};

/// A model file that cannot be read: `what()` names the source and the JSON location
/// ("FILE:LINE:COLUMN: …" for syntax errors, "FILE: /inputs/0/mfs/1/params: …" otherwise).
class ModelFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

std::string ModelToJson(const Model& model, const Provenance& provenance = {});
/// Throws ModelFileError.
ModelFile ModelFromJson(std::string_view text, const std::string& source);

/// Writes atomically (temporary file, fsync, rename). Throws std::system_error.
void SaveModel(const std::filesystem::path& path, const Model& model,
               const Provenance& provenance = {});
/// Throws ModelFileError (including when the file cannot be opened).
ModelFile LoadModel(const std::filesystem::path& path);

/// Current UTC time as ISO 8601, for Provenance::created_utc.
std::string UtcNowIso8601();

}  // namespace cubreach::anfis
