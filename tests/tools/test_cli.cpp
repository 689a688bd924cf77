// The imutext command-line program, run as a user would: exit codes, messages, files.
#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <regex>
#include <sstream>
#include <string>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "imutext/imutext.h"
#include "model/drivers/golden.h"
#include "model/io/safetensors.h"
#include "tests/support/test_util.h"

namespace imutext {
namespace {

const std::string kDir = IMUTEXT_WEIGHTS_DIR;
const std::string kCli = IMUTEXT_CLI;

using Result = CliResult;
using cli::have;
using cli::sh;
std::string tmp(const std::string& name) { return cli::tmp("imutext_cli_", name); }

// `imutext args` exits 2 (a usage error) with `message` in its output.
void fails(const std::string& args, const std::string& message) {
  const Result r = sh(args);
  EXPECT_EQ(r.code, 2) << args << "\n" << r.out;
  EXPECT_NE(r.out.find(message), std::string::npos) << args << "\n" << r.out;
}

TEST(Cli, ValidatePassesOnGolden) {
  if (!have("tiny_offline_stress.golden.safetensors")) GTEST_SKIP() << "no tiny golden";
  const Result r = sh("validate --weights " + kDir + "/tiny_offline_stress.safetensors --golden " + kDir +
                      "/tiny_offline_stress.golden.safetensors");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("0 above tolerance"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("fusion.blocks.1.out"), std::string::npos) << r.out;
}

// Another model's golden is named as such, in one line, not as a table of FAIL lines
// (23 of them before): other weights of the same configuration by the digest export.py
// records (computed again here from the file: Python's and C++'s digests agree, or the
// first validate would fail), another configuration by imutext.config.
TEST(Cli, ValidateNamesAGoldenOfOtherWeights) {
  const std::string g = kDir + "/tiny_online_default.golden.safetensors";
  EXPECT_EQ(sh("validate --weights " + kDir + "/tiny_online_default.safetensors --golden " + g).code, 0);
  fails("validate --weights " + kDir + "/tiny_online_stress.safetensors --golden " + g,
        "a golden of other weights: its imutext.weights_digest");
  fails("validate --weights " + kDir + "/tiny_offline_stress.safetensors --golden " + g,
        "a golden of another configuration than");
  const Result r = sh("validate --weights " + kDir + "/tiny_online_stress.safetensors --golden " + g);
  EXPECT_EQ(r.out.find("FAIL"), std::string::npos) << r.out;
}

TEST(Cli, ValidateFailsOnPerturbedGolden) {
  if (!have("tiny_online_default.golden.safetensors")) GTEST_SKIP() << "no tiny golden";
  // Copy the golden with one element of htt.out moved by 1% of the tensor's range.
  const SafeTensors g = SafeTensors::open(kDir + "/tiny_online_default.golden.safetensors");
  SafeTensorsWriter w;
  for (const auto& [k, v] : g.metadata()) w.set_metadata(k, v);
  for (const std::string& n : g.names()) {
    const auto& info = g.info(n);
    if (info.dtype == DType::I32) {
      w.add_i32(n, info.shape, g.to_i32(n));
      continue;
    }
    std::vector<float> d = g.to_f32(n);
    if (n == "htt.out") {
      float mx = 0;
      for (float v : d) mx = std::max(mx, std::fabs(v));
      d[17] += 0.01f * mx;
    }
    w.add_f32(n, info.shape, d);
  }
  const std::string bad = tmp("perturbed.golden.safetensors");
  w.write(bad);
  const Result r = sh("validate --weights " + kDir + "/tiny_online_default.safetensors --golden " + bad);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("FAIL"), std::string::npos) << r.out;
}

TEST(Cli, RunWindowWritesEveryOutput) {
  if (!have("tiny_offline_default.golden.safetensors")) GTEST_SKIP() << "no tiny golden";
  const std::string out = tmp("window_out.safetensors");
  const Result r = sh("run --weights " + kDir + "/tiny_offline_default.safetensors --input " + kDir +
                      "/tiny_offline_default.golden.safetensors --output " + out + " --reference " + kDir +
                      "/tiny_offline_default.golden.safetensors");
  ASSERT_EQ(r.code, 0) << r.out;
  const SafeTensors o = SafeTensors::open(out);
  for (const char* n : {"sigma", "rot6d", "rotmat", "pos", "root_vel", "sim", "rot6d_smoothed"})
    EXPECT_TRUE(o.has(n)) << n;
  EXPECT_EQ(shape_string(o.info("rotmat").shape), "[80, 15, 3, 3]");
}

// --dump writes every traced intermediate once, and each equals the PyTorch golden's
// tensor of the same name (the plain engine: 1e-4, rotmat* 1e-3).
TEST(Cli, RunDumpWritesEveryGoldenTensor) {
  for (const std::string stem : {"tiny_online_default", "tiny_offline_stress"}) {
    const std::string golden = kDir + "/" + stem + ".golden.safetensors", out = tmp(stem + "_dump.safetensors");
    const Result r =
        sh("run --weights " + kDir + "/" + stem + ".safetensors --input " + golden + " --output " + out + " --dump");
    ASSERT_EQ(r.code, 0) << r.out;
    const SafeTensors o = SafeTensors::open(out), g = SafeTensors::open(golden);
    int compared = 0;
    for (const std::string& n : g.names()) {
      if (n == "imu" || n == "imu_raw" || n.starts_with("label_")) continue;
      ASSERT_TRUE(o.has(n)) << stem << ": the dump lacks " << n;
      ASSERT_EQ(o.info(n).shape, g.info(n).shape) << n;
      const std::vector<float> a = o.to_f32(n), b = g.to_f32(n);
      double err = 0, scale = 0;
      for (size_t i = 0; i < a.size(); ++i)
        err = std::max(err, std::fabs(double(a[i]) - b[i])), scale = std::max(scale, std::fabs(double(b[i])));
      EXPECT_LE(err, (n.starts_with("rotmat") ? 1e-3 : 1e-4) * std::max(scale, 1e-30)) << stem << ": " << n;
      ++compared;
    }
    EXPECT_GT(compared, 20) << stem;
  }
}

// No control byte of what the user typed reaches the terminal: every byte outside
// printable ASCII is escaped (\xNN) in a message (the usage text is UTF-8 of ours), whatever they typed: the path, an
// option's value, an option's name, the command.
TEST(Cli, UserSuppliedBytesAreEscaped) {
  const std::string esc = "\x1b[31m", w = kDir + "/tiny_online_default.safetensors";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"info --weights 'w/evil" + esc + "name\n.safetensors'", "w/evil\\x1b[31mname\\x0a.safetensors"},
      {"run --weights " + w + " --input " + kDir + "/sample_imu.safetensors --output /tmp/x.safetensors --threads '2" +
           esc + "'",
       "got '2\\x1b[31m'"},
      {"'ru" + esc + "n'", "unknown command 'ru\\x1b[31mn'"},
      {"run '--x" + esc + "'", "unknown option --x\\x1b[31m"},
      {"run --weights " + w + " --input '/no/such" + esc + ".csv' --output /tmp/x.safetensors",
       "/no/such\\x1b[31m.csv"},
      {"run --weights " + w + " --input " + kDir + "/sample_imu.safetensors --output /tmp/x.safetensors --mode '" +
           esc + "'",
       "got '\\x1b[31m'"},
  };
  for (const auto& [args, want] : cases) {
    const Result r = sh(args);
    EXPECT_EQ(r.code, 2) << args;
    for (size_t i = 0; i < r.out.size(); ++i) {
      const auto c = static_cast<unsigned char>(r.out[i]);
      ASSERT_TRUE(c == '\n' || (c >= 0x20 && c != 0x7f)) << args << ": raw control byte " << int(c) << " at " << i;
    }
    EXPECT_NE(r.out.find(want), std::string::npos) << args << "\n" << r.out;
  }
}

