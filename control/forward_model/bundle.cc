// The forward-model file: one JSON document (format "cubreach-forward-model", version 1).
//
//   { "format": "cubreach-forward-model", "version": 1,
//     "setup": { "robot", "joint_names": [6], "held_joint": {"name", "position_rad"},
//                "head_rad": [6], "torso_rad": [3],
//                "cameras": [ {"width", "height", "fx", "fy", "cx", "cy"} × 2 ],
//                "markers": [ {"name", "p_hand_m": [x, y, z]} × 5 ] },
//     "networks": { "u_left": <cubreach-anfis-model>, "v_left": …, "u_right": …, "v_right": … },
//     "training": { "created_utc", "data_source", "data_hash", "poses", "observations",
//                   "train_poses", "check_poses", "radius", "epochs", "check_fraction", "seed",
//                   "seconds", "notes": [...],
//                   "outputs": [ {"name", "rules", "train_samples", "check_samples",
//                                 "initial_train_rmse_px", "train_rmse_px", "check_rmse_px",
//                                 "check_max_error_px", "epochs_run", "chosen_epoch",
//                                 "train_curve": [...], "check_curve": [...], "seconds"} × 4 ] } }
//
// Each network is a complete anfis model document (control/anfis/model_file.h), so a network can
// be cut out and used by `cubreach anfis eval`.

#include <cmath>
#include <fstream>
#include <sstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "control/anfis/json_reader.h"
#include "control/anfis/model_file.h"
#include "control/forward_model.h"
#include "core/atomic_file.h"

