find_package(GTest REQUIRED)
include(GoogleTest)

# One test executable per module: tests/<module>/*.cpp.
# MRF3D_DATA (shared data, default ../shared/data beside the repository) reaches the tests from the environment.

file(GLOB MRF3D_TEST_MODULES LIST_DIRECTORIES true RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(module ${MRF3D_TEST_MODULES})
  if(IS_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/${module})
    file(GLOB test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/*.cpp)
    if(test_sources)
      add_executable(test_${module} ${test_sources} ${CMAKE_CURRENT_SOURCE_DIR}/test_data.cpp)
      target_include_directories(test_${module} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
      # Defaults for test_data.cpp; the environment variables MRF3D_CLI / MRF3D_REPO / MRF3D_DATA override them.
      target_compile_definitions(test_${module} PRIVATE MRF3D_TEST_CLI="$<TARGET_FILE:mrf3d_cli>"
                                 MRF3D_TEST_REPO="${PROJECT_SOURCE_DIR}")
      target_compile_options(test_${module} PRIVATE ${MRF3D_WARNINGS})
      target_link_libraries(test_${module} PRIVATE mrf3d GTest::gtest GTest::gtest_main)
      add_dependencies(test_${module} mrf3d_cli)
      gtest_discover_tests(test_${module} TEST_PREFIX "${module}." DISCOVERY_TIMEOUT 60)
    endif()
  endif()
endforeach()

# The Hamming kernels below the host's best (MRF3D_HAMMING_ISA caps the run-time dispatch), so that an AVX-512 host
# also runs the AVX2, POPCNT and portable ones.
foreach(isa avx2 popcnt portable)
  add_test(NAME garment.hamming_kernels_${isa}
    COMMAND test_garment --gtest_filter=GarmentHamming.*:HammingIndex.*:LearnHammingWeights.*)
  set_tests_properties(garment.hamming_kernels_${isa} PROPERTIES ENVIRONMENT MRF3D_HAMMING_ISA=${isa})
endforeach()

# The exported package works for a consumer project (find_package(mrf3d)).
add_test(NAME install.find_package
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DBINARY_DIR=${PROJECT_BINARY_DIR}
          -DWORK_DIR=${PROJECT_BINARY_DIR}/install_test -DSANITIZE=${MRF3D_SANITIZE} -P ${CMAKE_CURRENT_SOURCE_DIR}/install/run_install_test.cmake)

# Every fuzz target replayed over its seed corpus (and its prefixes), with the normal compiler.
file(GLOB MRF3D_FUZZ_TARGETS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/fuzz/fuzz_*.cpp)
foreach(src ${MRF3D_FUZZ_TARGETS})
  get_filename_component(name ${src} NAME_WE)
  string(REPLACE "fuzz_" "" parser ${name})
  add_executable(replay_${parser} ${src} ${PROJECT_SOURCE_DIR}/fuzz/replay_main.cpp)
  target_compile_options(replay_${parser} PRIVATE ${MRF3D_WARNINGS})
  target_link_libraries(replay_${parser} PRIVATE mrf3d)
  add_test(NAME fuzz_corpus.${parser} COMMAND replay_${parser} ${PROJECT_SOURCE_DIR}/fuzz/corpus/${parser})
endforeach()
