# Cross build for 64-bit ARM Linux with Debian's cross compiler (g++-aarch64-linux-gnu),
# tests run under user-mode emulation (qemu-user): tools/arm64.sh.
#   cmake -S . -B build-arm64 -DCMAKE_TOOLCHAIN_FILE=cmake/aarch64-linux-gnu.cmake \
#         -DIMUTEXT_GTEST_SOURCE=/usr/src/googletest
# Libraries: zlib through Debian multiarch (zlib1g-dev:arm64, found in
# /usr/lib/aarch64-linux-gnu), libgomp with the cross compiler, the header-only ones
# (xsimd, nlohmann-json, Eigen) from the host's /usr/include, which the cross compiler
# searches after its own.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)
set(CMAKE_LIBRARY_ARCHITECTURE aarch64-linux-gnu)
# ctest and gtest_discover_tests run the test binaries through this. The cross
# toolchain's own libraries come first: with zlib1g-dev:arm64 installed, the host's
# /etc/ld.so.cache also lists the multiarch libc6:arm64, a different glibc build than the
# cross ld.so, and the mix hangs in pthread_create.
set(CMAKE_CROSSCOMPILING_EMULATOR qemu-aarch64 -L /usr/aarch64-linux-gnu -E LD_LIBRARY_PATH=/usr/aarch64-linux-gnu/lib)