// A file with both 'imu' and 'imu_raw' is read as 'imu' only when the two are the same
// readings (a golden); otherwise which one is meant is unknown, and it is refused.
TEST(Cli, InputWithDisagreeingImuAndImuRawIsRefused) {
  const std::string golden = kDir + "/tiny_online_default.golden.safetensors";
  const SafeTensors g = SafeTensors::open(golden);
  SafeTensorsWriter w;
  std::vector<float> imu = g.to_f32("imu");
  imu[5 * 72 + 1] += 0.25f;  // frame 5, the root's acceleration (y)
  w.add_f32("imu", g.info("imu").shape, imu);
  w.add_f32("imu_raw", g.info("imu_raw").shape, g.to_f32("imu_raw"));
  const std::string bad = tmp("imu_and_raw.safetensors");
  w.write(bad);
  const std::string cmd = "run --weights " + kDir + "/tiny_online_default.safetensors --output " +
                          tmp("imu_and_raw_out.safetensors") + " --input ";
  const Result r = sh(cmd + bad);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("holds both 'imu' and 'imu_raw', and frame 5 of 'imu' is not the normalised 'imu_raw'"),
            std::string::npos)
      << r.out;
  EXPECT_EQ(sh(cmd + golden).code, 0);  // a golden's two agree
}

// --output naming an input file (the same path, another spelling of it, a link to it)
// is refused before anything is written: the model file stays as it was.
TEST(Cli, OutputNamingAnInputIsRefused) {
  const std::string w = tmp("own_weights.safetensors"), link = tmp("own_weights_link.safetensors");
  std::filesystem::copy_file(kDir + "/tiny_online_default.safetensors", w,
                             std::filesystem::copy_options::overwrite_existing);
  std::filesystem::remove(link);
  std::filesystem::create_symlink(w, link);
  const std::string in = " --input " + kDir + "/sample_imu.safetensors";
  const std::string parent = std::filesystem::path(w).parent_path().string();
  const std::string other_spelling = parent + "/../" + std::filesystem::path(parent).filename().string() + "/" +
                                     std::filesystem::path(w).filename().string();
  for (const std::string& out : {w, other_spelling, link}) {
    fails("run --weights " + w + in + " --output " + out, "is the --weights file: it would be overwritten");
    fails("run --weights " + kDir + "/tiny_online_default.safetensors --input " + w + " --output " + out,
          "is the --input file");
  }
  const Result same = sh("info --weights " + w);
  EXPECT_EQ(same.code, 0) << same.out;  // still a model file
  std::ifstream a(w, std::ios::binary), b(kDir + "/tiny_online_default.safetensors", std::ios::binary);
  EXPECT_TRUE(std::equal(std::istreambuf_iterator<char>(a), {}, std::istreambuf_iterator<char>(b)));
}

