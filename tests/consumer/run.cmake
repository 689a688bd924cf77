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
if(NOT headers STREQUAL "imutext/error.h;imutext/imutext.h;imutext/imutext.hpp")
  message(FATAL_ERROR "installed headers are not the public API: ${headers}")
endif()
run(${CMAKE_COMMAND} -S ${SRC}/tests/consumer -B ${cbuild} -G Ninja -DCMAKE_PREFIX_PATH=${prefix}
    -DCMAKE_BUILD_TYPE=Release)
run(${CMAKE_COMMAND} --build ${cbuild} -j2)
run(${cbuild}/consumer_cxx ${WEIGHTS})
run(${cbuild}/consumer_c ${WEIGHTS})
# The CMake package, pkg-config and the library report the one version of imutext.h.
file(STRINGS ${SRC}/include/imutext/imutext.h vlines REGEX "^#define IMUTEXT_VERSION_(MAJOR|MINOR|PATCH) ")
string(REGEX REPLACE "[^;]*_(MAJOR|MINOR|PATCH) ([0-9]+)" "\\2" vnums "${vlines}")
string(REPLACE ";" "." want_version "${vnums}")
file(GLOB_RECURSE version_files ${prefix}/*/imutextConfigVersion.cmake)
list(GET version_files 0 vf)
file(READ ${vf} vtext)
if(NOT vtext MATCHES "set\\(PACKAGE_VERSION \"${want_version}\"\\)")
  message(FATAL_ERROR "${vf} does not give version ${want_version}")
endif()
# pkg-config: required (a missing pkg-config fails the test, it does not skip it), the
# .pc found under the install's own libdir (multiarch: lib/<triplet>), and the C
# consumer compiled and linked by the C compiler (CC), so the .pc's Libs must carry
# everything a C link needs (the C++ runtime, threads, zlib).
find_program(PKG_CONFIG pkg-config)
if(NOT PKG_CONFIG)
  message(FATAL_ERROR "pkg-config not found: install it (apt-get install pkg-config); the .pc half of this test needs it")
endif()
if(NOT CC)
  message(FATAL_ERROR "run.cmake needs -DCC=<C compiler>")
endif()
if(NOT LIBDIR)
  set(LIBDIR lib)
endif()
set(ENV{PKG_CONFIG_PATH} ${prefix}/${LIBDIR}/pkgconfig)
execute_process(COMMAND ${PKG_CONFIG} --cflags --libs imutext OUTPUT_VARIABLE flags OUTPUT_STRIP_TRAILING_WHITESPACE
                RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "pkg-config imutext failed (PKG_CONFIG_PATH ${prefix}/${LIBDIR}/pkgconfig)")
endif()
execute_process(COMMAND ${PKG_CONFIG} --variable=libdir imutext OUTPUT_VARIABLE pc_libdir
                OUTPUT_STRIP_TRAILING_WHITESPACE)
file(REAL_PATH "${pc_libdir}" pc_libdir)
file(REAL_PATH "${prefix}/${LIBDIR}" want_libdir)
if(NOT pc_libdir STREQUAL want_libdir)
  message(FATAL_ERROR "imutext.pc libdir is ${pc_libdir}, expected ${want_libdir}")
endif()
separate_arguments(flags UNIX_COMMAND "${flags}")
run(${CC} ${SRC}/tests/consumer/main.c ${flags} -o ${cbuild}/consumer_pc)
run(${cbuild}/consumer_pc ${WEIGHTS})
message(STATUS "install_and_consume: ok")
