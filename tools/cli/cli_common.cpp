#include "tools/cli/cli_common.h"

#include <algorithm>
#include <cstdlib>
#include <iterator>

#include "model/api/error.h"

namespace imutext::cli {

const std::string& Args::need(const std::string& k) const {
  auto it = opt.find(k);
  if (it == opt.end()) throw Error("missing option --" + k + "\n" + kUsage);
  return it->second;
}

Args parse(int argc, char** argv) {
  if (argc < 2) throw Error(std::string("no command given\n") + kUsage);
  Args a;
  a.cmd = argv[1];
  static const char* kFlags[] = {"dump", "profile", "stream", "truncate"};
  static const char* kValued[] = {"weights", "input",  "output", "golden", "reference", "threads", "isa",  "runs",
                                  "labels",  "engine", "mode",   "hops",   "realtime",  "bank",    "vocab"};
  for (int i = 2; i < argc; ++i) {
    std::string s = argv[i];
    if (s.rfind("--", 0) != 0) {  // positional: `tokenize` texts, `bank build`
      a.pos.push_back(s);
      continue;
    }
    s = s.substr(2);
    if (std::find(std::begin(kFlags), std::end(kFlags), s) != std::end(kFlags)) {
      a.opt[s] = "1";
    } else if (std::find(std::begin(kValued), std::end(kValued), s) != std::end(kValued)) {
      if (i + 1 >= argc) throw Error("option --" + s + " needs a value");
      a.opt[s] = argv[++i];
    } else {
      throw Error("unknown option --" + s + "\n" + kUsage);
    }
  }
  return a;
}

int int_option(const Args& a, const std::string& k, int def, int lo, int hi) {
  if (!a.has(k)) return def;
  const std::string& v = a.opt.at(k);
  char* end = nullptr;
  const long x = std::strtol(v.c_str(), &end, 10);
  if (v.empty() || *end || x < lo || x > hi)
    throw Error("--" + k + " must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got '" +
                v + "'");
  return static_cast<int>(x);
}

std::string engine_option(const Args& a) {
  const std::string engine = a.has("engine") ? a.opt.at("engine") : "fast";
  if (engine != "fast" && engine != "plain") throw Error("--engine must be fast or plain, got '" + engine + "'");
  return engine;
}

Isa isa_option(const Args& a) {
  if (!a.has("isa")) return best_isa();
  const std::string& v = a.opt.at("isa");
  for (Isa i : kAllIsas) {
    if (v != isa_name(i)) continue;
    if (!isa_supported(i)) throw Error("--isa " + v + ": this machine cannot run " + v + " code");
    return i;
  }
  throw Error("--isa must be scalar, avx2, avx512 or neon, got '" + v + "'");
}

}  // namespace imutext::cli
