/* Offline use of the imutext C API: a whole recorded sequence with text labels through
 * the SPEC §8 offline driver (§5 label selection, §7 smoothing), as a batch tool would.
 *
 *   imutext_offline_example WEIGHTS IN (--bank BANK | --vocab VOCAB.txt.gz) LABEL...
 *
 * IN is a safetensors file with imu_raw [L,6,12] (e.g. weights/sample_imu.safetensors)
 * or a CSV recording (docs/recordings.md; calibrated with no T-pose here). LABEL is
 * "text" (a sequence label) or "text@START-END" (a frame label over frames
 * [START, END)). Texts are looked up in the bank, or tokenized and run through the
 * model's CLIP tower. Prints the agreement score of each window and a few smoothed
 * root velocities; exits 0 when every frame came back finite. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "imutext/imutext.h"
#include "tools/example_check.h"

int main(int argc, char** argv) {
  if (argc < 6 || (strcmp(argv[3], "--bank") && strcmp(argv[3], "--vocab"))) {
    fprintf(stderr, "usage: %s WEIGHTS IN (--bank BANK | --vocab VOCAB) LABEL...\n", argv[0]);
    return 2;
  }
  imutext_model* m;
  CHECK(imutext_model_load(argv[1], &m));
  imutext_model_info info;
  CHECK(imutext_model_info_get(m, &info));

  /* The raw readings, then SPEC §1 normalisation. */
  int64_t L = 0, shape[8];
  int nd = 0;
  float* raw;
  const size_t n = strlen(argv[2]);
  const int csv = n > 4 && strcmp(argv[2] + n - 4, ".csv") == 0;
  if (csv) {
    CHECK(imutext_read_recording_csv(argv[2], NULL, 0, &L));
  } else {
    CHECK(imutext_read_f32(argv[2], "imu_raw", NULL, 0, shape, &nd));
    L = shape[0];
  }
  raw = malloc((size_t)L * 72 * sizeof(float));
  float* imu = malloc((size_t)L * 72 * sizeof(float));
  if (csv) {
    float* dev = malloc((size_t)L * 72 * sizeof(float));
    CHECK(imutext_read_recording_csv(argv[2], dev, (size_t)L * 72, &L));
    CHECK(imutext_calibrate_recording(dev, L, IMUTEXT_ACC_MS2, IMUTEXT_ACC_GLOBAL, 0, NULL, raw));
    free(dev);
  } else {
    CHECK(imutext_read_f32(argv[2], "imu_raw", raw, (size_t)L * 72, shape, &nd));
  }
  CHECK(imutext_normalize(m, raw, L, imu));

  /* Labels: texts, resolved by the bank or by the tokenizer + CLIP tower. */
  imutext_bank* bank = NULL;
  imutext_tokenizer* tok = NULL;
  if (!strcmp(argv[3], "--bank"))
    CHECK(imutext_bank_load(argv[4], m, &bank));
  else
    CHECK(imutext_tokenizer_load(argv[4], &tok));
  const int nl = argc - 5;
  imutext_sequence_label* labels = calloc((size_t)nl, sizeof *labels);
  for (int i = 0; i < nl; ++i) {
    char* text = argv[5 + i];
    char* at = strrchr(text, '@');
    long long a, b;
    labels[i].group = 0;
    labels[i].start = labels[i].end = -1;
    if (at && sscanf(at + 1, "%lld-%lld", &a, &b) == 2) {
      *at = 0;
      labels[i].group = 1;
      labels[i].start = a;
      labels[i].end = b;
    }
    labels[i].text = text;
  }

  int64_t windows = 0;
  CHECK(imutext_sequence_windows(m, L, &windows));
  float* head = malloc((size_t)L * 138 * sizeof(float));
  float* smoothed = malloc((size_t)L * 138 * sizeof(float));
  float* sim = malloc((size_t)windows * sizeof(float));
  imutext_session* s;
  CHECK(imutext_session_create(m, 1, &s));
  imutext_sequence_out out = {NULL, head, NULL, smoothed, NULL, sim, 0, L, windows}; /* capacities */
  CHECK(imutext_session_run_sequence(s, imu, L, labels, nl, bank, tok, &out));

  int finite = 1;
  for (int64_t i = 0; i < L * 138; ++i) finite &= isfinite(head[i]) && isfinite(smoothed[i]);
  printf("frames %lld, windows %lld, labels %d\n", (long long)L, (long long)out.windows, nl);
  for (int64_t w = 0; w < out.windows; ++w) printf("window %lld  sim % .4f\n", (long long)w, sim[w]);
  for (int64_t t = 0; t < L; t += 100) {
    const float* v = smoothed + t * 138 + 135; /* root_vel, smoothed */
    printf("frame %4lld  root_vel (smoothed) % .4f % .4f % .4f\n", (long long)t, v[0], v[1], v[2]);
  }
  printf("%s\n", finite ? "all outputs finite" : "NON-FINITE OUTPUT");

  imutext_session_destroy(s);
  imutext_bank_free(bank);
  imutext_tokenizer_free(tok);
  imutext_model_free(m);
  free(labels), free(head), free(smoothed), free(sim), free(raw), free(imu);
  return finite ? 0 : 1;
}