namespace cubreach::control {

namespace {

using Json = nlohmann::ordered_json;
std::size_t Sz(int i) {
  return static_cast<std::size_t>(i);
}

using Reader = anfis::JsonReader<ForwardModelFileError>;

Json SetupToJson(const DatasetHeader& s) {
  Json j;
  j["robot"] = s.robot;
  j["joint_names"] = s.joint_names;
  j["held_joint"] = {{"name", s.held_joint.name}, {"position_rad", s.held_joint.position_rad}};
  j["head_rad"] = s.head_rad;
  j["torso_rad"] = s.torso_rad;
  Json cams = Json::array();
  for (const DatasetCamera& c : s.cameras) {
    cams.push_back({{"width", c.width},
                    {"height", c.height},
                    {"fx", c.fx},
                    {"fy", c.fy},
                    {"cx", c.cx},
                    {"cy", c.cy}});
  }
  j["cameras"] = cams;
  Json markers = Json::array();
  for (const DatasetMarker& m : s.markers)
    markers.push_back({{"name", m.name}, {"p_hand_m", m.p_hand_m}});
  j["markers"] = markers;
  return j;
}

DatasetHeader SetupFromJson(const Reader& r, const Json& j, const std::string& at) {
  DatasetHeader s;
  if (const Json* robot = r.Optional(j, "robot")) s.robot = r.String(*robot, at + "/robot");
  const Json& names = r.Member(j, at, "joint_names");
  if (!names.is_array() || names.size() != Sz(kNumModelJoints)) {
    r.Fail(at + "/joint_names", fmt::format("expected {} joint names", kNumModelJoints));
  }
  for (std::size_t i = 0; i < names.size(); ++i) {
    s.joint_names.push_back(r.String(names[i], fmt::format("{}/joint_names/{}", at, i)));
  }
  const Json& held = r.Member(j, at, "held_joint");
  s.held_joint.name = r.String(r.Member(held, at + "/held_joint", "name"), at + "/held_joint/name");
  s.held_joint.position_rad =
      r.Number(r.Member(held, at + "/held_joint", "position_rad"), at + "/held_joint/position_rad");
  s.head_rad = r.Fixed<6>(r.Member(j, at, "head_rad"), at + "/head_rad");
  s.torso_rad = r.Fixed<3>(r.Member(j, at, "torso_rad"), at + "/torso_rad");
  const Json& cams = r.Member(j, at, "cameras");
  if (!cams.is_array() || cams.size() != 2)
    r.Fail(at + "/cameras", "expected 2 cameras (left, right)");
  s.cameras.clear();
  for (std::size_t e = 0; e < 2; ++e) {
    const std::string w = fmt::format("{}/cameras/{}", at, e);
    DatasetCamera c;
    c.width = static_cast<int>(r.Integer(r.Member(cams[e], w, "width"), w + "/width", 1, 100000));
    c.height =
        static_cast<int>(r.Integer(r.Member(cams[e], w, "height"), w + "/height", 1, 100000));
    c.fx = r.Number(r.Member(cams[e], w, "fx"), w + "/fx");
    c.fy = r.Number(r.Member(cams[e], w, "fy"), w + "/fy");
    c.cx = r.Number(r.Member(cams[e], w, "cx"), w + "/cx");
    c.cy = r.Number(r.Member(cams[e], w, "cy"), w + "/cy");
    if (!(c.fx > 0.0) || !(c.fy > 0.0)) r.Fail(w, "focal lengths must be > 0");
    s.cameras.push_back(c);
  }
  const Json& markers = r.Member(j, at, "markers");
  if (!markers.is_array() || markers.size() != Sz(kNumMarkers)) {
    r.Fail(at + "/markers", fmt::format("expected {} markers", kNumMarkers));
  }
  for (std::size_t m = 0; m < markers.size(); ++m) {
    const std::string w = fmt::format("{}/markers/{}", at, m);
    DatasetMarker dm;
    dm.name = r.String(r.Member(markers[m], w, "name"), w + "/name");
    dm.p_hand_m = r.Fixed<3>(r.Member(markers[m], w, "p_hand_m"), w + "/p_hand_m");
    s.markers.push_back(dm);
  }
  return s;
}

Json ReportToJson(const TrainingReport& t) {
  Json j;
  j["created_utc"] = t.created_utc;
  j["data_source"] = t.data_source;
  j["data_hash"] = t.data_hash;
  j["poses"] = t.poses;
  j["observations"] = t.observations;
  j["train_poses"] = t.train_poses;
  j["check_poses"] = t.check_poses;
  j["radius"] = t.radius;
  j["epochs"] = t.epochs;
  j["check_fraction"] = t.check_fraction;
  j["seed"] = t.seed;
  j["seconds"] = t.seconds;
  j["notes"] = t.notes;
  Json outs = Json::array();
  for (const OutputReport& o : t.outputs) {
    outs.push_back({{"name", o.name},
                    {"rules", o.rules},
                    {"train_samples", o.train_samples},
                    {"check_samples", o.check_samples},
                    {"initial_train_rmse_px", o.initial_train_rmse_px},
                    {"train_rmse_px", o.train_rmse_px},
                    {"check_rmse_px", o.check_rmse_px},
                    {"check_max_error_px", o.check_max_error_px},
                    {"epochs_run", o.epochs_run},
                    {"chosen_epoch", o.chosen_epoch},
                    {"train_curve", o.train_curve},
                    {"check_curve", o.check_curve},
                    {"seconds", o.seconds}});
  }
  j["outputs"] = outs;
  return j;
}

TrainingReport ReportFromJson(const Reader& r, const Json& j, const std::string& at) {
  TrainingReport t;
  auto str = [&](const char* key, std::string* out) {
    if (const Json* v = r.Optional(j, key)) *out = r.String(*v, at + "/" + key);
  };
  auto num = [&](const Json& obj, const std::string& w, const char* key, double* out) {
    if (const Json* v = r.Optional(obj, key)) *out = r.Number(*v, w + "/" + key);
  };
  auto integer = [&](const Json& obj, const std::string& w, const char* key, int* out) {
    if (const Json* v = r.Optional(obj, key)) {
      *out = static_cast<int>(r.Integer(*v, w + "/" + key, 0, 2000000000));
    }
  };
  str("created_utc", &t.created_utc);
  str("data_source", &t.data_source);
  str("data_hash", &t.data_hash);
  integer(j, at, "poses", &t.poses);
  integer(j, at, "observations", &t.observations);
  integer(j, at, "train_poses", &t.train_poses);
  integer(j, at, "check_poses", &t.check_poses);
  num(j, at, "radius", &t.radius);
  integer(j, at, "epochs", &t.epochs);
  num(j, at, "check_fraction", &t.check_fraction);
  if (const Json* v = r.Optional(j, "seed")) {
    if (!v->is_number_unsigned() && !v->is_number_integer())
      r.Fail(at + "/seed", "expected an integer");
    t.seed = v->get<std::uint64_t>();
  }
  num(j, at, "seconds", &t.seconds);
  if (const Json* notes = r.Optional(j, "notes")) {
    if (!notes->is_array()) r.Fail(at + "/notes", "expected an array of strings");
    for (std::size_t i = 0; i < notes->size(); ++i) {
      t.notes.push_back(r.String((*notes)[i], fmt::format("{}/notes/{}", at, i)));
    }
  }
  if (const Json* outs = r.Optional(j, "outputs")) {
    if (!outs->is_array() || outs->size() != Sz(kFeaturesPerMarker)) {
      r.Fail(at + "/outputs", fmt::format("expected {} outputs", kFeaturesPerMarker));
    }
    for (int f = 0; f < kFeaturesPerMarker; ++f) {
      const Json& o = (*outs)[Sz(f)];
      const std::string w = fmt::format("{}/outputs/{}", at, f);
      OutputReport& out = t.outputs[Sz(f)];
      if (const Json* v = r.Optional(o, "name")) out.name = r.String(*v, w + "/name");
      integer(o, w, "rules", &out.rules);
      integer(o, w, "train_samples", &out.train_samples);
      integer(o, w, "check_samples", &out.check_samples);
      num(o, w, "initial_train_rmse_px", &out.initial_train_rmse_px);
      num(o, w, "train_rmse_px", &out.train_rmse_px);
      num(o, w, "check_rmse_px", &out.check_rmse_px);
      num(o, w, "check_max_error_px", &out.check_max_error_px);
      integer(o, w, "epochs_run", &out.epochs_run);
      integer(o, w, "chosen_epoch", &out.chosen_epoch);
      if (const Json* v = r.Optional(o, "train_curve"))
        out.train_curve = r.Numbers(*v, w + "/train_curve");
      if (const Json* v = r.Optional(o, "check_curve"))
        out.check_curve = r.Numbers(*v, w + "/check_curve");
      num(o, w, "seconds", &out.seconds);
    }
  }
  return t;
}

}  // namespace

std::string ForwardModelToJson(const ForwardModelBundle& bundle) {
  bundle.Validate();
  Json j;
  j["format"] = kForwardModelFormat;
  j["version"] = kForwardModelFormatVersion;
  j["setup"] = SetupToJson(bundle.setup);
  Json nets;
  for (int f = 0; f < kFeaturesPerMarker; ++f) {
    anfis::Provenance p;
    p.structure = fmt::format("forward model {}, subtractive clustering radius {}",
                              kOutputNames[Sz(f)], bundle.report.radius);
    p.train_data = bundle.report.data_source;
    p.train_data_hash = bundle.report.data_hash;
    p.train_samples = bundle.report.outputs[Sz(f)].train_samples;
    p.check_samples = bundle.report.outputs[Sz(f)].check_samples;
    p.epochs_run = bundle.report.outputs[Sz(f)].epochs_run;
    p.chosen_epoch = bundle.report.outputs[Sz(f)].chosen_epoch;
    p.created_utc = bundle.report.created_utc;
    nets[std::string(kOutputNames[Sz(f)])] =
        Json::parse(anfis::ModelToJson(bundle.networks[Sz(f)], p));
  }
  j["networks"] = nets;
  j["training"] = ReportToJson(bundle.report);
  return j.dump(1) + "\n";
}

ForwardModelBundle ForwardModelFromJson(std::string_view text, const std::string& source) {
  const Reader r(source);
  const Json j = r.Parse(text);
  const std::string format = r.String(r.Member(j, "", "format"), "/format");
  if (format != kForwardModelFormat) {
    r.Fail("/format", fmt::format("expected '{}', got '{}'", kForwardModelFormat, format));
  }
  const std::int64_t version = r.Integer(r.Member(j, "", "version"), "/version", 0, 1000000);
  if (version != kForwardModelFormatVersion) {
    r.Fail("/version", fmt::format("version {} is not supported (only {})", version,
                                   kForwardModelFormatVersion));
  }
  ForwardModelBundle b;
  b.setup = SetupFromJson(r, r.Member(j, "", "setup"), "/setup");
  const Json& nets = r.Member(j, "", "networks");
  for (int f = 0; f < kFeaturesPerMarker; ++f) {
    const std::string key(kOutputNames[Sz(f)]);
    const Json& net = r.Member(nets, "/networks", key.c_str());
    try {
      b.networks[Sz(f)] =
          anfis::ModelFromJson(net.dump(), fmt::format("{}: /networks/{}", source, key)).model;
    } catch (const anfis::ModelFileError& e) {
      throw ForwardModelFileError(e.what());
    } catch (const anfis::AnfisError& e) {
      throw ForwardModelFileError(fmt::format("{}: /networks/{}: {}", source, key, e.what()));
    }
    if (b.networks[Sz(f)].num_inputs() != kNumModelInputs) {
      r.Fail("/networks/" + key, fmt::format("expected {} inputs (q0 … q5, px, py, pz), got {}",
                                             kNumModelInputs, b.networks[Sz(f)].num_inputs()));
    }
  }
  if (const Json* t = r.Optional(j, "training")) b.report = ReportFromJson(r, *t, "/training");
  try {
    b.Validate();
  } catch (const std::invalid_argument& e) {
    throw ForwardModelFileError(fmt::format("{}: {}", source, e.what()));
  }
  return b;
}

void SaveForwardModel(const std::filesystem::path& path, const ForwardModelBundle& bundle) {
  files::WriteFileAtomically(path, ForwardModelToJson(bundle));
}

ForwardModelBundle LoadForwardModel(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in)
    throw ForwardModelFileError(
        fmt::format("{}: cannot open the model file for reading", path.string()));
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw ForwardModelFileError(fmt::format("{}: read error", path.string()));
  return ForwardModelFromJson(text.str(), path.string());
}

}  // namespace cubreach::control
