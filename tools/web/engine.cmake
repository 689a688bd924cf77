# The Emscripten build's own targets (included by CMakeLists.txt when EMSCRIPTEN;
# tools/web/build.sh configures it):
#   imutext_web    the engine for the page: imutext_web.js (JS glue, a factory
#                  createImutext() the worker calls) and imutext_web.wasm
#   imutext_tests  (IMUTEXT_BUILD_TESTS) the GoogleTest binary, run under Node with the
#                  real file system (tools/web/build.sh runs the kernel tests and goldens)
add_executable(imutext_web ${CMAKE_SOURCE_DIR}/tools/web/engine.cpp ${CMAKE_SOURCE_DIR}/tools/cli/input.cpp
                           ${CMAKE_SOURCE_DIR}/tools/cli/cli_common.cpp ${CMAKE_SOURCE_DIR}/tools/cli/export.cpp)
target_link_libraries(imutext_web PRIVATE imutext nlohmann_json::nlohmann_json)
target_compile_options(imutext_web PRIVATE -Wall -Wextra)
# MODULARIZE: a factory, so the worker loads it with importScripts and awaits it.
# Memory grows with the model (the trained online model: 10 MB file, its packed copy
# and arena); the file bytes go to MEMFS (FS), the engine reads them as files.
target_link_options(imutext_web PRIVATE -sMODULARIZE=1 -sEXPORT_NAME=createImutext
  -sENVIRONMENT=web,worker,node -sALLOW_MEMORY_GROWTH=1 -sINITIAL_MEMORY=67108864
  -sEXPORTED_FUNCTIONS=_malloc,_free -sEXPORTED_RUNTIME_METHODS=FS,cwrap,UTF8ToString)
