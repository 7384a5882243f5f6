find_package(CLI11 REQUIRED)
file(GLOB SLAIM_APP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/slaim/*.cpp)
add_executable(slaim ${SLAIM_APP_SOURCES})
target_link_libraries(slaim PRIVATE slaim_core CLI11::CLI11)
if(TARGET slaim_io)
  # `slaim run` encodes its rendered views with OpenCV.
  target_link_libraries(slaim PRIVATE slaim_io ${OpenCV_LIBS})
  target_include_directories(slaim PRIVATE ${OpenCV_INCLUDE_DIRS})
  target_compile_definitions(slaim PRIVATE SLAIM_HAVE_IO=1)
endif()
target_compile_options(slaim PRIVATE -Wall -Wextra -Wno-missing-field-initializers)
# One translation unit: every subcommand registers its options through CLI11, a header-only
# library whose inline code each file that uses it would compile again (6-8 s a file).
set_target_properties(slaim PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}
  UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)
install(TARGETS slaim RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# The example application that is also the live viewer; it needs datasets and plots from io.
if(TARGET slaim_io)
  add_subdirectory(viewer)
endif()
