cmake_minimum_required(VERSION 3.22)
project(slaim VERSION 0.1.0 DESCRIPTION "Dense neural RGB-D SLAM on Vulkan compute" LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SLAIM_BUILD_TESTS "Build the GoogleTest suite" ON)
option(SLAIM_BUILD_APPS "Build the slaim command line" ON)
# libFuzzer targets for the file parsers (tests/fuzz/, run by tools/fuzz.sh); clang only. The
# libraries are built with coverage instrumentation and AddressSanitizer/UBSan for them.
option(SLAIM_FUZZ "Build the parser fuzz targets with libFuzzer (clang)" OFF)
if(SLAIM_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "SLAIM_FUZZ needs clang (libFuzzer), not ${CMAKE_CXX_COMPILER_ID}: configure with "
                        "-DCMAKE_CXX_COMPILER=clang++, as tools/fuzz.sh does")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
endif()

include(GNUInstallDirs)
list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/tools/cmake)

# Only the headers: the loader is opened at run time so that a machine without
# libvulkan gets a readable error instead of a dynamic-linker failure.
find_package(Vulkan REQUIRED COMPONENTS glslangValidator)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)

include(SlaimShaders)
slaim_embed_shaders(slaim_shaders
  SHADER_DIR ${CMAKE_CURRENT_SOURCE_DIR}/shaders
  INCLUDE_DIRS ${CMAKE_CURRENT_SOURCE_DIR}/shaders/lib ${CMAKE_CURRENT_SOURCE_DIR}/include/slaim/shaders)

# ---- core: gpu, field, render, loss, slam (Vulkan headers + Eigen only) ----
# The core types (include/slaim/*.hpp) have their sources directly in src/.
file(GLOB SLAIM_CORE_TYPE_SOURCES CONFIGURE_DEPENDS src/*.cpp)
file(GLOB_RECURSE SLAIM_CORE_SOURCES CONFIGURE_DEPENDS
  src/gpu/*.cpp src/field/*.cpp src/render/*.cpp src/loss/*.cpp src/slam/*.cpp)
add_library(slaim_core ${SLAIM_CORE_TYPE_SOURCES} ${SLAIM_CORE_SOURCES} ${SLAIM_EMBEDDED_SHADER_SOURCES})
add_library(slaim::core ALIAS slaim_core)
target_include_directories(slaim_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_include_directories(slaim_core PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/shaders)
target_link_libraries(slaim_core PUBLIC Vulkan::Headers Eigen3::Eigen PRIVATE Threads::Threads ${CMAKE_DL_LIBS})
# slaim calls Vulkan only through the entry points it loads; an application that links the
# loader keeps its prototypes.
target_compile_definitions(slaim_core PRIVATE VK_NO_PROTOTYPES)
target_compile_options(slaim_core PRIVATE -Wall -Wextra -Wno-missing-field-initializers)
add_dependencies(slaim_core slaim_shaders)
set_target_properties(slaim_core PROPERTIES OUTPUT_NAME slaim_core EXPORT_NAME core)

configure_file(tools/cmake/version.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/include/slaim/version.hpp @ONLY)

# ---- io and eval: datasets, configs, meshes, metrics (may use OpenCV, stb, nanoflann) ----
file(GLOB_RECURSE SLAIM_IO_SOURCES CONFIGURE_DEPENDS src/io/*.cpp src/eval/*.cpp)
if(SLAIM_IO_SOURCES)
  find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs calib3d)
  find_package(yaml-cpp REQUIRED)
  find_package(nlohmann_json 3 REQUIRED)
  add_library(slaim_io ${SLAIM_IO_SOURCES})
  add_library(slaim::io ALIAS slaim_io)
  # io/png.hpp hands out cv::Mat, so OpenCV's core is part of the interface. Its imported
  # targets carry no include directories: slaimConfig.cmake adds them for an installed slaim.
  target_link_libraries(slaim_io PUBLIC slaim_core opencv_core PRIVATE ${OpenCV_LIBS} yaml-cpp nlohmann_json::nlohmann_json)
  target_include_directories(slaim_io SYSTEM PUBLIC $<BUILD_INTERFACE:${OpenCV_INCLUDE_DIRS}>)
  target_include_directories(slaim_io PRIVATE /usr/include/stb)
  target_compile_definitions(slaim_io PRIVATE VK_NO_PROTOTYPES)
  target_compile_options(slaim_io PRIVATE -Wall -Wextra -Wno-missing-field-initializers)
  set_target_properties(slaim_io PROPERTIES EXPORT_NAME io)
endif()

if(SLAIM_BUILD_APPS)
  add_subdirectory(apps)
endif()

if(SLAIM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
elseif(SLAIM_FUZZ)
  add_subdirectory(tests/fuzz)
endif()

# ---- install + package config so that find_package(slaim) works ----
include(CMakePackageConfigHelpers)
set(SLAIM_INSTALLED_TARGETS slaim_core)
set(SLAIM_WITH_IO OFF)
if(TARGET slaim_io)
  list(APPEND SLAIM_INSTALLED_TARGETS slaim_io)
  set(SLAIM_WITH_IO ON)
endif()
install(TARGETS ${SLAIM_INSTALLED_TARGETS} EXPORT slaimTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/slaim DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/include/slaim/version.hpp DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/slaim)
install(EXPORT slaimTargets NAMESPACE slaim:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/slaim)
configure_package_config_file(tools/cmake/slaimConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/slaimConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/slaim)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/slaimConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/slaimConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/slaimConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/slaim)
