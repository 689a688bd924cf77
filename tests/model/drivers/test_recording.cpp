// Recordings in (model/io/recording.h, `imutext run --input rec.csv`, --calibrate-tpose)
// and poses out (`imutext export`, model/drivers/smpl.h, model/drivers/bvh.h): hand-computed
// cases, every refusal naming line and column, and end-to-end runs against the same
// data given as safetensors.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "model/drivers/bvh.h"
#include "model/drivers/calibration.h"
#include "model/drivers/golden.h"
#include "model/drivers/smpl.h"
#include "model/io/recording.h"
#include "model/io/safetensors.h"
#include "tests/support/test_util.h"

namespace imutext {
namespace {

const std::string kDir = IMUTEXT_WEIGHTS_DIR;
using cli::have;
using cli::sh;
std::string tmp(const std::string& name) { return cli::tmp("imutext_rec_", name); }

// Six identity rows of one frame in the quaternion layout, sensor `odd` given by name.
std::string frame_rows(int f, const std::string& odd_row = "") {
  std::string s;
  for (int k = 0; k < 6; ++k) s += std::to_string(f) + "," + std::to_string(k) + ",1,0,0,0,0.5,-1,2\n";
  return odd_row.empty() ? s : s + odd_row;
}

// A quaternion about a general axis (every component non-zero, every sensor its own)
// against the matrix of Rodrigues' formula, R = I + sin θ K + (1 − cos θ) K², computed
// here from the axis and angle; and two hand cases: 90° about x and about y (a reader
// with qx and qy swapped passed every test before).
TEST(Recording, QuaternionReaderMatchesRodrigues) {
  struct AxisAngle {
    double x, y, z, theta;
  };
  const AxisAngle cases[6] = {{1, 0, 0, M_PI / 2},   {0, 1, 0, M_PI / 2},    {0.3, -0.5, 0.8, 1.1},
                              {-0.7, 0.2, 0.4, 2.5}, {0.1, 0.9, -0.3, -0.6}, {0.6, 0.6, 0.5, 3.0}};
  std::string csv = "frame,sensor,qw,qx,qy,qz,ax,ay,az\n";
  double want[6][9];
  for (int k = 0; k < 6; ++k) {
    const AxisAngle c = cases[k];
    const double n = std::sqrt(c.x * c.x + c.y * c.y + c.z * c.z), u[3] = {c.x / n, c.y / n, c.z / n};
    const double K[9] = {0, -u[2], u[1], u[2], 0, -u[0], -u[1], u[0], 0};
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) {
        double k2 = 0;
        for (int l = 0; l < 3; ++l) k2 += K[i * 3 + l] * K[l * 3 + j];
        want[k][i * 3 + j] = (i == j) + std::sin(c.theta) * K[i * 3 + j] + (1 - std::cos(c.theta)) * k2;
      }
    char row[256];
    const double h = c.theta / 2;
    std::snprintf(row, sizeof row, "0,%d,%.17g,%.17g,%.17g,%.17g,0,0,0\n", k, std::cos(h), std::sin(h) * u[0],
                  std::sin(h) * u[1], std::sin(h) * u[2]);
    csv += row;
  }
  const Recording r = parse_recording_csv(csv, "general.csv");
  ASSERT_EQ(r.frames, 1);
  for (int k = 0; k < 6; ++k)
    for (int i = 0; i < 9; ++i) EXPECT_NEAR(r.raw[k * 12 + 3 + i], want[k][i], 1e-6) << "sensor " << k << " R" << i;
  // By hand: 90° about x maps y to z, 90° about y maps z to x.
  const double rx[9] = {1, 0, 0, 0, 0, -1, 0, 1, 0}, ry[9] = {0, 0, 1, 0, 1, 0, -1, 0, 0};
  for (int i = 0; i < 9; ++i) {
    EXPECT_NEAR(r.raw[0 * 12 + 3 + i], rx[i], 1e-6) << i;
    EXPECT_NEAR(r.raw[1 * 12 + 3 + i], ry[i], 1e-6) << i;
  }
}

TEST(Recording, QuaternionsMatricesNamesAndIgnoredColumns) {
  // Quaternion (cos 45°, 0, 0, sin 45°): 90° about z, R = [0 -1 0; 1 0 0; 0 0 1].
  const double h = std::sqrt(0.5);
  std::string csv = "# a comment\n\ntime,frame,sensor,qw,qx,qy,qz,ax,ay,az\n";
  for (int f = 0; f < 2; ++f)
    for (const char* s : {"head", "pelvis", "1", "right_lower_leg", "left_wrist", "4"})
      csv +=
          "0.1," + std::to_string(f + 7) + "," + s + "," + std::to_string(h) + ",0,0," + std::to_string(h) + ",1,2,3\n";
  const Recording r = parse_recording_csv(csv, "rec.csv");
  ASSERT_EQ(r.frames, 2);
  EXPECT_EQ(r.first_frame, 7);
  const float want[12] = {1, 2, 3, 0, -1, 0, 1, 0, 0, 0, 0, 1};
  for (int f = 0; f < 2; ++f)
    for (int s = 0; s < 6; ++s)
      for (int i = 0; i < 12; ++i) EXPECT_NEAR(r.raw[(f * 6 + s) * 12 + i], want[i], 1e-6) << f << " " << s << " " << i;
  // The same rotation as a matrix, columns in another order.
  std::string m = "sensor,frame,ax,ay,az,r00,r01,r02,r10,r11,r12,r20,r21,r22\n";
  for (int s = 0; s < 6; ++s) m += std::to_string(s) + ",0,1,2,3,0,-1,0,1,0,0,0,0,1\n";
  const Recording q = parse_recording_csv(m, "m.csv");
  ASSERT_EQ(q.frames, 1);
  for (int s = 0; s < 6; ++s)
    for (int i = 0; i < 12; ++i) EXPECT_EQ(q.raw[s * 12 + i], want[i]);
}

TEST(Recording, BadRowsNameLineAndColumn) {
  const std::string hdr = "frame,sensor,qw,qx,qy,qz,ax,ay,az\n";
  const auto bad = [&](const std::string& body, std::initializer_list<std::string_view> words) {
    return throws_with([&] { parse_recording_csv(hdr + body, "rec.csv"); }, words);
  };
  EXPECT_TRUE(bad(frame_rows(0) + "1,0,1,0,0,0,0.5,-1\n", {"rec.csv line 8", "8 fields, the header has 9"}));
  EXPECT_TRUE(bad("0,0,1,0,abc,0,0,0,0\n", {"rec.csv line 2, column 5 (qy)", "'abc' is not a number"}));
  EXPECT_TRUE(bad("0,0,1,0,0,0,nan,0,0\n", {"line 2, column 7 (ax)", "not finite"}));
  EXPECT_TRUE(bad("0,0,1,0,0,0,0,inf,0\n", {"line 2, column 8 (ay)", "not finite"}));
  EXPECT_TRUE(bad("0,0,1,,0,0,0,0,0\n", {"line 2, column 4 (qx)", "empty"}));
  EXPECT_TRUE(bad("0,0,1.2,0,0,0,0,0,0\n", {"line 2, columns 3-6 (qw, qx, qy, qz)", "norm is 1.2"}));
  EXPECT_TRUE(bad("0,0,1,0,0,0,0,0,0\n0,0,1,0,0,0,0,0,0\n", {"line 3, column 2 (sensor)", "pelvis twice"}));
  EXPECT_TRUE(bad("0,7,1,0,0,0,0,0,0\n", {"line 2, column 2 (sensor)", "'7' is no sensor"}));
  EXPECT_TRUE(bad("0,0,1,0,0,0,0,0,0\n1,0,1,0,0,0,0,0,0\n",
                  {"line 3", "frame 1 starts before frame 0 (line 2)", "missing: left_lower_leg"}));
  EXPECT_TRUE(bad(frame_rows(0) + frame_rows(2), {"line 8, column 1 (frame)", "frame 2 follows frame 0"}));
  EXPECT_TRUE(bad(frame_rows(0) + "1,head,1,0,0,0,0,0,0\n", {"the file ends before frame 1 (line 8)", "pelvis"}));
  EXPECT_TRUE(bad("0.5,0,1,0,0,0,0,0,0\n", {"column 1 (frame)", "not a frame index"}));
  EXPECT_TRUE(throws_with([] { parse_recording_csv("frame,sensor,ax,ay,az\n", "h.csv"); },
                          {"h.csv line 1", "neither all of qw, qx, qy, qz nor all of r00"}));
  EXPECT_TRUE(throws_with([] { parse_recording_csv("frame,ax,ay,az,qw,qx,qy,qz\n", "h.csv"); },
                          {"h.csv line 1", "lacks sensor"}));
  EXPECT_TRUE(throws_with([] { parse_recording_csv("# nothing\n", "e.csv"); }, {"e.csv: no header"}));
  std::string m = "frame,sensor,ax,ay,az,r00,r01,r02,r10,r11,r12,r20,r21,r22\n0,0,0,0,0,1,0,0,0,1,0,0,0,-1\n";
  EXPECT_TRUE(throws_with([&] { parse_recording_csv(m, "m.csv"); }, {"m.csv line 2, columns r00", "not a rotation"}));
  EXPECT_TRUE(throws_with([] { read_recording_csv("/nonexistent/rec.csv"); }, {"/nonexistent/rec.csv"}));
}

// Writes imu_raw [L,6,12] as a CSV in the matrix layout (%.9g: floats round-trip).
void write_csv(const std::string& path, const std::vector<float>& raw, int64_t L) {
  std::ofstream f(path);
  f << "frame,sensor,r00,r01,r02,r10,r11,r12,r20,r21,r22,ax,ay,az\n";
  char buf[32];
  for (int64_t t = 0; t < L; ++t)
    for (int s = 0; s < 6; ++s) {
      f << t << ',' << s;
      const float* x = raw.data() + (t * 6 + s) * 12;
      for (int i : {3, 4, 5, 6, 7, 8, 9, 10, 11, 0, 1, 2}) {
        std::snprintf(buf, sizeof buf, ",%.9g", static_cast<double>(x[i]));
        f << buf;
      }
      f << '\n';
    }
}

TEST(Recording, CliCsvEqualsSafetensorsInput) {
  const SafeTensors in = SafeTensors::open(kDir + "/sample_imu.safetensors");
  const auto raw = in.to_f32("imu_raw");
  const int64_t L = in.info("imu_raw").shape[0];
  write_csv(tmp("sample.csv"), raw, L);
  const std::string w = kDir + "/tiny_online_default.safetensors";
  auto r =
      sh("run --threads 1 --weights " + w + " --input " + tmp("sample.csv") + " --output " + tmp("csv.safetensors"));
  ASSERT_EQ(r.code, 0) << r.out;
  r = sh("run --threads 1 --weights " + w + " --input " + kDir + "/sample_imu.safetensors --output " +
         tmp("st.safetensors"));
  ASSERT_EQ(r.code, 0) << r.out;
  const SafeTensors a = SafeTensors::open(tmp("csv.safetensors")), b = SafeTensors::open(tmp("st.safetensors"));
  for (const char* n : {"head.out", "rotmat", "sigma", "root_rotmat"}) EXPECT_EQ(a.to_f32(n), b.to_f32(n)) << n;
  // A bad row through the CLI: exit 2, the line and column named.
  {
    std::ofstream f(tmp("bad.csv"));
    f << "frame,sensor,qw,qx,qy,qz,ax,ay,az\n" << frame_rows(0) << "1,0,1,0,0,0,NaN,0,0\n";
  }
  r = sh("run --threads 1 --weights " + w + " --input " + tmp("bad.csv") + " --output " + tmp("x.safetensors"));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("bad.csv line 8, column 7 (ax): 'NaN' is not finite"), std::string::npos) << r.out;
  r = sh("run --threads 1 --weights " + w + " --input " + tmp("sample.csv") + " --acc-unit furlong --output " +
         tmp("x.st"));
  EXPECT_NE(r.out.find("--acc-unit must be g or m/s2"), std::string::npos) << r.out;
  r = sh("run --threads 1 --weights " + w + " --input " + tmp("sample.csv") + " --calibrate-tpose 60 --output " +
         tmp("x.st"));
  EXPECT_NE(r.out.find("3600 T-pose frames"), std::string::npos) << r.out;
  r = sh("run --threads 1 --weights " + w + " --input " + kDir +
         "/tiny_online_default.golden.safetensors --calibrate-tpose 1 " + "--output " + tmp("x.st"));
  EXPECT_NE(r.out.find("are for raw readings"), std::string::npos) << r.out;
}

