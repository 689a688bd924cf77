cmake_minimum_required(VERSION 3.25)
# The version is written once, in the C header (IMUTEXT_VERSION_MAJOR/MINOR/PATCH).
file(STRINGS ${CMAKE_CURRENT_SOURCE_DIR}/include/imutext/imutext.h _imutext_version_lines
     REGEX "^#define IMUTEXT_VERSION_(MAJOR|MINOR|PATCH) [0-9]+$")
foreach(_line ${_imutext_version_lines})
  string(REGEX MATCH "IMUTEXT_VERSION_([A-Z]+) ([0-9]+)" _m "${_line}")
  set(_imutext_version_${CMAKE_MATCH_1} ${CMAKE_MATCH_2})
endforeach()
if(NOT DEFINED _imutext_version_MAJOR OR NOT DEFINED _imutext_version_MINOR OR NOT DEFINED _imutext_version_PATCH)
  message(FATAL_ERROR "include/imutext/imutext.h lacks #define IMUTEXT_VERSION_MAJOR/MINOR/PATCH")
endif()
project(imutext VERSION ${_imutext_version_MAJOR}.${_imutext_version_MINOR}.${_imutext_version_PATCH}
        LANGUAGES C CXX)

# Release by default: the library is a performance product.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(IMUTEXT_BUILD_TESTS "Build the GoogleTest suite" ON)
option(IMUTEXT_BUILD_BENCH "Build the Google Benchmark binaries" ON)
# Robustness builds (tools/sanitize.sh, tools/fuzz.sh). IMUTEXT_SANITIZE instruments
# every target: "address,undefined" or "thread". IMUTEXT_FUZZ (clang only) builds the
# libFuzzer targets of tests/fuzz with ASan+UBSan and coverage on the library.
set(IMUTEXT_SANITIZE "" CACHE STRING "Sanitizers for every target: address,undefined | thread")
option(IMUTEXT_FUZZ "Build the libFuzzer targets in tests/fuzz (clang)" OFF)
if(IMUTEXT_FUZZ AND NOT IMUTEXT_SANITIZE)
  set(IMUTEXT_SANITIZE "address,undefined")
endif()
if(IMUTEXT_SANITIZE)
  add_compile_options(-fsanitize=${IMUTEXT_SANITIZE} -fno-sanitize-recover=all
                      -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=${IMUTEXT_SANITIZE})
  add_compile_definitions(IMUTEXT_SANITIZED=1)
endif()
if(IMUTEXT_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "IMUTEXT_FUZZ needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++-14")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

# Target architecture. Everything but the ISA units is plain C++ on the target's
# baseline (generic x86-64, or ARMv8-A, whose Advanced SIMD is always there), so the
# library runs on any machine of its architecture. ISA code lives only in files named
# for it, compiled for their architecture only and entered through run-time dispatch
# (kernels/common/cpu.h): *_avx2.cpp (x86-64-v3 flags), *_avx512.cpp (x86-64-v3 plus
# AVX-512), *_x86.cpp (baseline flags, target attributes inside), *_neon.cpp (AArch64).
# Another architecture builds the scalar path only.
if(EMSCRIPTEN)
  set(IMUTEXT_ARCH wasm)
