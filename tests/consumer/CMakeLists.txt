# A tiny out-of-tree project that uses an installed imutext (find_package), as a user's
# application would. Built and run by the ctest test install_and_consume.
cmake_minimum_required(VERSION 3.25)
project(imutext_consumer LANGUAGES C CXX)
find_package(imutext 0.1 REQUIRED)
add_executable(consumer_cxx main.cpp)
target_compile_features(consumer_cxx PRIVATE cxx_std_20)
target_link_libraries(consumer_cxx PRIVATE imutext::imutext)
add_executable(consumer_c main.c)
target_link_libraries(consumer_c PRIVATE imutext::imutext)
