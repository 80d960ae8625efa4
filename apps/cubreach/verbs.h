#pragma once

/// @file
/// Each group of `cubreach` verbs lives in its own file and adds itself to the command line
/// through one of these functions (called from main.cc).

#include <CLI/CLI.hpp>

namespace cubreach::cli {

void AddConfigVerbs(CLI::App* app);
void AddDemoVerb(CLI::App* app);
void AddAnfisVerbs(CLI::App* app);   // anfis_verbs.cc: train, eval, export, import
void AddVisionVerbs(CLI::App* app);  // vision_verbs.cc: learn-color, detect, fit-ellipse
void AddSimVerbs(CLI::App* app);     // sim_verbs.cc: sim
void AddCtlVerb(CLI::App* app);      // ctl_verb.cc: ctl (client of cubreachd)
void AddCanVerbs(CLI::App* app);     // can_verbs.cc: can serve-boards, dump, discover, load
void AddReportVerb(CLI::App* app);   // report_verb.cc: report (remake a run's plots)

/// Thrown by a verb to end the program with `code` after printing `message` on stderr.
struct ExitError {
  int code;
  std::string message;
};

}  // namespace cubreach::cli
