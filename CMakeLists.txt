# fluidsurf: the C++ geometry module (mesh motion, normal update, curvature,
# surface checks).
#
# Two ways in:
#   * pip (setup.py) configures this with FLUIDSURF_MODULE_OUTPUT_DIR pointing at the
#     Python package and builds the pybind11 module `_geometry` only;
#   * `make test` configures build/cpp with FLUIDSURF_BUILD_TESTS=ON and runs ctest on
#     the GoogleTest suite of the dolfinx-free core.
cmake_minimum_required(VERSION 3.18)
project(fluidsurf_geometry LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(FLUIDSURF_BUILD_MODULE "Build the pybind11 module _geometry" ON)
option(FLUIDSURF_BUILD_TESTS "Build the GoogleTest suite of geometry_cpp" OFF)
set(FLUIDSURF_MODULE_OUTPUT_DIR "${CMAKE_CURRENT_SOURCE_DIR}/fluidsurf"
    CACHE PATH "Where the compiled _geometry module is written")

# Debian's Eigen, CGAL (header-only, libcgal-dev) and pybind11 only: nothing is
# downloaded.
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(CGAL 5.5 REQUIRED)

if(FLUIDSURF_BUILD_TESTS)
  enable_testing()
endif()

add_subdirectory(geometry_cpp)
