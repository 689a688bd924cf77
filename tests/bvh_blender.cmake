# ctest blender_bvh: `imutext export` on the README main job's output (readme_main_job
# writes it), as BVH and as SMPL parameters, then Blender's own BVH importer loads the
# BVH (tools/blender_bvh_check.py): 24 bones, every frame, 60 fps, joint positions
# within 1 mm of imutext's forward kinematics.
#   cmake -DCLI=<imutext> -DBLENDER=<blender> -DPOSES=<run output> -DOUT=<dir> -DSRC=<source> -P bvh_blender.cmake
foreach(fmt bvh smpl)
  set(ext ${fmt})
  if(fmt STREQUAL "smpl")  # not sample_poses.safetensors: that is the input (--poses)
    set(ext smpl.safetensors)
  endif()
  execute_process(COMMAND ${CLI} export --poses ${POSES} --format ${fmt} --output ${OUT}/sample_poses.${ext}
                  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  message(STATUS "${out}${err}")
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "imutext export --format ${fmt} failed (exit ${rc})")
  endif()
endforeach()
execute_process(COMMAND ${BLENDER} -b --factory-startup --python-exit-code 1 -P ${SRC}/tools/blender_bvh_check.py --
                        ${OUT}/sample_poses.bvh ${OUT}/sample_poses.smpl.safetensors
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
message(STATUS "${out}${err}")
if(NOT rc EQUAL 0 OR NOT out MATCHES "BVH check passed")
  message(FATAL_ERROR "Blender's BVH check failed (exit ${rc})")
endif()