// The same recording as spreadsheets and old exporters write it: a UTF-8 byte order
// mark, CRLF or lone-CR line ends, upper-case column and sensor names, a value beyond
// float range named by line and column.
TEST(Recording, BomLineEndsCaseAndFloatRange) {
  std::string plain = "frame,sensor,qw,qx,qy,qz,ax,ay,az\n";
  for (int f = 0; f < 2; ++f) plain += frame_rows(f);
  const Recording want = parse_recording_csv(plain, "plain.csv");
  const auto replace_all = [](std::string t, const std::string& a, const std::string& b) {
    for (size_t i = t.find(a); i != std::string::npos; i = t.find(a, i + b.size())) t.replace(i, a.size(), b);
    return t;
  };
  std::string upper = replace_all(plain, "frame,sensor,qw,qx,qy,qz,ax,ay,az", "FRAME,Sensor,QW,QX,QY,QZ,AX,AY,AZ");
  upper = replace_all(upper, ",0,1,0,0,0,", ",PELVIS,1,0,0,0,");  // sensor 0 by name, upper case
  const std::vector<std::pair<std::string, std::string>> variants = {
      {"bom", "\xEF\xBB\xBF" + plain},
      {"crlf", replace_all(plain, "\n", "\r\n")},
      {"cr", replace_all(plain, "\n", "\r")},
      {"upper", upper},
  };
  for (const auto& [name, text] : variants) {
    const Recording r = parse_recording_csv(text, name + ".csv");
    EXPECT_EQ(r.frames, want.frames) << name;
    EXPECT_EQ(r.raw, want.raw) << name;
  }
  EXPECT_TRUE(throws_with(
      [&] {
        parse_recording_csv("frame,sensor,qw,qx,qy,qz,ax,ay,az\r" + frame_rows(0).substr(0, 12) + "1e39,0,0\r",
                            "big.csv");
      },
      {"big.csv line 2, column 7 (ax): '1e39' is beyond float range"}));
}

