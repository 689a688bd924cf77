/* Streams a recorded IMU sequence through the imutext C API, frame by frame, as a
 * device loop would, and prints the poses.
 *
 *   imutext_stream_example WEIGHTS.safetensors IMU.safetensors [every [POSES.f32]]
 *
 * IMU.safetensors holds imu_raw [L,6,12] (e.g. weights/sample_imu.safetensors). Prints
 * every `every`-th pose (default 50): frame, root velocity and the first joint's
 * rotation matrix; exits 0 when every frame came back exactly once, in order. With
 * POSES.f32, every pose is also written there as raw float32, frame by frame:
 * head_out [138] | rotmat [135] | sigma [72] (CApi.StreamExampleMatchesCppStream
 * compares them with the C++ Stream's). */
#include <stdio.h>
#include <stdlib.h>

#include "imutext/imutext.h"
#include "tools/example_check.h"

struct state {
  long long next; /* the frame expected next */
  long long every;
  int order_ok;
  FILE* out; /* POSES.f32, or NULL */
  int write_ok;
};

static void on_pose(const imutext_pose* p, void* user) {
  struct state* st = (struct state*)user;
  if (p->frame != st->next) st->order_ok = 0;
  st->next = p->frame + 1;
  if (st->out &&
      (fwrite(p->head_out, sizeof(float), 138, st->out) != 138 ||
       fwrite(p->rotmat, sizeof(float), 135, st->out) != 135 || fwrite(p->sigma, sizeof(float), 72, st->out) != 72))
    st->write_ok = 0;
  if (p->frame % st->every == 0) {
    const float* v = p->head_out + 135; /* root_vel */
    const float* R = p->rotmat;         /* joint 0, row-major 3x3 */
    printf("frame %4lld  root_vel % .4f % .4f % .4f  R0 [% .3f % .3f % .3f; % .3f % .3f % .3f; % .3f % .3f % .3f]\n",
           (long long)p->frame, v[0], v[1], v[2], R[0], R[1], R[2], R[3], R[4], R[5], R[6], R[7], R[8]);
  }
}

int main(int argc, char** argv) {
  if (argc < 3) {
    fprintf(stderr, "usage: %s WEIGHTS.safetensors IMU.safetensors [every [POSES.f32]]\n", argv[0]);
    return 2;
  }
  struct state st = {0, argc > 3 ? atoll(argv[3]) : 50, 1, NULL, 1};
  if (st.every < 1) st.every = 1;
  if (argc > 4 && !(st.out = fopen(argv[4], "wb"))) {
    fprintf(stderr, "%s: cannot open for writing\n", argv[4]);
    return 1;
  }

  int64_t shape[8];
  int ndim = 0;
  CHECK(imutext_read_f32(argv[2], "imu_raw", NULL, 0, shape, &ndim));
  if (ndim != 3 || shape[1] != 6 || shape[2] != 12) {
    fprintf(stderr, "%s: imu_raw must be [L,6,12]\n", argv[2]);
    return 1;
  }
  const long long L = shape[0];
  float* raw = (float*)malloc((size_t)L * 72 * sizeof(float));
  if (!raw) return 1;
  CHECK(imutext_read_f32(argv[2], "imu_raw", raw, (size_t)L * 72, shape, &ndim));

  imutext_model* model = NULL;
  CHECK(imutext_model_load(argv[1], &model));
  imutext_model_info info;
  CHECK(imutext_model_info_get(model, &info));
  printf("model: T=%d, hop=%d, emit=%d, %s\n", info.frames, info.stream_hop, info.stream_emit,
         info.offline ? "offline" : "online");

  imutext_stream_options opt = {1, 0, on_pose, &st};
  /* A device that paces its input has nothing to do between hops: its threads sleep at
   * once instead of spinning (same poses; docs/streaming.md). */
  imutext_session_options run = imutext_session_options_default();
  run.spin_us = 0;
  imutext_stream* stream = NULL;
  CHECK(imutext_stream_create_ex(model, &opt, &run, &stream));
  CHECK(imutext_model_free(model)); /* the stream keeps what it needs */
  for (long long f = 0; f < L; ++f) CHECK(imutext_stream_push(stream, raw + f * 72));
  CHECK(imutext_stream_finish(stream));

  /* A bad reading is refused with a message naming frame and sensor. */
  if (imutext_stream_push(stream, raw) == IMUTEXT_OK) return 1;
  printf("push after finish: %s\n", imutext_last_error());
  CHECK(imutext_stream_destroy(stream));
  free(raw);
  if (st.out && fclose(st.out) != 0) st.write_ok = 0;
  if (!st.write_ok) fprintf(stderr, "%s: write failed\n", argv[4]);

  printf("frames in %lld, out %lld, %s\n", L, st.next, st.order_ok ? "in order" : "OUT OF ORDER");
  return (st.next == L && st.order_ok && st.write_ok) ? 0 : 1;
}
