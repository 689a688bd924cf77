// imutext validate: a golden's inputs through an engine, every tensor compared.
#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "model/drivers/golden.h"
#include "model/io/params.h"
#include "model/io/safetensors.h"
#include "tools/cli/cli_common.h"

namespace imutext::cli {

namespace {

std::string status(const TensorDiff& d) {
  if (!d.problem.empty()) return "FAIL: " + d.problem;
  if (d.exempt) return "exempt (SPEC §10)";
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

}  // namespace

int cmd_validate(const Args& a) {
  const Model model = Model::load(a.need("weights"));
  const SafeTensors golden = SafeTensors::open(a.need("golden"));
  check_golden_for(SafeTensors::open(a.need("weights")), golden);
  const std::string engine = engine_option(a);
  const CompileOptions opt = compile_options(a);
  const auto diffs = engine == "plain" ? validate_plain(model, golden)
                                       : validate_session(model, golden, threads_option(a, 2), opt.isa, opt.precision);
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
