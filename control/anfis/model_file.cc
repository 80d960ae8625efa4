#include "control/anfis/model_file.h"

#include <chrono>
#include <cmath>
#include <ctime>
#include <fstream>
#include <sstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "control/anfis/json_reader.h"
#include "core/atomic_file.h"
#include "core/config_schema.h"

namespace cubreach::anfis {

namespace {
using Json = nlohmann::ordered_json;  // keeps "format" and "version" first

using Reader = JsonReader<ModelFileError>;

// The model file's integers (versions, counts, indices) fit an int.
int Int(const Reader& rd, const Json& v, const std::string& where) {
  return static_cast<int>(rd.Integer(v, where, -1000000000, 1000000000));
}
}  // namespace

std::string UtcNowIso8601() {
  const std::time_t t = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

std::string ModelToJson(const Model& model, const Provenance& p) {
  const ModelSpec spec = model.ToSpec();
  Json doc;
  doc["format"] = kModelFormat;
  doc["version"] = kModelFormatVersion;
  doc["name"] = spec.name;
  doc["order"] = static_cast<int>(spec.order);
  Json inputs = Json::array();
  for (const InputVariable& in : spec.inputs) {
    Json mfs = Json::array();
    for (const MembershipFunction& mf : in.mfs) {
      mfs.push_back({{"name", mf.name}, {"type", MfTypeName(mf.type)}, {"params", mf.params}});
    }
    inputs.push_back({{"name", in.name}, {"range", {in.range_min, in.range_max}}, {"mfs", mfs}});
  }
  doc["inputs"] = inputs;
  doc["output"] = {{"name", spec.output.name},
                   {"range", {spec.output.range_min, spec.output.range_max}}};
  Json rules = Json::array();
  for (const Rule& r : spec.rules) {
    std::vector<int> ante;
    for (int k : r.antecedent) ante.push_back(k == Rule::kDontCare ? 0 : k + 1);
    rules.push_back({{"antecedent", ante}, {"consequent", r.consequent}, {"name", r.name}});
  }
  doc["rules"] = rules;
  Json prov;
  prov["created_by"] = p.created_by;
  prov["created_utc"] = p.created_utc;
  prov["structure"] = p.structure;
  prov["train_data"] = {
      {"source", p.train_data}, {"hash", p.train_data_hash}, {"samples", p.train_samples}};
  prov["check_data"] = {
      {"source", p.check_data}, {"hash", p.check_data_hash}, {"samples", p.check_samples}};
  prov["epochs_requested"] = p.epochs_requested;
  prov["epochs_run"] = p.epochs_run;
  prov["initial_step"] = p.initial_step;
  prov["error_goal"] = p.error_goal;
  prov["chosen_epoch"] = p.chosen_epoch;
  prov["chosen_by"] = p.chosen_by;
  prov["train_rmse"] = p.train_rmse;
  prov["check_rmse"] = p.check_rmse;
  prov["step_sizes"] = p.step_sizes;
  prov["notes"] = p.notes;
  doc["provenance"] = prov;
  // Names imported from .fis files may not be UTF-8: replace bad bytes rather than fail.
  return doc.dump(2, ' ', false, Json::error_handler_t::replace) + "\n";
}

ModelFile ModelFromJson(std::string_view text, const std::string& source) {
  const Reader rd(source);
  const Json doc = rd.Parse(text);
  if (!doc.is_object()) rd.Fail("", "expected a JSON object");
  const std::string format = rd.String(rd.Member(doc, "", "format"), "/format");
  if (format != kModelFormat) {
    rd.Fail("/format", fmt::format("'{}' is not a {} file", config::Excerpt(format), kModelFormat));
  }
  const int version = Int(rd, rd.Member(doc, "", "version"), "/version");
  if (version != kModelFormatVersion) {
    rd.Fail("/version", fmt::format("version {} is not supported (this build reads version {})",
                                    version, kModelFormatVersion));
  }
  ModelSpec spec;
  if (const Json* v = rd.Optional(doc, "name")) spec.name = rd.String(*v, "/name");
  const int order = Int(rd, rd.Member(doc, "", "order"), "/order");
  if (order != 0 && order != 1) rd.Fail("/order", "the order must be 0 or 1");
  spec.order = order == 0 ? Order::kZero : Order::kFirst;
  const Json& inputs = rd.Array(rd.Member(doc, "", "inputs"), "/inputs");
  for (std::size_t j = 0; j < inputs.size(); ++j) {
    const std::string w = fmt::format("/inputs/{}", j);
    InputVariable in;
    in.name = rd.String(rd.Member(inputs[j], w, "name"), w + "/name");
    std::tie(in.range_min, in.range_max) = rd.Range(rd.Member(inputs[j], w, "range"), w + "/range");
    const Json& mfs = rd.Array(rd.Member(inputs[j], w, "mfs"), w + "/mfs");
    for (std::size_t k = 0; k < mfs.size(); ++k) {
      const std::string wm = fmt::format("{}/mfs/{}", w, k);
      MembershipFunction mf;
      mf.name = rd.String(rd.Member(mfs[k], wm, "name"), wm + "/name");
      const std::string type = rd.String(rd.Member(mfs[k], wm, "type"), wm + "/type");
      if (type == "gbell") {
        mf.type = MfType::kGbell;
      } else if (type == "gauss") {
        mf.type = MfType::kGauss;
      } else {
        rd.Fail(wm + "/type",
                fmt::format("unsupported membership function type '{}' (gbell or gauss)",
                            config::Excerpt(type)));
      }
      mf.params = rd.Numbers(rd.Member(mfs[k], wm, "params"), wm + "/params");
      if (static_cast<int>(mf.params.size()) != NumMfParams(mf.type)) {
        rd.Fail(wm + "/params", fmt::format("{} takes {} parameters, found {}", type,
                                            NumMfParams(mf.type), mf.params.size()));
      }
      if (mf.params[0] == 0.0) rd.Fail(wm + "/params/0", "the width is zero");
      in.mfs.push_back(std::move(mf));
    }
    spec.inputs.push_back(std::move(in));
  }
  const Json& out = rd.Member(doc, "", "output");
  spec.output.name = rd.String(rd.Member(out, "/output", "name"), "/output/name");
  std::tie(spec.output.range_min, spec.output.range_max) =
      rd.Range(rd.Member(out, "/output", "range"), "/output/range");
  const Json& rules = rd.Array(rd.Member(doc, "", "rules"), "/rules");
  for (std::size_t i = 0; i < rules.size(); ++i) {
    const std::string w = fmt::format("/rules/{}", i);
    Rule rule;
    const Json& ante = rd.Array(rd.Member(rules[i], w, "antecedent"), w + "/antecedent");
    if (ante.size() != spec.inputs.size()) {
      rd.Fail(w + "/antecedent",
              fmt::format("{} entries for {} inputs", ante.size(), spec.inputs.size()));
    }
    for (std::size_t j = 0; j < ante.size(); ++j) {
      const int k = Int(rd, ante[j], fmt::format("{}/antecedent/{}", w, j));
      if (k < 0 || k > static_cast<int>(spec.inputs[j].mfs.size())) {
        rd.Fail(fmt::format("{}/antecedent/{}", w, j),
                fmt::format("MF {} does not exist (input {} has {})", k, j + 1,
                            spec.inputs[j].mfs.size()));
      }
      rule.antecedent.push_back(k == 0 ? Rule::kDontCare : k - 1);
    }
    rule.consequent = rd.Numbers(rd.Member(rules[i], w, "consequent"), w + "/consequent");
    const std::size_t expected = spec.order == Order::kFirst ? spec.inputs.size() + 1 : 1;
    if (rule.consequent.size() != expected) {
      rd.Fail(w + "/consequent", fmt::format("{} values, a model of order {} needs {}",
                                             rule.consequent.size(), order, expected));
    }
    if (const Json* v = rd.Optional(rules[i], "name")) rule.name = rd.String(*v, w + "/name");
    spec.rules.push_back(std::move(rule));
  }
  ModelFile file;
  try {
    file.model = Model(spec);
  } catch (const AnfisError& e) {
    throw ModelFileError(fmt::format("{}: {}", source, e.what()));
  }
  if (const Json* pv = rd.Optional(doc, "provenance")) {
    const Json& pj = *pv;
    if (!pj.is_object()) rd.Fail("/provenance", "expected an object");
    Provenance& p = file.provenance;
    auto str = [&](const char* key, std::string* dst) {
      if (const Json* v = rd.Optional(pj, key))
        *dst = rd.String(*v, fmt::format("/provenance/{}", key));
    };
    auto num = [&](const char* key, double* dst) {
      if (const Json* v = rd.Optional(pj, key))
        *dst = rd.Number(*v, fmt::format("/provenance/{}", key));
    };
    auto integer = [&](const char* key, int* dst) {
      if (const Json* v = rd.Optional(pj, key))
        *dst = Int(rd, *v, fmt::format("/provenance/{}", key));
    };
    auto nums = [&](const char* key, std::vector<double>* dst) {
      if (const Json* v = rd.Optional(pj, key))
        *dst = rd.Numbers(*v, fmt::format("/provenance/{}", key));
    };
    auto data = [&](const char* key, std::string* src, std::string* hash, int* samples) {
      const Json* v = rd.Optional(pj, key);
      if (v == nullptr) return;
      const std::string w = fmt::format("/provenance/{}", key);
      if (!v->is_object()) rd.Fail(w, "expected an object");
      if (const Json* s = rd.Optional(*v, "source")) *src = rd.String(*s, w + "/source");
      if (const Json* s = rd.Optional(*v, "hash")) *hash = rd.String(*s, w + "/hash");
      if (const Json* s = rd.Optional(*v, "samples")) *samples = Int(rd, *s, w + "/samples");
    };
    str("created_by", &p.created_by);
    str("created_utc", &p.created_utc);
    str("structure", &p.structure);
    data("train_data", &p.train_data, &p.train_data_hash, &p.train_samples);
    data("check_data", &p.check_data, &p.check_data_hash, &p.check_samples);
    integer("epochs_requested", &p.epochs_requested);
    integer("epochs_run", &p.epochs_run);
    num("initial_step", &p.initial_step);
    num("error_goal", &p.error_goal);
    integer("chosen_epoch", &p.chosen_epoch);
    str("chosen_by", &p.chosen_by);
    nums("train_rmse", &p.train_rmse);
    nums("check_rmse", &p.check_rmse);
    nums("step_sizes", &p.step_sizes);
    if (const Json* v = rd.Optional(pj, "notes")) {
      rd.Array(*v, "/provenance/notes");
      for (std::size_t i = 0; i < v->size(); ++i) {
        p.notes.push_back(rd.String((*v)[i], fmt::format("/provenance/notes/{}", i)));
      }
    }
  }
  return file;
}

void SaveModel(const std::filesystem::path& path, const Model& model,
               const Provenance& provenance) {
  files::WriteFileAtomically(path, ModelToJson(model, provenance));
}

ModelFile LoadModel(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in)
    throw ModelFileError(fmt::format("{}: cannot open the model file for reading", path.string()));
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw ModelFileError(fmt::format("{}: read error", path.string()));
  return ModelFromJson(text.str(), path.string());
}

}  // namespace cubreach::anfis
