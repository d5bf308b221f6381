#pragma once
// `s2d v2x ...`: the V2X link at the command line.
//   s2d v2x latency --model dsrc|cv2x --bandwidth-mhz B --distance-m D --bytes N [--noise-dbm X]
//                   [--neighbours K] [--json PATH|-]       the paper's latency terms for one message
//   s2d v2x loopback --bytes N --count K [--vs-ddsperf] [--json PATH|-]
//                                                          two processes over DDS on loopback

namespace s2d::tools {

int v2x_latency(int argc, const char* const* argv);
int v2x_loopback(int argc, const char* const* argv);
int v2x_echo(int argc, const char* const* argv);

}  // namespace s2d::tools
