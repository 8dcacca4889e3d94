cmake_minimum_required(VERSION 3.22)
project(mrf3d VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(MRF3D_BUILD_TESTS "Build the ctest suite" ON)
option(MRF3D_BUILD_BENCH "Build mrf3d-bench (links Open3D as the peer when found)" ON)
option(MRF3D_BUILD_FUZZERS "Build libFuzzer targets (needs clang)" OFF)
option(MRF3D_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(MRF3D_NATIVE "Tune for the build machine (-march=native)" OFF)

# ccache, where installed, makes rebuilds in several work trees cheap (set CCACHE_BASEDIR to share across them).
find_program(MRF3D_CCACHE ccache)
if(MRF3D_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_C_COMPILER_LAUNCHER ${MRF3D_CCACHE})
  set(CMAKE_CXX_COMPILER_LAUNCHER ${MRF3D_CCACHE})
endif()

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)
find_package(embree 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(spdlog REQUIRED)
find_package(PNG REQUIRED)
find_package(JPEG REQUIRED)
find_package(ZLIB REQUIRED)
find_package(nanoflann QUIET)
find_path(LZF_INCLUDE_DIR lzf.h PATH_SUFFIXES liblzf REQUIRED)
find_library(LZF_LIBRARY lzf REQUIRED)
find_path(NANOFLANN_INCLUDE_DIR nanoflann.hpp REQUIRED)
# FFTW 3, single precision (restore/fft_deconvolution): Debian libfftw3-dev.
find_path(FFTW3_INCLUDE_DIR fftw3.h REQUIRED)
find_library(FFTW3F_LIBRARY fftw3f REQUIRED)
# Plots (PNG and SVG) with cairo; Bullet soft bodies (garment simulation); CGAL (surface parameterisation,
# geodesics); liblinear (ranking SVM); zstd (the RTF index's trees). Libraries as full paths so the exported static target links anywhere.
find_package(PkgConfig REQUIRED)
pkg_check_modules(CAIRO REQUIRED cairo)
pkg_check_modules(BULLET REQUIRED bullet)
pkg_check_modules(ZSTD REQUIRED libzstd)
find_package(CGAL REQUIRED)
find_path(LIBLINEAR_INCLUDE_DIR linear.h PATH_SUFFIXES liblinear REQUIRED)
find_library(LIBLINEAR_LIBRARY linear REQUIRED)

# Warnings are errors for our own code only.
set(MRF3D_WARNINGS -Wall -Wextra -Wpedantic -Werror -Wno-missing-field-initializers)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  # GCC 12 false positive in std::string operator+ (GCC bug 105329).
  list(APPEND MRF3D_WARNINGS -Wno-restrict)
endif()
if(MRF3D_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(MRF3D_NATIVE)
  add_compile_options(-march=native)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    # GCC 12 flags Eigen's 256-bit unaligned loads of fixed-size vectors (e.g. a 3-vector into a 6-vector block in
    # icp.cpp) as partly out of bounds under AVX: a false positive that stopped the -march=native build on AVX2.
    list(APPEND MRF3D_WARNINGS -Wno-array-bounds)
  endif()
endif()

file(GLOB_RECURSE MRF3D_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/mrf3d/*.cpp)
add_library(mrf3d ${MRF3D_SOURCES})
add_library(mrf3d::mrf3d ALIAS mrf3d)
set_target_properties(mrf3d PROPERTIES POSITION_INDEPENDENT_CODE ON OUTPUT_NAME mrf3d)
target_include_directories(mrf3d
  PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/src> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${LZF_INCLUDE_DIR} ${NANOFLANN_INCLUDE_DIR} ${FFTW3_INCLUDE_DIR} ${CAIRO_INCLUDE_DIRS} ${BULLET_INCLUDE_DIRS}
          ${ZSTD_INCLUDE_DIRS}
          ${LIBLINEAR_INCLUDE_DIR})
target_compile_options(mrf3d PRIVATE ${MRF3D_WARNINGS})
target_compile_definitions(mrf3d PUBLIC MRF3D_VERSION="${PROJECT_VERSION}")
target_link_libraries(mrf3d
  PUBLIC Eigen3::Eigen TBB::tbb
  PRIVATE embree nlohmann_json::nlohmann_json spdlog::spdlog PNG::PNG JPEG::JPEG ZLIB::ZLIB ${LZF_LIBRARY} ${FFTW3F_LIBRARY}
          ${CAIRO_LINK_LIBRARIES} ${BULLET_LINK_LIBRARIES} ${ZSTD_LINK_LIBRARIES} CGAL::CGAL ${LIBLINEAR_LIBRARY})

if(MRF3D_SANITIZE)
  # CGAL 5.5's Heat_method_3 swaps its uninitialised member m_source_change_flag during construction (a library
  # bug: UBSan "load of value 190, which is not a valid value for type 'bool'"); exempt that one check there only.
  set_source_files_properties(src/mrf3d/garment/compute_geodesic_distances.cpp PROPERTIES COMPILE_OPTIONS
                              -fno-sanitize=bool)
endif()

file(GLOB MRF3D_APP_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/apps/*.cpp)
add_executable(mrf3d_cli ${MRF3D_APP_SOURCES})
set_target_properties(mrf3d_cli PROPERTIES OUTPUT_NAME mrf3d RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
target_compile_options(mrf3d_cli PRIVATE ${MRF3D_WARNINGS})
target_link_libraries(mrf3d_cli PRIVATE mrf3d CLI11::CLI11 nlohmann_json::nlohmann_json spdlog::spdlog)

if(MRF3D_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(MRF3D_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()
if(MRF3D_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

# ---- install and exported package: find_package(mrf3d) ----
install(TARGETS mrf3d EXPORT mrf3dTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(TARGETS mrf3d_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY src/mrf3d DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.h")
install(EXPORT mrf3dTargets NAMESPACE mrf3d:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/mrf3d)
configure_package_config_file(cmake/mrf3dConfig.cmake.in ${PROJECT_BINARY_DIR}/mrf3dConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/mrf3d)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/mrf3dConfigVersion.cmake COMPATIBILITY SameMajorVersion)
install(FILES ${PROJECT_BINARY_DIR}/mrf3dConfig.cmake ${PROJECT_BINARY_DIR}/mrf3dConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/mrf3d)
