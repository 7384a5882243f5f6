cmake_minimum_required(VERSION 3.22)
project(slaim_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(slaim REQUIRED)
# The README's embedding example calls Vulkan itself, as the application it stands for does.
find_package(Vulkan REQUIRED)
add_executable(consumer main.cpp embedding_example.cpp)
target_link_libraries(consumer PRIVATE slaim::core slaim::io Vulkan::Vulkan)
