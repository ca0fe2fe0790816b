/*
 * Writes the seed corpus of fuzz_pcd_harmonics into a directory (fuzz/corpus by scripts/fuzz.sh
 * --make-corpus): small clouds in each PCD encoding and each degenerate case of issue 8, so the
 * fuzzer starts from inputs that reach every stage of the pipeline. Deterministic.
 */
#include <pcl_pbmh/synthetic_shapes.h>

#include <pcl/io/pcd_io.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>

using Cloud = pcl::PointCloud<pcl::PointXYZ>;

namespace {

Cloud
xyz(const pcl_pbmh::ShapeSample& s)
{
  Cloud c;
  for (const auto& p : s.cloud)
    c.push_back(pcl::PointXYZ(p.x, p.y, p.z));
  return c;
}

enum class Encoding { kAscii, kBinary, kCompressed };

template <typename PointT>
void
save(const std::string& dir, const std::string& name, const pcl::PointCloud<PointT>& c, Encoding e)
{
  pcl::PCDWriter w;
  const std::string path = dir + "/" + name;
  int rc = -1;
  if (e == Encoding::kAscii)
    rc = w.writeASCII(path, c, 8);
  else if (e == Encoding::kBinary)
    rc = w.writeBinary(path, c);
  else
    rc = w.writeBinaryCompressed(path, c);
  std::printf("%s %s\n", rc == 0 ? "wrote" : "FAILED", path.c_str());
}

} // namespace

int
main(int argc, char** argv)
{
  using namespace pcl_pbmh;
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s <output directory>\n", argv[0]);
    return 1;
  }
  const std::string dir = argv[1];
  const float nan = std::numeric_limits<float>::quiet_NaN();

  save(dir, "sphere_60_ascii.pcd", xyz(makeSphere(60, Sampling::kFibonacci)), Encoding::kAscii);
  save(dir, "sphere_300_binary.pcd", xyz(makeSphere(300, Sampling::kRandom, 3)), Encoding::kBinary);
  save(dir, "torus_200_compressed.pcd", xyz(makeTorus(200, Sampling::kFibonacci)), Encoding::kCompressed);
  save(dir, "square_8x8_ascii.pcd", xyz(makeSquare(8)), Encoding::kAscii);
  save(dir, "folded_square_9x9_binary.pcd", xyz(makeSquare(9, 90.0)), Encoding::kBinary);
  {
    // organized 12 x 10 depth-camera-like patch with NaN holes
    Cloud c(12, 10);
    for (int v = 0; v < 10; ++v)
      for (int u = 0; u < 12; ++u)
        c.at(u, v) = (u * 7 + v * 3) % 5 == 0 ? pcl::PointXYZ(nan, nan, nan)
                                               : pcl::PointXYZ(0.1f * u, 0.1f * v, 1.0f + 0.01f * u * v);
    c.is_dense = false;
    save(dir, "organized_nan_12x10_ascii.pcd", c, Encoding::kAscii);
    save(dir, "organized_nan_12x10_binary.pcd", c, Encoding::kBinary);
  }
  {
    Cloud c(4, 3, pcl::PointXYZ(nan, nan, nan));
    c.is_dense = false;
    save(dir, "all_nan_4x3_ascii.pcd", c, Encoding::kAscii);
  }
  {
    Cloud c = xyz(makeSphere(40, Sampling::kFibonacci));
    const Cloud copy = c;
    c += copy; // exact duplicates
    save(dir, "sphere_40_duplicated_ascii.pcd", c, Encoding::kAscii);
  }
  {
    Cloud c;
    for (int i = 0; i < 12; ++i)
      c.push_back(pcl::PointXYZ(0.25f * i, 0.5f * i, -0.125f * i));
    save(dir, "line_12_ascii.pcd", c, Encoding::kAscii);
  }
  {
    Cloud c;
    c.push_back(pcl::PointXYZ(1, 2, 3));
    save(dir, "one_point_ascii.pcd", c, Encoding::kAscii);
    c.push_back(pcl::PointXYZ(1, 2, 4));
    c.push_back(pcl::PointXYZ(2, 2, 3));
    save(dir, "three_points_binary.pcd", c, Encoding::kBinary);
  }
  {
    // two components of very different density and scale, far from the origin
    Cloud c = xyz(makeSphere(120, Sampling::kFibonacci, 1, 0.01));
    for (const auto& p : xyz(makeSphere(30, Sampling::kFibonacci, 1, 5.0)))
      c.push_back(pcl::PointXYZ(p.x + 20.0f, p.y, p.z));
    for (auto& p : c)
      p.x += 1e5f;
    save(dir, "two_components_far_ascii.pcd", c, Encoding::kAscii);
  }
  {
    pcl::PointCloud<pcl::PointNormal> c;
    for (const auto& p : makeSphere(50, Sampling::kFibonacci).cloud)
      c.push_back(p);
    save(dir, "sphere_50_normals_ascii.pcd", c, Encoding::kAscii);
  }
  {
    pcl::PointCloud<pcl::Normal> c;
    for (const auto& p : makeSphere(20, Sampling::kFibonacci).cloud)
      c.push_back(pcl::Normal(p.normal_x, p.normal_y, p.normal_z));
    save(dir, "no_xyz_ascii.pcd", c, Encoding::kAscii);
  }
  {
    // x y z stored as doubles (F8)
    std::ofstream f(dir + "/double_xyz_ascii.pcd");
    const Cloud c = xyz(makeSphere(30, Sampling::kFibonacci));
    f << "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z\nSIZE 8 8 8\nTYPE F F F\n"
         "COUNT 1 1 1\nWIDTH " << c.size() << "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " << c.size()
      << "\nDATA ascii\n";
    f.precision(17);
    for (const auto& p : c)
      f << double(p.x) << ' ' << double(p.y) << ' ' << double(p.z) << '\n';
    std::printf("wrote %s/double_xyz_ascii.pcd\n", dir.c_str());
  }
  {
    // a binary file cut in the middle of its data
    const std::string full = dir + "/sphere_300_binary.pcd";
    std::ifstream in(full, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::ofstream(dir + "/truncated_binary.pcd", std::ios::binary) << bytes.substr(0, bytes.size() / 2);
    std::printf("wrote %s/truncated_binary.pcd\n", dir.c_str());
  }
  return 0;
}
