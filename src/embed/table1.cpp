// Table 1's record (methods.h): sums, the text and JSON forms, and the hybrid's state
// names (hybrid.h). Split from methods.cpp and hybrid.cpp so that the dataset record's
// reader (dataset/manifest.cpp) links without the methods.
#include <algorithm>
#include <sstream>

#include "embed/methods.h"
#include "error.h"

namespace kdsm::embed {

const char* state_name(HybridState s) {
  switch (s) {
    case HybridState::kSingle: return "single";
    case HybridState::kChosen: return "chosen";
    case HybridState::kValidated: return "validated";
    case HybridState::kMorphed: return "morphed";
  }
  return "?";
}

namespace {

void add_stats(MethodStats& a, const MethodStats& b) {
  a.max_error = std::max(a.max_error, b.max_error);
  a.sum_error += b.sum_error;
  a.vertices += b.vertices;
  if (b.max_dd > a.max_dd) {
    a.max_dd = b.max_dd;
    a.worst_pose = b.worst_pose;
    a.worst_a = b.worst_a;
    a.worst_b = b.worst_b;
  }
  a.sum_dd += b.sum_dd;
  a.edges += b.edges;
}

}  // namespace

void Table1::add(const Table1& o) {
  if (o.hybrid.max_dd > hybrid.max_dd) {
    worst_state_a = o.worst_state_a;
    worst_state_b = o.worst_state_b;
  }
  add_stats(method1, o.method1);
  add_stats(method2, o.method2);
  add_stats(hybrid, o.hybrid);
  poses += o.poses;
  evaluated += o.evaluated;
  single += o.single;
  chosen += o.chosen;
  validated += o.validated;
  morphed += o.morphed;
  method1_undefined += o.method1_undefined;
  most_rounds = std::max(most_rounds, o.most_rounds);
  morph_solves += o.morph_solves;
  morph_unconverged += o.morph_unconverged;
  morph_most_sweeps = std::max(morph_most_sweeps, o.morph_most_sweeps);
}

std::string Table1::serialize() const {
  std::ostringstream o;
  o.precision(17);
  o << poses << ' ' << evaluated << ' ' << single << ' ' << chosen << ' ' << validated << ' ' << morphed << ' '
    << method1_undefined << ' ' << most_rounds << ' ' << int(worst_state_a) << ' ' << int(worst_state_b) << ' '
    << morph_solves << ' ' << morph_unconverged << ' ' << morph_most_sweeps;
  for (const MethodStats* m : {&method1, &method2, &hybrid}) {
    o << ' ' << m->max_error << ' ' << m->sum_error << ' ' << m->max_dd << ' ' << m->sum_dd << ' '
      << m->vertices << ' ' << m->edges << ' ' << m->worst_pose << ' ' << m->worst_a << ' ' << m->worst_b;
  }
  return o.str();
}

Table1 Table1::parse(const std::string& line) {
  std::istringstream in(line);
  Table1 t;
  int a = 0, b = 0;
  in >> t.poses >> t.evaluated >> t.single >> t.chosen >> t.validated >> t.morphed >> t.method1_undefined >>
      t.most_rounds >> a >> b >> t.morph_solves >> t.morph_unconverged >> t.morph_most_sweeps;
  for (MethodStats* m : {&t.method1, &t.method2, &t.hybrid}) {
    in >> m->max_error >> m->sum_error >> m->max_dd >> m->sum_dd >> m->vertices >> m->edges >> m->worst_pose >>
        m->worst_a >> m->worst_b;
  }
  std::string rest;
  if (!in || (in >> rest) || a < 0 || a > 3 || b < 0 || b > 3) {
    throw Error("table", ErrorKind::kInput, "malformed Table 1 record: " + line.substr(0, 80));
  }
  t.worst_state_a = HybridState(a);
  t.worst_state_b = HybridState(b);
  return t;
}

std::string Table1::markdown() const {
  std::ostringstream o;
  o.precision(4);
  o << "| method | max vertex error (cm) | mean vertex error (cm) | max ‖Δd‖ (cm) | mean ‖Δd‖ (cm) |\n"
    << "|---|---|---|---|---|\n";
  auto row = [&](const char* name, const MethodStats& s) {
    o << "| " << name << " | " << 1e2 * s.max_error << " | " << 1e2 * s.mean_error() << " | "
      << 1e2 * s.max_dd << " | " << 1e2 * s.mean_dd() << " |\n";
  };
  row("Method 1", method1);
  row("Method 2", method2);
  row("Hybrid", hybrid);
  const double total = double(single + chosen + validated + morphed);
  o << "\n" << poses << " poses";
  if (evaluated != poses) o << " (vertex errors over " << evaluated << " of them)";
  o << ". Hybrid: " << 100 * double(single) / total << " % single parent, "
    << 100 * double(chosen) / total << " % chosen (several parents, one within 1 cm of Method 2), "
    << 100 * double(validated) / total << " % validated, " << 100 * double(morphed) / total
    << " % morphed; at most " << most_rounds << " rounds. Method 1 undefined (no candidate) on "
    << method1_undefined << " vertex·poses, left out of its row. Hybrid's largest ‖Δd‖: pose "
    << hybrid.worst_pose << ", edge " << hybrid.worst_a << " (" << state_name(worst_state_a) << ") – "
    << hybrid.worst_b << " (" << state_name(worst_state_b) << ").\n";
  o << "Morph: " << morph_solves << " Jacobi solves, at most " << morph_most_sweeps << " sweeps; ";
  if (morph_unconverged == 0) {
    o << "all converged.\n";
  } else {
    o << "**" << morph_unconverged << " stopped at the sweep cap without converging** (their morphed "
      << "vertices carry the last iterate).\n";
  }
  return o.str();
}

std::string Table1::json() const {
  std::ostringstream o;
  o.precision(6);
  auto method = [&](const char* name, const MethodStats& s) {
    o << "  \"" << name << "\": {\"max_error_cm\": " << 1e2 * s.max_error
      << ", \"mean_error_cm\": " << 1e2 * s.mean_error() << ", \"max_dd_cm\": " << 1e2 * s.max_dd
      << ", \"mean_dd_cm\": " << 1e2 * s.mean_dd() << ", \"vertices\": " << s.vertices
      << ", \"edges\": " << s.edges << ", \"max_dd_at\": {\"pose\": " << s.worst_pose
      << ", \"edge\": [" << s.worst_a << ", " << s.worst_b << "]}},\n";
  };
  o << "{\n  \"poses\": " << poses << ", \"evaluated_poses\": " << evaluated << ",\n";
  method("method1", method1);
  method("method2", method2);
  method("hybrid", hybrid);
  o << "  \"hybrid_states\": {\"single\": " << single << ", \"chosen\": " << chosen
    << ", \"validated\": " << validated << ", \"morphed\": " << morphed << "},\n"
    << "  \"hybrid_most_rounds\": " << most_rounds << ",\n  \"method1_undefined\": "
    << method1_undefined << ",\n  \"hybrid_morph\": {\"solves\": " << morph_solves
    << ", \"unconverged\": " << morph_unconverged << ", \"most_sweeps\": " << morph_most_sweeps
    << "},\n  \"hybrid_max_dd_states\": [\"" << state_name(worst_state_a)
    << "\", \"" << state_name(worst_state_b) << "\"]\n}\n";
  return o.str();
}

}  // namespace kdsm::embed
