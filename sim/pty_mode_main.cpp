// lm629-sim-pty: the pty mode of lm629-sim as a program of its own, until lm629-sim's main
// dispatches to RunPtyMode() for its default mode (then this file can go).
#include <cstdio>
#include <exception>

#include "sim/pty_mode.h"

int main(int argc, char** argv) {
  try {
    return tvs::sim::RunPtyMode(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lm629-sim: %s\n", e.what());
    return 1;
  }
}
