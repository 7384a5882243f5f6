#!/usr/bin/env bash
# Installs what slaim needs to build and run on Debian 12: the Vulkan loader and headers,
# lavapipe (the CPU Vulkan driver) and the validation layer, glslang, Eigen, OpenCV,
# yaml-cpp, CLI11, nlohmann-json, nanoflann, stb and GoogleTest; for slaim_viewer GLFW, and for
# its window test Xvfb (xvfb-run needs xauth) and xwd (x11-apps), which captures the window.
set -euo pipefail
packages=(
  build-essential cmake ninja-build pkg-config
  libvulkan-dev mesa-vulkan-drivers vulkan-validationlayers glslang-tools
  libeigen3-dev libopencv-dev
  libyaml-cpp-dev libcli11-dev nlohmann-json3-dev libnanoflann-dev libstb-dev libgtest-dev
  libglfw3-dev xvfb xauth x11-apps
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "setup-debian: all packages present"
  exit 0
fi
sudo_cmd=()
[ "$(id -u)" -eq 0 ] || sudo_cmd=(sudo)
"${sudo_cmd[@]}" apt-get update -qq
DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