// A recording is told by its content, not its name: rec.CSV and a name without a
// suffix read as CSV (rec.CSV read as safetensors: "header length 7162256266204356643
// runs past the end"), and `eval` takes a CSV as `run` does.
TEST(Recording, CliReadsCsvByContentAndEvalTakesIt) {
  const SafeTensors in = SafeTensors::open(kDir + "/sample_imu.safetensors");
  const auto raw = in.to_f32("imu_raw");
  const int64_t L = in.info("imu_raw").shape[0];
  const std::string w = kDir + "/tiny_online_default.safetensors";
  auto r = sh("run --threads 1 --weights " + w + " --input " + kDir + "/sample_imu.safetensors --output " +
              tmp("ref_by_name.safetensors"));
  ASSERT_EQ(r.code, 0) << r.out;
  const auto want = SafeTensors::open(tmp("ref_by_name.safetensors")).to_f32("head.out");
  for (const std::string name : {"rec.CSV", "recording"}) {
    write_csv(tmp(name), raw, L);
    r = sh("run --threads 1 --weights " + w + " --input " + tmp(name) + " --output " + tmp(name + ".out"));
    ASSERT_EQ(r.code, 0) << name << "\n" << r.out;
    EXPECT_EQ(SafeTensors::open(tmp(name + ".out")).to_f32("head.out"), want) << name;
  }
  // A reading refused midway (frame 200's rotation is no rotation): named by line and
  // column in a CSV (its rows are all checked before any output is made), by frame in a
  // safetensors input, found while streaming: no half-written output is left behind.
  std::vector<float> bad = raw;
  bad[(200 * 6 + 2) * 12 + 3] = 5;
  write_csv(tmp("bad_midway.csv"), bad, L);
  SafeTensorsWriter bw;
  bw.add_f32("imu_raw", {L, 6, 12}, bad);
  bw.write(tmp("bad_midway.safetensors"));
  for (const std::string in : {"bad_midway.csv", "bad_midway.safetensors"}) {
    std::filesystem::remove(tmp("bad_midway.out"));
    r = sh("run --threads 1 --weights " + w + " --input " + tmp(in) + " --output " + tmp("bad_midway.out"));
    EXPECT_EQ(r.code, 2) << r.out;
    EXPECT_NE(r.out.find(in.ends_with(".csv") ? "line 1204, columns r00" : "frame 200, sensor 2"), std::string::npos)
        << r.out;  // the header, then 6 rows a frame
    EXPECT_FALSE(std::filesystem::exists(tmp("bad_midway.out"))) << in;
  }
  // /dev/null takes a streamed output, and a midway error leaves it alone (only a file
  // the run made is removed).
  r = sh("run --threads 1 --weights " + w + " --input " + kDir + "/sample_imu.safetensors --output /dev/null");
  EXPECT_EQ(r.code, 0) << r.out;
  r = sh("run --threads 1 --weights " + w + " --input " + tmp("bad_midway.safetensors") + " --output /dev/null");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(std::filesystem::is_character_file("/dev/null"));
  if (!have("heldout/truth.safetensors")) return;
  const SafeTensors h = SafeTensors::open(kDir + "/heldout/imu.safetensors");
  write_csv(tmp("heldout.csv"), h.to_f32("imu_raw"), h.info("imu_raw").shape[0]);
  const std::string eval = "eval --threads 1 --weights " + kDir + "/trained_online.safetensors --truth " + kDir +
                           "/heldout/truth.safetensors --calibrate-tpose 1 --input ";
  const CliResult a = sh(eval + tmp("heldout.csv")), b = sh(eval + kDir + "/heldout/imu.safetensors");
  ASSERT_EQ(a.code, 0) << a.out;
  ASSERT_EQ(b.code, 0) << b.out;
  const auto last = [](const std::string& out) { return out.substr(out.rfind("sip_deg=")); };
  EXPECT_EQ(last(a.out), last(b.out));
}