elseif(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  set(IMUTEXT_ARCH x86)
elseif(CMAKE_SYSTEM_PROCESSOR MATCHES "^(aarch64|arm64|ARM64)$")
  set(IMUTEXT_ARCH arm64)
else()
  set(IMUTEXT_ARCH generic)
endif()
message(STATUS "imutext: target ${CMAKE_SYSTEM_PROCESSOR} (${IMUTEXT_ARCH} kernel units)")
set(IMUTEXT_BASE_FLAGS "")
set(IMUTEXT_AVX2_FLAGS -march=x86-64-v3)
set(IMUTEXT_AVX512_FLAGS -march=x86-64-v3 -mavx512f -mavx512bw -mavx512dq -mavx512vl)
# *_avx512bf16.cpp: AVX-512 plus the BF16 extension (vdpbf16ps), entered only when
# the CPU reports avx512bf16 (kernels/common/cpu.h has_avx512_bf16).
set(IMUTEXT_AVX512BF16_FLAGS ${IMUTEXT_AVX512_FLAGS} -mavx512bf16)
# The int8 GEMM's dot-product units, each entered only when the CPU reports its
# extension (kernels/common/cpu.h has_ext): *_avx512vnni.cpp (vpdpbusd on zmm),
# *_avx2vnni.cpp (AVX-VNNI: vpdpbusd on ymm, VEX), *_neondot.cpp (ARMv8.2 sdot).
set(IMUTEXT_AVX512VNNI_FLAGS ${IMUTEXT_AVX512_FLAGS} -mavx512vnni)
set(IMUTEXT_AVX2VNNI_FLAGS ${IMUTEXT_AVX2_FLAGS} -mavxvnni)
set(IMUTEXT_NEONDOT_FLAGS -march=armv8.2-a+dotprod)
# *_wasm.cpp: WebAssembly SIMD128, in the Emscripten build only (tools/web/build.sh).
set(IMUTEXT_WASM_FLAGS -msimd128)
# Units of the other architectures are left out of the build.
set(IMUTEXT_FOREIGN_UNITS "_(neon|neondot|avx2|avx2vnni|avx512|avx512bf16|avx512vnni|x86|wasm)\\.cpp$")
if(IMUTEXT_ARCH STREQUAL "x86")
  set(IMUTEXT_FOREIGN_UNITS "_(neon|neondot|wasm)\\.cpp$")
elseif(IMUTEXT_ARCH STREQUAL "arm64")
  set(IMUTEXT_FOREIGN_UNITS "_(avx2|avx2vnni|avx512|avx512bf16|avx512vnni|x86|wasm)\\.cpp$")
elseif(IMUTEXT_ARCH STREQUAL "wasm")
  set(IMUTEXT_FOREIGN_UNITS "_(neon|neondot|avx2|avx2vnni|avx512|avx512bf16|avx512vnni|x86)\\.cpp$")
endif()
set(CMAKE_CXX_FLAGS_RELEASE "-O3")
set(CMAKE_C_FLAGS_RELEASE "-O3")

if(EMSCRIPTEN)
  include(cmake/emscripten-deps.cmake)
else()
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(xsimd REQUIRED)
# Debian's xsimd 8.1 package config links a target "xtl" it does not depend on (xsimd
# is header-only and we use none of xtl); drop it so consumers do not link -lxtl.
set_target_properties(xsimd PROPERTIES INTERFACE_LINK_LIBRARIES "")
# The library's threads are its own (model/graph/team.h); OpenMP is for the benchmarks'
# peers (oneDNN's runtime), found there.
find_package(Threads REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(ZLIB REQUIRED)
endif()

# The library in layers, lowest first: kernels, then model/io, graph, text, drivers, api
# (docs/architecture.md). Each layer is an object library that links only the layers
# below it; tools/check_layers.py runs before any of them compiles and fails the build
# on an include of a higher layer (or of tools/, tests/, bench/, shapes/), and on the
# programs, benchmarks and tests breaking their own rules (the product includes neither
# bench/ nor tests/; bench/ and tests/ share only shapes/). libimutext.a holds them all,
# so a consumer links one library.
set(IMUTEXT_LAYERS kernels io graph text drivers api)
file(GLOB_RECURSE IMUTEXT_LAYER_INPUTS CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/kernels/*.h ${CMAKE_SOURCE_DIR}/kernels/*.cpp
     ${CMAKE_SOURCE_DIR}/model/*.h ${CMAKE_SOURCE_DIR}/model/*.cpp ${CMAKE_SOURCE_DIR}/include/imutext/*
     ${CMAKE_SOURCE_DIR}/bench/*.h ${CMAKE_SOURCE_DIR}/bench/*.cpp ${CMAKE_SOURCE_DIR}/bench/*.inc
     ${CMAKE_SOURCE_DIR}/tests/*.h ${CMAKE_SOURCE_DIR}/tests/*.cpp ${CMAKE_SOURCE_DIR}/shapes/*.h
     ${CMAKE_SOURCE_DIR}/python/*.cpp ${CMAKE_SOURCE_DIR}/tools/cli/*.h ${CMAKE_SOURCE_DIR}/tools/cli/*.cpp)
file(GLOB _outside CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tools/*.h ${CMAKE_SOURCE_DIR}/tools/*.c
     ${CMAKE_SOURCE_DIR}/tools/web/*.h ${CMAKE_SOURCE_DIR}/tools/web/*.cpp)
list(APPEND IMUTEXT_LAYER_INPUTS ${_outside})
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_custom_command(OUTPUT ${CMAKE_BINARY_DIR}/layers.ok
                   COMMAND Python3::Interpreter ${CMAKE_SOURCE_DIR}/tools/check_layers.py --root ${CMAKE_SOURCE_DIR}
                           --stamp ${CMAKE_BINARY_DIR}/layers.ok
                   DEPENDS ${CMAKE_SOURCE_DIR}/tools/check_layers.py ${IMUTEXT_LAYER_INPUTS}
                   COMMENT "Checking the layer order of includes (tools/check_layers.py)")
add_custom_target(imutext_layers DEPENDS ${CMAKE_BINARY_DIR}/layers.ok)
set(_below "")
foreach(layer IN LISTS IMUTEXT_LAYERS)
  if(layer STREQUAL "kernels")
    file(GLOB_RECURSE _src CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/kernels/*.cpp)
  else()
    file(GLOB_RECURSE _src CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/model/${layer}/*.cpp)
  endif()
  list(FILTER _src EXCLUDE REGEX "${IMUTEXT_FOREIGN_UNITS}")
  add_library(imutext_${layer} OBJECT ${_src})
  add_dependencies(imutext_${layer} imutext_layers)
  target_include_directories(imutext_${layer} PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_SOURCE_DIR}/include)
  target_compile_options(imutext_${layer} PRIVATE ${IMUTEXT_BASE_FLAGS} -Wall -Wextra)
  target_link_libraries(imutext_${layer} PUBLIC ${_below} Threads::Threads PRIVATE xsimd nlohmann_json::nlohmann_json
                        Eigen3::Eigen ZLIB::ZLIB)
  foreach(src IN LISTS _src)
    if(src MATCHES "_avx512\\.cpp$")
      set_source_files_properties(${src} PROPERTIES COMPILE_OPTIONS "${IMUTEXT_AVX512_FLAGS}")
    elseif(src MATCHES "_avx512bf16\\.cpp$")
      set_source_files_properties(${src} PROPERTIES COMPILE_OPTIONS "${IMUTEXT_AVX512BF16_FLAGS}")
    elseif(src MATCHES "_avx512vnni\\.cpp$")
      set_source_files_properties(${src} PROPERTIES COMPILE_OPTIONS "${IMUTEXT_AVX512VNNI_FLAGS}")
    elseif(src MATCHES "_avx2vnni\\.cpp$")
      set_source_files_properties(${src} PROPERTIES COMPILE_OPTIONS "${IMUTEXT_AVX2VNNI_FLAGS}")
    elseif(src MATCHES "_neondot\\.cpp$")
      set_source_files_properties(${src} PROPERTIES COMPILE_OPTIONS "${IMUTEXT_NEONDOT_FLAGS}")
    elseif(src MATCHES "_avx2\\.cpp$")
      set_source_files_properties(${src} PROPERTIES COMPILE_OPTIONS "${IMUTEXT_AVX2_FLAGS}")
    elseif(src MATCHES "_wasm\\.cpp$")
      set_source_files_properties(${src} PROPERTIES COMPILE_OPTIONS "${IMUTEXT_WASM_FLAGS}")
    endif()
  endforeach()
  list(APPEND _below imutext_${layer})
  list(APPEND IMUTEXT_LAYER_OBJECTS $<TARGET_OBJECTS:imutext_${layer}>)
endforeach()
add_library(imutext STATIC ${IMUTEXT_LAYER_OBJECTS})
target_include_directories(imutext PUBLIC
  $<BUILD_INTERFACE:${CMAKE_SOURCE_DIR}> $<BUILD_INTERFACE:${CMAKE_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(imutext PUBLIC Threads::Threads PRIVATE ZLIB::ZLIB)
if(EMSCRIPTEN)
  # The engine as a .wasm with its JS glue, and the test binary run under Node.
  include(tools/web/engine.cmake)
endif()

file(GLOB IMUTEXT_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tools/cli/*.cpp)
add_executable(imutext_cli ${IMUTEXT_CLI_SOURCES})
set_target_properties(imutext_cli PROPERTIES OUTPUT_NAME imutext)
target_compile_options(imutext_cli PRIVATE ${IMUTEXT_BASE_FLAGS} -Wall -Wextra)
target_link_libraries(imutext_cli PRIVATE imutext nlohmann_json::nlohmann_json)

# The C example of the C API (model/imutext.h): streams a recorded sequence.
add_executable(imutext_stream_example tools/stream_example.c)
target_compile_options(imutext_stream_example PRIVATE -Wall -Wextra)
target_link_libraries(imutext_stream_example PRIVATE imutext)

# The Python package `imutext` (python/imutext/, its compiled part `_imutext` from
# python/module.cpp, pybind11 from Debian): on by default when pybind11 and the Python
# headers are found. It is built for /usr/bin/python3 (the interpreter with Debian's numpy
# and torch) into <build>/python/imutext/, next to copies of the package's Python files,
# so PYTHONPATH=<build>/python imports it; the library is then compiled
# position-independent so that it links into the module. `pip install .` (pyproject.toml,
# setup.py) builds the same target with this file.
include(GNUInstallDirs)
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python 3 COMPONENTS Interpreter Development.Module QUIET)
if(Python_FOUND)
  find_package(pybind11 2.6 CONFIG QUIET)
endif()
option(IMUTEXT_BUILD_PYTHON "Build the Python module (pybind11)" ${pybind11_FOUND})
if(IMUTEXT_BUILD_PYTHON)
  if(NOT pybind11_FOUND)
    message(FATAL_ERROR "IMUTEXT_BUILD_PYTHON needs pybind11 and the Python headers: apt install pybind11-dev python3-dev")
  endif()
  foreach(layer IN LISTS IMUTEXT_LAYERS)
    set_target_properties(imutext_${layer} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  endforeach()
  # NO_EXTRAS: no LTO or stripping of the module (the library does the work, and LTO
  # would double the link time on two cores).
  pybind11_add_module(imutext_python MODULE NO_EXTRAS python/module.cpp)
  set_target_properties(imutext_python PROPERTIES OUTPUT_NAME _imutext
                        LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python/imutext)
  target_compile_options(imutext_python PRIVATE ${IMUTEXT_BASE_FLAGS} -Wall -Wextra)
  target_link_libraries(imutext_python PRIVATE imutext)
  # The package's Python files beside the module (copied when they change).
  set(IMUTEXT_PY_FILES __init__.py _imutext.pyi py.typed)
  set(_imutext_py_out "")
  foreach(f IN LISTS IMUTEXT_PY_FILES)
    add_custom_command(OUTPUT ${CMAKE_BINARY_DIR}/python/imutext/${f}
                       COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_SOURCE_DIR}/python/imutext/${f}
                               ${CMAKE_BINARY_DIR}/python/imutext/${f}
                       DEPENDS ${CMAKE_SOURCE_DIR}/python/imutext/${f} VERBATIM)
    list(APPEND _imutext_py_out ${CMAKE_BINARY_DIR}/python/imutext/${f})
  endforeach()
  add_custom_target(imutext_python_files ALL DEPENDS ${_imutext_py_out})
  add_dependencies(imutext_python imutext_python_files)
  # A build tree from before the package held the module as python/imutext*.so: removed,
  # so that nothing but the package answers `import imutext`.
  file(GLOB _imutext_old_module ${CMAKE_BINARY_DIR}/python/imutext.*.so ${CMAKE_BINARY_DIR}/python/imutext.so)
  if(_imutext_old_module)
    file(REMOVE ${_imutext_old_module})
  endif()
  # Debian's python3 looks in <prefix>/lib/python3/dist-packages (e.g. /usr/local).
  install(TARGETS imutext_python LIBRARY DESTINATION lib/python3/dist-packages/imutext)
  install(FILES ${_imutext_py_out} DESTINATION lib/python3/dist-packages/imutext)
else()
  message(STATUS "imutext: Python module off (pybind11-dev / python3-dev not found)")
endif()

# The C example of offline use: a recorded sequence with text labels.
add_executable(imutext_offline_example tools/offline_example.c)
target_compile_options(imutext_offline_example PRIVATE -Wall -Wextra)
target_link_libraries(imutext_offline_example PRIVATE imutext m)

# Installation: static library, headers, CMake package (find_package(imutext) →
# imutext::imutext) and pkg-config file (imutext.pc, relocatable).
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
install(TARGETS imutext EXPORT imutextTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
# Only the public API is installed: the C API, the C++ API and its error type
# (include/imutext/). The consumer test (tests/consumer) builds against nothing else.
install(FILES include/imutext/imutext.h include/imutext/imutext.hpp include/imutext/error.h
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/imutext)
install(EXPORT imutextTargets NAMESPACE imutext:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/imutext)
configure_package_config_file(cmake/imutextConfig.cmake.in ${CMAKE_BINARY_DIR}/imutextConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/imutext)
write_basic_package_version_file(${CMAKE_BINARY_DIR}/imutextConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_BINARY_DIR}/imutextConfig.cmake ${CMAKE_BINARY_DIR}/imutextConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/imutext)
# The .pc finds the prefix from its own place, ${libdir}/pkgconfig: one ".." per
# component of the (relative) libdir, so lib/x86_64-linux-gnu works as well as lib.
set(IMUTEXT_PC_PREFIX "\${pcfiledir}/..")
string(REPLACE "/" ";" _imutext_libdir_parts "${CMAKE_INSTALL_LIBDIR}")
foreach(_part IN LISTS _imutext_libdir_parts)
  string(APPEND IMUTEXT_PC_PREFIX "/..")
endforeach()
configure_file(cmake/imutext.pc.in ${CMAKE_BINARY_DIR}/imutext.pc @ONLY)
install(FILES ${CMAKE_BINARY_DIR}/imutext.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
install(TARGETS imutext_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

if(IMUTEXT_BUILD_TESTS)
  enable_testing()
  # A cross build has no GoogleTest for its target installed: IMUTEXT_GTEST_SOURCE builds
  # it from sources (Debian's googletest package: /usr/src/googletest).
  set(IMUTEXT_GTEST_SOURCE "" CACHE PATH "GoogleTest sources to build instead of find_package(GTest)")
  if(IMUTEXT_GTEST_SOURCE)
    set(BUILD_GMOCK OFF CACHE BOOL "" FORCE)
    set(INSTALL_GTEST OFF CACHE BOOL "" FORCE)
    if(EMSCRIPTEN)
      set(gtest_disable_pthreads ON CACHE BOOL "" FORCE)  # one thread (docs/web.md)
    endif()
    add_subdirectory(${IMUTEXT_GTEST_SOURCE} ${CMAKE_BINARY_DIR}/googletest EXCLUDE_FROM_ALL SYSTEM)
  else()
    find_package(GTest REQUIRED)
  endif()
  include(GoogleTest)
  # tests/ mirrors the tree: tests/kernels/<family>/, tests/model/<layer>/, tests/tools/,
  # and tests/support/ (helpers and shape lists); tests/fuzz and tests/consumer build apart.
  file(GLOB_RECURSE IMUTEXT_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tests/kernels/*.cpp
       ${CMAKE_SOURCE_DIR}/tests/model/*.cpp ${CMAKE_SOURCE_DIR}/tests/tools/*.cpp ${CMAKE_SOURCE_DIR}/tests/support/*.cpp)
  if(EMSCRIPTEN)
    # The web build runs the kernel families, plans, sessions, goldens, streams and the
    # CSV reader under Node (tools/web/build.sh); the rest drive host programs or
    # threads. Fewer files, a shorter cold build.
    set(_web_tests kernels/activation/test_activation kernels/attention/test_attention kernels/gemm/test_gemm
                   kernels/layernorm/test_layernorm kernels/pose/test_pose kernels/softmax/test_softmax
                   kernels/test_kernels_ref model/graph/test_bf16 model/graph/test_golden model/graph/test_plan
                   model/graph/test_session model/drivers/test_recording model/drivers/test_stream)
    list(TRANSFORM _web_tests REPLACE "(.+)" "${CMAKE_SOURCE_DIR}/tests/\\1.cpp")
    set(IMUTEXT_TEST_SOURCES ${_web_tests} ${CMAKE_SOURCE_DIR}/tests/support/alloc_count.cpp)
  endif()
  add_executable(imutext_tests ${IMUTEXT_TEST_SOURCES})
  target_compile_options(imutext_tests PRIVATE ${IMUTEXT_BASE_FLAGS})
  target_link_libraries(imutext_tests PRIVATE imutext GTest::gtest GTest::gtest_main nlohmann_json::nlohmann_json)
  # Tests find the committed model files through this definition.
  target_compile_definitions(imutext_tests PRIVATE
    IMUTEXT_WEIGHTS_DIR="${CMAKE_SOURCE_DIR}/weights"
    IMUTEXT_SHARED_DIR="${CMAKE_SOURCE_DIR}/../shared"
    IMUTEXT_CLI="$<TARGET_FILE:imutext_cli>"
    IMUTEXT_STREAM_EXAMPLE="$<TARGET_FILE:imutext_stream_example>")
  if(EMSCRIPTEN)
    # Run under Node (tools/web/build.sh), which reads weights/ through the real file system.
    target_link_options(imutext_tests PRIVATE -sNODERAWFS=1 -sALLOW_MEMORY_GROWTH=1 -sINITIAL_MEMORY=134217728)
    return()  # the ctest entries below run host programs (the CLI, Python, Blender)
  endif()
  gtest_discover_tests(imutext_tests DISCOVERY_TIMEOUT 60)
  add_test(NAME c_stream_example
           COMMAND imutext_stream_example ${CMAKE_SOURCE_DIR}/weights/tiny_online_default.safetensors
                   ${CMAKE_SOURCE_DIR}/weights/sample_imu.safetensors)
  set_tests_properties(c_stream_example PROPERTIES PASS_REGULAR_EXPRESSION "frames in 317, out 317, in order")
  add_test(NAME c_offline_example
           COMMAND imutext_offline_example ${CMAKE_SOURCE_DIR}/weights/base_offline.safetensors
                   ${CMAKE_SOURCE_DIR}/weights/sample_imu.safetensors --bank
                   ${CMAKE_SOURCE_DIR}/weights/base_offline.bank.safetensors "walk@0-120" "turn left@120-200"
                   "a person walks in a circle and waves")
  set_tests_properties(c_offline_example PROPERTIES PASS_REGULAR_EXPRESSION
                       "frames 317, windows 4, labels 3\n.*all outputs finite")
  add_test(NAME readme_main_job
           COMMAND ${CMAKE_COMMAND} -DCLI=$<TARGET_FILE:imutext_cli> -DWEIGHTS=${CMAKE_SOURCE_DIR}/weights
                   -DOUT=${CMAKE_BINARY_DIR}/sample_poses.safetensors -P ${CMAKE_SOURCE_DIR}/tests/support/main_job.cmake)
  set_tests_properties(readme_main_job PROPERTIES FIXTURES_SETUP main_job_poses)
  # The main job's poses as BVH, loaded by Blender (Debian's blender; docs/poses.md).
  find_program(IMUTEXT_BLENDER blender)
  if(IMUTEXT_BLENDER)
    add_test(NAME blender_bvh
             COMMAND ${CMAKE_COMMAND} -DCLI=$<TARGET_FILE:imutext_cli> -DBLENDER=${IMUTEXT_BLENDER}
                     -DPOSES=${CMAKE_BINARY_DIR}/sample_poses.safetensors -DOUT=${CMAKE_BINARY_DIR} -DSRC=${CMAKE_SOURCE_DIR}
                     -P ${CMAKE_SOURCE_DIR}/tests/support/bvh_blender.cmake)
    set_tests_properties(blender_bvh PROPERTIES FIXTURES_REQUIRED main_job_poses TIMEOUT 300)
  else()
    message(STATUS "imutext: no blender, the ctest blender_bvh is left out (apt install blender)")
  endif()
  # The Python module against the PyTorch reference in the same process (tests/python).
  if(IMUTEXT_BUILD_PYTHON)
    add_test(NAME python_module COMMAND ${Python_EXECUTABLE} -m unittest discover -s ${CMAKE_SOURCE_DIR}/tests/python)
    set_tests_properties(python_module PROPERTIES TIMEOUT 600 ENVIRONMENT
                         "PYTHONPATH=${CMAKE_BINARY_DIR}/python;IMUTEXT_CLI=$<TARGET_FILE:imutext_cli>")
    # `pip wheel .` (pyproject.toml, setup.py) building the module in this tree (already
    # built: only the target is brought up to date), installed into a fresh venv and
    # run there with PYTHONPATH unset, outside the source tree (about 3 s).
    add_test(NAME python_wheel COMMAND ${Python_EXECUTABLE} ${CMAKE_SOURCE_DIR}/tests/python/wheel_check.py
                                       --build-dir ${CMAKE_BINARY_DIR})
    set_tests_properties(python_wheel PROPERTIES TIMEOUT 900 RESOURCE_LOCK build_tree)
    # The docs test: every sh block of README.md and docs/*.md runs (tools/docs_test.py),
    # docs/cli.md holds this CLI's `imutext help`, every relative link resolves. Its pip
    # block brings this tree's module up to date, as python_wheel does: never both at once.
    add_test(NAME docs COMMAND ${Python_EXECUTABLE} ${CMAKE_SOURCE_DIR}/tools/docs_test.py
                               --build ${CMAKE_BINARY_DIR})
    set_tests_properties(docs PROPERTIES TIMEOUT 1200 RESOURCE_LOCK build_tree)
  endif()
  # The layer order (tools/check_layers.py, also run before the library compiles): the
  # tree passes, an include against the order put into a copy fails naming it.
  add_test(NAME layers COMMAND ${Python3_EXECUTABLE} ${CMAKE_SOURCE_DIR}/tests/tools/test_layers.py)
  # bench/peers/quantize_dynamic.py (the int8 ONNX Runtime peer's model) on tiny hand-built
  # graphs: the rewritten structure, SPEC §11's weights, the integer semantics in numpy, and
  # the model under onnxruntime-node where bench/peers/node_modules has it (else that test
  # skips). Debian's python3-onnx and numpy: /usr/bin/python3 (tools/test.sh installs it).
  if(EXISTS /usr/bin/python3)
    add_test(NAME quantize_dynamic COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/tests/tools/test_quantize_dynamic.py)
  else()
    add_test(NAME quantize_dynamic COMMAND ${Python3_EXECUTABLE} ${CMAKE_SOURCE_DIR}/tests/tools/test_quantize_dynamic.py)
  endif()
  # bench/peers/run.py's judging of a row (its error column and **WRONG** flag) on hand-made
  # rows: what each precision leaves out and the bound it is held to.
  if(EXISTS /usr/bin/python3)
    add_test(NAME peer_judging COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/tests/tools/test_peer_judging.py)
  else()
    add_test(NAME peer_judging COMMAND ${Python3_EXECUTABLE} ${CMAKE_SOURCE_DIR}/tests/tools/test_peer_judging.py)
  endif()
  add_test(NAME install_and_consume
           COMMAND ${CMAKE_COMMAND} -DBUILD=${CMAKE_BINARY_DIR} -DSRC=${CMAKE_SOURCE_DIR}
                   -DWEIGHTS=${CMAKE_SOURCE_DIR}/weights/tiny_online_default.safetensors
                   -DCC=${CMAKE_C_COMPILER} -DLIBDIR=${CMAKE_INSTALL_LIBDIR}
                   -P ${CMAKE_SOURCE_DIR}/tests/consumer/run.cmake)
  set_tests_properties(install_and_consume PROPERTIES TIMEOUT 300)
  # The filtered steps of tools/sanitize.sh match at least the tests they claim
  # (tools/gtest_filter.sh), checked against this binary's names; and the check itself
  # refuses a pattern that matches nothing.
  add_test(NAME sanitize_filters COMMAND bash ${CMAKE_SOURCE_DIR}/tools/sanitize.sh filters)
  set_tests_properties(sanitize_filters PROPERTIES ENVIRONMENT "IMUTEXT_TESTS_BIN=$<TARGET_FILE:imutext_tests>")
  add_test(NAME gtest_filter_selftest
           COMMAND bash ${CMAKE_SOURCE_DIR}/tools/gtest_filter_selftest.sh $<TARGET_FILE:imutext_tests>)
endif()

# libFuzzer targets: one binary per tests/fuzz/fuzz_*.cpp (tools/fuzz.sh runs them).
if(IMUTEXT_FUZZ)
  file(GLOB IMUTEXT_FUZZ_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tests/fuzz/fuzz_*.cpp)
  foreach(src IN LISTS IMUTEXT_FUZZ_SOURCES)
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    target_compile_options(${name} PRIVATE ${IMUTEXT_BASE_FLAGS})
    target_link_options(${name} PRIVATE -fsanitize=fuzzer)
    target_link_libraries(${name} PRIVATE imutext)
    target_compile_definitions(${name} PRIVATE IMUTEXT_WEIGHTS_DIR="${CMAKE_SOURCE_DIR}/weights"
                               IMUTEXT_SHARED_DIR="${CMAKE_SOURCE_DIR}/../shared")
  endforeach()
endif()

# Kernel benchmarks (Google Benchmark): one binary from every bench/bench_*.cpp, with
# bench/*_avx512.cpp compiled with the AVX-512 flags (entered only after a runtime
# check), against oneDNN, XNNPACK and Eigen. x86-64 only, on the x86-64-v3 baseline (its FMA peak
# and Eigen comparison are AVX2 code); on ARM64 tools/neon_report.py stands in for it.
if(IMUTEXT_BUILD_BENCH AND NOT IMUTEXT_ARCH STREQUAL "x86")
  message(STATUS "imutext: kernel benchmarks are x86-64 only, not built")
  set(IMUTEXT_BUILD_BENCH OFF)
endif()
if(IMUTEXT_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  find_package(dnnl REQUIRED)
  # XNNPACK, the GEMM peer edge runtimes are built on (bench_gemm.cpp): Debian's
  # libxnnpack-dev ships no CMake or pkg-config file, and its header includes pthreadpool.h.
  find_path(IMUTEXT_XNNPACK_INCLUDE xnnpack.h)
  find_path(IMUTEXT_PTHREADPOOL_INCLUDE pthreadpool.h)
  find_library(IMUTEXT_XNNPACK_LIB XNNPACK)
  if(NOT IMUTEXT_XNNPACK_INCLUDE OR NOT IMUTEXT_PTHREADPOOL_INCLUDE OR NOT IMUTEXT_XNNPACK_LIB)
    message(FATAL_ERROR "imutext: the kernel benchmarks need XNNPACK (xnnpack.h, pthreadpool.h, "
                        "libXNNPACK.so): apt-get install libxnnpack-dev libpthreadpool-dev, "
                        "or configure with -DIMUTEXT_BUILD_BENCH=OFF")
  endif()
  find_package(OpenMP REQUIRED)
  file(GLOB IMUTEXT_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/bench/bench_*.cpp
       ${CMAKE_SOURCE_DIR}/bench/*_avx512.cpp)
  add_executable(imutext_bench_kernels ${IMUTEXT_BENCH_SOURCES})
  target_compile_options(imutext_bench_kernels PRIVATE ${IMUTEXT_AVX2_FLAGS} -Wall -Wextra)
  foreach(src IN LISTS IMUTEXT_BENCH_SOURCES)
    if(src MATCHES "_avx512\\.cpp$")
      set_source_files_properties(${src} PROPERTIES COMPILE_OPTIONS "${IMUTEXT_AVX512_FLAGS}")
    endif()
  endforeach()
  target_include_directories(imutext_bench_kernels SYSTEM PRIVATE ${IMUTEXT_XNNPACK_INCLUDE}
                             ${IMUTEXT_PTHREADPOOL_INCLUDE})
  target_link_libraries(imutext_bench_kernels PRIVATE imutext benchmark::benchmark DNNL::dnnl
                        ${IMUTEXT_XNNPACK_LIB} Eigen3::Eigen OpenMP::OpenMP_CXX)
  # Model-level benchmarks (CLIP tower, offline window) read weights/ from the source tree.
  target_compile_definitions(imutext_bench_kernels PRIVATE IMUTEXT_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
endif()

# Peer comparison driver child (bench/peers/run.sh): the imutext side of the
# PyTorch / ONNX Runtime side-by-side benchmark.
if(IMUTEXT_BUILD_BENCH)
  add_executable(imutext_peer bench/peers/imutext_peer.cpp)
  target_compile_options(imutext_peer PRIVATE ${IMUTEXT_BASE_FLAGS} -Wall -Wextra)
  target_link_libraries(imutext_peer PRIVATE imutext)
endif()
