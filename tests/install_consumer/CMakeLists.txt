# A tiny out-of-tree project that uses the installed package, as a user would.
cmake_minimum_required(VERSION 3.25)
project(sddpg_consumer LANGUAGES C CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(sddpg_loihi 0.1 REQUIRED CONFIG)
add_executable(consumer consumer.cc)
target_link_libraries(consumer PRIVATE sddpg_loihi::runtime)
