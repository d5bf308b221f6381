#pragma once
// `s2d can ...`: the CAN codec at the command line.
//   s2d can encode --steer X --throttle Y --brake Z --counter K   frames in candump -L format
//   s2d can decode FILE                                            a candump log, one line per frame
//   s2d can dbc                                                    where the DBC is

namespace s2d::tools {

int can_encode(int argc, const char* const* argv);
int can_decode(int argc, const char* const* argv);
int can_dbc(int argc, const char* const* argv);

}  // namespace s2d::tools
