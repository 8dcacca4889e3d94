# libFuzzer targets, one per parser: fuzz/fuzz_<parser>.cpp. Build with clang:
#   cmake -B build-fuzz -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_C_COMPILER=clang -DMRF3D_BUILD_FUZZERS=ON
# Each target also has a seed corpus under fuzz/corpus/<parser>/; scripts/run_fuzzers.sh runs them all.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "MRF3D_BUILD_FUZZERS needs clang (libFuzzer): set CMAKE_CXX_COMPILER=clang++")
endif()
# The library itself gets coverage instrumentation and the sanitizers, so the fuzzer sees inside the parsers.
target_compile_options(mrf3d PRIVATE -fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer)
file(GLOB MRF3D_FUZZ_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_*.cpp)
foreach(src ${MRF3D_FUZZ_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_compile_options(${name} PRIVATE ${MRF3D_WARNINGS} -fsanitize=fuzzer,address,undefined)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(${name} PRIVATE mrf3d)
endforeach()