// More threads than cores run on the cores, with a note (a 256-thread team on two
// cores took 16 s of wall time for a 0.15 ms window).
TEST(Cli, TeamLargerThanTheCoresRunsOnTheCores) {
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const Result r = sh("run --weights " + kDir + "/tiny_online_default.safetensors --input " + kDir +
                      "/sample_imu.safetensors --output " + tmp("many_threads.safetensors") + " --threads 256");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("--threads 256 is more than the " + std::to_string(cores) + " cores here; running " +
                       std::to_string(cores)),
            std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find(std::to_string(cores) + (cores == 1 ? " thread)" : " threads)")), std::string::npos) << r.out;
}

// A usage error is one line naming the problem and the nearest name, never the whole
// usage text; --help and --version answer.
TEST(Cli, UsageErrorsAreOneLineAndSuggest) {
  const std::string w = kDir + "/tiny_online_default.safetensors";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"runn", "unknown command 'runn' (did you mean run?)"},
      {"run --wieghts " + w, "unknown option --wieghts (did you mean --weights?)"},
      {"bench --weights " + w + " --threds 2", "unknown option --threds (did you mean --threads?)"},
      {"run --weights " + w, "missing option --input"},
      {"frobnicate", "unknown command 'frobnicate';"},
      {"", "no command given"},
  };
  for (const auto& [args, want] : cases) {
    const Result r = sh(args);
    EXPECT_EQ(r.code, 2) << args;
    EXPECT_NE(r.out.find(want), std::string::npos) << args << "\n" << r.out;
    EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << args << "\n" << r.out;
    EXPECT_NE(r.out.find("`imutext help`"), std::string::npos) << r.out;
  }
  EXPECT_EQ(sh("frobnicate").out.find("did you mean"), std::string::npos);  // nothing near
  for (const std::string args : {"help", "--help", "-h", "run --help", "bench -h"}) {
    const Result r = sh(args);
    EXPECT_EQ(r.code, 0) << args;
    EXPECT_EQ(r.out.rfind("usage:", 0), 0u) << args << "\n" << r.out;
  }
  for (const std::string args : {"--version", "version"}) {
    const Result r = sh(args);
    EXPECT_EQ(r.code, 0) << args;
    EXPECT_EQ(r.out, std::string("imutext ") + IMUTEXT_VERSION_STRING + "\n");  // the header's, one place
  }
  if (have("trained_offline.safetensors")) {  // bank-only: no CLIP tower to build a bank with
    const std::string labels = tmp("bank_labels.txt");
    std::ofstream(labels) << "walk\n";
    fails("bank build --weights " + kDir + "/trained_offline.safetensors --labels " + labels + " --output " +
              tmp("bank_out.safetensors"),
          "a bank-only model (no text.clip.* weights)");
  }
}

// A label the bank lacks, with no tokenizer to encode it: the message names the labels
// file as well as the label.
TEST(Cli, LabelErrorsNameTheLabelsFile) {
  if (!have("trained_offline.safetensors") || !have("heldout/imu.safetensors")) GTEST_SKIP() << "no trained files";
  const std::string labels = tmp("unknown_label.json");
  std::ofstream(labels) << R"([{"text": "juggle three balls", "group": 0}])";
  fails("run --mode offline --weights " + kDir + "/trained_offline.safetensors --bank " + kDir +
            "/trained_offline.bank.safetensors --input " + kDir + "/heldout/imu.safetensors --output " +
            tmp("unknown_label_out.safetensors") + " --labels " + labels,
        labels + ": label 'juggle three balls' is not in the label bank");
}

TEST(Cli, RunStreamsSampleAgainstReference) {
  if (!have("sample_imu.ref.tiny_online_default.safetensors")) GTEST_SKIP() << "no sample reference";
  const std::string out = tmp("stream_out.safetensors");
  const Result r = sh("run --weights " + kDir + "/tiny_online_default.safetensors --input " + kDir +
                      "/sample_imu.safetensors --output " + out + " --reference " + kDir +
                      "/sample_imu.ref.tiny_online_default.safetensors");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("within SPEC tolerance"), std::string::npos) << r.out;
  const SafeTensors o = SafeTensors::open(out);
  const SafeTensors in = SafeTensors::open(kDir + "/sample_imu.safetensors");
  EXPECT_EQ(o.info("rot6d").shape[0], in.info("imu_raw").shape[0]);
}

TEST(Cli, ErrorsNameTheProblem) {
  Result r = sh("run --weights /nonexistent/w.safetensors --input x --output y");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("/nonexistent/w.safetensors"), std::string::npos) << r.out;
  r = sh("frobnicate");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("unknown command 'frobnicate'"), std::string::npos) << r.out;
  r = sh("bench --weights " + kDir + "/tiny_online_default.safetensors --threads zero");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("--threads"), std::string::npos) << r.out;
  r = sh("run --weights " + kDir + "/tiny_online_default.safetensors");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("missing option --input"), std::string::npos) << r.out;
}

