#pragma once
// Per-frame camera tracking (paper Sec. 3.3): Adam on the 6-vector pose offset with the network
// frozen, the iterations split evenly over the levels of the coarse-to-fine schedule.
#include "slaim/slam/map.hpp"

namespace slaim::slam {

class Tracker {
 public:
  Tracker(Map& map, const TrackingOptions& options);

  struct Result {
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    PhaseLosses losses;
  };
  // Refines `initial` (camera-to-world) against the frame's pyramid.
  Result track(const std::vector<loss::ImageLevel>& pyramid, const Intrinsics& intrinsics,
               const Eigen::Isometry3d& initial);

 private:
  Map& map_;
  TrackingOptions options_;
};

}  // namespace slaim::slam
