// Runs PCL's supervoxels + LCCP on a PCD file, as PCL's example_lccp_segmentation.cpp does, and writes one label
// per input point (0: unlabelled) to a text file; prints the time of each stage in milliseconds.
// Usage: lccp_labels IN.pcd OUT.txt [voxel_resolution seed_resolution color_importance spatial_importance
//        normal_importance concavity_tolerance_threshold smoothness_threshold min_segment_size
//        use_extended_convexity use_sanity_criterion]
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <map>

#include <pcl/io/pcd_io.h>
#include <pcl/point_types.h>
#include <pcl/segmentation/lccp_segmentation.h>
#include <pcl/segmentation/supervoxel_clustering.h>

using PointT = pcl::PointXYZRGBA;

int main(int argc, char** argv) {
  if (argc < 3) {
    std::cerr << "usage: lccp_labels IN.pcd OUT.txt [parameters...]\n";
    return 2;
  }
  auto arg = [&](int i, double fallback) { return argc > i ? std::atof(argv[i]) : fallback; };
  const float voxel_resolution = arg(3, 0.0075), seed_resolution = arg(4, 0.03);
  const float color_importance = arg(5, 0.0), spatial_importance = arg(6, 1.0), normal_importance = arg(7, 4.0);
  const float concavity_tolerance_threshold = arg(8, 10), smoothness_threshold = arg(9, 0.1);
  const auto min_segment_size = static_cast<std::uint32_t>(arg(10, 0));
  const bool use_extended_convexity = arg(11, 0) != 0, use_sanity_criterion = arg(12, 0) != 0;

  pcl::PointCloud<PointT>::Ptr cloud(new pcl::PointCloud<PointT>);
  if (pcl::io::loadPCDFile(argv[1], *cloud) < 0) return 2;

  const auto start = std::chrono::steady_clock::now();
  pcl::SupervoxelClustering<PointT> super(voxel_resolution, seed_resolution);
  super.setUseSingleCameraTransform(false);
  super.setInputCloud(cloud);
  super.setColorImportance(color_importance);
  super.setSpatialImportance(spatial_importance);
  super.setNormalImportance(normal_importance);
  std::map<std::uint32_t, pcl::Supervoxel<PointT>::Ptr> supervoxel_clusters;
  super.extract(supervoxel_clusters);
  std::multimap<std::uint32_t, std::uint32_t> supervoxel_adjacency;
  super.getSupervoxelAdjacency(supervoxel_adjacency);
  const auto supervoxels_done = std::chrono::steady_clock::now();

  pcl::LCCPSegmentation<PointT> lccp;
  lccp.setConcavityToleranceThreshold(concavity_tolerance_threshold);
  lccp.setSanityCheck(use_sanity_criterion);
  lccp.setSmoothnessCheck(true, voxel_resolution, seed_resolution, smoothness_threshold);
  lccp.setKFactor(use_extended_convexity ? 1 : 0);
  lccp.setInputSupervoxels(supervoxel_clusters, supervoxel_adjacency);
  lccp.setMinSegmentSize(min_segment_size);
  lccp.segment();
  pcl::PointCloud<pcl::PointXYZL>::Ptr labels = super.getLabeledCloud();
  pcl::PointCloud<pcl::PointXYZL>::Ptr supervoxel_labels(new pcl::PointCloud<pcl::PointXYZL>(*labels));
  lccp.relabelCloud(*labels);
  const auto done = std::chrono::steady_clock::now();

  std::ofstream out(argv[2]);
  for (std::size_t i = 0; i < labels->size(); ++i)
    out << (*labels)[i].label << ' ' << (*supervoxel_labels)[i].label << '\n';
  using ms = std::chrono::duration<double, std::milli>;
  std::cout << "supervoxels_ms " << ms(supervoxels_done - start).count() << "\n"
            << "lccp_ms " << ms(done - supervoxels_done).count() << "\n"
            << "total_ms " << ms(done - start).count() << "\n"
            << "supervoxels " << supervoxel_clusters.size() << "\n"
            << "max_label " << super.getMaxLabel() << "\n";
  return 0;
}