// Every command takes only its own options: one it does not read is an error naming
// the command (it used to be ignored: `info --runs 5` ran, `run --spin-us 0` spun).
TEST(Cli, OptionsBelongToTheirCommand) {
  if (!have("sample_imu.ref.tiny_online_default.safetensors")) GTEST_SKIP() << "no sample reference";
  const std::string w = kDir + "/tiny_online_default.safetensors";
  const std::string run = "run --weights " + w + " --input " + kDir + "/sample_imu.safetensors --output ";
  fails("info --weights " + w + " --runs 5", "--runs is not an option of `imutext info` (it takes --weights");
  fails("tokenize --weights " + w + " walk", "--weights is not an option of `imutext tokenize`");
  fails("validate --weights " + w + " --golden g --spin-us 0", "--spin-us is not an option of `imutext validate`");
  fails("bench --weights " + w + " --hops 5", "--hops is for --stream");
  fails("bench --stream --weights " + w + " --profile", "--profile is for window benchmarks, not --stream");
  fails(run + tmp("x.safetensors") + " --engine plain --spin-us 0", "--spin-us is how the fast engine's threads wait");
  fails(run + tmp("x.safetensors") + " --spin-us 2000000", "--spin-us must be an integer in [0, 1000000]");
  fails("run --frobnicate 1", "unknown option --frobnicate");
  // --spin-us changes how threads wait, not what they compute: the same bytes as the
  // default spin, both against the PyTorch reference.
  const std::string a = tmp("spin_default.safetensors"), b = tmp("spin_0.safetensors");
  const std::string ref = " --threads 2 --reference " + kDir + "/sample_imu.ref.tiny_online_default.safetensors";
  const Result ra = sh(run + a + ref), rb = sh(run + b + ref + " --spin-us 0");
  ASSERT_EQ(ra.code, 0) << ra.out;
  ASSERT_EQ(rb.code, 0) << rb.out;
  const SafeTensors oa = SafeTensors::open(a), ob = SafeTensors::open(b);
  ASSERT_EQ(oa.names(), ob.names());
  for (const std::string& n : oa.names()) EXPECT_EQ(oa.to_f32(n), ob.to_f32(n)) << n;
}

// The usage text and the commands' option lists agree: every option a command's
// synopsis shows (`imutext help`) is one the command takes.
TEST(Cli, EveryOptionTheUsageShowsIsTaken) {
  const Result help = sh("help");
  ASSERT_EQ(help.code, 0) << help.out;
  std::istringstream in(help.out);
  std::string line, cmd;
  int checked = 0;
  while (std::getline(in, line)) {
    const bool synopsis = line.rfind("  imutext ", 0) == 0;
    const size_t first = line.find_first_not_of(' ');
    if (synopsis)
      cmd = line.substr(10, line.find(' ', 10) - 10);
    else if (cmd.empty() || first == std::string::npos || first < 10 || (line[first] != '[' && line[first] != '-'))
      cmd.clear();  // past the synopsis: the description
    if (cmd.empty()) continue;
    for (size_t at = line.find("--"); at != std::string::npos; at = line.find("--", at + 2)) {
      size_t end = at + 2;
      while (end < line.size() && (std::isalnum(static_cast<unsigned char>(line[end])) || line[end] == '-')) ++end;
      const std::string opt = line.substr(at, end - at);
      const Result r = sh(cmd + " " + opt + " 1");
      EXPECT_EQ(r.out.find("is not an option of"), std::string::npos) << "imutext " << cmd << " " << opt << ":\n"
                                                                      << r.out;
      ++checked;
    }
  }
  EXPECT_GE(checked, 50) << help.out;
}

TEST(Cli, BenchPrintsMachineReadableLastLine) {
  if (!have("tiny_online_default.safetensors")) GTEST_SKIP() << "no tiny model";
  const Result r = sh("bench --weights " + kDir + "/tiny_online_default.safetensors --runs 20 --threads 1");
  ASSERT_EQ(r.code, 0) << r.out;
  const auto last = r.out.substr(r.out.rfind("median_ms="));
  EXPECT_NE(last.find("p99_ms="), std::string::npos) << r.out;
  EXPECT_NE(last.find("gflops="), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("timed windows ran on one thread"), std::string::npos) << "1 thread: no adaptive line";
  // 2 threads: how many timed windows the adaptive team ran alone (the team's own count)
  const Result r2 = sh("bench --weights " + kDir + "/tiny_online_default.safetensors --runs 20 --threads 2");
  ASSERT_EQ(r2.code, 0) << r2.out;
  unsigned long solo = 1000;
  int timed = 0;
  const size_t at = r2.out.find("threads  ");
  ASSERT_NE(at, std::string::npos) << r2.out;
  ASSERT_EQ(std::sscanf(r2.out.c_str() + at, "threads  %lu of the %d timed windows", &solo, &timed), 2) << r2.out;
  EXPECT_EQ(timed, 20);
  EXPECT_LE(solo, 20u);
}

const std::string kClip = std::string(IMUTEXT_SHARED_DIR) + "/data/clip";

TEST(Cli, TokenizeMatchesClipCases) {
  if (!std::filesystem::exists(kClip + "/tokenizer_cases.json")) GTEST_SKIP() << "no " << kClip;
  std::ifstream f(kClip + "/tokenizer_cases.json");
  const auto cases = nlohmann::json::parse(f)["cases"];
  std::string args, want;
  int n = 0;
  for (const auto& c : cases) {
    if (c["ids"].size() > 77 || n == 12) continue;
    const std::string text = c["text"];
    if (text.find('\'') != std::string::npos || text.find('\\') != std::string::npos)
      continue;  // keep the shell quoting simple
    args += " '" + text + "'";
    for (size_t i = 0; i < c["ids"].size(); ++i) want += (i ? " " : "") + std::to_string(c["ids"][i].get<int>());
    want += "\n";
    ++n;
  }
  const Result r = sh("tokenize --vocab " + kClip + "/bpe_simple_vocab_16e6.txt.gz" + args);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(r.out, want);
  const Result none = sh("tokenize --vocab " + kClip + "/bpe_simple_vocab_16e6.txt.gz");
  EXPECT_EQ(none.code, 2);
}

