#pragma once
// Depth images moved to the time of their colour image. Sensors whose two streams run
// unsynchronised (the Kinect of TUM RGB-D: depth 8-20 ms before colour) give each frame a depth
// image seen from where the camera was a little earlier, so one pose cannot fit both images;
// at fr1/xyz's 40 cm/s that is about half a centimetre. The motion over that offset is taken
// as uniform, from poses the camera was tracked at (slam::System: its last frames).
#include <Eigen/Geometry>
#include <vector>

#include "slaim/frame.hpp"

namespace slaim::slam {

// `fraction` of the relative motion `step` (a camera-to-camera transform), for the small
// motions of a fraction of a frame: the rotation's angle about its axis and the translation,
// each scaled by `fraction` (negative: backwards).
Eigen::Isometry3d fraction_of_step(const Eigen::Isometry3d& step, double fraction);

// The depth image `depth` (metres, 0 invalid, pinhole `intrinsics`) as a camera at
// `target_from_source` (a point's coordinates in the target camera from those in the depth's
// own camera) sees it: every valid pixel's point is projected into the target camera's
// nearest pixel, the nearest point kept where several meet. A pixel that none reached, whose
// own pixel in `depth` is valid and whose two neighbours across it (left and right, or above
// and below) were reached takes the nearer of the two: the cracks that a small change of scale
// leaves. Other pixels that no point reached stay 0.
std::vector<float> depth_seen_from(const std::vector<float>& depth, const Intrinsics& intrinsics,
                                   const Eigen::Isometry3d& target_from_source);

// `frame`'s depth moved to its colour image's time (Frame::depth_time_offset before it), by the
// camera's motion between two of its poses (camera-to-world) at the colour times `earlier_time`
// < `later_time`, taken as uniform over time; the depth as it is where there is no offset or
// the times are not in order.
std::vector<float> depth_at_colour_time(const Frame& frame, const Eigen::Isometry3d& earlier, double earlier_time,
                                        const Eigen::Isometry3d& later, double later_time);

}  // namespace slaim::slam
