# A user's project that links cubreach through its installed CMake package.
cmake_minimum_required(VERSION 3.25)
project(cubreach_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(cubreach REQUIRED)
add_executable(consumer main.cc)
target_link_libraries(consumer PRIVATE cubreach::rt cubreach::hal_fake)
