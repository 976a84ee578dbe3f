// `kdsm eval`: trained networks against the ground truth — the paper's Tables 2 and 3 on
// our data (eval/evaluate.h).
#include <cstdio>
#include <filesystem>

#include "base/error.h"
#include "cli/commands.h"
#include "eval/evaluate.h"

namespace kdsm::cli {

const char* const kEvalHelp =
    "usage: kdsm eval --model MODEL[,MODEL...] --data DIR [--out DIR] [--split train|val|test]\n"
    "                 [--renders K] [--range CM] [--motion-data DIR] [--max-examples N]\n"
    "                 [--backend cpu|vulkan|auto] [--device N] [--quiet]\n"
    "\n"
    "Evaluates trained models (kdsm train; a comma-separated list, e.g. the baseline and the\n"
    "three KDSM variants) on a dataset's split (default test): per example the mean vertex\n"
    "error of the predicted cloth against the ground truth (cm) and the enclosed-volume error\n"
    "with neck, waist and sleeves capped (cm³); mean ± std per model — the paper's Tables 2\n"
    "and 3 — in OUT/eval.md and eval.json (default OUT: DIR/eval); OUT/histogram_<model>.png\n"
    "(Figure 8); OUT/render_NN_rowR.png for K examples (default 4): ground truth and each\n"
    "model, front and back, coloured by per-vertex error up to --range (default 3 cm;\n"
    "Figure 9). --motion-data: a dataset generated from a motion clip (generate --motion) of\n"
    "the same KDSM and cloth, for each model's frame-to-frame jitter against the ground truth's.\n";

int run_eval(Args& args) {
  const std::optional<std::string> model_arg = args.value("--model"), data = args.value("--data"),
                                   out_arg = args.value("--out"), motion = args.value("--motion-data");
  eval::EvalConfig c;
  c.split = args.text("--split", c.split);
  c.renders = args.integer("--renders", c.renders, 0, 1000);
  c.max_examples = args.integer("--max-examples", 0, 0, UINT64_MAX);
  c.render_range_cm = float(args.real("--range", c.render_range_cm, 0.0, 1000.0));
  if (motion) c.motion_data = *motion;
  const bool quiet = args.flag("--quiet");
  const kernels::KernelOptions backend = read_backend_options(args);
  args.finish();
  if (!model_arg || !data) throw Error("cli", ErrorKind::kUsage, "kdsm eval needs --model MODEL[,MODEL...] and --data DIR");
  std::vector<std::filesystem::path> models;
  for (size_t at = 0; at <= model_arg->size();) {
    const size_t comma = std::min(model_arg->find(',', at), model_arg->size());
    if (comma > at) models.emplace_back(model_arg->substr(at, comma - at));
    at = comma + 1;
  }
  const std::filesystem::path out = out_arg ? std::filesystem::path(*out_arg) : std::filesystem::path(*data) / "eval";
  kernels::Kernels k = kernels::make_kernels(backend);
  const eval::EvalReport r = eval::run_eval(c, *data, models, out, k, [&](const std::string& line) {
    if (!quiet) std::fprintf(stderr, "eval: %s\n", line.c_str());
  });
  std::printf("%s\nkdsm eval: %zu models on %zu %s examples → %s\n", r.markdown().c_str(), r.models.size(), r.examples,
              r.split.c_str(), (out / "eval.md").c_str());
  return 0;
}

}  // namespace kdsm::cli
