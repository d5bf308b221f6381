# libFuzzer targets for the V2X wire path, built with Debian's clang-14 by run_fuzz.sh (a
# project of its own, since the main build uses GCC): the bytes of a sample as Cyclone
# receives it go through Cyclone's CDR normaliser and deserialiser into our pre-allocated
# slot (drivers/src/v2x/idl_mapping), then through the runtime's validator.
cmake_minimum_required(VERSION 3.25)
project(s2d_fuzz LANGUAGES C CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(Threads REQUIRED)
find_package(CycloneDDS REQUIRED)
set(root ${CMAKE_CURRENT_SOURCE_DIR}/../..)

idlc_generate(TARGET fuzz_v2x_idl FILES ${root}/drivers/idl/s2d_v2x.idl)

set(instrument -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=all -g -O1)
add_library(fuzz_core STATIC
  ${root}/platform/src/clock.cpp ${root}/platform/src/log.cpp ${root}/platform/src/status.cpp
  ${root}/runtime/src/v2x/compact_map.cpp ${root}/runtime/src/v2x/messages.cpp ${root}/runtime/src/v2x/validation.cpp
  ${root}/drivers/src/v2x/idl_mapping.cpp)
target_include_directories(fuzz_core PUBLIC ${root}/platform/include ${root}/runtime/include ${root}/drivers/include
  ${root}/drivers/src/v2x)
target_compile_options(fuzz_core PRIVATE ${instrument})
target_link_libraries(fuzz_core PUBLIC fuzz_v2x_idl CycloneDDS::ddsc Threads::Threads)

foreach(kind bsm features)
  add_executable(fuzz_${kind}_cdr fuzz_cdr.cpp)
  target_compile_definitions(fuzz_${kind}_cdr PRIVATE S2D_FUZZ_$<UPPER_CASE:${kind}>=1)
  target_compile_options(fuzz_${kind}_cdr PRIVATE ${instrument})
  target_link_options(fuzz_${kind}_cdr PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(fuzz_${kind}_cdr PRIVATE fuzz_core)
endforeach()

# Writes the seed corpus (valid CDR of each type); its output is kept in tests/fuzz/corpus.
add_executable(fuzz_seedgen seedgen.cpp)
target_link_libraries(fuzz_seedgen PRIVATE fuzz_core)
target_compile_options(fuzz_seedgen PRIVATE -fsanitize=address,undefined -g)
target_link_options(fuzz_seedgen PRIVATE -fsanitize=address,undefined)
