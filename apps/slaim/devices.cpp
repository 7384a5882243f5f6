#include <cstdio>
#include <exception>

#include "commands.hpp"

namespace slaim::app {

void add_devices_command(CLI::App& app, const GlobalOptions& global) {
  CLI::App* command = app.add_subcommand("devices", "list every Vulkan device and its capabilities; * marks the one used");
  command->callback([&global] {
    auto devices = gpu::list_devices();
    int selected = -1;
    try {
      selected = static_cast<int>(gpu::select_device(devices, global.device));
    } catch (const std::exception& e) {
      std::fprintf(stderr, "slaim: warning: %s\n", e.what());
    }
    if (devices.empty()) std::printf("no Vulkan devices\n");
    for (const auto& d : devices) {
      const gpu::Capabilities& c = d.caps;
      std::printf("%s %u: %s (%s, Vulkan %s, driver %s %s)\n", static_cast<int>(d.index) == selected ? "*" : " ",
                  d.index, c.device_name.c_str(), c.device_type_name().c_str(), c.api_version_string().c_str(),
                  c.driver_name.c_str(), c.driver_info.c_str());
      std::printf("    compute queue: %s, subgroup size: %u, device-local memory: %.1f GiB\n",
                  d.has_compute_queue ? "yes" : "no", c.subgroup_size, c.device_local_bytes / double(1ull << 30));
      std::printf("    max storage buffer range: %llu MiB, shared memory: %u KiB, push constants: %u B\n",
                  static_cast<unsigned long long>(c.max_storage_buffer_range >> 20), c.max_shared_memory_bytes >> 10,
                  c.max_push_constant_bytes);
      std::printf("    max workgroup count: %u x %u x %u, max workgroup invocations: %u\n", c.max_workgroup_count[0],
                  c.max_workgroup_count[1], c.max_workgroup_count[2], c.max_workgroup_invocations);
      std::printf("    float atomic add (VK_EXT_shader_atomic_float): buffer %s, shared %s\n",
                  c.float_atomic_add_buffer ? "yes" : "no", c.float_atomic_add_shared ? "yes" : "no");
      std::printf("    timestamps: %s, period %.3f ns\n", c.timestamps ? "yes" : "no", c.timestamp_period_ns);
    }
  });
}

}  // namespace slaim::app
