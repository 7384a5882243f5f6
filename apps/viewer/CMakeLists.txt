# slaim_viewer: an application built as one outside slaim would be, on slaim::core and
# slaim::io, with its own Vulkan device (the loader linked) and a GLFW window.
find_package(glfw3 3.3 REQUIRED)
find_package(Vulkan REQUIRED)
add_executable(slaim_viewer main.cpp application_vulkan.cpp picture.cpp)
target_link_libraries(slaim_viewer PRIVATE slaim::core slaim::io glfw Vulkan::Vulkan CLI11::CLI11 ${OpenCV_LIBS})
target_include_directories(slaim_viewer PRIVATE ${OpenCV_INCLUDE_DIRS})
target_compile_options(slaim_viewer PRIVATE -Wall -Wextra -Wno-missing-field-initializers)
set_target_properties(slaim_viewer PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
install(TARGETS slaim_viewer RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
