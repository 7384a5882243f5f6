// `slaim mesh CHECKPOINT_DIR [--out FILE.ply] [--voxel-size M]`: the mesh of a saved map.
#include <cstdio>
#include <memory>
#include <stdexcept>

#include "commands.hpp"
#include "map_outputs.hpp"
#include "slaim/io/checkpoint.hpp"
#include "slaim/io/ply.hpp"

namespace slaim::app {
namespace {

struct MeshArguments {
  std::string checkpoint, out = "mesh.ply";
  double voxel_size = 0;  // 0: output.mesh_voxel_size of the checkpoint's config, else 2 cm
};

void mesh(const GlobalOptions& global, const MeshArguments& args) {
  gpu::Context context(global.context_options());
  io::LoadedCheckpoint checkpoint = io::load_checkpoint(context, args.checkpoint);
  double voxel_size = args.voxel_size;
  if (voxel_size <= 0) {
    voxel_size = 0.02;
    io::ConfigReader reader(checkpoint.config);
    reader.read("output.mesh_voxel_size", voxel_size, io::Range::positive());
  }
  ProgressLine progress;
  const Mesh mesh = extract_mesh(*checkpoint.map, checkpoint.intrinsics, voxel_size, progress);
  if (mesh.empty())
    throw std::runtime_error("the field of checkpoint '" + args.checkpoint + "' holds no surface inside its keyframes' views");
  io::write_ply(args.out, mesh);
  std::printf("%zu vertices, %zu faces (voxel %.3f m, %zu keyframes, frustum culling only) -> %s\n", mesh.vertices.size(),
              mesh.faces.size(), voxel_size, checkpoint.map->keyframes().size(), args.out.c_str());
}

}  // namespace

void add_mesh_command(CLI::App& app, const GlobalOptions& global) {
  CLI::App* command = app.add_subcommand("mesh", "extract the mesh of a checkpoint that `slaim run` saved");
  auto args = std::make_shared<MeshArguments>();
  command->add_option("checkpoint", args->checkpoint, "checkpoint folder (DIR/checkpoint of a run)")->required();
  command->add_option("--out", args->out, "PLY file to write")->capture_default_str();
  command->add_option("--voxel-size", args->voxel_size, "marching-cubes voxel in metres (default: the run's output.mesh_voxel_size)")
      ->check(positive_number());
  command->callback([&global, args] { mesh(global, *args); });
}

}  // namespace slaim::app
