# Builds the C scan subscriber against an installed iceoryx2 v0.10.0 C library; see README.md.
cmake_minimum_required(VERSION 3.22)
project(mmae_c_client LANGUAGES C)

find_package(iceoryx2-c 0.10.0 REQUIRED)

add_executable(mmae_scan_subscriber subscriber.c)
set_target_properties(mmae_scan_subscriber PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON)
target_include_directories(mmae_scan_subscriber PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../../include)
target_link_libraries(mmae_scan_subscriber iceoryx2-c::static-lib m)
