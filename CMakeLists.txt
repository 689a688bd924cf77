cmake_minimum_required(VERSION 3.25)
project(imutext VERSION 0.1.0 LANGUAGES C CXX)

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

# Baseline ISA is x86-64-v3 (AVX2+FMA); AVX-512 code lives only in files named
# *_avx512.cpp, compiled with extra flags and entered through runtime dispatch, so the
# build never needs an AVX-512 machine.
set(IMUTEXT_BASE_FLAGS -march=x86-64-v3)
set(IMUTEXT_AVX512_FLAGS -mavx512f -mavx512bw -mavx512dq -mavx512vl)
set(CMAKE_CXX_FLAGS_RELEASE "-O3")
set(CMAKE_C_FLAGS_RELEASE "-O3")

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(xsimd REQUIRED)
# Debian's xsimd 8.1 package config links a target "xtl" it does not depend on (xsimd
# is header-only and we use none of xtl); drop it so consumers do not link -lxtl.
set_target_properties(xsimd PROPERTIES INTERFACE_LINK_LIBRARIES "")
find_package(OpenMP REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(ZLIB REQUIRED)

file(GLOB IMUTEXT_KERNEL_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/kernels/*.cpp)
file(GLOB IMUTEXT_MODEL_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/model/*.cpp)
add_library(imutext STATIC ${IMUTEXT_KERNEL_SOURCES} ${IMUTEXT_MODEL_SOURCES})
target_include_directories(imutext PUBLIC
  $<BUILD_INTERFACE:${CMAKE_SOURCE_DIR}>
  $<INSTALL_INTERFACE:include>)
target_compile_options(imutext PRIVATE ${IMUTEXT_BASE_FLAGS} -Wall -Wextra)
target_link_libraries(imutext PUBLIC OpenMP::OpenMP_CXX PRIVATE xsimd nlohmann_json::nlohmann_json Eigen3::Eigen ZLIB::ZLIB)
foreach(src IN LISTS IMUTEXT_KERNEL_SOURCES IMUTEXT_MODEL_SOURCES)
  if(src MATCHES "_avx512\\.cpp$")
    set_source_files_properties(${src} PROPERTIES COMPILE_OPTIONS "${IMUTEXT_AVX512_FLAGS}")
  endif()
endforeach()

add_executable(imutext_cli tools/imutext_main.cpp)
set_target_properties(imutext_cli PROPERTIES OUTPUT_NAME imutext)
target_compile_options(imutext_cli PRIVATE ${IMUTEXT_BASE_FLAGS} -Wall -Wextra)
target_link_libraries(imutext_cli PRIVATE imutext nlohmann_json::nlohmann_json)

if(IMUTEXT_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  file(GLOB IMUTEXT_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tests/*.cpp)
  add_executable(imutext_tests ${IMUTEXT_TEST_SOURCES})
  target_compile_options(imutext_tests PRIVATE ${IMUTEXT_BASE_FLAGS})
  target_link_libraries(imutext_tests PRIVATE imutext GTest::gtest GTest::gtest_main nlohmann_json::nlohmann_json)
  # Tests find the committed model files through this definition.
  target_compile_definitions(imutext_tests PRIVATE
    IMUTEXT_WEIGHTS_DIR="${CMAKE_SOURCE_DIR}/weights"
    IMUTEXT_SHARED_DIR="${CMAKE_SOURCE_DIR}/../shared"
    IMUTEXT_CLI="$<TARGET_FILE:imutext_cli>")
  gtest_discover_tests(imutext_tests DISCOVERY_TIMEOUT 60)
endif()

# Kernel benchmarks (Google Benchmark): one binary from every bench/bench_*.cpp, with
# bench/*_avx512.cpp compiled with the AVX-512 flags (entered only after a runtime
# check), against oneDNN and Eigen.
if(IMUTEXT_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  find_package(dnnl REQUIRED)
  file(GLOB IMUTEXT_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/bench/bench_*.cpp
       ${CMAKE_SOURCE_DIR}/bench/*_avx512.cpp)
  add_executable(imutext_bench_kernels ${IMUTEXT_BENCH_SOURCES} ${CMAKE_SOURCE_DIR}/bench/peak.cpp)
  target_compile_options(imutext_bench_kernels PRIVATE ${IMUTEXT_BASE_FLAGS} -Wall -Wextra)
  foreach(src IN LISTS IMUTEXT_BENCH_SOURCES)
    if(src MATCHES "_avx512\\.cpp$")
      set_source_files_properties(${src} PROPERTIES COMPILE_OPTIONS "${IMUTEXT_AVX512_FLAGS}")
    endif()
  endforeach()
  target_link_libraries(imutext_bench_kernels PRIVATE imutext benchmark::benchmark DNNL::dnnl
                        Eigen3::Eigen OpenMP::OpenMP_CXX)
endif()

# Peer comparison driver child (bench/peers/run.sh): the imutext side of the
# PyTorch / ONNX Runtime side-by-side benchmark.
if(IMUTEXT_BUILD_BENCH)
  add_executable(imutext_peer bench/peers/imutext_peer.cpp)
  target_compile_options(imutext_peer PRIVATE ${IMUTEXT_BASE_FLAGS} -Wall -Wextra)
  target_link_libraries(imutext_peer PRIVATE imutext)
endif()
