# geometry_cpp: dolfinx-free C++ core (static library), the pybind11 module _geometry and
# the GoogleTest suite. Configured from the top-level CMakeLists.txt.

file(GLOB FLUIDSURF_GEOMETRY_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp")
# The one CGAL translation unit is a library of its own: CGAL::CGAL compiles its users with
# -frounding-math (which CGAL's interval filters need), the kernels need not pay for it.
set(FLUIDSURF_CGAL_SOURCE "${CMAKE_CURRENT_SOURCE_DIR}/src/self_intersections.cpp")
list(REMOVE_ITEM FLUIDSURF_GEOMETRY_SOURCES "${FLUIDSURF_CGAL_SOURCE}")
add_library(fluidsurf_geometry_cgal STATIC "${FLUIDSURF_CGAL_SOURCE}")
target_include_directories(fluidsurf_geometry_cgal
  PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/include")
target_link_libraries(fluidsurf_geometry_cgal PUBLIC Eigen3::Eigen PRIVATE CGAL::CGAL)
set_target_properties(fluidsurf_geometry_cgal PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_compile_features(fluidsurf_geometry_cgal PUBLIC cxx_std_17)

add_library(fluidsurf_geometry_core STATIC ${FLUIDSURF_GEOMETRY_SOURCES})
target_include_directories(fluidsurf_geometry_core
  PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/include")
target_link_libraries(fluidsurf_geometry_core PUBLIC Eigen3::Eigen fluidsurf_geometry_cgal)
set_target_properties(fluidsurf_geometry_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_compile_features(fluidsurf_geometry_core PUBLIC cxx_std_17)
# Portable: -O3 for optimised builds, no -march.
foreach(target fluidsurf_geometry_core fluidsurf_geometry_cgal)
  if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(${target} PRIVATE
      -Wall -Wextra -Wpedantic -Wshadow
      $<$<OR:$<CONFIG:Release>,$<CONFIG:RelWithDebInfo>>:-O3>)
  elseif(MSVC)
    target_compile_options(${target} PRIVATE /W4)
  endif()
endforeach()

if(FLUIDSURF_BUILD_MODULE)
  find_package(pybind11 CONFIG REQUIRED)
  pybind11_add_module(_geometry bindings.cpp)
  target_link_libraries(_geometry PRIVATE fluidsurf_geometry_core)
  if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(_geometry PRIVATE -Wall -Wextra)
  endif()
  set_target_properties(_geometry PROPERTIES
    LIBRARY_OUTPUT_DIRECTORY "${FLUIDSURF_MODULE_OUTPUT_DIR}")
  foreach(config Debug Release RelWithDebInfo MinSizeRel ${CMAKE_CONFIGURATION_TYPES})
    string(TOUPPER "${config}" config_upper)
    set_target_properties(_geometry PROPERTIES
      LIBRARY_OUTPUT_DIRECTORY_${config_upper} "${FLUIDSURF_MODULE_OUTPUT_DIR}")
  endforeach()
endif()

if(FLUIDSURF_BUILD_TESTS)
  find_package(GTest REQUIRED)
  include(GoogleTest)
  enable_testing()
  file(GLOB FLUIDSURF_GEOMETRY_TEST_SOURCES CONFIGURE_DEPENDS
    "${CMAKE_CURRENT_SOURCE_DIR}/tests/*.cpp")
  add_executable(geometry_tests ${FLUIDSURF_GEOMETRY_TEST_SOURCES})
  target_link_libraries(geometry_tests PRIVATE fluidsurf_geometry_core GTest::gtest_main)
  if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(geometry_tests PRIVATE -Wall -Wextra)
  endif()
  gtest_discover_tests(geometry_tests)
endif()