using R3 = std::array<double, 9>;
R3 rodrigues(double x, double y, double z) {
  const double t = std::sqrt(x * x + y * y + z * z);
  x /= t, y /= t, z /= t;
  const double c = std::cos(t), s = std::sin(t), C = 1 - c;
  return {c + x * x * C,     x * y * C - z * s, x * z * C + y * s, y * x * C + z * s, c + y * y * C,
          y * z * C - x * s, z * x * C - y * s, z * y * C + x * s, c + z * z * C};
}

// --calibrate-tpose end to end: device readings made from known body frames with
// random device-to-bone offsets, acceleration offsets, in g and in the device frame,
// after 30 still T-pose frames. The CLI on them must give what the true body frames
// give as imu_raw.
TEST(Recording, CliCalibrateTposeRecoversTheBodyFrames) {
  const SafeTensors in = SafeTensors::open(kDir + "/sample_imu.safetensors");
  const auto body = in.to_f32("imu_raw");
  const int64_t L0 = in.info("imu_raw").shape[0], P = 30, L = P + L0;
  std::vector<float> truth(static_cast<size_t>(L) * 72, 0.f), dev(truth.size());
  for (int64_t t = 0; t < P; ++t)
    for (int s = 0; s < 6; ++s)
      for (int i : {3, 7, 11}) truth[(t * 6 + s) * 12 + i] = 1;  // T-pose: bones at identity, still
  std::copy(body.begin(), body.end(), truth.begin() + P * 72);
  std::mt19937 rng(5);
  std::normal_distribution<double> n01;
  std::array<R3, 6> R_sb;
  std::array<std::array<double, 3>, 6> b;
  for (int s = 0; s < 6; ++s) {
    R_sb[s] = rodrigues(n01(rng), n01(rng), n01(rng));
    b[s] = {0.3 * n01(rng), 0.3 * n01(rng), 0.3 * n01(rng)};
  }
  for (int64_t t = 0; t < L; ++t)
    for (int s = 0; s < 6; ++s) {
      const float* x = truth.data() + (t * 6 + s) * 12;
      float* d = dev.data() + (t * 6 + s) * 12;
      R3 R_wb;
      for (int i = 0; i < 9; ++i) R_wb[i] = x[3 + i];
      R3 R_is{};  // R_WB = R_IS R_SB (alignment identity): R_IS = R_WB R_SBᵀ
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
          for (int k = 0; k < 3; ++k) R_is[i * 3 + j] += R_wb[i * 3 + k] * R_sb[s][j * 3 + k];
      // acceleration: a_W + b in the world, then into the device frame, in g.
      double aw[3], as[3];
      for (int i = 0; i < 3; ++i) aw[i] = x[i] + b[s][i];
      for (int i = 0; i < 3; ++i) as[i] = R_is[0 * 3 + i] * aw[0] + R_is[1 * 3 + i] * aw[1] + R_is[2 * 3 + i] * aw[2];
      for (int i = 0; i < 3; ++i) d[i] = static_cast<float>(as[i] / kStandardGravity);
      for (int i = 0; i < 9; ++i) d[3 + i] = static_cast<float>(R_is[i]);
    }
  write_csv(tmp("device.csv"), dev, L);
  SafeTensorsWriter w;
  w.add_f32("imu_raw", {L, 6, 12}, truth);
  w.write(tmp("truth.safetensors"));
  const std::string wt = kDir + "/tiny_online_default.safetensors";
  auto r = sh("run --threads 1 --weights " + wt + " --input " + tmp("device.csv") +
              " --calibrate-tpose 0.5 --acc-unit g --acc-frame sensor --output " + tmp("cal.safetensors"));
  ASSERT_EQ(r.code, 0) << r.out;
  r = sh("run --threads 1 --weights " + wt + " --input " + tmp("truth.safetensors") + " --output " +
         tmp("truth_out.safetensors"));
  ASSERT_EQ(r.code, 0) << r.out;
  const SafeTensors a = SafeTensors::open(tmp("cal.safetensors")), t = SafeTensors::open(tmp("truth_out.safetensors"));
  for (const char* nm : {"head.out", "rotmat", "sigma"}) {
    const auto x = a.to_f32(nm), y = t.to_f32(nm);
    const auto d = compare_tensor(nm, a.info(nm).shape, x.data(), y.data(), static_cast<int64_t>(y.size()));
    EXPECT_TRUE(d.ok) << nm << " rel_err " << d.rel_err;
  }
  // Without the calibration the offsets stay in: the outputs differ a lot.
  r = sh("run --threads 1 --weights " + wt + " --input " + tmp("device.csv") +
         " --acc-unit g --acc-frame sensor --output " + tmp("uncal.safetensors"));
  ASSERT_EQ(r.code, 0) << r.out;
  const auto u = SafeTensors::open(tmp("uncal.safetensors")).to_f32("head.out"), y = t.to_f32("head.out");
  EXPECT_GT(compare_tensor("head.out", {L, 138}, u.data(), y.data(), static_cast<int64_t>(y.size())).rel_err, 1e-2);
}

