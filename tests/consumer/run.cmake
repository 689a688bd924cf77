# ctest install_and_consume: install the build tree into a prefix inside the build
# directory, configure and build tests/consumer against it with find_package, run both
# consumers; then link the C consumer by hand with the pkg-config flags and run it.
#   cmake -DBUILD=<build dir> -DSRC=<source dir> -DWEIGHTS=<model> -P run.cmake
set(prefix ${BUILD}/test-install)
set(cbuild ${BUILD}/test-consumer)
function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  message(STATUS "${out}")
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "failed (${rc}): ${ARGN}\n${out}\n${err}")
  endif()
endfunction()
file(REMOVE_RECURSE ${prefix} ${cbuild})
run(${CMAKE_COMMAND} --install ${BUILD} --prefix ${prefix})
# Only the public API headers are installed (the consumers below build on them alone).
file(GLOB_RECURSE headers RELATIVE ${prefix}/include ${prefix}/include/*)
list(SORT headers)
if(NOT headers STREQUAL "model/api/error.h;model/api/imutext.h;model/api/imutext.hpp")
  message(FATAL_ERROR "installed headers are not the public API: ${headers}")
endif()
run(${CMAKE_COMMAND} -S ${SRC}/tests/consumer -B ${cbuild} -G Ninja -DCMAKE_PREFIX_PATH=${prefix}
    -DCMAKE_BUILD_TYPE=Release)
run(${CMAKE_COMMAND} --build ${cbuild} -j2)
run(${cbuild}/consumer_cxx ${WEIGHTS})
run(${cbuild}/consumer_c ${WEIGHTS})
# pkg-config
find_program(PKG_CONFIG pkg-config)
if(PKG_CONFIG)
  set(ENV{PKG_CONFIG_PATH} ${prefix}/lib/pkgconfig)
  execute_process(COMMAND ${PKG_CONFIG} --cflags --libs imutext OUTPUT_VARIABLE flags OUTPUT_STRIP_TRAILING_WHITESPACE
                  RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "pkg-config imutext failed")
  endif()
  separate_arguments(flags UNIX_COMMAND "${flags}")
  run(c++ -x c ${SRC}/tests/consumer/main.c -x none ${flags} -o ${cbuild}/consumer_pc)
  run(${cbuild}/consumer_pc ${WEIGHTS})
endif()
message(STATUS "install_and_consume: ok")