TEST(Cli, BankBuildEqualsReferenceBuilderAndFeedsRun) {
  const std::string ref_bank = kDir + "/base_offline.bank.safetensors";
  if (!have("base_offline.bank.safetensors") || !std::filesystem::exists(kClip))
    GTEST_SKIP() << "needs command 1's base files";
  const std::string vocab = kClip + "/bpe_simple_vocab_16e6.txt.gz", bank = tmp("cpp.bank.safetensors");
  Result r = sh("bank build --weights " + kDir + "/base_offline.safetensors --labels " + kDir +
                "/sample_labels.txt --output " + bank + " --vocab " + vocab);
  ASSERT_EQ(r.code, 0) << r.out;
  const SafeTensors a = SafeTensors::open(bank), b = SafeTensors::open(ref_bank);
  EXPECT_EQ(nlohmann::json::parse(a.metadata_value("imutext.bank_labels")),
            nlohmann::json::parse(b.metadata_value("imutext.bank_labels")));
  EXPECT_EQ(a.metadata_value("imutext.clip_digest"), b.metadata_value("imutext.clip_digest"));
  const auto fa = a.to_f32("bank.features"), fb = b.to_f32("bank.features");
  ASSERT_EQ(fa.size(), fb.size());
  EXPECT_LT(compare_tensor("bank", {}, fa.data(), fb.data(), static_cast<int64_t>(fa.size())).rel_err, 1e-4);
  // Labels as text: from the bank, or through the tokenizer and tower: same poses.
  const std::string js = tmp("text_labels.json");
  std::ofstream(js) << R"([{"text": "walk", "group": "frame", "start_s": 0.0, "end_s": 2.5},
    {"text": "turn left", "group": "frame", "start_s": 2.5, "end_s": 4.0},
    {"text": "a person walks in a circle and waves", "group": "sequence"}])";
  const std::string base =
      "run --weights " + kDir + "/base_offline.safetensors --input " + kDir + "/sample_imu.safetensors --labels " + js;
  r = sh(base + " --bank " + bank + " --output " + tmp("ob.safetensors"));
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("3 from the bank"), std::string::npos) << r.out;
  r = sh(base + " --vocab " + vocab + " --output " + tmp("ot.safetensors"));
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("3 through the CLIP tower"), std::string::npos) << r.out;
  const SafeTensors ob = SafeTensors::open(tmp("ob.safetensors")), ot = SafeTensors::open(tmp("ot.safetensors"));
  for (const char* n : {"rot6d_smoothed", "sim"}) {
    const auto x = ob.to_f32(n), y = ot.to_f32(n);
    EXPECT_LT(compare_tensor(n, {}, x.data(), y.data(), static_cast<int64_t>(x.size())).rel_err, 1e-4) << n;
  }
  r = sh(base + " --output " + tmp("on.safetensors"));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("'walk'"), std::string::npos) << r.out;
}

// --isa picks the ISA of every kernel of the fast engine; bad or unsupported names are
// errors, never a silent fallback.
TEST(Cli, IsaOptionCompilesForThatIsa) {
  const std::string w = kDir + "/tiny_online_stress";
  for (Isa i : kAllIsas) {
    const std::string isa(isa_name(i));
    if (!isa_supported(i)) {
      const Result no = sh("info --weights " + w + ".safetensors --isa " + isa);
      EXPECT_EQ(no.code, 2) << isa;
      EXPECT_NE(no.out.find("this machine cannot run " + isa + " code"), std::string::npos) << no.out;
      continue;
    }
    const Result v = sh("validate --weights " + w + ".safetensors --golden " + w + ".golden.safetensors --isa " + isa);
    EXPECT_EQ(v.code, 0) << isa << "\n" << v.out;
    const Result info = sh("info --weights " + w + ".safetensors --isa " + isa);
    EXPECT_NE(info.out.find(std::string("(") + isa + " f32 panels"), std::string::npos) << info.out;
    const Result b = sh("bench --weights " + w + ".safetensors --runs 3 --threads 1 --isa " + isa);
    EXPECT_NE(b.out.find(std::string("isa      ") + isa + ","), std::string::npos) << b.out;
  }
  const Result bad = sh("bench --weights " + w + ".safetensors --isa sse9");
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.out.find("--isa must be scalar, avx2, avx512, neon or wasm, got 'sse9'"), std::string::npos) << bad.out;
}

// IMUTEXT_ISA sets only the default: an unknown value warns (the variable, the names,
// the value) and the widest ISA runs.
TEST(Cli, ImutextIsaBogusWarnsAndRunsTheWidest) {
  const Result r = run_cli("IMUTEXT_ISA=bogus " + kCli, "info --weights " + kDir + "/tiny_online_stress.safetensors");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("imutext: IMUTEXT_ISA must be scalar, avx2, avx512, neon or wasm, got 'bogus'; using "),
            std::string::npos)
      << r.out;
}

