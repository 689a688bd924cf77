# ctest blender_bvh: exports loaded by Blender's own BVH importer with its default axes
# (tools/blender_bvh_check.py), checked against the truth, not only against imutext:
# 1. the README main job's output (readme_main_job writes it) as BVH and as SMPL
#    parameters: 24 bones, every frame, 60 fps, joints within 1 mm of imutext's forward
#    kinematics (random weights on a synthetic sample: no body to be upright);
# 2. a held-out motion.py sequence with walking and turns (seed 10, 20 s, its T-pose
#    first): its ground truth exported on the subject's skeleton must put every joint
#    within 1 mm of motion.py's own positions in Blender (BVH) and in the SMPL export,
#    upright; the trained online model's reconstruction of the same sequence
#    (calibrated from the T-pose) must be upright and its pelvis path must follow the
#    truth's heading.
#   cmake -DCLI=<imutext> -DBLENDER=<blender> -DPOSES=<run output> -DOUT=<dir> -DSRC=<source> -P bvh_blender.cmake
function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  message(STATUS "${out}${err}")
  if(NOT rc EQUAL 0)
    string(REPLACE ";" " " cmd "${ARGN}")
    message(FATAL_ERROR "failed (exit ${rc}): ${cmd}")
  endif()
  set(last_out "${out}" PARENT_SCOPE)
endfunction()
function(blender)
  run(${BLENDER} -b --factory-startup --python-exit-code 1 -P ${SRC}/tools/blender_bvh_check.py -- ${ARGN})
  if(NOT last_out MATCHES "BVH check passed")
    message(FATAL_ERROR "Blender's BVH check failed: ${ARGN}")
  endif()
endfunction()

# 1. The main job's poses.
run(${CLI} export --poses ${POSES} --format bvh --output ${OUT}/sample_poses.bvh)
# not sample_poses.safetensors: that is the input (--poses)
run(${CLI} export --poses ${POSES} --format smpl --output ${OUT}/sample_poses.smpl.safetensors)
blender(${OUT}/sample_poses.bvh ${OUT}/sample_poses.smpl.safetensors)

# 2. Truth and reconstruction of a held-out sequence.
set(seq ${OUT}/blender_walk)
run(bash ${SRC}/tools/reference/python.sh ${SRC}/tools/reference/motion.py --seed 10 --seconds 20 --mounting --joints
    --out ${seq})
run(${CLI} export --poses ${seq}/truth.safetensors --format bvh --output ${seq}/truth.bvh)
run(${CLI} export --poses ${seq}/truth.safetensors --format smpl --output ${seq}/truth.smpl.safetensors)
blender(${seq}/truth.bvh ${seq}/truth.safetensors --upright --also ${seq}/truth.smpl.safetensors)
run(${CLI} run --weights ${SRC}/weights/trained_online.safetensors --input ${seq}/imu.safetensors
    --calibrate-tpose 1 --output ${seq}/recon.safetensors)
run(${CLI} export --poses ${seq}/recon.safetensors --skeleton ${seq}/truth.safetensors --format bvh
    --output ${seq}/recon.bvh)
run(${CLI} export --poses ${seq}/recon.safetensors --skeleton ${seq}/truth.safetensors --format smpl
    --output ${seq}/recon.smpl.safetensors)
blender(${seq}/recon.bvh ${seq}/recon.smpl.safetensors --upright --follows ${seq}/truth.safetensors)
