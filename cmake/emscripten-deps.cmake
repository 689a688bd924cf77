# The dependencies of the Emscripten build (tools/web/build.sh), in place of the host's
# find_package: Emscripten compiles against its own sysroot, and the host's
# /usr/include (where Debian's xsimd, nlohmann-json and Eigen live) would bring glibc's
# headers with them. So the three header-only libraries are reached through a directory
# of links to just their folders. zlib is left out: the library's one use is the CLIP
# vocabulary's .gz (model/text/tokenizer.cpp refuses it in this build; the online model
# the page runs has no text). One thread (docs/web.md), so Threads is empty too.
set(_hostinc ${CMAKE_BINARY_DIR}/host-include)
file(MAKE_DIRECTORY ${_hostinc})
foreach(_dir xsimd nlohmann)
  if(NOT EXISTS /usr/include/${_dir})
    message(FATAL_ERROR "imutext: the web build needs /usr/include/${_dir} (apt-get install libxsimd-dev nlohmann-json3-dev)")
  endif()
  file(CREATE_LINK /usr/include/${_dir} ${_hostinc}/${_dir} SYMBOLIC)
endforeach()
if(NOT EXISTS /usr/include/eigen3/Eigen)
  message(FATAL_ERROR "imutext: the web build needs /usr/include/eigen3 (apt-get install libeigen3-dev)")
endif()
add_library(xsimd INTERFACE IMPORTED)
target_include_directories(xsimd SYSTEM INTERFACE ${_hostinc})
add_library(nlohmann_json::nlohmann_json INTERFACE IMPORTED)
target_include_directories(nlohmann_json::nlohmann_json SYSTEM INTERFACE ${_hostinc})
add_library(Eigen3::Eigen INTERFACE IMPORTED)
target_include_directories(Eigen3::Eigen SYSTEM INTERFACE /usr/include/eigen3)
add_library(ZLIB::ZLIB INTERFACE IMPORTED)
target_compile_definitions(ZLIB::ZLIB INTERFACE IMUTEXT_NO_ZLIB=1)
add_library(Threads::Threads INTERFACE IMPORTED)
# The library reports errors by exceptions (the C API and the page catch them):
# Emscripten's prebuilt exception-enabled runtime.
add_compile_options(-fexceptions)
add_link_options(-fexceptions)
# libc++ 13's gaps (tools/web/libcxx_compat.h).
add_compile_options("SHELL:-include ${CMAKE_SOURCE_DIR}/tools/web/libcxx_compat.h")
