find_package(GTest REQUIRED)
include(GoogleTest)

# lavapipe, the CPU Vulkan driver, is the device every test runs on unless
# SLAIM_TEST_ICD names another driver manifest (an empty value keeps the system's choice).
# The test executables set VK_DRIVER_FILES / VK_ICD_FILENAMES themselves when the environment
# does not, so a run of a test binary by hand uses the same device as CTest.
find_file(SLAIM_LAVAPIPE_ICD NAMES lvp_icd.x86_64.json lvp_icd.aarch64.json lvp_icd.json
  PATHS /usr/share/vulkan/icd.d /usr/local/share/vulkan/icd.d /etc/vulkan/icd.d NO_DEFAULT_PATH)
set(SLAIM_TEST_ICD "${SLAIM_LAVAPIPE_ICD}" CACHE STRING "Vulkan driver manifest the tests run on")
set(SLAIM_TEST_SHARED_DATA "${CMAKE_SOURCE_DIR}/../shared/data")

find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
# The double-precision references the kernels are tested against are test oracles, not library code.
add_library(slaim_test_support STATIC support/gpu_test.cpp support/field_reference.cpp support/render_reference.cpp
  support/source_tree.cpp)
target_link_libraries(slaim_test_support PUBLIC slaim_core GTest::gtest ${OpenCV_LIBS})
target_include_directories(slaim_test_support SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_include_directories(slaim_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(slaim_test_support PRIVATE SLAIM_TEST_ICD="${SLAIM_TEST_ICD}"
  SLAIM_TEST_SHARED_DATA="${SLAIM_TEST_SHARED_DATA}" SLAIM_SOURCE_TREE="${CMAKE_SOURCE_DIR}")

# tests/<area>/test_<name>.cpp becomes one executable labelled <area>; one whose name ends in
# _slow is labelled slow instead, so CI can include or exclude it on purpose. (One label each:
# gtest_discover_tests passes its properties on a command line that splits lists.)
file(GLOB SLAIM_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*/test_*.cpp)
foreach(source IN LISTS SLAIM_TEST_SOURCES)
  get_filename_component(name ${source} NAME_WE)
  get_filename_component(dir ${source} DIRECTORY)
  get_filename_component(area ${dir} NAME)
  set(target ${area}_${name})
  add_executable(${target} ${source})
  target_link_libraries(${target} PRIVATE slaim_test_support GTest::gtest_main)
  # A test file is set-up and assertions around calls into the libraries and the references,
  # which keep their optimisation; at -O1 it compiles in two thirds of the time.
  target_compile_options(${target} PRIVATE $<$<CONFIG:Release,RelWithDebInfo>:-O1>)
  if(TARGET slaim_io)
    target_link_libraries(${target} PRIVATE slaim_io)
  endif()
  set(label ${area})
  if(name MATCHES "_slow$")
    set(label slow)
  endif()
  gtest_discover_tests(${target}
    TEST_PREFIX "${area}."
    DISCOVERY_TIMEOUT 60
    PROPERTIES LABELS ${label} TIMEOUT 900)
endforeach()

# The embedding tests play a graphics application: it links the Vulkan loader and makes its
# own device, and runs the README's embedding example (compiled by the install test's
# consumer too) on it.
target_sources(gpu_test_embedding PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/install/consumer/embedding_example.cpp)
target_link_libraries(gpu_test_embedding PRIVATE Vulkan::Vulkan)

# The README's embedding example is that file, word for word.
add_test(NAME docs.readme_example
  COMMAND ${CMAKE_COMMAND} -DREADME=${CMAKE_SOURCE_DIR}/README.md
    -DEXAMPLE=${CMAKE_CURRENT_SOURCE_DIR}/install/consumer/embedding_example.cpp
    -DEXAMPLE_NAME=tests/install/consumer/embedding_example.cpp
    -P ${CMAKE_CURRENT_SOURCE_DIR}/install/check_readme_example.cmake)
set_tests_properties(docs.readme_example PROPERTIES LABELS "docs" TIMEOUT 60)

# The installed tree must be usable from another CMake project.
add_test(NAME install.find_package
  COMMAND ${CMAKE_COMMAND}
    -DSOURCE_DIR=${CMAKE_SOURCE_DIR} -DBUILD_DIR=${CMAKE_BINARY_DIR}
    -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/install_consumer
    -P ${CMAKE_CURRENT_SOURCE_DIR}/install/check_install.cmake)
set_tests_properties(install.find_package PROPERTIES LABELS "install" TIMEOUT 600)
if(SLAIM_TEST_ICD)
  set_tests_properties(install.find_package PROPERTIES
    ENVIRONMENT "VK_DRIVER_FILES=${SLAIM_TEST_ICD};VK_ICD_FILENAMES=${SLAIM_TEST_ICD}")
endif()

# A script that drives the slaim binary: SCRIPT SLAIM_BINARY WORK_DIR, on the test driver.
# SECONDS, about what it takes on lavapipe, is its COST: a run without CTest's timings of an
# earlier one (a clean checkout, as in CI) starts the longest tests first instead of last,
# where one of them would run alone at the end.
function(add_cli_test name script work seconds)
  add_test(NAME ${name}
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/${script} $<TARGET_FILE:slaim> ${CMAKE_CURRENT_BINARY_DIR}/${work})
  set_tests_properties(${name} PROPERTIES LABELS "cli" TIMEOUT 600 COST ${seconds})
  if(SLAIM_TEST_ICD)
    set_tests_properties(${name} PROPERTIES
      ENVIRONMENT "VK_DRIVER_FILES=${SLAIM_TEST_ICD};VK_ICD_FILENAMES=${SLAIM_TEST_ICD}")
  endif()
endfunction()

# The slaim binary end to end: run, mesh and render from its checkpoint, eval, bad input.
add_cli_test(cli.commands check_commands.sh cli_work 50)
# Asynchronous mapping and localisation against a first pass's checkpoint (--map).
add_cli_test(cli.localisation check_localisation.sh localisation_work 20)
# slaim bench render --profile: per-kernel device times, phase counts, first-use compile times.
add_cli_test(cli.bench_profile check_bench.sh bench_work 23)
# slaim eval basin: the table of tracking's basin of convergence per coarse-to-fine mode.
add_cli_test(cli.basin check_basin.sh basin_work 17)
# tools/robustness.sh: its table of frame-skipping runs, reuse and failed runs.
add_cli_test(cli.robustness check_robustness.sh robustness_work 9)

# Headers and sources include only their own layer and the layers below it.
add_test(NAME layering.includes COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/layering/check_layers.sh ${CMAKE_SOURCE_DIR})
set_tests_properties(layering.includes PROPERTIES LABELS "layering" TIMEOUT 60)

# The parser fuzz targets' corpora replayed (tests/fuzz/; tools/fuzz.sh runs the fuzzers).
add_subdirectory(fuzz)

# The example application and live viewer, headless and in a window under Xvfb, validation on.
if(TARGET slaim_viewer)
  add_executable(viewer_check_pictures viewer/check_pictures.cpp)
  target_link_libraries(viewer_check_pictures PRIVATE ${OpenCV_LIBS})
  target_include_directories(viewer_check_pictures SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
  foreach(mode headless window)
    add_test(NAME viewer.${mode}
      COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/viewer/check_viewer.sh ${mode} $<TARGET_FILE:slaim_viewer>
        $<TARGET_FILE:viewer_check_pictures> ${CMAKE_SOURCE_DIR}/configs/ci.yaml ${CMAKE_CURRENT_BINARY_DIR}/viewer_${mode})
    # COST: about its seconds on lavapipe, as for the cli tests.
    set_tests_properties(viewer.${mode} PROPERTIES LABELS "viewer" TIMEOUT 300 SKIP_RETURN_CODE 77 COST 15)
    if(SLAIM_TEST_ICD)
      set_tests_properties(viewer.${mode} PROPERTIES
        ENVIRONMENT "VK_DRIVER_FILES=${SLAIM_TEST_ICD};VK_ICD_FILENAMES=${SLAIM_TEST_ICD}")
    endif()
  endforeach()
endif()