// bench --profile: every op of the plan gets a row with its roofline bound, and a GEMM's
// bound is at least its FLOPs at the peak the run printed (2·M·K·N over threads × peak,
// computed here from the printed shape), whichever limit it names.
TEST(Cli, BenchProfilePrintsEachOpsRoofline) {
  const Result r = sh("bench --weights " + kDir + "/tiny_online_stress.safetensors --runs 20 --threads 2 --profile");
  ASSERT_EQ(r.code, 0) << r.out;
  const size_t at = r.out.find("peak ");
  ASSERT_NE(at, std::string::npos) << r.out;
  const double peak = std::stod(r.out.substr(at + 5));  // GFLOP/s per thread
  ASSERT_GT(peak, 1.0);
  EXPECT_NE(r.out.find("roofline window: "), std::string::npos) << r.out;
  std::istringstream lines(r.out);
  std::string line;
  int gemms = 0;
  while (std::getline(lines, line)) {
    int idx, M, K, N;
    char label[128], kind[32];
    double us, gflops, gbs, bound;
    char pct[16], limit[16];
    if (std::sscanf(line.c_str(), " %d %127s %31s %d x %d -> %d %lf %lf %lf %lf %15s %15s", &idx, label, kind, &M, &K,
                    &N, &us, &gflops, &gbs, &bound, pct, limit) != 12 ||
        std::string(kind) != "gemm")
      continue;
    ++gemms;
    const double compute_us = 2.0 * M * K * N / (2 * peak * 1e3);
    EXPECT_GE(bound, compute_us * 0.999 - 0.05) << line;  // printed to 0.1 µs
    EXPECT_TRUE(std::string(limit) == "compute" || std::string(limit) == "weights" || std::string(limit) == "acts")
        << line;
  }
  EXPECT_GE(gemms, 10) << r.out;
  EXPECT_EQ(r.out.find("  quantize "), std::string::npos) << r.out;  // float32: no quantization line
}

// bench --profile --precision int8: the activations' quantization apart, as a share of
// the GEMM line it is part of, and per GEMM shape (each at most its shape's time).
TEST(Cli, BenchProfileShowsInt8Quantization) {
  const Result r = sh("bench --weights " + kDir +
                      "/tiny_online_stress.safetensors --runs 20 --threads 2 --profile --precision int8");
  ASSERT_EQ(r.code, 0) << r.out;
  double gemm_ms = 0, quant_ms = 0, pct = 0;
  std::istringstream lines(r.out);
  std::string line;
  int shapes = 0;
  while (std::getline(lines, line)) {
    std::sscanf(line.c_str(), "  gemm %lf ms", &gemm_ms);
    if (std::sscanf(line.c_str(), "    quantize %lf ms %lf %% of gemm", &quant_ms, &pct) == 2) continue;
    int M, K, N;
    double calls, us, gflops, qus;
    if (std::sscanf(line.c_str(), " %d x %d -> %d %lf %lf %lf %lf", &M, &K, &N, &calls, &us, &gflops, &qus) == 7) {
      ++shapes;
      EXPECT_LE(qus, us + 0.05) << line;  // printed to 0.1 µs
    }
  }
  EXPECT_GT(quant_ms, 0.0) << r.out;
  EXPECT_LT(quant_ms, gemm_ms) << r.out;
  EXPECT_NEAR(pct, 100 * quant_ms / gemm_ms, 1.0) << r.out;
  EXPECT_GE(shapes, 5) << r.out;
}

// bench --no-adapt: the team never runs a window alone (its own count), where the
// adaptive team does at least at its periodic probe (run 256 of these 350); the same
// count is what bench prints.
TEST(Cli, BenchNoAdaptNeverRunsAlone) {
  if (!have("tiny_online_default.safetensors")) GTEST_SKIP() << "no tiny model";
  const std::string b = "bench --weights " + kDir + "/tiny_online_default.safetensors --runs 300 --threads 2";
  const auto solo = [](const Result& r, const char* how) {
    unsigned long n = 1000;
    int timed = 0;
    const size_t at = r.out.find("threads  ");
    EXPECT_NE(at, std::string::npos) << r.out;
    if (at == std::string::npos) return n;
    const std::string fmt = std::string("threads  %lu of the %d timed windows ran on one thread (") + how;
    EXPECT_EQ(std::sscanf(r.out.c_str() + at, fmt.c_str(), &n, &timed), 2) << r.out;
    EXPECT_EQ(timed, 300);
    return n;
  };
  const Result fixed = sh(b + " --no-adapt"), adaptive = sh(b);
  ASSERT_EQ(fixed.code, 0) << fixed.out;
  ASSERT_EQ(adaptive.code, 0) << adaptive.out;
  EXPECT_EQ(solo(fixed, "--no-adapt"), 0u);
  EXPECT_GE(solo(adaptive, "adaptive"), 1u);
}

