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
set_target_properties(slaim PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
install(TARGETS slaim RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# The example application that is also the live viewer; it needs datasets and plots from io.
if(TARGET slaim_io)
  add_subdirectory(viewer)
endif()
