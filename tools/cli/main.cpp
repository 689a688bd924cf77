// imutext command-line program: argument dispatch and the usage text. Each command is
// in its own file (run.cpp, eval.cpp, validate.cpp, info.cpp, bench.cpp with bench_stream.cpp,
// tokenize.cpp, bank.cpp); option parsing in cli_common.cpp.
#include <cstdio>
#include <exception>
#include <string>

#include "imutext/error.h"
#include "imutext/imutext.h"
#include "kernels/common/quote.h"
#include "tools/cli/cli_common.h"

namespace imutext::cli {

const char* const kUsage = R"(usage:
  imutext run --weights W.safetensors --input IN.safetensors|REC.csv --output OUT.safetensors
              [--mode window|stream|offline] [--labels LABELS.json [--bank B] [--vocab V]] [--dump]
              [--reference REF.safetensors] [--engine fast|plain] [--threads N] [--isa I] [--precision P]
              [--spin-us U] [--calibrate-tpose SECONDS] [--acc-unit g|m/s2] [--acc-frame global|sensor]
              [--world w|enu|nwu|ned] [--facing DEG]
      IN holds `imu` [L,6,12] (normalised, SPEC §1) or `imu_raw` [L,6,12] (raw; normalised
      here), any L >= 1. Modes: window (L = T, one window; offline models read
      label_tokens [N,77] I32, label_group [N] I32, label_time [N] F32), stream (SPEC §8
      online streaming, online models), offline (SPEC §8 offline driver with §5 label
      selection and §7 smoothing; labels from IN: label_tokens, label_group and
      label_span [N,2] frames, -1 -1 = whole sequence, or from --labels: a JSON list of
      {"text", "group", "start"/"end" frames or "start_s"/"end_s" seconds, "tokens"}).
      Default: window when L = T, else stream (online) or offline (offline models).
      OUT holds the outputs of SPEC §9 with L frames (offline: also *_smoothed and
      sim [windows]); --dump adds every intermediate (window mode). --reference
      compares the outputs with a reference export. OUT also holds root_rotmat [L,3,3]
      (for `export`). REC.csv: raw readings, one row per frame and sensor, header
      frame,sensor,qw,qx,qy,qz (or r00..r22),ax,ay,az (docs/recordings.md); raw
      inputs are calibrated with --calibrate-tpose SECONDS (the first SECONDS are a still
      T-pose), --acc-unit (default m/s2) and --acc-frame (default global). --world names
      the axes of the devices' world frame (w: SPEC §7's, y up, the default; enu: x east,
      y north, z up; nwu: x north, y west, z up; ned: x north, y east, z down) and
      --facing DEG where the subject faces in the T-pose (degrees about the up axis,
      counterclockwise seen from above, from that frame's x axis; for w from +z;
      default 0): both need --calibrate-tpose, which then takes the T-pose to SPEC §7's.
      --isa scalar|avx2|avx512|neon|wasm (run, eval, validate, info, bench): the instruction set every
      kernel of the fast engine runs; default the widest this machine has, or the
      IMUTEXT_ISA environment variable. An ISA the machine lacks is an error.
      --precision fp32|bf16|int8 (run, eval, validate, info, bench; fast engine): SPEC §10,
      §11. bf16 rounds every Linear's weights and inputs to bf16 (float32 sums; the rest
      stays float32); int8 quantizes them (weights per output channel at load, inputs per
      row at run time; int32 sums, dequantized to float32); default fp32. Every --isa has
      a bf16 GEMM (vdpbf16ps on AVX512-BF16, elsewhere bf16 widened to float32: the same
      numbers within the bf16 tolerance) and an int8 one (VNNI, AVX-VNNI, vpmaddwd, sdot:
      the same bits; AVX-512 without VNNI runs the AVX2 one).
      --spin-us U (run, eval, bench; fast engine): how long a thread waiting for the
      others or for the next window spins before it sleeps, 0..1000000 (default 100; 0
      never spins: a device pacing windows at 60 Hz saves CPU). Same outputs either way.
      Each command takes only the options its usage line shows; another is an error.
  imutext export --poses OUT.safetensors --format bvh|smpl --output FILE [--skeleton S.safetensors]
      A 24-joint SMPL motion from what `run` wrote (offline: the smoothed pose) or from
      motion.py's truth.safetensors (rot6d): the regressed global rotations made local
      down the SMPL tree, the pelvis from its sensor (root_rotmat), the other joints
      identity, the pelvis position integrated from root_vel, starting at the file's
      root_pos if it has one, else at the rest height over the origin. The skeleton:
      offsets [24,3] of --skeleton S (e.g. a truth file: its subject's), else of the
      poses file, else SMPL's mean body. World frame SPEC §7's (y up, facing +z, as BVH
      and SMPL expect). bvh: SMPL hierarchy and rest offsets (metres), 60 fps, ZYX Euler
      channels. smpl: safetensors with pose [L,24,3] (axis-angle, local), trans [L,3]
      (pelvis position) and joints [L,24,3] (world positions).
  imutext eval --weights W.safetensors --input IMU.safetensors|REC.csv --truth TRUTH.safetensors
               [--labels LABELS.json [--bank B] [--vocab V] | --no-labels] [--calibrate-tpose S]
               [--acc-unit g|m/s2] [--acc-frame global|sensor] [--world w|enu|nwu|ned] [--facing DEG]
               [--precision fp32|bf16|int8] [--threads N] [--isa I] [--spin-us U]
      Runs the model over the sequence (online: SPEC §8 streaming; offline: the SPEC §8
      offline driver, smoothed output, with the labels or none) and compares it with the
      ground truth of tools/reference/motion.py (rot6d, pos [L,15,*], kind [L]): per
      motion kind and overall, SIP error (deg, hips and shoulders), angular error (deg,
      15 joints), position error (cm, root-aligned) and jitter (m/s³, TransPose's). The
      last line is `sip_deg=<a> ang_deg=<b> pos_cm=<c> jitter=<d>`. --calibrate-tpose S:
      the first S seconds are a still T-pose; calibrate the sensor mounting from them
      (model/drivers/calibration.h) and leave them out of the metrics; the input, --acc-unit,
      --acc-frame, --world and --facing as for run. --precision: SPEC §10, §11.
  imutext tokenize --vocab bpe_simple_vocab_16e6.txt.gz [--truncate] TEXT…
      CLIP BPE ids of each TEXT, one line each, SOT … EOT, unpadded. A text over the
      77-token context is an error unless --truncate (then it ends with EOT, as CLIP).
  imutext bank build --weights W.safetensors --labels labels.txt --output bank.safetensors [--vocab V]
                     [--threads N]
      A SPEC §5 label bank: one label per line through the tokenizer and the CLIP tower
      (on N threads, default 2).
  imutext validate --weights W.safetensors --golden G.safetensors [--engine fast|plain] [--threads N] [--isa I] [--precision P]
                   [--int8-golden G8.safetensors]
      Runs the golden's inputs (on the optimised graph, or the plain engine) and prints, per tensor, shape, max abs error and relative
      error max|a-b|/max|ref|; exits 1 when any exceeds the SPEC §9 tolerance (SPEC §10
      in bf16, or against a bf16 golden: 5e-3 bf16 vs bf16, 3e-2 across precisions;
      SPEC §11 in int8 or against an int8 golden: 1e-4 int8 vs int8 on tiny default-init
      models, else 1.5x the int8 golden's recorded distance from float32; rotmat*
      reported but exempt). --precision int8 against a golden that is not int8 reads
      that record from --int8-golden, default G's X.int8.golden.safetensors beside it.
  imutext info --weights W.safetensors [--isa I] [--precision P]
      Prints the configuration, parameter count, packed and arena bytes.
  imutext bench --weights W.safetensors [--threads N] [--runs R] [--labels K] [--profile] [--isa I] [--precision P]
                [--spin-us U] [--no-adapt]
      Times the planned window graph in-process on a fixed input (offline models: K
      bank-style labels, default 8) and prints median and p99 ms per window (and, on N > 1
      threads, how many timed windows the adaptive team ran on one; --no-adapt: always N);
      the last line is `median_ms=<x> p99_ms=<y> gflops=<z>`. --precision fp32,bf16 (a
      list) times each precision in the same run, R windows each (down to a multiple of
      10) in 10 blocks that alternate them, and prints each one's median and its ratio to
      the first (the median of the blocks' ratios); the last line adds `<p>_median_ms=`
      and `<p>_ratio=`. --profile adds a per-op-kind breakdown (GEMM, attention,
      layernorm, element-wise, barrier wait), the time of every op of the plan (its
      weights' name, M x K -> N, GFLOP/s, GB/s read) against its roofline bound (FLOPs at
      the measured FMA peak, or its bytes at the measured read bandwidth of L2 for
      activations and of the level the packed weights stream from), each thread's barrier
      wait after it, and the GEMM time per shape; int8 (--precision int8) also the
      activations' per-row quantization, timed apart inside each GEMM (same outputs).
      --spin-us: how long a waiting thread spins before it sleeps (default 100).
  imutext bench --stream --weights W.safetensors [--threads N] [--hops H] [--realtime S] [--isa I] [--precision P]
                [--spin-us U]
      SPEC §8 streaming of a synthetic 60 Hz sequence (online models): per-hop latency
      (median, p99, max over H hops, default 10000, frames pushed back to back) and
      process CPU time per second of input, back to back and paced in real time for
      S seconds (default 10; 0 skips). --spin-us as above (0: threads never spin).
)";

}  // namespace imutext::cli

int main(int argc, char** argv) {
  using namespace imutext;
  using namespace imutext::cli;
  try {
    const Args a = parse(argc, argv);
    if (a.cmd == "help") {
      std::fputs(kUsage, stdout);
      return 0;
    }
    if (a.cmd == "version") {
      std::printf("imutext %s\n", imutext_version());
      return 0;
    }
    if (!a.pos.empty() && a.cmd != "tokenize" && a.cmd != "bank")
      throw Error("unexpected argument " + quote(a.pos[0]) + " (" + kHelpHint + ")");
    if (a.cmd == "run") return cmd_run(a);
    if (a.cmd == "eval") return cmd_eval(a);
    if (a.cmd == "validate") return cmd_validate(a);
    if (a.cmd == "info") return cmd_info(a);
    if (a.cmd == "bench") return cmd_bench(a);
    if (a.cmd == "tokenize") return cmd_tokenize(a);
    if (a.cmd == "bank") return cmd_bank(a);
    if (a.cmd == "export") return cmd_export(a);
    throw Error("unknown command " + quote(a.cmd) +
                did_you_mean(a.cmd, {"run", "eval", "validate", "info", "bench", "tokenize", "bank", "export"}, "") +
                "; " + kHelpHint);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "imutext: error: %s\n", e.what());
    return 2;
  }
}
