# protocol/link/: the serial link codec shared with the Arduino firmware (docs/link-protocol.md).
# Freestanding C++14 so avr-g++ 5.4 builds the same sources (firmware/CMakeLists.txt); the host
# library is compiled as C++14 too, so a C++17/20-ism cannot creep in unnoticed.
set(GW_LINK_SOURCES
  ${CMAKE_CURRENT_SOURCE_DIR}/crc16.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/frame.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/messages.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/reply_cache.cpp)
set(GW_LINK_SOURCES ${GW_LINK_SOURCES} CACHE INTERNAL "protocol/link sources (also built by avr-g++)")

add_library(gw_link STATIC ${GW_LINK_SOURCES})
set_target_properties(gw_link PROPERTIES CXX_STANDARD 14 CXX_EXTENSIONS OFF)
target_compile_options(gw_link PRIVATE -fno-exceptions -fno-rtti)

# Check target (the link code must build for the AVR too, docs/link-protocol.md): the same
# sources, host helpers included, as a freestanding subset on the host. (The ARDUINO-defined
# variant is compiled by avr-g++ in firmware/.)
add_library(gw_link_freestanding_check OBJECT ${GW_LINK_SOURCES})
set_target_properties(gw_link_freestanding_check PROPERTIES CXX_STANDARD 14 CXX_EXTENSIONS OFF)
target_compile_options(gw_link_freestanding_check PRIVATE
  -ffreestanding -fno-exceptions -fno-rtti -fno-threadsafe-statics)

gw_add_gtest(link_test
  SOURCES crc16_test.cpp frame_test.cpp messages_test.cpp reply_cache_test.cpp
  LIBS gw_link)
target_compile_definitions(link_test PRIVATE GW_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