// SPEC §7: a recording's world enters W only through the world alignment. The held-out
// sequence (W: y up, its T-pose facing +z, random device mountings) re-expressed in a
// vendor's z-up world with the subject facing an arbitrary direction — every device
// orientation R_IS = R_IW · R_WS and every free acceleration a_I = R_IW · a_W, written
// as a CSV — must give, through the CSV reader, --world/--facing and --calibrate-tpose,
// the outputs of the W-frame input (within 1e-4). R_IW is written here column by column
// from the frame's definition (W's left, up, forward in I), not by vendor_world.
TEST(Recording, VendorWorldWithAnyHeadingEqualsTheWFrameInput) {
  if (!have("heldout/imu.safetensors")) GTEST_SKIP() << "no heldout";
  const SafeTensors h = SafeTensors::open(kDir + "/heldout/imu.safetensors");
  const auto raw = h.to_f32("imu_raw");
  const int64_t L = h.info("imu_raw").shape[0];
  const std::string wt = kDir + "/trained_online.safetensors";
  auto r = sh("run --threads 1 --weights " + wt + " --input " + kDir +
              "/heldout/imu.safetensors --calibrate-tpose 1 --output " + tmp("w.safetensors"));
  ASSERT_EQ(r.code, 0) << r.out;
  const SafeTensors want = SafeTensors::open(tmp("w.safetensors"));
  struct Case {
    const char* world;
    double facing;  // degrees, counterclockwise seen from above, from the frame's x axis
  };
  for (const Case c : {Case{"enu", 123.0}, Case{"nwu", -41.5}, Case{"ned", 207.0}}) {
    const double a = c.facing * M_PI / 180, ca = std::cos(a), sa = std::sin(a);
    // z up (enu, nwu): forward (cos, sin, 0), left = up × forward = (−sin, cos, 0).
    // z down (ned; counterclockwise from above is toward −y): forward (cos, −sin, 0),
    // up (0, 0, −1), left = up × forward = (−sin, −cos, 0).
    const bool down = std::string(c.world) == "ned";
    const double left[3] = {-sa, down ? -ca : ca, 0}, up[3] = {0, 0, down ? -1.0 : 1.0},
                 fwd[3] = {ca, down ? -sa : sa, 0};
    double R_iw[9];  // columns: W's x (left), y (up), z (forward) in I
    for (int i = 0; i < 3; ++i) R_iw[i * 3] = left[i], R_iw[i * 3 + 1] = up[i], R_iw[i * 3 + 2] = fwd[i];
    std::vector<float> vendor(raw.size());
    for (int64_t k = 0; k < L * 6; ++k) {
      const float* x = raw.data() + k * 12;
      float* v = vendor.data() + k * 12;
      for (int i = 0; i < 3; ++i) {
        double acc = 0;
        for (int j = 0; j < 3; ++j) acc += R_iw[i * 3 + j] * x[j];
        v[i] = static_cast<float>(acc);
        for (int col = 0; col < 3; ++col) {
          double e = 0;
          for (int j = 0; j < 3; ++j) e += R_iw[i * 3 + j] * x[3 + j * 3 + col];
          v[3 + i * 3 + col] = static_cast<float>(e);
        }
      }
    }
    const std::string csv = tmp(std::string("vendor_") + c.world + ".csv");
    write_csv(csv, vendor, L);
    const std::string run = "run --threads 1 --weights " + wt + " --input " + csv + " --calibrate-tpose 1 --world " +
                            c.world + " --output " + tmp("vendor.safetensors");
    char facing[32];
    std::snprintf(facing, sizeof facing, " --facing %.17g", c.facing);
    r = sh(run + facing);
    ASSERT_EQ(r.code, 0) << r.out;
    const SafeTensors got = SafeTensors::open(tmp("vendor.safetensors"));
    for (const char* nm : {"head.out", "rotmat", "sigma", "root_rotmat"}) {
      const auto x = got.to_f32(nm), y = want.to_f32(nm);
      const auto d = compare_tensor(nm, want.info(nm).shape, x.data(), y.data(), static_cast<int64_t>(y.size()));
      EXPECT_LT(d.rel_err, 1e-4) << c.world << " " << nm;
    }
    // Taking the vendor's world as W, or the right frame facing the wrong way, gives a
    // body the model never saw: the outputs differ by far more than the tolerance.
    for (const std::string wrong : {std::string(" --facing 0"), std::string(facing) + " --world w"}) {
      r = sh(run + wrong);
      ASSERT_EQ(r.code, 0) << r.out;
      const auto x = SafeTensors::open(tmp("vendor.safetensors")).to_f32("head.out"), y = want.to_f32("head.out");
      EXPECT_GT(
          compare_tensor("head.out", want.info("head.out").shape, x.data(), y.data(), static_cast<int64_t>(y.size()))
              .rel_err,
          1e-2)
          << c.world << wrong;
    }
  }
  // What the options refuse, naming the problem.
  r = sh("run --threads 1 --weights " + wt + " --input " + tmp("vendor_enu.csv") +
         " --calibrate-tpose 1 --world 'e<n>u' --output " + tmp("x.safetensors"));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("world frame 'e<n>u' is not one of w, enu, nwu, ned"), std::string::npos) << r.out;
  r = sh("run --threads 1 --weights " + wt + " --input " + tmp("vendor_enu.csv") +
         " --calibrate-tpose 1 --world enu --facing north --output " + tmp("x.safetensors"));
  EXPECT_NE(r.out.find("--facing must be a number of degrees, got 'north'"), std::string::npos) << r.out;
  r = sh("run --threads 1 --weights " + wt + " --input " + tmp("vendor_enu.csv") + " --world enu --output " +
         tmp("x.safetensors"));
  EXPECT_NE(r.out.find("give --calibrate-tpose too"), std::string::npos) << r.out;
}

