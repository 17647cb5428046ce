#Test - only helpers shared by integration tests(subprocesses, vcan fixtures).
add_library(gw_test_support STATIC subprocess.cpp vcan.cpp)