// bench --precision fp32,bf16: both precisions timed in one run, each its median and
// lone-thread count, bf16's ratio to fp32 (the blocks' median inside their printed
// range, the whole runs' ratio that of the printed medians), and the last line with
// both; a list elsewhere, a repeated or unknown precision, or a list with --profile are
// errors.
TEST(Cli, BenchComparesPrecisionsInOneRun) {
  if (!have("tiny_online_default.safetensors")) GTEST_SKIP() << "no tiny model";
  const std::string w = kDir + "/tiny_online_default.safetensors";
  const Result r = sh("bench --weights " + w + " --runs 200 --threads 2 --no-adapt --precision fp32,bf16");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("200 windows per precision in 10 alternating blocks"), std::string::npos) << r.out;
  double f = 0, bf = 0, ratio = 0, lo = 0, hi = 0, whole = 0;
  ASSERT_EQ(std::sscanf(r.out.c_str() + r.out.find("window   fp32"), "window   fp32 median %lf", &f), 1) << r.out;
  ASSERT_EQ(std::sscanf(r.out.c_str() + r.out.find("window   bf16"), "window   bf16 median %lf", &bf), 1) << r.out;
  const size_t at = r.out.find("ratio    bf16 / fp32 ");
  ASSERT_NE(at, std::string::npos) << r.out;
  ASSERT_EQ(std::sscanf(r.out.c_str() + at,
                        "ratio    bf16 / fp32 %lf (median of the 10 blocks' ratios, %lf\xe2\x80\x93%lf; of the whole "
                        "runs' medians %lf)",
                        &ratio, &lo, &hi, &whole),
            4)
      << r.out;
  EXPECT_LE(lo, ratio);
  EXPECT_LE(ratio, hi);
  // Every figure is printed to 3 decimals (±0.0005): bf / f from the printed medians is
  // then within 0.0005·(1 + bf/f)/(f − 0.0005) of the true ratio, `whole` within 0.0005.
  EXPECT_NEAR(whole, bf / f, 0.0005 + 0.0005 * (1 + bf / f) / (f - 0.0005) + 1e-9) << r.out;
  size_t n = 0;
  for (size_t p = r.out.find("timed windows ran on one thread (--no-adapt)"); p != std::string::npos;
       p = r.out.find("timed windows ran on one thread (--no-adapt)", p + 1))
    ++n;
  EXPECT_EQ(n, 2u) << r.out;
  const std::string last = r.out.substr(r.out.rfind('\n', r.out.size() - 2) + 1);  // the last line
  double lf = 0, lb = 0, lr = 0;
  ASSERT_EQ(
      std::sscanf(last.c_str(), "median_ms=%lf p99_ms=%*f gflops=%*f bf16_median_ms=%lf bf16_ratio=%lf", &lf, &lb, &lr),
      3)
      << last;
  EXPECT_NEAR(lf, f, 6e-4);
  EXPECT_NEAR(lb, bf, 6e-4);
  EXPECT_NEAR(lr, ratio, 6e-4);
  fails("bench --weights " + w + " --precision bf16,bf16", "--precision bf16,bf16 names bf16 twice");
  fails("bench --weights " + w + " --precision fp32,fp16", "--precision must be fp32, bf16 or int8, got 'fp16'");
  fails("bench --weights " + w + " --precision fp32,bf16 --profile", "--profile times one precision, not a list");
  fails("info --weights " + w + " --precision fp32,bf16", "--precision must be fp32, bf16 or int8, got 'fp32,bf16'");
  fails("bench --stream --weights " + w + " --no-adapt", "--no-adapt is for window benchmarks, not --stream");
}

// --precision bf16 (SPEC §10) on every command that compiles the fast engine: validate
// passes against the bf16 golden (and says what it compared), info shows the precision
// and fewer prepacked bytes (on AVX2 too), bench says what it timed; a bad value or
// the plain engine are errors, never a float32 run.
TEST(Cli, PrecisionOption) {
  const std::string w = kDir + "/tiny_online_default";
  ASSERT_TRUE(have("tiny_online_default.bf16.golden.safetensors")) << "made by tools/reference/make_defaults.sh";
  Result r = sh("validate --weights " + w + ".safetensors --golden " + w + ".bf16.golden.safetensors --precision bf16");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("precision bf16; golden computed in bf16"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("exempt (SPEC §10, §11)"), std::string::npos) << r.out;  // rotmat
  // base_online's root_vel golden reproduces itself only to 4.9e-3 (its recorded
  // spread): validate judges it as Bf16Golden does and says so.
  if (have("base_online.bf16.golden.safetensors")) {
    const std::string b = kDir + "/base_online";
    const Result rb =
        sh("validate --weights " + b + ".safetensors --golden " + b + ".bf16.golden.safetensors --precision bf16");
    EXPECT_EQ(rb.code, 0) << rb.out;
    EXPECT_NE(rb.out.find("the reference's own spread"), std::string::npos) << rb.out;
  }
  r = sh("validate --weights " + w + ".safetensors --golden " + w + ".bf16.golden.safetensors");
  EXPECT_EQ(r.code, 0) << r.out;  // float32 engine vs bf16 golden: 3e-2
  const auto bytes = [](const std::string& out) {
    const size_t at = out.find("prepacked   ");
    return at == std::string::npos ? 0L : std::stol(out.substr(at + 12));
  };
  const Result f = sh("info --weights " + w + ".safetensors");
  const Result b = sh("info --weights " + w + ".safetensors --precision bf16");
  EXPECT_NE(b.out.find("precision   bf16"), std::string::npos) << b.out;
  EXPECT_NE(f.out.find("precision   fp32"), std::string::npos) << f.out;
  EXPECT_GT(bytes(b.out), 0);
  EXPECT_LT(bytes(b.out), bytes(f.out));
  r = sh("bench --weights " + w + ".safetensors --runs 3 --threads 1 --precision bf16");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("precision bf16"), std::string::npos) << r.out;
  r = sh("run --weights " + w + ".safetensors --input " + kDir + "/sample_imu.safetensors --output " +
         tmp("bf16_stream.safetensors") + " --reference " + kDir +
         "/sample_imu.ref.tiny_online_default.safetensors --precision bf16");
  EXPECT_EQ(r.code, 0) << r.out;  // the float32 stream reference, at SPEC §10's 3e-2
  EXPECT_NE(r.out.find("within SPEC tolerance"), std::string::npos) << r.out;
  r = sh("info --weights " + w + ".safetensors --precision fp16");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("--precision must be fp32, bf16 or int8, got 'fp16'"), std::string::npos) << r.out;
  if (isa_supported(Isa::kAvx2)) {  // every ISA has a bf16 GEMM: AVX2 widens bf16 to float32
    r = sh("info --weights " + w + ".safetensors --precision bf16 --isa avx2");
    EXPECT_EQ(r.code, 0) << r.out;
    EXPECT_NE(r.out.find("precision   bf16"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("(avx2 bf16 panels"), std::string::npos) << r.out;
  }
  r = sh("validate --weights " + w + ".safetensors --golden " + w +
         ".golden.safetensors --engine plain --precision bf16");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("plain engine is the float32 reference"), std::string::npos) << r.out;
}

