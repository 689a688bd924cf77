/* The C API of an installed imutext: load, stream in poll mode, count poses. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "imutext/imutext.h"

int main(int argc, char** argv) {
  if (argc < 2) return 2;
  /* The installed library is the version of the installed header (one version, one place). */
  if (strcmp(imutext_version(), IMUTEXT_VERSION_STRING) != 0) {
    fprintf(stderr, "consumer_c: library %s, header %s\n", imutext_version(), IMUTEXT_VERSION_STRING);
    return 1;
  }
  printf("consumer_c: imutext %s\n", imutext_version());
  imutext_model* m = NULL;
  if (imutext_model_load(argv[1], &m) != IMUTEXT_OK) {
    fprintf(stderr, "consumer_c: %s\n", imutext_last_error());
    return 1;
  }
  imutext_stream_options opt = {1, 0, NULL, NULL};
  imutext_stream* s = NULL;
  if (imutext_stream_create(m, &opt, &s) != IMUTEXT_OK) return 1;
  float f[72] = {0};
  long long got_total = 0;
  imutext_pose p;
  int got = 0;
  for (int i = 0; i < 57; ++i) {
    for (int k = 0; k < 6; ++k) {
      const float a = 0.02f * (float)i + (float)k;
      f[k * 12 + 3] = cosf(a), f[k * 12 + 4] = -sinf(a), f[k * 12 + 6] = sinf(a), f[k * 12 + 7] = cosf(a);
      f[k * 12 + 11] = 1.f;
    }
    if (imutext_stream_push(s, f) != IMUTEXT_OK) return 1;
    while (imutext_stream_poll(s, &p, &got) == IMUTEXT_OK && got) got_total += p.frame == got_total;
  }
  if (imutext_stream_finish(s) != IMUTEXT_OK) return 1;
  while (imutext_stream_poll(s, &p, &got) == IMUTEXT_OK && got) got_total += p.frame == got_total;
  imutext_stream_destroy(s);
  imutext_model_free(m);
  printf("consumer_c: %lld of 57 frames in order\n", got_total);
  return got_total == 57 ? 0 : 1;
}