// SMPL motion on hand-made cases: one regressed joint rotated, the rest identity.
TEST(Smpl, HandComputedPoseTranslationAndBvh) {
  Config cfg;
  const int J = cfg.num_joints();
  const int64_t L = 2;
  std::vector<float> rotmat(L * J * 9, 0.f), root(L * 9, 0.f), vel = {0.6f, 0, 0, 0, 0, 0};
  for (int64_t i = 0; i < L * J; ++i) rotmat[i * 9] = rotmat[i * 9 + 4] = rotmat[i * 9 + 8] = 1;
  // Frame 0: the pelvis turned 90° about y, and joint 4 (left knee, k = 3 in the list)
  // at 90° about x in the pelvis frame; its parent (left hip) is identity.
  const float Ry[9] = {0, 0, 1, 0, 1, 0, -1, 0, 0}, Rx[9] = {1, 0, 0, 0, 0, -1, 0, 1, 0};
  std::copy_n(Ry, 9, root.data());
  for (int i : {0, 4, 8}) root[9 + i] = 1;
  ASSERT_EQ(cfg.joints[3], 4);
  std::copy_n(Rx, 9, rotmat.data() + 3 * 9);
  const smpl::Motion m = smpl::build_motion(cfg, rotmat.data(), root.data(), vel.data(), L);
  const auto aa = smpl::axis_angles(m);
  EXPECT_NEAR(aa[0 * 3 + 1], M_PI / 2, 1e-6);  // pelvis: 90° about y
  EXPECT_NEAR(aa[4 * 3 + 0], M_PI / 2, 1e-6);  // left knee local = hipᵀ · knee = Rx
  for (int j : {1, 2, 3}) EXPECT_NEAR(std::abs(aa[j * 3]) + std::abs(aa[j * 3 + 1]) + std::abs(aa[j * 3 + 2]), 0, 1e-9);
  for (int j : {7, 8, 10, 11, 20, 21, 22, 23})  // unobserved: identity relative to the parent
    for (int i = 0; i < 3; ++i) EXPECT_EQ(aa[j * 3 + i], 0.f) << j;
  // Start: the pelvis at the rest height over the origin; SMPL's lowest rest joint is the
  // right foot, 0.09051332 + 0.38368791 + 0.4200455 + 0.06210566 m below it (kOffset's
  // y column; the left foot is 0.9559 m down). Translation: p(1) = p(0) + R_root(0) ·
  // (0.6, 0, 0) / 60 = p(0) + (0, 0, −0.01).
  EXPECT_NEAR(m.trans[1], 0.95635239, 1e-8);
  EXPECT_EQ(m.trans[0], 0);
  EXPECT_NEAR(m.trans[3], 0, 1e-12);
  EXPECT_NEAR(m.trans[4], m.trans[1], 1e-12);
  EXPECT_NEAR(m.trans[5], -0.01, 1e-8);  // 0.6f is not 0.6
  // A given skeleton and start: every bone twice as long, p(0) given; the pelvis frame
  // turned 90° about y maps the knee's rest offset (x, y, z) to (z, y, −x).
  smpl::Skeleton twice = smpl::kOffset;
  for (auto& o : twice)
    for (double& v : o) v *= 2;
  const double start[3] = {1, 2, 3};
  const smpl::Motion m2 = smpl::build_motion(cfg, rotmat.data(), root.data(), vel.data(), L, twice, start);
  const auto p2 = smpl::positions(m2);
  EXPECT_NEAR(p2[1 * 3 + 0], 1 + 2 * smpl::kOffset[1][2], 1e-6);
  EXPECT_NEAR(p2[1 * 3 + 1], 2 + 2 * smpl::kOffset[1][1], 1e-6);
  EXPECT_NEAR(p2[1 * 3 + 2], 3 - 2 * smpl::kOffset[1][0], 1e-6);
  EXPECT_NE(bvh_text(m2).find("JOINT L_Hip\n  {\n    OFFSET 0.11716270 -0.16456008 -0.03532816\n"), std::string::npos);
  smpl::Skeleton bad = smpl::kOffset;
  bad[5][1] = std::nan("");
  EXPECT_TRUE(throws_with([&] { smpl::build_motion(cfg, rotmat.data(), root.data(), vel.data(), L, bad); },
                          {"skeleton offset of joint 5 (R_Knee)"}));
  // Forward kinematics: the left knee sits at R_root · offset_hip + R_root · offset_knee.
  const auto p = smpl::positions(m);
  const auto& oh = smpl::kOffset[1];
  const auto& ok = smpl::kOffset[4];
  EXPECT_NEAR(p[4 * 3 + 1], m.trans[1] + oh[1] + ok[1], 1e-6);
  EXPECT_NEAR(p[4 * 3 + 0], oh[2] + ok[2], 1e-6);  // Ry maps (x,y,z) to (z, y, −x)
  EXPECT_NEAR(p[4 * 3 + 2], -(oh[0] + ok[0]), 1e-6);
  // Axis-angle of a rotation by 179.99° and by 180° keeps its axis.
  const R3 near_pi = rodrigues(0, 0, M_PI - 1e-4), pi = rodrigues(0, M_PI, 0);
  double v[3];
  smpl::axis_angle(near_pi.data(), v);
  EXPECT_NEAR(v[2], M_PI - 1e-4, 1e-9);
  smpl::axis_angle(pi.data(), v);
  EXPECT_NEAR(std::abs(v[1]), M_PI, 1e-9);
  // BVH: 24 JOINT/ROOT entries, the frame count, one line per frame of 6 + 23·3 numbers.
  const std::string b = bvh_text(m);
  size_t joints = 0;
  for (size_t at = 0; (at = b.find("JOINT ", at)) != std::string::npos; ++at) ++joints;
  EXPECT_EQ(joints, 23u);
  EXPECT_NE(b.find("ROOT Pelvis"), std::string::npos);
  EXPECT_NE(b.find("Frames: 2\nFrame Time: 0.01666667\n"), std::string::npos);
  std::istringstream lines(b.substr(b.find("Frame Time")));
  std::string line;
  std::getline(lines, line);
  std::getline(lines, line);
  std::istringstream nums(line);
  std::vector<double> x;
  for (double d; nums >> d;) x.push_back(d);
  ASSERT_EQ(x.size(), 6u + 23 * 3);
  EXPECT_NEAR(x[4], 90, 1e-4);  // pelvis Z Y X: (0, 90, 0)
}