// --precision int8 (SPEC §11): validate against the int8 golden (1e-4 here) and against
// the float32 golden, whose tolerance comes from the int8 golden beside it or the one
// --int8-golden names (missing: an error saying what to give, never a float32 verdict);
// info prints every precision's packed bytes (int8 the fewest); run --reference against
// a float32 reference is refused, naming the file; bench times int8 beside bf16.
TEST(Cli, Int8PrecisionOption) {
  const std::string w = kDir + "/tiny_online_default";
  ASSERT_TRUE(have("tiny_online_default.int8.golden.safetensors")) << "made by tools/reference/make_defaults.sh";
  Result r = sh("validate --weights " + w + ".safetensors --golden " + w + ".int8.golden.safetensors --precision int8");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("precision int8; golden computed in int8"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(" 1.00e-04  ok"), std::string::npos) << r.out;
  r = sh("validate --weights " + w + ".safetensors --golden " + w + ".golden.safetensors --precision int8");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("precision int8; golden computed in fp32"), std::string::npos) << r.out;
  // the beside-file rule, on a copy of the float32 golden without its int8 neighbour
  const std::string lone = tmp("lone.golden.safetensors");
  std::filesystem::copy_file(w + ".golden.safetensors", lone, std::filesystem::copy_options::overwrite_existing);
  r = sh("validate --weights " + w + ".safetensors --golden " + lone + " --precision int8");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("--int8-golden"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("lone.int8.golden.safetensors' does not exist"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("export.py --precision int8 writes one, given the export arguments"), std::string::npos)
      << r.out;  // how to make one
  r = sh("validate --weights " + w + ".safetensors --golden " + lone + " --precision int8 --int8-golden " + w +
         ".int8.golden.safetensors");
  EXPECT_EQ(r.code, 0) << r.out;
  // another model's int8 golden is not a record for this one
  r = sh("validate --weights " + w + ".safetensors --golden " + lone + " --precision int8 --int8-golden " + kDir +
         "/tiny_online_stress.int8.golden.safetensors");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("an int8 golden of other weights"), std::string::npos) << r.out;
  r = sh("validate --weights " + w + ".safetensors --golden " + w + ".golden.safetensors --int8-golden " + w +
         ".int8.golden.safetensors");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("--int8-golden is for --precision int8"), std::string::npos) << r.out;
  // a bf16 golden has no SPEC tolerance against int8: refused as such, not "give --int8-golden"
  r = sh("validate --weights " + w + ".safetensors --golden " + w + ".bf16.golden.safetensors --precision int8");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("SPEC gives no tolerance between int8 and bf16"), std::string::npos) << r.out;
  const Result i = sh("info --weights " + w + ".safetensors --precision int8");
  EXPECT_EQ(i.code, 0) << i.out;
  EXPECT_NE(i.out.find("precision   int8"), std::string::npos) << i.out;
  long p8 = 0, p32 = 0, p16 = 0;
  const size_t at = i.out.find("packed by   ");
  ASSERT_NE(at, std::string::npos) << i.out;
  ASSERT_EQ(std::sscanf(i.out.c_str() + at, "packed by   int8 %ld, fp32 %ld, bf16 %ld bytes", &p8, &p32, &p16), 3)
      << i.out;
  EXPECT_LT(p8, p16);
  EXPECT_LT(p16, p32);
  EXPECT_EQ(i.out.find("prepacked   " + std::to_string(p8) + " bytes"), i.out.find("prepacked   ")) << i.out;
  const Result f = sh("info --weights " + w + ".safetensors");  // the float32 compile packs what info said
  EXPECT_NE(f.out.find("prepacked   " + std::to_string(p32) + " bytes"), std::string::npos) << f.out;
  r = sh("run --weights " + w + ".safetensors --input " + kDir + "/sample_imu.safetensors --output " +
         tmp("int8_stream.safetensors") + " --reference " + kDir +
         "/sample_imu.ref.tiny_online_default.safetensors --precision int8");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("sample_imu.ref.tiny_online_default.safetensors: computed in fp32; an int8 run"),
            std::string::npos)
      << r.out;
  r = sh("bench --weights " + w + ".safetensors --runs 20 --threads 1 --precision bf16,int8");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("ratio    int8 / bf16 "), std::string::npos) << r.out;
}

}  // namespace
}  // namespace imutext
