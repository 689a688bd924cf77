// imutext tokenize: CLIP BPE ids of texts.
#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "imutext/error.h"
#include "model/text/tokenizer.h"
#include "tools/cli/cli_common.h"

namespace imutext::cli {

int cmd_tokenize(const Args& a) {
  if (a.pos.empty()) throw Error(std::string("tokenize needs at least one TEXT (") + kHelpHint + ")");
  const ClipTokenizer tok = ClipTokenizer::from_gz(a.need("vocab"));
  for (const std::string& text : a.pos) {
    std::vector<int32_t> ids = tok.tokenize(text, 77, a.has("truncate"));  // throws when too long
    // SOT … EOT unpadded; the length comes from encode(): a text may hold a literal EOT.
    ids.resize(std::min<size_t>(77, tok.encode(text).size() + 2));
    for (size_t i = 0; i < ids.size(); ++i) std::printf(i ? " %d" : "%d", ids[i]);
    std::printf("\n");
  }
  return 0;
}

}  // namespace imutext::cli
