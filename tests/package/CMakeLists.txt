# An outside project: what a user of the installed package writes. Built by tests/package_test.py
# against a temporary install prefix.
cmake_minimum_required(VERSION 3.25)
project(starref_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(starref 0.1 CONFIG REQUIRED)
add_executable(consumer consumer.cc)
target_link_libraries(consumer PRIVATE starref::core starref::formats)
