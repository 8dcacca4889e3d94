# libFuzzer targets, one per parser: fuzz/fuzz_<parser>.cpp. Build with clang:
#   cmake -B build-fuzz -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_C_COMPILER=clang -DMRF3D_BUILD_FUZZERS=ON
# Each target also has a seed corpus under fuzz/corpus/<parser>/.
file(GLOB MRF3D_FUZZ_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_*.cpp)
foreach(src ${MRF3D_FUZZ_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(${name} PRIVATE mrf3d)
endforeach()
