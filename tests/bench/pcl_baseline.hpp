// The reference baseline for perception's speed: a straightforward PCL pipeline on the same
// cloud (voxel grid, statistical outlier removal, k-d tree normals, region growing). Kept in its
// own file so that PCL's headers stay out of everything else.
#pragma once

#include <cstddef>

#include <binpick/perception/cloud.hpp>

namespace binpick::bench {

/// Segments the cloud as PCL's tutorials do; returns the number of regions found.
std::size_t PclBaselineSegmentation(const perception::Cloud& cloud);

}  // namespace binpick::bench