TEST(Smpl, ExportCliWritesBothFormatsAndRefusesBadInput) {
  const std::string w = kDir + "/tiny_online_default.safetensors";
  auto r = sh("run --threads 1 --weights " + w + " --input " + kDir + "/sample_imu.safetensors --output " +
              tmp("p.safetensors"));
  ASSERT_EQ(r.code, 0) << r.out;
  r = sh("export --poses " + tmp("p.safetensors") + " --format smpl --output " + tmp("smpl.safetensors"));
  ASSERT_EQ(r.code, 0) << r.out;
  const SafeTensors s = SafeTensors::open(tmp("smpl.safetensors"));
  EXPECT_EQ(s.info("pose").shape, (std::vector<int64_t>{317, 24, 3}));
  EXPECT_EQ(s.info("trans").shape, (std::vector<int64_t>{317, 3}));
  EXPECT_EQ(s.info("joints").shape, (std::vector<int64_t>{317, 24, 3}));
  r = sh("export --poses " + tmp("p.safetensors") + " --format bvh --output " + tmp("p.bvh"));
  ASSERT_EQ(r.code, 0) << r.out;
  std::ifstream f(tmp("p.bvh"));
  const std::string text((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("Frames: 317\n"), std::string::npos);
  r = sh("export --poses " + tmp("p.safetensors") + " --format fbx --output " + tmp("p.fbx"));
  EXPECT_NE(r.out.find("--format must be bvh or smpl"), std::string::npos) << r.out;
  r = sh("export --poses " + kDir + "/sample_imu.safetensors --format bvh --output " + tmp("q.bvh"));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("no tensor 'rotmat'"), std::string::npos) << r.out;
  r = sh("export --poses " + kDir + "/tiny_online_default.golden.safetensors --format bvh --output " + tmp("q.bvh"));
  EXPECT_NE(r.out.find("root_rotmat"), std::string::npos) << r.out;
  r = sh("export --poses " + tmp("p.safetensors") + " --skeleton " + kDir + "/sample_imu.safetensors --format bvh " +
         "--output " + tmp("q.bvh"));
  EXPECT_NE(r.out.find("sample_imu.safetensors: no tensor 'offsets'"), std::string::npos) << r.out;
  // motion.py's truth on its own subject's skeleton (the file's offsets): the pelvis
  // follows root_pos and each regressed joint sits at root_pos + R_root · pos, both
  // motion.py's own positions, within 1 mm on every frame (the export builds them from
  // rot6d, the offsets and the integrated root_vel instead).
  if (!have("heldout/truth.safetensors")) return;
  const SafeTensors t = SafeTensors::open(kDir + "/heldout/truth.safetensors");
  r = sh("export --poses " + kDir + "/heldout/truth.safetensors --format smpl --output " + tmp("truth.smpl"));
  ASSERT_EQ(r.code, 0) << r.out;
  const auto joints = SafeTensors::open(tmp("truth.smpl")).to_f32("joints");
  const auto root_pos = t.to_f32("root_pos"), R = t.to_f32("root_rotmat"), pos = t.to_f32("pos");
  const int64_t L = t.info("pos").shape[0];
  const std::vector<int> regressed = Config{}.joints;
  double worst = 0;
  for (int64_t f = 0; f < L; ++f) {
    const float* p0 = root_pos.data() + f * 3;
    for (int i = 0; i < 3; ++i) worst = std::max(worst, std::abs(joints[f * 72 + i] - double(p0[i])));
    for (size_t k = 0; k < regressed.size(); ++k)
      for (int i = 0; i < 3; ++i) {
        double w = p0[i];
        for (int c = 0; c < 3; ++c) w += R[f * 9 + i * 3 + c] * double(pos[(f * 15 + k) * 3 + c]);
        worst = std::max(worst, std::abs(joints[f * 72 + regressed[k] * 3 + i] - w));
      }
  }
  EXPECT_LT(worst, 1e-3) << "metres";
  std::printf("truth export vs motion.py positions: max %.3g mm over %ld frames\n", worst * 1e3, long(L));
}

}  // namespace
}  // namespace imutext
