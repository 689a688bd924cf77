#pragma once
// imutext bench --stream: per-hop latency and CPU cost of SPEC §8 streaming.
#include "kernels/common/cpu.h"
#include "model/graph/session.h"
#include "model/io/params.h"

namespace imutext {
// hops: timed hops (≥ 1); realtime_s: seconds of 60 Hz paced input for the CPU-time
// measurement (0: skip); spin_us: SessionOptions::spin_us of every session and stream it
// makes. Prints a report; the last line is machine-readable.
int bench_stream(const Model& model, int threads, int hops, double realtime_s, int spin_us, CompileOptions opt);
}  // namespace imutext
