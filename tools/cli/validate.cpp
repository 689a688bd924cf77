// imutext validate: a golden's inputs through an engine, every tensor compared.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "kernels/common/quote.h"
#include "model/drivers/golden.h"
#include "model/io/params.h"
#include "model/io/safetensors.h"
#include "tools/cli/cli_common.h"

namespace imutext::cli {

namespace {

std::string status(const TensorDiff& d) {
  if (!d.problem.empty()) return "FAIL: " + d.problem;
  if (d.exempt) return "exempt (SPEC §10, §11)";
  std::string s = d.ok ? "ok" : "FAIL";
  // Say why a bf16 tolerance is above 5e-3: the golden reproduces itself only so far.
  if (d.tolerance > 5e-3 && d.spread > 0) {
    char buf[96];
    std::snprintf(buf, sizeof buf, " (tol 1.5x the reference's own spread %.2e)", d.spread);
    s += buf;
  }
  return s;
}

void print_diffs(const std::vector<TensorDiff>& diffs) {
  std::printf("%-36s %-16s %12s %12s %10s  %s\n", "tensor", "shape", "max_abs_err", "rel_err", "tol", "status");
  for (const auto& d : diffs)
    std::printf("%-36s %-16s %12.3e %12.3e %10.2e  %s\n", d.name.c_str(), shape_string(d.shape).c_str(), d.max_abs_err,
                d.rel_err, d.tolerance, status(d).c_str());
}

// X.golden.safetensors → X.int8.golden.safetensors ("" for another name).
std::string int8_golden_beside(const std::string& golden) {
  const std::string suffix = ".golden.safetensors";
  if (golden.size() <= suffix.size() || golden.compare(golden.size() - suffix.size(), suffix.size(), suffix) != 0)
    return "";
  return golden.substr(0, golden.size() - suffix.size()) + ".int8" + suffix;
}

}  // namespace

int cmd_validate(const Args& a) {
  const Model model = Model::load(a.need("weights"));
  const SafeTensors golden = SafeTensors::open(a.need("golden"));
  check_golden_for(SafeTensors::open(a.need("weights")), golden);
  const std::string engine = engine_option(a);
  const CompileOptions opt = compile_options(a);
  // An int8 run against a float32 golden takes its SPEC §11 tolerances from the int8
  // golden of the same weights: --int8-golden, else the file beside the golden
  // (X.golden.safetensors → X.int8.golden.safetensors, as make_defaults.sh names them).
  std::optional<SafeTensors> int8_golden;
  const Precision gp = golden_precision(golden);
  if (opt.precision == Precision::kInt8 && gp == Precision::kBf16)  // SPEC §11 judges int8 only against fp32/int8
    throw Error("validate: an int8 run cannot be judged against the bf16 golden " + quote(a.need("golden")) +
                ": SPEC gives no tolerance between int8 and bf16; use the float32 or the int8 golden");
  if (engine != "plain" && opt.precision == Precision::kInt8 && gp != Precision::kInt8) {
    std::string path = a.has("int8-golden") ? a.need("int8-golden") : int8_golden_beside(a.need("golden"));
    if (path.empty() || !std::filesystem::exists(path))
      throw Error(
          "validate: an int8 run against " + quote(a.need("golden")) +
          " (not an int8 golden) is judged by the int8 golden of the same weights (SPEC §11): give it with "
          "--int8-golden" +
          (path.empty() ? std::string() : " (" + quote(path) + " does not exist)") +
          "; tools/reference/export.py --precision int8 writes one, given the export arguments of these weights "
          "(docs/numerics.md)");
    int8_golden.emplace(SafeTensors::open(path));
  } else if (a.has("int8-golden")) {
    throw Error("validate: --int8-golden is for --precision int8 against a golden that is not int8");
  }
  const auto diffs = engine == "plain" ? validate_plain(model, golden)
                                       : validate_session(model, golden, threads_option(a, 2), opt.isa, opt.precision,
                                                          int8_golden ? &*int8_golden : nullptr);
  std::printf("engine: %s, precision %s; golden computed in %s\n",
              engine == "plain" ? "plain (scalar references)" : "fast (planned graph, optimised kernels)",
              precision_name(opt.precision), precision_name(golden_precision(golden)));
  print_diffs(diffs);
  const auto bad = std::count_if(diffs.begin(), diffs.end(), [](const TensorDiff& d) { return !d.ok; });
  double worst = 0;
  for (const auto& d : diffs)
    if (!d.exempt) worst = std::max(worst, d.rel_err);  // exempt tensors are reported, not judged
  std::printf("%zu tensors, %ld above tolerance, worst judged rel_err %.3e\n", diffs.size(), static_cast<long>(bad),
              worst);
  return bad == 0 ? 0 : 1;
}

}  // namespace imutext::cli
