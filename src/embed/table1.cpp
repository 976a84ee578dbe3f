// Table 1's record (methods.h): sums, the text and JSON forms, and the hybrid's state
// and validation-rule names (hybrid.h). Split from methods.cpp and hybrid.cpp so that the dataset record's
// reader (dataset/manifest.cpp) links without the methods.
#include <algorithm>
#include <sstream>

#include "base/error.h"
#include "embed/methods.h"
#include "io/json_write.h"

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

const char* validation_name(HybridValidation v) {
  return v == HybridValidation::kParentNearMorph ? "parent-near-morph" : "morph-near-method2";
}

HybridValidation parse_validation(const std::string& name) {
  for (HybridValidation v : {HybridValidation::kParentNearMorph, HybridValidation::kMorphNearMethod2}) {
    if (name == validation_name(v)) return v;
  }
  throw Error("hybrid", ErrorKind::kUsage, "validation " + name + ": parent-near-morph or morph-near-method2");
}

namespace {

void add_stats(MethodStats& a, const MethodStats& b) {
  a.error_poses += b.error_poses;
  a.dd_poses += b.dd_poses;
  a.sum_pose_max_error += b.sum_pose_max_error;
  a.sum_pose_mean_error += b.sum_pose_mean_error;
  a.max_pose_mean_error = std::max(a.max_pose_mean_error, b.max_pose_mean_error);
  a.sum_pose_max_dd += b.sum_pose_max_dd;
  a.sum_pose_mean_dd += b.sum_pose_mean_dd;
  a.max_pose_mean_dd = std::max(a.max_pose_mean_dd, b.max_pose_mean_dd);
  if (b.max_error > a.max_error) {
    a.worst_error_pose = b.worst_error_pose;
    a.worst_error_vertex = b.worst_error_vertex;
  }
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

// The stats a record carries past its first 13 + 3 × 9 numbers (records written before the
// per-pose terms and the trivial rows end there, and read as having none).
constexpr const char* kRecordV2 = "v2";

}  // namespace

void MethodStats::close_pose() {
  error_poses = vertices > 0;
  sum_pose_max_error = vertices > 0 ? max_error : 0;
  sum_pose_mean_error = max_pose_mean_error = mean_error();
  dd_poses = edges > 0;
  sum_pose_max_dd = edges > 0 ? max_dd : 0;
  sum_pose_mean_dd = max_pose_mean_dd = mean_dd();
}

void Table1::add(const Table1& o) {
  if (o.hybrid.max_dd > hybrid.max_dd) {
    worst_state_a = o.worst_state_a;
    worst_state_b = o.worst_state_b;
  }
  if (o.hybrid.max_error > hybrid.max_error) worst_error_state = o.worst_error_state;
  add_stats(method1, o.method1);
  add_stats(method2, o.method2);
  add_stats(hybrid, o.hybrid);
  add_stats(rest_cloth, o.rest_cloth);
  add_stats(body_weights, o.body_weights);
  poses += o.poses;
  evaluated += o.evaluated;
  single += o.single;
  chosen += o.chosen;
  validated += o.validated;
  morphed += o.morphed;
  guarded += o.guarded;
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
  o << ' ' << kRecordV2 << ' ' << int(worst_error_state) << ' ' << guarded;
  for (const MethodStats* m : {&method1, &method2, &hybrid, &rest_cloth, &body_weights}) {
    o << ' ' << m->worst_error_pose << ' ' << m->worst_error_vertex << ' ' << m->error_poses << ' ' << m->dd_poses << ' ' << m->sum_pose_max_error << ' ' << m->sum_pose_mean_error
      << ' ' << m->max_pose_mean_error << ' ' << m->sum_pose_max_dd << ' ' << m->sum_pose_mean_dd << ' '
      << m->max_pose_mean_dd;
  }
  for (const MethodStats* m : {&rest_cloth, &body_weights}) {
    o << ' ' << m->max_error << ' ' << m->sum_error << ' ' << m->max_dd << ' ' << m->sum_dd << ' ' << m->vertices
      << ' ' << m->edges;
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
  auto malformed = [&] { return Error("table", ErrorKind::kInput, "malformed Table 1 record: " + line.substr(0, 80)); };
  if (!in || a < 0 || a > 3 || b < 0 || b > 3) throw malformed();
  std::string tag;
  if (in >> tag) {  // (a record from before the per-pose terms has none)
    if (tag != kRecordV2) throw malformed();
    int e = 0;
    in >> e >> t.guarded;
    if (e < 0 || e > 3) throw malformed();
    t.worst_error_state = HybridState(e);
    for (MethodStats* m : {&t.method1, &t.method2, &t.hybrid, &t.rest_cloth, &t.body_weights}) {
      in >> m->worst_error_pose >> m->worst_error_vertex >> m->error_poses >> m->dd_poses >> m->sum_pose_max_error >> m->sum_pose_mean_error >>
          m->max_pose_mean_error >> m->sum_pose_max_dd >> m->sum_pose_mean_dd >> m->max_pose_mean_dd;
    }
    for (MethodStats* m : {&t.rest_cloth, &t.body_weights}) {
      in >> m->max_error >> m->sum_error >> m->max_dd >> m->sum_dd >> m->vertices >> m->edges;
    }
    std::string extra;
    if (!in || (in >> extra)) throw malformed();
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
  if (rest_cloth.vertices > 0) row("d = 0 (the rest cloth through the KDSM)", rest_cloth);
  if (body_weights.vertices > 0) {
    o << "| the body's weights (the rest cloth skinned as the body) | " << 1e2 * body_weights.max_error << " | "
      << 1e2 * body_weights.mean_error() << " | — | — |\n";
  }
  o << "\nPooled: the max and mean over every vertex·pose (vertex errors) and edge·pose (‖Δd‖).\n";
  // Per pose: each pose's max and mean, then over the poses.
  if (evaluated > 0) {
    o << "\nPer pose, over the poses (a pose's max and mean, then their mean, or the worst pose's):\n\n"
      << "| method | mean of the poses' max error (cm) | worst pose's mean error (cm) | mean of the poses' mean "
         "error (cm) | mean of the poses' max ‖Δd‖ (cm) | worst pose's mean ‖Δd‖ (cm) | poses |\n"
      << "|---|---|---|---|---|---|---|\n";
    auto per_pose = [&](const char* name, const MethodStats& s, bool dd) {
      auto mean = [](double sum, size_t n) { return n ? sum / double(n) : 0.0; };
      o << "| " << name << " | " << 1e2 * mean(s.sum_pose_max_error, s.error_poses) << " | "
        << 1e2 * s.max_pose_mean_error << " | " << 1e2 * mean(s.sum_pose_mean_error, s.error_poses) << " | ";
      if (dd) {
        o << 1e2 * mean(s.sum_pose_max_dd, s.dd_poses) << " | " << 1e2 * s.max_pose_mean_dd << " | ";
      } else {
        o << "— | — | ";
      }
      o << s.error_poses << " |\n";
    };
    per_pose("Method 1", method1, true);
    per_pose("Method 2", method2, true);
    per_pose("Hybrid", hybrid, true);
    if (rest_cloth.error_poses > 0) per_pose("d = 0 (the rest cloth through the KDSM)", rest_cloth, true);
    if (body_weights.error_poses > 0) per_pose("the body's weights", body_weights, false);
    o << "\nThe worst pose's max is the pooled max. The paper's Table 1 gives \"the maximum L² and L∞ norms\": "
         "read per pose, its max vertex error is the pooled max and its average the worst pose's mean.";
    if (hybrid.error_poses < evaluated) {
      o << " Per-pose terms cover " << hybrid.error_poses << " of the " << evaluated
        << " evaluated poses (records written before they were kept have none).";
    }
    o << "\n";
  }
  const double total = std::max(double(single + chosen + validated + morphed), 1.0);
  o << "\n" << poses << " poses";
  if (evaluated != poses) o << " (vertex errors over " << evaluated << " of them)";
  o << ". Hybrid: " << 100 * double(single) / total << " % single parent, "
    << 100 * double(chosen) / total << " % chosen (several parents, one within " << 100 * threshold
    << " cm of Method 2), " << 100 * double(validated) / total << " % validated ("
    << (validation == HybridValidation::kParentNearMorph ? "a parent within the threshold of the morph"
                                                          : "the morph within the threshold of Method 2")
    << "), " << 100 * double(morphed) / total << " % morphed";
  if (guarded > 0) o << " (" << 100 * double(guarded) / total << " % given Method 2's value by the guard)";
  o << "; at most " << most_rounds << " rounds. Method 1 undefined (no candidate) on "
    << method1_undefined << " vertex·poses, left out of its row. ";
  if (evaluated > 0) {
    o << "Worst vertices: Method 1 pose " << method1.worst_error_pose << " vertex " << method1.worst_error_vertex
      << ", Method 2 pose " << method2.worst_error_pose << " vertex " << method2.worst_error_vertex
      << ", Hybrid pose " << hybrid.worst_error_pose << " vertex " << hybrid.worst_error_vertex << " ("
      << state_name(worst_error_state) << "). ";
  }
  o << "Hybrid's largest ‖Δd‖: pose "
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
  auto cm = [](double v) { return io::json_round(1e2 * v); };
  auto mean = [](double sum, size_t n) { return n ? sum / double(n) : 0.0; };
  const std::pair<const char*, const MethodStats*> rows[] = {{"method1", &method1},
                                                             {"method2", &method2},
                                                             {"hybrid", &hybrid},
                                                             {"rest_cloth_d0", &rest_cloth},
                                                             {"body_weights", &body_weights}};
  io::Json j = {{"poses", poses}, {"evaluated_poses", evaluated}};
  for (const auto& [name, s] : rows) {
    j[name] = {{"max_error_cm", cm(s->max_error)},
               {"mean_error_cm", cm(s->mean_error())},
               {"max_dd_cm", cm(s->max_dd)},
               {"mean_dd_cm", cm(s->mean_dd())},
               {"vertices", s->vertices},
               {"edges", s->edges},
               {"max_dd_at", {{"pose", s->worst_pose}, {"edge", {s->worst_a, s->worst_b}}}},
               {"max_error_at", {{"pose", s->worst_error_pose}, {"vertex", s->worst_error_vertex}}}};
  }
  io::Json per_pose = io::Json::object();
  for (const auto& [name, s] : rows) {
    per_pose[name] = {{"poses", s->error_poses},
                      {"mean_of_max_error_cm", cm(mean(s->sum_pose_max_error, s->error_poses))},
                      {"max_of_mean_error_cm", cm(s->max_pose_mean_error)},
                      {"mean_of_mean_error_cm", cm(mean(s->sum_pose_mean_error, s->error_poses))},
                      {"dd_poses", s->dd_poses},
                      {"mean_of_max_dd_cm", cm(mean(s->sum_pose_max_dd, s->dd_poses))},
                      {"max_of_mean_dd_cm", cm(s->max_pose_mean_dd)}};
  }
  j["per_pose"] = per_pose;
  j["hybrid_states"] = {{"single", single}, {"chosen", chosen}, {"validated", validated}, {"morphed", morphed},
                        {"guarded", guarded}};
  j["hybrid_threshold_cm"] = cm(threshold);
  j["hybrid_validation"] = validation_name(validation);
  j["hybrid_most_rounds"] = most_rounds;
  j["method1_undefined"] = method1_undefined;
  j["hybrid_morph"] = {{"solves", morph_solves}, {"unconverged", morph_unconverged}, {"most_sweeps", morph_most_sweeps}};
  j["hybrid_max_dd_states"] = {state_name(worst_state_a), state_name(worst_state_b)};
  j["hybrid_max_error_state"] = state_name(worst_error_state);
  return io::json_text(j, 2) + "\n";
}

}  // namespace kdsm::embed
