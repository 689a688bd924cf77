# ctest readme_main_job: the README's main job (tools/quickstart.sh without --setup):
# the base online model streams weights/sample_imu.safetensors (317 frames) and its
# poses are compared with the PyTorch reference driver's. Passes when the CLI exits 0,
# ran 64 windows in stream mode, and reports every tensor within the SPEC tolerance.
#   cmake -DCLI=<imutext> -DWEIGHTS=<weights dir> -DOUT=<output file> -P main_job.cmake
foreach(f base_online.safetensors sample_imu.safetensors sample_imu.ref.base_online.safetensors)
  if(NOT EXISTS ${WEIGHTS}/${f})
    message(FATAL_ERROR "${WEIGHTS}/${f} is missing: make it with tools/reference/make_defaults.sh --base")
  endif()
endforeach()
execute_process(COMMAND ${CLI} run --weights ${WEIGHTS}/base_online.safetensors --input ${WEIGHTS}/sample_imu.safetensors
                        --output ${OUT} --reference ${WEIGHTS}/sample_imu.ref.base_online.safetensors
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
message(STATUS "${out}${err}")
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "the main job failed (exit ${rc})")
endif()
if(NOT out MATCHES "frames +317\n")
  message(FATAL_ERROR "the main job did not stream 317 frames")
endif()
if(NOT out MATCHES "windows +64 \\(stream\\)")
  message(FATAL_ERROR "the main job did not run 64 windows in stream mode")
endif()
if(NOT out MATCHES "within SPEC tolerance")
  message(FATAL_ERROR "the main job's poses are not within the SPEC tolerance of the reference")
endif()

# The accuracy half: `imutext eval` of the trained online model on the held-out sequence.
set(MAX_ANG_DEG 7)  # measured 3.60 (the model trained in W, 2026-12-24); 5.33 before it
foreach(f trained_online.safetensors heldout/imu.safetensors heldout/truth.safetensors)
  if(NOT EXISTS ${WEIGHTS}/${f})
    message(FATAL_ERROR "${WEIGHTS}/${f} is missing (committed; see weights/README.md)")
  endif()
endforeach()
execute_process(COMMAND ${CLI} eval --weights ${WEIGHTS}/trained_online.safetensors
                        --input ${WEIGHTS}/heldout/imu.safetensors --truth ${WEIGHTS}/heldout/truth.safetensors
                        --calibrate-tpose 1
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
message(STATUS "${out}${err}")
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "the main job's accuracy check failed (exit ${rc})")
endif()
if(NOT out MATCHES "sip_deg=([0-9.]+) ang_deg=([0-9.]+) pos_cm=([0-9.]+) jitter=([0-9.]+)\n$")
  message(FATAL_ERROR "imutext eval did not end with its metrics line")
endif()
if(CMAKE_MATCH_2 GREATER MAX_ANG_DEG)
  message(FATAL_ERROR "the trained online model's angular error ${CMAKE_MATCH_2} deg is above ${MAX_ANG_DEG}")
endif()
