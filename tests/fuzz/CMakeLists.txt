# tests/fuzz/: fuzz targets, one per decoder, each also run as a plain test. With
# GW_FUZZ_LINKMAIN (default, GCC) each target is linked with replay_main.cpp and CTest replays its
# checked-in corpus (label unit). Without it (clang), the target is built for libFuzzer for
# real fuzzing runs:
#   build/bin/link_decoder_fuzz -max_total_time=60 tests/fuzz/corpus/link_decoder
if(GW_FUZZ_LINKMAIN)
  add_executable(link_decoder_fuzz link_decoder_fuzz.cpp replay_main.cpp)
  target_link_libraries(link_decoder_fuzz PRIVATE gw_link)
  add_test(NAME link_decoder_fuzz_replay
           COMMAND link_decoder_fuzz ${CMAKE_CURRENT_SOURCE_DIR}/corpus/link_decoder)
  set_tests_properties(link_decoder_fuzz_replay PROPERTIES LABELS unit)
else()
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "GW_FUZZ_LINKMAIN=OFF builds libFuzzer targets and needs clang "
                        "(-DCMAKE_CXX_COMPILER=clang++); GCC uses the replay main (ON).")
  endif()
  add_executable(link_decoder_fuzz link_decoder_fuzz.cpp)
  target_compile_options(link_decoder_fuzz PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_options(link_decoder_fuzz PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(link_decoder_fuzz PRIVATE gw_link)
endif()

include(sdo.cmake OPTIONAL)  # SDO decoder fuzz target
