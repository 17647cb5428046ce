# tests/fuzz/sdo.cmake: the SDO codec + client/server fuzz target (include()d from
# tests/fuzz/CMakeLists.txt). Replayed over corpus/sdo_decoder as a unit test under GCC;
# with clang and GW_FUZZ_LINKMAIN=OFF a libFuzzer binary:
#   build/bin/sdo_decoder_fuzz -max_total_time=60 tests/fuzz/corpus/sdo_decoder
if(GW_FUZZ_LINKMAIN)
  add_executable(sdo_decoder_fuzz sdo_decoder_fuzz.cpp replay_main.cpp)
  target_link_libraries(sdo_decoder_fuzz PRIVATE gw_canopen_client)
  add_test(NAME sdo_decoder_fuzz_replay
           COMMAND sdo_decoder_fuzz ${CMAKE_CURRENT_SOURCE_DIR}/corpus/sdo_decoder)
  set_tests_properties(sdo_decoder_fuzz_replay PROPERTIES LABELS unit)
else()
  add_executable(sdo_decoder_fuzz sdo_decoder_fuzz.cpp)
  target_compile_options(sdo_decoder_fuzz PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_options(sdo_decoder_fuzz PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(sdo_decoder_fuzz PRIVATE gw_canopen_client)
endif()
