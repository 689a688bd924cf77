#pragma once
#include <array>
// Shared parts of the imutext command-line program: the parsed arguments, option
// helpers, and one entry point per command (one file each: run.cpp, validate.cpp,
// info.cpp, bench.cpp, tokenize.cpp, bank.cpp; main.cpp dispatches).
#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "kernels/common/cpu.h"
#include "model/drivers/calibration.h"
#include "model/drivers/sequence.h"
#include "model/drivers/smpl.h"
#include "model/graph/session.h"
#include "model/io/config.h"
#include "model/io/params.h"
#include "model/io/safetensors.h"

namespace imutext::cli {

// The usage text (main.cpp); errors about arguments end with it.
extern const char* const kUsage;
extern const char* const kHelpHint;  // where a usage error points the user
// " (did you mean <prefix><name>?)" for the name nearest s, or "" when none is near.
std::string did_you_mean(const std::string& s, const std::vector<std::string>& names, const std::string& prefix);

struct Args {
  std::string cmd;
  std::map<std::string, std::string> opt;
  std::vector<std::string> pos;  // positional arguments (tokenize TEXT…, bank build)
  bool has(const std::string& k) const { return opt.count(k) != 0; }
  // The value of --k; throws Error("missing option --k" + usage) when absent.
  const std::string& need(const std::string& k) const;
};

// argv[1] is the command; flags and valued options as the usage lists them; anything
// not starting with "--" is positional. Throws Error on an unknown option or a
// valued option without a value.
Args parse(int argc, char** argv);

// --k as an integer in [lo, hi], def when absent; throws Error naming the option.
int int_option(const Args& a, const std::string& k, int def, int lo, int hi);
// --spin-us: SessionOptions::spin_us, default team::kDefaultSpinUs, at most
// team::kMaxSpinUs (the bound the C API and the Python module check).
int spin_option(const Args& a);
// --threads (1..256, default def): more than the machine's cores runs on the cores, with a note.
int threads_option(const Args& a, int def);
// --output, refused when it names the same file as an input option (--weights, --input, …).
const std::string& output_option(const Args& a);
// --engine: "fast" (default) or "plain"; throws Error on anything else.
std::string engine_option(const Args& a);
// --isa: the ISA every kernel of the compiled model runs (scalar | avx2 | avx512);
// default best_isa() (the widest here, or IMUTEXT_ISA). Throws Error naming the value
// when it is unknown or this machine cannot run it (no silent fallback).
Isa isa_option(const Args& a);
// --precision fp32 (default) | bf16 (SPEC §10) with --isa: what the fast engine is
// compiled for. Throws Error on an unknown value, and on bf16 with --engine plain (the
// plain engine is the float32 reference); a bf16 request this machine has no GEMM for
// fails at compile (std::invalid_argument naming it), never runs as float32.
CompileOptions compile_options(const Args& a);

// --acc-unit g|m/s2 (default m/s2) and --acc-frame global|sensor (default global): how a
// recording's accelerations are given. Throws Error naming the option.
CalibrationOptions calibration_options(const Args& a);

// The sequence input of `run` and `eval`: a CSV recording (model/io/recording.h; told
// from safetensors by its content, whatever the file is called) or a safetensors file
// with `imu` [L,6,12] (normalised) or `imu_raw` [L,6,12]. Raw readings pass through the
// calibration of calibrate_recording() when the file is a recording or any of
// --calibrate-tpose SECONDS (the first SECONDS·60 frames are the T-pose), --acc-unit,
// --acc-frame, --world, --facing is given, then SPEC §1 normalisation. Every frame is validated (naming
// file, frame and sensor).
struct ImuInput {
  std::string path, source;         // as given; as messages show it
  std::optional<SafeTensors> file;  // the safetensors input (labels may come from it)
  bool csv = false, raw = false, calibrate = false;
  std::string name;  // the safetensors tensor read: imu or imu_raw
  CalibrationOptions calibration;
  int64_t frames = 0;
  int64_t tpose = 0;                                      // --calibrate-tpose frames at the start (0: none)
  std::array<float, 9> world{1, 0, 0, 0, 1, 0, 0, 0, 1};  // R_WI of --world/--facing (vendor_world)
  std::vector<float> imu;                                 // [frames, 6, 12] normalised (read_imu_input)
};
// The whole input in memory.
ImuInput read_imu_input(const Args& a, const Config& cfg, const std::string& path);
// The same in bounded memory: open_imu_input checks the file and counts its frames (a
// CSV is read through once for that, every row checked); for_each_input_frame then
// gives each normalised frame [6, 12] in order, holding only the T-pose frames a
// calibration needs before its first conversion.
ImuInput open_imu_input(const Args& a, const Config& cfg, const std::string& path);
void for_each_input_frame(const ImuInput& in, const Config& cfg,
                          const std::function<void(int64_t t, const float* imu)>& fn);
// Every frame of an opened input into in.imu.
void load_imu(ImuInput& in, const Config& cfg);
// A file with both 'imu' and 'imu_raw' (a golden) is read as 'imu': frame t of the two
// must be the same reading (SPEC §1 normalisation of imu_raw), or which is meant is unknown.
void check_imu_matches_raw(const Config& cfg, const float* imu, const float* raw, int64_t t, const std::string& src);

// Labels without tokens get CLIP features from --bank, else the tokenizer (--vocab) and
// the model's CLIP tower, through one LabelEncoder (cache: each text encoded once).
void resolve_label_features(const Model& model, const Args& a, std::vector<SequenceLabel>& labels, int threads);

int cmd_run(const Args& a);
// run --mode stream on the fast engine in bounded memory (run_stream.cpp).
int run_streamed(const Args& a, const Model& model, std::shared_ptr<const CompiledModel> cm, const ImuInput& input,
                 const std::string& out_path, int threads, int spin);
int cmd_eval(const Args& a);
int cmd_validate(const Args& a);
int cmd_info(const Args& a);
int cmd_bench(const Args& a);
int cmd_tokenize(const Args& a);
int cmd_bank(const Args& a);
int cmd_export(const Args& a);

// What `imutext run` wrote, or motion.py's truth (rot6d instead of rotmat, with the
// subject's root_rotmat, root_pos and offsets), as `export` animates it (export.cpp;
// the web engine draws the truth with it). skeleton_path: --skeleton, or "".
smpl::Motion read_motion(const std::string& path, const std::string& skeleton_path);

}  // namespace imutext::cli
