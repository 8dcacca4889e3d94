# mrf3d-bench: benchmarks that report measured figures (JSON). Open3D (Debian's libopen3d-dev) is the peer
# where the benchmark has one; without it the peer columns are reported as unavailable.
file(GLOB MRF3D_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(NOT MRF3D_BENCH_SOURCES)
  return()
endif()
add_executable(mrf3d_bench ${MRF3D_BENCH_SOURCES})
set_target_properties(mrf3d_bench PROPERTIES OUTPUT_NAME mrf3d-bench RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
target_compile_options(mrf3d_bench PRIVATE ${MRF3D_WARNINGS})
target_link_libraries(mrf3d_bench PRIVATE mrf3d CLI11::CLI11 nlohmann_json::nlohmann_json)
# The retrieval benchmark reads queries and feature settings as the CLI does (apps/retrieval_common.h).
target_include_directories(mrf3d_bench PRIVATE ${PROJECT_SOURCE_DIR}/apps)
find_package(Open3D QUIET)
if(Open3D_FOUND)
  target_compile_definitions(mrf3d_bench PRIVATE MRF3D_HAVE_OPEN3D=1)
  target_link_libraries(mrf3d_bench PRIVATE Open3D::Open3D)
  # Open3D's headers are not warning-clean.
  target_compile_options(mrf3d_bench PRIVATE -Wno-error -w)
endif()
# OpenCV's photo module (Debian's libopencv-dev): cv::fastNlMeansDenoising, the peer of the restore benchmark.
find_package(OpenCV QUIET COMPONENTS core photo)
if(OpenCV_FOUND)
  target_compile_definitions(mrf3d_bench PRIVATE MRF3D_HAVE_OPENCV=1)
  target_include_directories(mrf3d_bench SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
  target_link_libraries(mrf3d_bench PRIVATE ${OpenCV_LIBS})
endif()
target_compile_definitions(mrf3d_bench PRIVATE MRF3D_BENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
