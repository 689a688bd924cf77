// Every C entry point with each of its required pointer arguments NULL in turn: each
// call is IMUTEXT_ERROR_ARGUMENT with a message naming the function and the argument,
// and the free/destroy functions accept NULL (include/imutext/imutext.h). A mutation that
// made imutext_stream_finish(NULL) return OK failed no test before.
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "imutext/imutext.h"

namespace imutext {
namespace {

const std::string kDir = IMUTEXT_WEIGHTS_DIR;
const std::string kVocab = std::string(IMUTEXT_SHARED_DIR) + "/data/clip/bpe_simple_vocab_16e6.txt.gz";

struct Call {
  const char* fn;
  const char* arg;  // the argument passed as NULL
  std::function<imutext_status()> call;
};

TEST(CApiNull, EveryRequiredPointerIsChecked) {
  imutext_model *m = nullptr, *off = nullptr;
  ASSERT_EQ(imutext_model_load((kDir + "/tiny_online_default.safetensors").c_str(), &m), IMUTEXT_OK);
  ASSERT_EQ(imutext_model_load((kDir + "/tiny_offline_stress.safetensors").c_str(), &off), IMUTEXT_OK);
  imutext_session* s = nullptr;
  ASSERT_EQ(imutext_session_create(m, 1, &s), IMUTEXT_OK);
  imutext_stream* st = nullptr;
  ASSERT_EQ(imutext_stream_create(m, nullptr, &st), IMUTEXT_OK);
  imutext_calibration* cal = nullptr;
  ASSERT_EQ(imutext_calibration_create(IMUTEXT_ACC_MS2, IMUTEXT_ACC_GLOBAL, &cal), IMUTEXT_OK);
  imutext_tokenizer* tok = nullptr;
  const bool have_vocab = std::filesystem::exists(kVocab);
  if (have_vocab) ASSERT_EQ(imutext_tokenizer_load(kVocab.c_str(), &tok), IMUTEXT_OK);

  std::vector<float> f(80 * 72 * 4, 0.f), out(80 * 138 * 4);
  for (int k = 0; k < 80 * 6 * 4; ++k) f[k * 12 + 3] = f[k * 12 + 7] = f[k * 12 + 11] = 1;  // identity rotations
  const std::string csv = "rec.csv";  // never opened: the NULL check comes first
  const std::string w = kDir + "/tiny_online_default.safetensors", bank = kDir + "/trained_offline.bank.safetensors";
  imutext_model_info info;
  imutext_model* mo = nullptr;
  imutext_session* so = nullptr;
  imutext_stream* sto = nullptr;
  imutext_tokenizer* to = nullptr;
  imutext_bank* bo = nullptr;
  imutext_calibration* co = nullptr;
  imutext_window_out wo{nullptr, nullptr, nullptr, 0};
  imutext_sequence_out seq{nullptr, nullptr, nullptr, nullptr, nullptr, nullptr, 0, 0, 0};
  imutext_pose pose;
  int got = 0, nd = 0;
  int64_t n64 = 0, shape[8];
  int32_t ids[77];
  const char* texts[1] = {"walk"};
  const imutext_session_options sopt = imutext_session_options_default();
  const imutext_stream_options stopt{1, 0, nullptr, nullptr};
  const float* F = f.data();
  float* O = out.data();

  const std::vector<Call> calls = {
      {"imutext_model_load", "path", [&] { return imutext_model_load(nullptr, &mo); }},
      {"imutext_model_load", "out", [&] { return imutext_model_load(w.c_str(), nullptr); }},
      {"imutext_model_load_ex", "path", [&] { return imutext_model_load_ex(nullptr, nullptr, &mo); }},
      {"imutext_model_load_ex", "out", [&] { return imutext_model_load_ex(w.c_str(), nullptr, nullptr); }},
      {"imutext_model_info_get", "model", [&] { return imutext_model_info_get(nullptr, &info); }},
      {"imutext_model_info_get", "info", [&] { return imutext_model_info_get(m, nullptr); }},
      {"imutext_normalize", "model", [&] { return imutext_normalize(nullptr, F, 1, O); }},
      {"imutext_normalize", "raw", [&] { return imutext_normalize(m, nullptr, 1, O); }},
      {"imutext_normalize", "out", [&] { return imutext_normalize(m, F, 1, nullptr); }},
      {"imutext_session_create", "model", [&] { return imutext_session_create(nullptr, 1, &so); }},
      {"imutext_session_create", "out", [&] { return imutext_session_create(m, 1, nullptr); }},
      {"imutext_session_create_ex", "model", [&] { return imutext_session_create_ex(nullptr, &sopt, &so); }},
      {"imutext_session_create_ex", "out", [&] { return imutext_session_create_ex(m, &sopt, nullptr); }},
      {"imutext_session_run", "s", [&] { return imutext_session_run(nullptr, F, nullptr, &wo); }},
      {"imutext_session_run", "imu", [&] { return imutext_session_run(s, nullptr, nullptr, &wo); }},
      {"imutext_session_run", "out", [&] { return imutext_session_run(s, F, nullptr, nullptr); }},
      {"imutext_stream_create", "model", [&] { return imutext_stream_create(nullptr, &stopt, &sto); }},
      {"imutext_stream_create", "out", [&] { return imutext_stream_create(m, &stopt, nullptr); }},
      {"imutext_stream_create_ex", "model", [&] { return imutext_stream_create_ex(nullptr, &stopt, &sopt, &sto); }},
      {"imutext_stream_create_ex", "out", [&] { return imutext_stream_create_ex(m, &stopt, &sopt, nullptr); }},
      {"imutext_stream_push", "s", [&] { return imutext_stream_push(nullptr, F); }},
      {"imutext_stream_push", "raw", [&] { return imutext_stream_push(st, nullptr); }},
      {"imutext_stream_push_normalized", "s", [&] { return imutext_stream_push_normalized(nullptr, F); }},
      {"imutext_stream_push_normalized", "imu", [&] { return imutext_stream_push_normalized(st, nullptr); }},
      {"imutext_stream_finish", "s", [&] { return imutext_stream_finish(nullptr); }},
      {"imutext_stream_poll", "s", [&] { return imutext_stream_poll(nullptr, &pose, &got); }},
      {"imutext_stream_poll", "pose", [&] { return imutext_stream_poll(st, nullptr, &got); }},
      {"imutext_stream_poll", "got", [&] { return imutext_stream_poll(st, &pose, nullptr); }},
      {"imutext_tokenizer_load", "vocab_gz", [&] { return imutext_tokenizer_load(nullptr, &to); }},
      {"imutext_tokenizer_load", "out", [&] { return imutext_tokenizer_load(kVocab.c_str(), nullptr); }},
      {"imutext_tokenize", "tok", [&] { return imutext_tokenize(nullptr, "walk", 77, 0, ids); }},
      {"imutext_bank_load", "path", [&] { return imutext_bank_load(nullptr, off, &bo); }},
      {"imutext_bank_load", "model", [&] { return imutext_bank_load(bank.c_str(), nullptr, &bo); }},
      {"imutext_bank_load", "out", [&] { return imutext_bank_load(bank.c_str(), off, nullptr); }},
      {"imutext_encode_labels", "model", [&] { return imutext_encode_labels(nullptr, texts, 1, nullptr, tok, O); }},
      {"imutext_encode_labels", "texts", [&] { return imutext_encode_labels(off, nullptr, 1, nullptr, tok, O); }},
      {"imutext_encode_labels", "features",
       [&] { return imutext_encode_labels(off, texts, 1, nullptr, tok, nullptr); }},
      {"imutext_sequence_windows", "model", [&] { return imutext_sequence_windows(nullptr, 100, &n64); }},
      {"imutext_sequence_windows", "windows", [&] { return imutext_sequence_windows(m, 100, nullptr); }},
      {"imutext_session_run_sequence", "s",
       [&] { return imutext_session_run_sequence(nullptr, F, 100, nullptr, 0, nullptr, nullptr, &seq); }},
      {"imutext_session_run_sequence", "imu",
       [&] { return imutext_session_run_sequence(s, nullptr, 100, nullptr, 0, nullptr, nullptr, &seq); }},
      {"imutext_session_run_sequence", "out",
       [&] { return imutext_session_run_sequence(s, F, 100, nullptr, 0, nullptr, nullptr, nullptr); }},
      {"imutext_session_run_sequence", "labels",
       [&] { return imutext_session_run_sequence(s, F, 100, nullptr, 1, nullptr, nullptr, &seq); }},
      {"imutext_smooth", "model", [&] { return imutext_smooth(nullptr, F, 10, O, nullptr); }},
      {"imutext_smooth", "head_out", [&] { return imutext_smooth(m, nullptr, 10, O, nullptr); }},
      {"imutext_read_recording_csv", "path", [&] { return imutext_read_recording_csv(nullptr, O, 10, &n64); }},
      {"imutext_read_recording_csv", "frames", [&] { return imutext_read_recording_csv(csv.c_str(), O, 10, nullptr); }},
      {"imutext_calibrate_recording", "raw",
       [&] { return imutext_calibrate_recording(nullptr, 1, 0, 0, 0, nullptr, O); }},
      {"imutext_calibrate_recording", "body",
       [&] { return imutext_calibrate_recording(F, 1, 0, 0, 0, nullptr, nullptr); }},
      {"imutext_calibration_create", "out", [&] { return imutext_calibration_create(0, 0, nullptr); }},
      {"imutext_vendor_world", "world", [&] { return imutext_vendor_world(nullptr, 0, O); }},
      {"imutext_vendor_world", "R_wi", [&] { return imutext_vendor_world("enu", 0, nullptr); }},
      {"imutext_calibration_align_world", "c", [&] { return imutext_calibration_align_world(nullptr, F + 3, F + 3); }},
      {"imutext_calibration_align_world", "R_is", [&] { return imutext_calibration_align_world(cal, nullptr, F + 3); }},
      {"imutext_calibration_align_world", "R_ws_known",
       [&] { return imutext_calibration_align_world(cal, F + 3, nullptr); }},
      {"imutext_calibration_tpose", "c", [&] { return imutext_calibration_tpose(nullptr, F, 1, nullptr); }},
      {"imutext_calibration_tpose", "frames", [&] { return imutext_calibration_tpose(cal, nullptr, 1, nullptr); }},
      {"imutext_calibration_skip_tpose", "c", [&] { return imutext_calibration_skip_tpose(nullptr); }},
      {"imutext_calibration_to_body", "c", [&] { return imutext_calibration_to_body(nullptr, F, O); }},
      {"imutext_calibration_to_body", "raw", [&] { return imutext_calibration_to_body(cal, nullptr, O); }},
      {"imutext_calibration_to_body", "body", [&] { return imutext_calibration_to_body(cal, F, nullptr); }},
      {"imutext_read_f32", "path", [&] { return imutext_read_f32(nullptr, "imu_raw", nullptr, 0, shape, &nd); }},
      {"imutext_read_f32", "name", [&] { return imutext_read_f32(w.c_str(), nullptr, nullptr, 0, shape, &nd); }},
      {"imutext_read_f32", "shape", [&] { return imutext_read_f32(w.c_str(), "x", nullptr, 0, nullptr, &nd); }},
      {"imutext_read_f32", "ndim", [&] { return imutext_read_f32(w.c_str(), "x", nullptr, 0, shape, nullptr); }},
  };
  for (const Call& c : calls) {
    if (!have_vocab && std::string(c.fn).find("tokeniz") != std::string::npos) continue;
    EXPECT_EQ(c.call(), IMUTEXT_ERROR_ARGUMENT) << c.fn << "(" << c.arg << " = NULL)";
    const std::string msg = imutext_last_error();
    EXPECT_NE(msg.find(c.fn), std::string::npos) << c.fn << "(" << c.arg << " = NULL): " << msg;
    EXPECT_NE(msg.find(c.arg), std::string::npos) << c.fn << "(" << c.arg << " = NULL): " << msg;
  }
  if (have_vocab) {  // tokenize's text and ids
    EXPECT_EQ(imutext_tokenize(tok, nullptr, 77, 0, ids), IMUTEXT_ERROR_ARGUMENT);
    EXPECT_EQ(imutext_tokenize(tok, "walk", 77, 0, nullptr), IMUTEXT_ERROR_ARGUMENT);
  }
  // NULL is fine for every free and destroy.
  EXPECT_EQ(imutext_model_free(nullptr), IMUTEXT_OK);
  EXPECT_EQ(imutext_session_destroy(nullptr), IMUTEXT_OK);
  EXPECT_EQ(imutext_stream_destroy(nullptr), IMUTEXT_OK);
  EXPECT_EQ(imutext_tokenizer_free(nullptr), IMUTEXT_OK);
  EXPECT_EQ(imutext_bank_free(nullptr), IMUTEXT_OK);
  EXPECT_EQ(imutext_calibration_free(nullptr), IMUTEXT_OK);

  imutext_tokenizer_free(tok);
  imutext_calibration_free(cal);
  imutext_stream_destroy(st);
  imutext_session_destroy(s);
  imutext_model_free(off);
  imutext_model_free(m);
}

}  // namespace
}  // namespace imutext
