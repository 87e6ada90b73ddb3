#include "pcl_baseline.hpp"

#include <pcl/features/normal_3d.h>
#include <pcl/filters/statistical_outlier_removal.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>
#include <pcl/segmentation/region_growing.h>

namespace binpick::bench {

std::size_t PclBaselineSegmentation(const perception::Cloud& cloud) {
  pcl::PointCloud<pcl::PointXYZ>::Ptr input(new pcl::PointCloud<pcl::PointXYZ>);
  input->reserve(cloud.Size());
  for (const Eigen::Vector3f& p : cloud.points_m) input->push_back({p.x(), p.y(), p.z()});
  // The same resolution as perception's height map: 0.4 mm.
  pcl::PointCloud<pcl::PointXYZ>::Ptr voxels(new pcl::PointCloud<pcl::PointXYZ>);
  pcl::VoxelGrid<pcl::PointXYZ> grid;
  grid.setInputCloud(input);
  grid.setLeafSize(0.0004f, 0.0004f, 0.0004f);
  grid.filter(*voxels);
  pcl::PointCloud<pcl::PointXYZ>::Ptr clean(new pcl::PointCloud<pcl::PointXYZ>);
  pcl::StatisticalOutlierRemoval<pcl::PointXYZ> sor;
  sor.setInputCloud(voxels);
  sor.setMeanK(20);
  sor.setStddevMulThresh(1.0);
  sor.filter(*clean);
  pcl::search::KdTree<pcl::PointXYZ>::Ptr tree(new pcl::search::KdTree<pcl::PointXYZ>);
  pcl::PointCloud<pcl::Normal>::Ptr normals(new pcl::PointCloud<pcl::Normal>);
  pcl::NormalEstimation<pcl::PointXYZ, pcl::Normal> estimation;
  estimation.setSearchMethod(tree);
  estimation.setInputCloud(clean);
  estimation.setKSearch(20);
  estimation.compute(*normals);
  pcl::RegionGrowing<pcl::PointXYZ, pcl::Normal> growing;
  growing.setMinClusterSize(50);
  growing.setSearchMethod(tree);
  growing.setNumberOfNeighbours(20);
  growing.setInputCloud(clean);
  growing.setInputNormals(normals);
  growing.setSmoothnessThreshold(static_cast<float>(5.0 / 180.0 * M_PI));
  growing.setCurvatureThreshold(1.0f);
  std::vector<pcl::PointIndices> clusters;
  growing.extract(clusters);
  return clusters.size();
}

}  // namespace binpick::bench
