/*
 * Tests of tools/tool_common.h: robust loading, atomic saving, field helpers, option parsing.
 * Every file used here is generated in a fresh temporary directory.
 */
#include "../tools/tool_common.h"
#include "support/scratch_directory.h"

#include <gtest/gtest.h>

#include <pcl/io/pcd_io.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace fs = std::filesystem;
using namespace pcl_pbmh::tools;

namespace {

using pcl_pbmh::test::ScratchDirectory;

pcl::PointCloud<pcl::PointXYZ>
smallCloud(std::size_t n)
{
  pcl::PointCloud<pcl::PointXYZ> c;
  for (std::size_t i = 0; i < n; ++i)
    c.push_back(pcl::PointXYZ(static_cast<float>(i), 0.5f * static_cast<float>(i), -1.0f));
  return c;
}

void
writeBytes(const std::string& path, const std::string& bytes)
{
  std::ofstream os(path, std::ios::binary);
  os << bytes;
}

std::string
readBytes(const std::string& path)
{
  std::ifstream is(path, std::ios::binary);
  std::stringstream ss;
  ss << is.rdbuf();
  return ss.str();
}

} // namespace

TEST(ToolCommonLoad, RoundTripAllFormats)
{
  const ScratchDirectory dir("tool_common");
  const auto cloud = smallCloud(50);
  pcl::io::savePCDFileASCII(dir.file("a.pcd"), cloud);
  pcl::io::savePCDFileBinary(dir.file("b.pcd"), cloud);
  pcl::io::savePCDFileBinaryCompressed(dir.file("c.pcd"), cloud);
  for (const char* name : {"a.pcd", "b.pcd", "c.pcd"}) {
    pcl::PCLPointCloud2 c2;
    std::string error;
    ASSERT_TRUE(loadCloud(dir.file(name), c2, error)) << name << ": " << error;
    pcl::PointCloud<pcl::PointXYZ> back;
    ASSERT_TRUE(toPointXYZ(c2, back, error)) << error;
    ASSERT_EQ(back.size(), cloud.size());
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      EXPECT_EQ(back[i].x, cloud[i].x);
      EXPECT_EQ(back[i].y, cloud[i].y);
      EXPECT_EQ(back[i].z, cloud[i].z);
    }
  }
}

TEST(ToolCommonLoad, MissingFileAndDirectory)
{
  const ScratchDirectory dir("tool_common");
  pcl::PCLPointCloud2 c2;
  std::string error;
  EXPECT_FALSE(loadCloud(dir.file("nope.pcd"), c2, error));
  EXPECT_NE(error.find("no such file"), std::string::npos) << error;
  EXPECT_FALSE(loadCloud(dir.path(), c2, error));
  EXPECT_NE(error.find("directory"), std::string::npos) << error;
  EXPECT_EQ(error.find('\n'), std::string::npos);
}

TEST(ToolCommonLoad, EmptyAndGarbageFiles)
{
  const ScratchDirectory dir("tool_common");
  writeBytes(dir.file("empty.pcd"), "");
  std::mt19937_64 rng(7);
  std::string garbage;
  for (int i = 0; i < 4096; ++i)
    garbage.push_back(static_cast<char>(rng() & 0xff));
  writeBytes(dir.file("garbage.pcd"), garbage);
  writeBytes(dir.file("text.pcd"), "hello world\nthis is not a point cloud\n");
  for (const char* name : {"empty.pcd", "garbage.pcd", "text.pcd"}) {
    pcl::PCLPointCloud2 c2;
    std::string error;
    EXPECT_FALSE(loadCloud(dir.file(name), c2, error)) << name;
    EXPECT_FALSE(error.empty());
    EXPECT_EQ(error.find('\n'), std::string::npos) << error;
  }
}

TEST(ToolCommonLoad, TruncatedFilesEveryLength)
{
  // Cut each format at many lengths (inside the header, inside the data): never a crash, never a
  // success with fewer points than the header promised.
  const ScratchDirectory dir("tool_common");
  const auto cloud = smallCloud(200);
  pcl::io::savePCDFileASCII(dir.file("a.pcd"), cloud);
  pcl::io::savePCDFileBinary(dir.file("b.pcd"), cloud);
  pcl::io::savePCDFileBinaryCompressed(dir.file("c.pcd"), cloud);
  for (const char* name : {"a.pcd", "b.pcd", "c.pcd"}) {
    const std::string full = readBytes(dir.file(name));
    ASSERT_GT(full.size(), 100u);
    int failures = 0, tried = 0;
    for (std::size_t len = 0; len < full.size(); len += std::max<std::size_t>(1, full.size() / 97)) {
      const std::string cut = dir.file("cut.pcd");
      writeBytes(cut, full.substr(0, len));
      pcl::PCLPointCloud2 c2;
      std::string error;
      ++tried;
      const bool ok = loadCloud(cut, c2, error);
      if (!ok) {
        ++failures;
        EXPECT_FALSE(error.empty());
        EXPECT_EQ(error.find('\n'), std::string::npos);
      }
      else {
        // ASCII cut exactly after a complete line of the last point could still be complete;
        // a success must in any case deliver the full, consistent cloud.
        EXPECT_EQ(pointCount(c2), 200u) << name << " cut at " << len;
        EXPECT_EQ(c2.data.size(), 200u * c2.point_step);
      }
    }
    EXPECT_EQ(failures, tried) << name << ": a truncated file loaded";
  }
}

TEST(ToolCommonLoad, BinaryCorruptCompressedSizes)
{
  const ScratchDirectory dir("tool_common");
  pcl::io::savePCDFileBinaryCompressed(dir.file("c.pcd"), smallCloud(100));
  std::string bytes = readBytes(dir.file("c.pcd"));
  const std::size_t data = bytes.find("DATA binary_compressed\n");
  ASSERT_NE(data, std::string::npos);
  const std::size_t idx = data + std::string("DATA binary_compressed\n").size();
  // Claim a huge uncompressed size: must be refused, not allocated.
  std::string bad = bytes;
  bad[idx + 4] = '\xff';
  bad[idx + 5] = '\xff';
  bad[idx + 6] = '\xff';
  bad[idx + 7] = '\x7f';
  writeBytes(dir.file("bad.pcd"), bad);
  pcl::PCLPointCloud2 c2;
  std::string error;
  EXPECT_FALSE(loadCloud(dir.file("bad.pcd"), c2, error));
  // Claim a compressed block larger than the file.
  bad = bytes;
  bad[idx + 3] = '\x7f';
  writeBytes(dir.file("bad2.pcd"), bad);
  EXPECT_FALSE(loadCloud(dir.file("bad2.pcd"), c2, error));
  EXPECT_NE(error.find("truncated"), std::string::npos) << error;
  // Scramble the compressed payload.
  bad = bytes;
  for (std::size_t i = idx + 8; i < bad.size(); ++i)
    bad[i] = static_cast<char>(0xA5 ^ static_cast<unsigned char>(bad[i]));
  writeBytes(dir.file("bad3.pcd"), bad);
  EXPECT_FALSE(loadCloud(dir.file("bad3.pcd"), c2, error));
}

TEST(ToolCommonLoad, HugePointCountInHeader)
{
  const ScratchDirectory dir("tool_common");
  writeBytes(dir.file("h.pcd"),
             "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
             "WIDTH 4000000000\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 4000000000\nDATA binary\n"
             "0123456789ab");
  writeBytes(dir.file("ha.pcd"),
             "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
             "WIDTH 4000000000\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 4000000000\nDATA ascii\n"
             "1 2 3\n");
  pcl::PCLPointCloud2 c2;
  std::string error;
  // Refused from the header text, before PCL's reader allocates the claimed 48 GB (which ASan
  // aborts on and a machine with more memory would zero-fill).
  EXPECT_FALSE(loadCloud(dir.file("h.pcd"), c2, error));
  EXPECT_NE(error.find("more than its"), std::string::npos) << error;
  EXPECT_FALSE(loadCloud(dir.file("ha.pcd"), c2, error));
  EXPECT_NE(error.find("more than its"), std::string::npos) << error;
  writeBytes(dir.file("hc.pcd"),
             "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
             "WIDTH 4000000000\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 4000000000\nDATA binary_compressed\n"
             "0123456789ab");
  EXPECT_FALSE(loadCloud(dir.file("hc.pcd"), c2, error));
  EXPECT_NE(error.find("more than its"), std::string::npos) << error;
  // without POINTS, WIDTH x HEIGHT counts
  writeBytes(dir.file("hw.pcd"),
             "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
             "WIDTH 100000\nHEIGHT 100000\nVIEWPOINT 0 0 0 1 0 0 0\nDATA binary\n0123456789ab");
  EXPECT_FALSE(loadCloud(dir.file("hw.pcd"), c2, error));
}

TEST(ToolCommonLoad, NoXyzAndEmptyCloud)
{
  const ScratchDirectory dir("tool_common");
  pcl::PointCloud<pcl::Normal> normals;
  normals.push_back(pcl::Normal(0, 0, 1));
  pcl::io::savePCDFileBinary(dir.file("n.pcd"), normals);
  pcl::PCLPointCloud2 c2;
  std::string error;
  EXPECT_FALSE(loadCloud(dir.file("n.pcd"), c2, error));
  EXPECT_NE(error.find("x, y, z"), std::string::npos) << error;

  writeBytes(dir.file("e.pcd"),
             "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
             "WIDTH 0\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 0\nDATA ascii\n");
  EXPECT_FALSE(loadCloud(dir.file("e.pcd"), c2, error));
  EXPECT_NE(error.find("empty"), std::string::npos) << error;
}

TEST(ToolCommonLoad, AsciiWithTooFewLines)
{
  const ScratchDirectory dir("tool_common");
  writeBytes(dir.file("s.pcd"),
             "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
             "WIDTH 5\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 5\nDATA ascii\n"
             "1 2 3\n4 5 6\n");
  pcl::PCLPointCloud2 c2;
  std::string error;
  EXPECT_FALSE(loadCloud(dir.file("s.pcd"), c2, error));
}

TEST(ToolCommonLoad, AsciiValuesAreCheckedAgainstTheirTypes)
{
  // PCL's reader takes "abc" for 0, "1.5.6" for 1.5, wraps 399 in a U1 field to 143 and ignores
  // lines beyond POINTS: each is refused here, with the line and value named.
  const ScratchDirectory dir("tool_common");
  const std::string header = "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z label\nSIZE 4 4 4 1\nTYPE F F F U\n"
                             "COUNT 1 1 1 1\nWIDTH 2\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\nDATA ascii\n";
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"1 abc 3 4\n4 5 6 7\n", "line 1, value 2 'abc'"},
      {"1 2 3 4\n4 5 1.5.6 7\n", "line 2, value 3 '1.5.6'"},
      {"1 2 3 399\n4 5 6 7\n", "value 4 '399' is not a U1"},
      {"1 2 3 -1\n4 5 6 7\n", "value 4 '-1'"},
      {"1 2 3 2.5\n4 5 6 7\n", "value 4 '2.5'"},
      {"1 2 3 4\n4 5 6 7\n8 9 10 11\n", "more data lines"},
  };
  for (const auto& [data, reason] : bad) {
    writeBytes(dir.file("bad.pcd"), header + data);
    pcl::PCLPointCloud2 c2;
    std::string error;
    EXPECT_FALSE(loadCloud(dir.file("bad.pcd"), c2, error)) << data;
    EXPECT_NE(error.find(reason), std::string::npos) << error;
    EXPECT_EQ(error.find('\n'), std::string::npos);
  }
  // What is valid stays valid: nan and inf floats, signs, exponents, 255 in U1, blank lines.
  writeBytes(dir.file("good.pcd"), header + "nan -inf 1e-3 255\n\n+4 -5.5e2 6 0\n");
  pcl::PCLPointCloud2 c2;
  std::string error;
  ASSERT_TRUE(loadCloud(dir.file("good.pcd"), c2, error)) << error;
  std::vector<double> label, y;
  ASSERT_TRUE(getFieldAsDouble(c2, "label", label, error)) << error;
  ASSERT_TRUE(getFieldAsDouble(c2, "y", y, error)) << error;
  EXPECT_EQ(label, (std::vector<double>{255, 0}));
  EXPECT_EQ(y[1], -550.0);
  // A DATA line that names no format (PCL reads it as ascii) is refused.
  std::string unknown = header + "1 2 3 4\n4 5 6 7\n";
  unknown.replace(unknown.find("DATA ascii"), 10, "DATA foo");
  writeBytes(dir.file("foo.pcd"), unknown);
  EXPECT_FALSE(loadCloud(dir.file("foo.pcd"), c2, error));
  EXPECT_NE(error.find("DATA 'foo'"), std::string::npos) << error;
}

TEST(ToolCommonSave, ViewpointIsKeptFromInputToOutput)
{
  const ScratchDirectory dir("tool_common");
  pcl::PointCloud<pcl::PointXYZ> cloud = smallCloud(20);
  cloud.sensor_origin_ = Eigen::Vector4f(1.0f, -2.0f, 3.5f, 0.0f);
  cloud.sensor_orientation_ = Eigen::Quaternionf(0.5f, 0.5f, -0.5f, 0.5f);
  pcl::io::savePCDFileBinary(dir.file("in.pcd"), cloud);
  pcl::PCLPointCloud2 c2;
  SensorPose pose;
  std::string error;
  ASSERT_TRUE(loadCloud(dir.file("in.pcd"), c2, error, &pose)) << error;
  EXPECT_EQ(pose.origin, cloud.sensor_origin_);
  EXPECT_EQ(pose.orientation.coeffs(), cloud.sensor_orientation_.coeffs());
  for (const bool ascii : {false, true}) {
    ASSERT_TRUE(saveCloudAtomic(dir.file("out.pcd"), c2, ascii, dir.file("in.pcd"), error, pose)) << error;
    pcl::PointCloud<pcl::PointXYZ> back;
    ASSERT_EQ(pcl::io::loadPCDFile(dir.file("out.pcd"), back), 0);
    EXPECT_TRUE(back.sensor_origin_.isApprox(cloud.sensor_origin_, 1e-6f)) << back.sensor_origin_.transpose();
    EXPECT_TRUE(back.sensor_orientation_.coeffs().isApprox(cloud.sensor_orientation_.coeffs(), 1e-6f));
  }
}

TEST(ToolCommonSave, LinksAreFollowedAndFifosWrittenThrough)
{
  const ScratchDirectory dir("tool_common");
  const auto c2 = toCloud2(smallCloud(10));
  std::string error;
  // A symbolic link stays a link; the file it names is replaced, or created when it is missing.
  writeBytes(dir.file("target.txt"), "old");
  fs::create_symlink("target.txt", dir.file("link.txt"));
  ASSERT_TRUE(writeFileAtomic(dir.file("link.txt"), [](std::ostream& os) { return bool(os << "new"); }, "", error))
      << error;
  EXPECT_TRUE(fs::is_symlink(dir.file("link.txt")));
  EXPECT_EQ(readBytes(dir.file("target.txt")), "new");
  fs::create_symlink("missing.pcd", dir.file("dangling.pcd"));
  ASSERT_TRUE(saveCloudAtomic(dir.file("dangling.pcd"), c2, false, "", error)) << error;
  EXPECT_TRUE(fs::is_symlink(dir.file("dangling.pcd")));
  EXPECT_TRUE(fs::is_regular_file(dir.file("missing.pcd")));
  // A FIFO is written through, not replaced by a regular file; without a reader it is an error
  // at once, not a wait.
  ASSERT_EQ(::mkfifo(dir.file("fifo").c_str(), 0600), 0);
  EXPECT_FALSE(writeFileAtomic(dir.file("fifo"), [](std::ostream& os) { return bool(os << "x"); }, "", error));
  EXPECT_NE(error.find("no process reads"), std::string::npos) << error;
  std::string received;
  std::thread reader([&] {
    std::ifstream in(dir.file("fifo"), std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    received = ss.str();
  });
  bool written = false;
  for (int attempt = 0; attempt < 200 && !written; ++attempt) { // until the reader has opened it
    written = writeFileAtomic(dir.file("fifo"), [](std::ostream& os) { return bool(os << "through the fifo"); }, "",
                              error);
    if (!written)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  reader.join();
  EXPECT_TRUE(written) << error;
  EXPECT_EQ(received, "through the fifo");
  EXPECT_TRUE(fs::is_fifo(dir.file("fifo")));
  // No temporary file is left beside the outputs.
  EXPECT_EQ(dir.entries(), (std::vector<std::string>{"dangling.pcd", "fifo", "link.txt", "missing.pcd", "target.txt"}));
}

TEST(ToolCommonSave, AtomicSaveAndRoundTrip)
{
  const ScratchDirectory dir("tool_common");
  const auto c2 = toCloud2(smallCloud(30));
  std::string error;
  ASSERT_TRUE(saveCloudAtomic(dir.file("out.pcd"), c2, false, "", error)) << error;
  ASSERT_TRUE(saveCloudAtomic(dir.file("out_ascii.pcd"), c2, true, "", error)) << error;
  EXPECT_NE(readBytes(dir.file("out.pcd")).find("DATA binary_compressed"), std::string::npos);
  EXPECT_NE(readBytes(dir.file("out_ascii.pcd")).find("DATA ascii"), std::string::npos);
  for (const char* name : {"out.pcd", "out_ascii.pcd"}) {
    pcl::PCLPointCloud2 back;
    ASSERT_TRUE(loadCloud(dir.file(name), back, error)) << error;
    Eigen::Matrix3Xd a, b;
    ASSERT_TRUE(toMatrix3Xd(back, a, error));
    ASSERT_TRUE(toMatrix3Xd(c2, b, error));
    EXPECT_EQ(a, b) << name;
  }
  // No temporary left behind.
  EXPECT_EQ(dir.entries(), (std::vector<std::string>{"out.pcd", "out_ascii.pcd"}));
  // Overwriting an existing output works and replaces it.
  const auto bigger = toCloud2(smallCloud(60));
  ASSERT_TRUE(saveCloudAtomic(dir.file("out.pcd"), bigger, false, "", error)) << error;
  pcl::PCLPointCloud2 back;
  ASSERT_TRUE(loadCloud(dir.file("out.pcd"), back, error));
  EXPECT_EQ(pointCount(back), 60u);
}

TEST(ToolCommonSave, AsciiKeepsDoublePrecision)
{
  const ScratchDirectory dir("tool_common");
  auto c2 = toCloud2(smallCloud(3));
  Eigen::MatrixXd v(3, 1);
  v << 0.1, 1.0 / 3.0, 2.718281828459045;
  std::string error;
  ASSERT_TRUE(appendFields(c2, {"area"}, v, pcl::PCLPointField::FLOAT64, error)) << error;
  ASSERT_TRUE(saveCloudAtomic(dir.file("d.pcd"), c2, true, "", error)) << error;
  pcl::PCLPointCloud2 back;
  ASSERT_TRUE(loadCloud(dir.file("d.pcd"), back, error)) << error;
  std::vector<double> area;
  ASSERT_TRUE(getFieldAsDouble(back, "area", area, error));
  for (int i = 0; i < 3; ++i)
    EXPECT_EQ(area[i], v(i, 0));
}

TEST(ToolCommonSave, RefusesSameFileAsInput)
{
  const ScratchDirectory dir("tool_common");
  const auto c2 = toCloud2(smallCloud(10));
  std::string error;
  ASSERT_TRUE(saveCloudAtomic(dir.file("in.pcd"), c2, false, "", error));
  const std::string before = readBytes(dir.file("in.pcd"));
  const auto other = toCloud2(smallCloud(20));
  EXPECT_FALSE(saveCloudAtomic(dir.file("in.pcd"), other, false, dir.file("in.pcd"), error));
  EXPECT_NE(error.find("same file"), std::string::npos) << error;
  // Spelled differently (./, ..), and through a hard link and a symlink.
  const std::string odd = dir.path() + "/./sub/../in.pcd";
  fs::create_directory(dir.file("sub"));
  EXPECT_FALSE(saveCloudAtomic(odd, other, false, dir.file("in.pcd"), error));
  fs::create_hard_link(dir.file("in.pcd"), dir.file("hard.pcd"));
  EXPECT_FALSE(saveCloudAtomic(dir.file("hard.pcd"), other, false, dir.file("in.pcd"), error));
  fs::create_symlink(dir.file("in.pcd"), dir.file("soft.pcd"));
  EXPECT_FALSE(saveCloudAtomic(dir.file("soft.pcd"), other, false, dir.file("in.pcd"), error));
  EXPECT_FALSE(writeFileAtomic(dir.file("in.pcd"), [](std::ostream& os) { return bool(os << "x"); },
                               dir.file("in.pcd"), error));
  EXPECT_EQ(readBytes(dir.file("in.pcd")), before);
}

TEST(ToolCommonSave, UnwritableDestinations)
{
  const ScratchDirectory dir("tool_common");
  const auto c2 = toCloud2(smallCloud(10));
  std::string error;
  EXPECT_FALSE(saveCloudAtomic(dir.file("missing_dir/out.pcd"), c2, false, "", error));
  EXPECT_NE(error.find("does not exist"), std::string::npos) << error;
  writeBytes(dir.file("plain"), "x");
  EXPECT_FALSE(saveCloudAtomic(dir.file("plain/out.pcd"), c2, false, "", error));
  EXPECT_NE(error.find("not a directory"), std::string::npos) << error;
  fs::create_directory(dir.file("adir.pcd"));
  EXPECT_FALSE(saveCloudAtomic(dir.file("adir.pcd"), c2, false, "", error));
  EXPECT_EQ(error.find('\n'), std::string::npos);

  // A read-only directory (only meaningful when not running as root, who may write anyway).
  fs::create_directory(dir.file("ro"));
  fs::permissions(dir.file("ro"), fs::perms::owner_read | fs::perms::owner_exec);
  const bool ro_ok = saveCloudAtomic(dir.file("ro/out.pcd"), c2, false, "", error);
  if (::geteuid() != 0) {
    EXPECT_FALSE(ro_ok);
    EXPECT_NE(error.find("cannot write"), std::string::npos) << error;
  }
  fs::permissions(dir.file("ro"), fs::perms::owner_all);
  EXPECT_EQ(dir.entries(), (std::vector<std::string>{"adir.pcd", "plain", "ro"}));
}

TEST(ToolCommonSave, FailureLeavesExistingOutputIntact)
{
  const ScratchDirectory dir("tool_common");
  std::string error;
  ASSERT_TRUE(writeFileAtomic(dir.file("values.txt"), [](std::ostream& os) { return bool(os << "old\n"); }, "",
                              error));
  // The writer fails halfway: the old content stays, no temporary remains.
  EXPECT_FALSE(writeFileAtomic(dir.file("values.txt"),
                               [](std::ostream& os) {
                                 os << "partial new content";
                                 return false;
                               },
                               "", error));
  EXPECT_EQ(readBytes(dir.file("values.txt")), "old\n");
  // A writer that throws is a failure too.
  EXPECT_FALSE(writeFileAtomic(dir.file("values.txt"),
                               [](std::ostream& os) -> bool {
                                 os << "partial";
                                 throw std::runtime_error("boom");
                               },
                               "", error));
  EXPECT_EQ(readBytes(dir.file("values.txt")), "old\n");
  EXPECT_NE(error.find("boom"), std::string::npos);

  // An inconsistent cloud is refused before anything is written over an existing PCD.
  auto c2 = toCloud2(smallCloud(10));
  ASSERT_TRUE(saveCloudAtomic(dir.file("out.pcd"), c2, false, "", error));
  const std::string before = readBytes(dir.file("out.pcd"));
  c2.data.resize(c2.data.size() - 3);
  EXPECT_FALSE(saveCloudAtomic(dir.file("out.pcd"), c2, false, "", error));
  EXPECT_EQ(readBytes(dir.file("out.pcd")), before);
  EXPECT_EQ(dir.entries(), (std::vector<std::string>{"out.pcd", "values.txt"}));
}

TEST(ToolCommonFields, AppendKeepsInputFieldsAndReplaces)
{
  pcl::PointCloud<pcl::PointNormal> pn;
  for (int i = 0; i < 5; ++i) {
    pcl::PointNormal p;
    p.x = static_cast<float>(i);
    p.y = 1;
    p.z = 2;
    p.normal_x = 0;
    p.normal_y = 0;
    p.normal_z = 1;
    p.curvature = 0.25f;
    pn.push_back(p);
  }
  auto c2 = toCloud2(pn);
  Eigen::MatrixXd v(5, 2);
  for (int i = 0; i < 5; ++i)
    v.row(i) << i * 0.5, -i;
  std::string error;
  ASSERT_TRUE(appendFields(c2, {"h0", "h1"}, v, pcl::PCLPointField::FLOAT32, error)) << error;
  // Input fields first, in order, then the new ones.
  std::vector<std::string> order;
  for (const auto& f : c2.fields)
    order.push_back(f.name);
  EXPECT_EQ(order, (std::vector<std::string>{"x", "y", "z", "normal_x", "normal_y", "normal_z", "curvature", "h0",
                                             "h1"}));
  EXPECT_TRUE(hasNormals(c2));
  EXPECT_TRUE(hasField(c2, "curvature"));
  std::vector<double> h1;
  ASSERT_TRUE(getFieldAsDouble(c2, "h1", h1, error));
  EXPECT_EQ(h1[3], -3.0);
  pcl::PointCloud<pcl::PointNormal> back;
  ASSERT_TRUE(toPointNormal(c2, back, error)) << error;
  for (int i = 0; i < 5; ++i) {
    EXPECT_EQ(back[i].x, pn[i].x);
    EXPECT_EQ(back[i].normal_z, 1.0f);
    EXPECT_EQ(back[i].curvature, 0.25f);
  }
  // Replace h0 with a double field: one h0 only, new values, other fields intact.
  Eigen::MatrixXd w = Eigen::MatrixXd::Constant(5, 1, 1.0 / 3.0);
  ASSERT_TRUE(appendFields(c2, {"h0"}, w, pcl::PCLPointField::FLOAT64, error)) << error;
  int count = 0;
  for (const auto& f : c2.fields)
    count += f.name == "h0";
  EXPECT_EQ(count, 1);
  std::vector<double> h0;
  ASSERT_TRUE(getFieldAsDouble(c2, "h0", h0, error));
  EXPECT_EQ(h0[2], 1.0 / 3.0);
  ASSERT_TRUE(getFieldAsDouble(c2, "h1", h1, error));
  EXPECT_EQ(h1[4], -4.0);
  ASSERT_TRUE(toPointNormal(c2, back, error));
  EXPECT_EQ(back[4].x, 4.0f);
  // Wrong shape is refused, cloud unchanged.
  const auto fields_before = c2.fields.size();
  EXPECT_FALSE(appendFields(c2, {"a"}, Eigen::MatrixXd::Zero(4, 1), pcl::PCLPointField::FLOAT32, error));
  EXPECT_FALSE(appendFields(c2, {"a", "a"}, Eigen::MatrixXd::Zero(5, 2), pcl::PCLPointField::FLOAT32, error));
  EXPECT_EQ(c2.fields.size(), fields_before);
  EXPECT_FALSE(toPointNormal(toCloud2(smallCloud(3)), back, error));
  // A caller's x, y, z matrix of another size is refused, not read out of bounds.
  EXPECT_FALSE(toPointNormal(c2, Eigen::Matrix3Xd::Zero(3, 2), back, error));
  EXPECT_NE(error.find("2 columns for 5 points"), std::string::npos) << error;
}

TEST(ToolCommonFields, IntegerFieldsAppended)
{
  // Status codes and counts (pcl_pbmh_voronoi_area): INT32 fields after the input's fields,
  // values exact; every integer type stores its range; a value that does not fit is refused.
  auto c2 = toCloud2(smallCloud(4));
  Eigen::MatrixXd v(4, 2);
  v << 0, 1, 5, 2, -3, 1, 2147483647, -2147483648.0;
  std::string error;
  ASSERT_TRUE(appendFields(c2, {"status", "multiplicity"}, v, pcl::PCLPointField::INT32, error)) << error;
  ASSERT_EQ(c2.fields.size(), 5u);
  EXPECT_EQ(c2.fields[3].name, "status");
  EXPECT_EQ(c2.fields[3].datatype, pcl::PCLPointField::INT32);
  EXPECT_EQ(c2.fields[4].offset, c2.fields[3].offset + 4);
  std::vector<double> back;
  ASSERT_TRUE(getFieldAsDouble(c2, "multiplicity", back, error)) << error;
  EXPECT_EQ(back, (std::vector<double>{1, 2, 1, -2147483648.0}));
  ASSERT_TRUE(getFieldAsDouble(c2, "status", back, error)) << error;
  EXPECT_EQ(back[3], 2147483647.0);
  for (const std::uint8_t t : {pcl::PCLPointField::INT8, pcl::PCLPointField::UINT8, pcl::PCLPointField::INT16,
                               pcl::PCLPointField::UINT16, pcl::PCLPointField::UINT32}) {
    auto c = toCloud2(smallCloud(2));
    ASSERT_TRUE(appendFields(c, {"k"}, Eigen::MatrixXd::Constant(2, 1, 7.0), t, error)) << int(t) << error;
    ASSERT_TRUE(getFieldAsDouble(c, "k", back, error));
    EXPECT_EQ(back[1], 7.0) << int(t);
  }
  const auto fields_before = c2.fields.size();
  const auto refuse = [&](double value, std::uint8_t type) {
    Eigen::MatrixXd w = Eigen::MatrixXd::Zero(4, 1);
    w(2, 0) = value;
    EXPECT_FALSE(appendFields(c2, {"bad"}, w, type, error)) << value;
    EXPECT_NE(error.find("does not fit"), std::string::npos) << error;
  };
  refuse(0.5, pcl::PCLPointField::INT32);
  refuse(std::numeric_limits<double>::quiet_NaN(), pcl::PCLPointField::INT32);
  refuse(2147483648.0, pcl::PCLPointField::INT32);
  refuse(-1.0, pcl::PCLPointField::UINT8);
  refuse(256.0, pcl::PCLPointField::UINT8);
  refuse(9223372036854775808.0, pcl::PCLPointField::INT64); // 2^63: int64's max rounds up to it in double
  refuse(18446744073709551616.0, pcl::PCLPointField::UINT64);
  refuse(2.0, pcl::PCLPointField::BOOL);
  EXPECT_FALSE(appendFields(c2, {"bad"}, Eigen::MatrixXd::Zero(4, 1), 99, error));
  EXPECT_EQ(c2.fields.size(), fields_before); // unchanged on failure
}

TEST(ToolCommonFields, SixtyFourBitAndBoolFieldsAreReadAndKept)
{
  // PCL 1.13 defines I 8, U 8 and B 1 (a scan's timestamps, flags). They load, read as double,
  // and survive the tools' appending of fields byte for byte; before, the field code gave them
  // size 0. A TYPE/SIZE pair PCD does not define is refused by name.
  const ScratchDirectory dir("tool_common");
  const std::string path = dir.file("stamps.pcd");
  std::ofstream(path) << "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z t flag n\nSIZE 4 4 4 8 1 8\nTYPE F F F U B I\n"
                         "COUNT 1 1 1 1 1 1\nWIDTH 3\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 3\nDATA ascii\n"
                         "0 0 0 1734660000123 1 -5000000000\n1 0 0 1734660000124 0 7\n0 1 0 1734660000125 1 0\n";
  pcl::PCLPointCloud2 c2;
  std::string error;
  ASSERT_TRUE(loadCloud(path, c2, error)) << error;
  std::vector<double> t, flag, n;
  ASSERT_TRUE(getFieldAsDouble(c2, "t", t, error)) << error;
  ASSERT_TRUE(getFieldAsDouble(c2, "flag", flag, error)) << error;
  ASSERT_TRUE(getFieldAsDouble(c2, "n", n, error)) << error;
  EXPECT_EQ(t, (std::vector<double>{1734660000123.0, 1734660000124.0, 1734660000125.0}));
  EXPECT_EQ(flag, (std::vector<double>{1, 0, 1}));
  EXPECT_EQ(n, (std::vector<double>{-5e9, 7, 0}));
  const std::vector<std::uint8_t> bytes_before = c2.data;
  const std::uint32_t step_before = c2.point_step;
  ASSERT_TRUE(appendFields(c2, {"h0"}, Eigen::MatrixXd::Constant(3, 1, 0.5), pcl::PCLPointField::FLOAT32, error))
      << error;
  ASSERT_EQ(c2.point_step, step_before + 4);
  for (std::size_t i = 0; i < 3; ++i) // the input's 29 bytes of each point, unchanged
    for (std::uint32_t b = 0; b < step_before; ++b)
      EXPECT_EQ(c2.data[i * c2.point_step + b], bytes_before[i * step_before + b]) << i << " " << b;
  ASSERT_TRUE(saveCloudAtomic(dir.file("out.pcd"), c2, false, {path}, error)) << error;
  pcl::PCLPointCloud2 back;
  ASSERT_TRUE(loadCloud(dir.file("out.pcd"), back, error)) << error;
  EXPECT_EQ(back.data, c2.data);
  ASSERT_TRUE(getFieldAsDouble(back, "t", t, error)) << error;
  EXPECT_EQ(t[2], 1734660000125.0);

  // Beyond 2^53 PCL's ASCII reader (atof) rounds and wraps; loadCloud parses those tokens itself.
  std::ofstream(dir.file("big.pcd")) << "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z t n\nSIZE 4 4 4 8 8\nTYPE F F F U I\n"
                                        "COUNT 1 1 1 1 1\nWIDTH 3\nHEIGHT 1\nPOINTS 3\nDATA ascii\n"
                                        "0 0 0 9007199254740993 9223372036854775807\n"
                                        "1 0 0 18446744073709551615 -9223372036854775808\n"
                                        "0 1 0 1734660000123456789 -9007199254740993\n";
  ASSERT_TRUE(loadCloud(dir.file("big.pcd"), back, error)) << error;
  const auto value = [&](const char* name, std::size_t point) {
    std::uint64_t bits = 0;
    std::memcpy(&bits, &back.data[point * back.point_step + back.fields[fieldIndex(back, name)].offset], 8);
    return bits;
  };
  EXPECT_EQ(value("t", 0), 9007199254740993ULL);
  EXPECT_EQ(value("t", 1), 18446744073709551615ULL);
  EXPECT_EQ(value("t", 2), 1734660000123456789ULL);
  EXPECT_EQ(static_cast<std::int64_t>(value("n", 0)), std::numeric_limits<std::int64_t>::max());
  EXPECT_EQ(static_cast<std::int64_t>(value("n", 1)), std::numeric_limits<std::int64_t>::min());
  EXPECT_EQ(static_cast<std::int64_t>(value("n", 2)), -9007199254740993LL);

  std::ofstream(dir.file("type_d.pcd")) << "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE D F F\n"
                                           "COUNT 1 1 1\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n1 2 3\n";
  EXPECT_FALSE(loadCloud(dir.file("type_d.pcd"), back, error));
  EXPECT_NE(error.find("field x has a TYPE and SIZE PCD does not define"), std::string::npos) << error;
}

TEST(ToolCommonSave, OutputChecksBeforeWorkMatchTheWriter)
{
  // checkOutputPath (called before any work) refuses what saveCloudAtomic would refuse, with the
  // same message.
  const ScratchDirectory dir("tool_common");
  const auto c2 = toCloud2(smallCloud(3));
  writeBytes(dir.file("in.pcd"), "x");
  writeBytes(dir.file("plain"), "x");
  fs::create_directory(dir.file("adir.pcd"));
  const std::vector<std::string> outputs = {dir.file("in.pcd"), dir.file("missing/o.pcd"), dir.file("plain/o.pcd"),
                                            dir.file("adir.pcd"), std::string()};
  for (const std::string& out : outputs) {
    std::string before, during;
    EXPECT_FALSE(checkOutputPath(out, {dir.file("in.pcd")}, before)) << out;
    EXPECT_FALSE(saveCloudAtomic(out, c2, false, dir.file("in.pcd"), during)) << out;
    EXPECT_EQ(before, during) << out;
  }
  std::string error;
  EXPECT_TRUE(checkOutputPath(dir.file("new.pcd"), {dir.file("in.pcd")}, error)) << error;
}

TEST(ToolCommonFields, DoubleXyzConverted)
{
  // fromPCLPointCloud2 would leave double x, y, z unset; ours converts any type.
  pcl::PCLPointCloud2 c2;
  c2.width = 2;
  c2.height = 1;
  Eigen::MatrixXd v(2, 3);
  v << 1.5, 2.5, 3.5, -1, -2, -3;
  std::string error;
  ASSERT_TRUE(appendFields(c2, {"x", "y", "z"}, v, pcl::PCLPointField::FLOAT64, error)) << error;
  Eigen::Matrix3Xd m;
  ASSERT_TRUE(toMatrix3Xd(c2, m, error)) << error;
  EXPECT_EQ(m(2, 0), 3.5);
  EXPECT_EQ(m(0, 1), -1.0);
  pcl::PointCloud<pcl::PointXYZ> xyz;
  ASSERT_TRUE(toPointXYZ(c2, xyz, error));
  EXPECT_EQ(xyz[1].y, -2.0f);
}

TEST(ToolCommonFields, FloatOriginBringsFarCloudsNearZeroAndLeavesCentredOnesAlone)
{
  const double nan = std::numeric_limits<double>::quiet_NaN();
  Eigen::Matrix3Xd box(3, 3); // a box of sides 3, 1, 0.5 around the origin, and a NaN point
  box << -1.0, 2.0, nan, -0.5, 0.5, 0.0, 0.2, -0.3, 1.0;
  EXPECT_EQ(floatOrigin(box), Eigen::Vector3d::Zero()) << "a box around the origin is left where it is";
  Eigen::Matrix3Xd shifted = box;
  shifted.row(0).array() += 6.0; // centre 6.5 <= 2 g = 8: still 0, results unchanged to the bit
  EXPECT_EQ(floatOrigin(shifted), Eigen::Vector3d::Zero());
  Eigen::Matrix3Xd unit_box(3, 2); // [0, 1]^3, touching the origin: 0 (rounding 0.5 up moved it)
  unit_box << 0.0, 1.0, 0.0, 1.0, 0.0, 1.0;
  EXPECT_EQ(floatOrigin(unit_box), Eigen::Vector3d::Zero());

  const Eigen::Vector3d offsets[] = {{6.5e5, -4.2e6, 312.25}, {-1.0e9, 3.0e7, -1e8}};
  for (const Eigen::Vector3d& offset : offsets) {
    Eigen::Matrix3Xd far = box;
    far.colwise() += offset;
    const Eigen::Vector3d origin = floatOrigin(far);
    for (Eigen::Index i = 0; i < 2; ++i) // every finite point within g = 4 of the origin, per axis
      for (int a = 0; a < 3; ++a) {
        EXPECT_LE(std::abs(far(a, i) - origin(a)), 4.0) << offset.transpose();
        // never farther than the point itself: float's quantum cannot grow
        EXPECT_LE(std::abs(far(a, i) - origin(a)), std::abs(far(a, i))) << offset.transpose();
      }
    for (int a = 0; a < 3; ++a) // a multiple of g = 4: the subtraction is exact
      EXPECT_EQ(std::fmod(origin(a), 4.0), 0.0) << offset.transpose();
  }
  // A float file far away shifts exactly: its float values minus the origin are floats again.
  Eigen::Matrix3Xd float_far(3, 2);
  float_far << 6.5e5 + 0.0625, 6.5e5 + 2.5, -3e6 + 0.25, -3e6 - 1.0, 17.125, 18.0;
  const Eigen::Vector3d float_origin = floatOrigin(float_far);
  EXPECT_EQ(float_origin, Eigen::Vector3d(6.5e5, -3e6, 16.0)); // g = 4 (E = 2.44); z's centre 17.6 > 2 g too
  for (Eigen::Index i = 0; i < 2; ++i)
    for (int a = 0; a < 3; ++a) {
      const double shifted_value = float_far(a, i) - float_origin(a);
      EXPECT_EQ(static_cast<double>(static_cast<float>(shifted_value)), shifted_value);
    }
  EXPECT_EQ(floatOrigin(Eigen::Matrix3Xd::Constant(3, 4, nan)), Eigen::Vector3d::Zero());
  EXPECT_EQ(floatOrigin(Eigen::Matrix3Xd::Constant(3, 4, 7e6)), Eigen::Vector3d::Zero()) << "one position";
  EXPECT_EQ(floatOrigin(Eigen::Matrix3Xd()), Eigen::Vector3d::Zero());

  // toPointXYZ subtracts it in double: the float values are those of the cloud near the origin.
  pcl::PCLPointCloud2 c2;
  c2.width = 2;
  c2.height = 1;
  Eigen::MatrixXd v(2, 3);
  v << 1e7 + 0.125, -2e7 + 0.375, 5.0, 1e7 - 0.25, -2e7, 6.0;
  std::string error;
  ASSERT_TRUE(appendFields(c2, {"x", "y", "z"}, v, pcl::PCLPointField::FLOAT64, error)) << error;
  const Eigen::Vector3d origin(1e7, -2e7, 4.0);
  pcl::PointCloud<pcl::PointXYZ> xyz;
  ASSERT_TRUE(toPointXYZ(c2, xyz, error, origin)) << error;
  EXPECT_EQ(xyz[0].x, 0.125f); // without the origin: 1e7 in float, the 0.125 lost
  EXPECT_EQ(xyz[0].y, 0.375f);
  EXPECT_EQ(xyz[1].x, -0.25f);
  EXPECT_EQ(xyz[1].z, 2.0f);
}

TEST(ToolCommonOptions, StrictParsing)
{
  const char* args[] = {"tool", "in.pcd", "-n", "12", "-t", "abc", "-s", "-3.5", "out.pcd", "-quiet", "-seed", "18446744073709551615"};
  int argc = static_cast<int>(sizeof(args) / sizeof(args[0]));
  char** argv = const_cast<char**>(args);
  std::string error;
  const std::vector<std::string> values = {"-n", "-t", "-s", "-seed"};
  EXPECT_TRUE(checkOptions(argc, argv, values, {}, error)) << error;
  EXPECT_EQ(positionalArguments(argc, argv, values), (std::vector<std::string>{"in.pcd", "out.pcd"}));
  std::int64_t n = 0;
  EXPECT_EQ(parseInt64(argc, argv, "-n", n, 1, 100, error), ParseResult::kOk);
  EXPECT_EQ(n, 12);
  EXPECT_EQ(parseInt64(argc, argv, "-n", n, 20, 100, error), ParseResult::kError);
  double d = 0;
  EXPECT_EQ(parseDouble(argc, argv, "-t", d, 0, 1, error), ParseResult::kError);
  EXPECT_EQ(parseDouble(argc, argv, "-s", d, -10, 10, error), ParseResult::kOk);
  EXPECT_EQ(d, -3.5);
  EXPECT_EQ(parseDouble(argc, argv, "-missing", d, 0, 1, error), ParseResult::kAbsent);
  std::uint64_t seed = 0;
  EXPECT_EQ(parseUInt64(argc, argv, "-seed", seed, error), ParseResult::kOk);
  EXPECT_EQ(seed, 18446744073709551615ull);
  EXPECT_TRUE(parseCommonOptions(argc, argv).quiet);
  pcl::console::setVerbosityLevel(pcl::console::L_INFO);
  // Unknown option and missing value.
  EXPECT_FALSE(checkOptions(argc, argv, {"-n", "-t", "-s"}, {}, error));
  EXPECT_NE(error.find("-seed"), std::string::npos);
  const char* args2[] = {"tool", "in.pcd", "-n"};
  EXPECT_FALSE(checkOptions(3, const_cast<char**>(args2), values, {}, error));
  // An option given twice, a value option or a switch: an error, not "the last one wins".
  const char* twice[] = {"tool", "in.pcd", "-n", "5", "-s", "1", "-n", "6"};
  EXPECT_FALSE(checkOptions(8, const_cast<char**>(twice), values, {}, error));
  EXPECT_NE(error.find("-n given twice"), std::string::npos) << error;
  const char* twice_switch[] = {"tool", "in.pcd", "-x", "-quiet", "-x"};
  EXPECT_FALSE(checkOptions(5, const_cast<char**>(twice_switch), values, {"-x"}, error));
  EXPECT_NE(error.find("-x given twice"), std::string::npos) << error;
  const char* value_like[] = {"tool", "-n", "-s", "-s", "3"}; // the value of -n is "-s": once each
  EXPECT_TRUE(checkOptions(5, const_cast<char**>(value_like), values, {}, error)) << error;
  EXPECT_TRUE(hasPcdExtension("a/b.PCD"));
  EXPECT_FALSE(hasPcdExtension("a/b.ply"));
  EXPECT_EQ(oneLine("a\nb\n"), "a b");
}

TEST(ToolCommonProgress, QuietPrintsNothingAndTimerSums)
{
  detail::progressConsole().tty = false; // captured stderr is a file, whatever runs the test
  testing::internal::CaptureStderr();
  {
    Progress p("stage", 10, true);
    for (int i = 0; i <= 10; ++i)
      p.update(i);
    p.finish();
    StageTimer t(true);
    t.start("a");
    t.start("b");
    EXPECT_GE(t.stop(), 0.0);
  }
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
  testing::internal::CaptureStderr();
  {
    Progress p("stage", 4, false);
    p.finish();
    StageTimer t(false);
    t.start("load");
    t.stop();
  }
  const std::string out = testing::internal::GetCapturedStderr();
  EXPECT_NE(out.find("] stage 100 %  "), std::string::npos) << out;
  EXPECT_NE(out.find("load: "), std::string::npos) << out;
}

TEST(ToolCommonProgress, StageProgressShowsLongAndAnnouncedStagesOnly)
{
  // stderr is a file here (not a terminal): whole lines "[tool] stage  43 %  1.2 s".
  detail::progressConsole().tty = false;
  testing::internal::CaptureStderr();
  {
    StageProgress display(false);
    for (int i = 0; i <= 10; ++i)
      display.report("areas", i / 10.0); // fast: no line within the interval, none at its end
    display.announce("eigen factorisation"); // no progress of its own: 0 % now ...
    display.report("eigen iterations", 0.0); // ... and 100 % when the next stage starts
    display.report("eigen iterations", 1.0);
  }
  std::string out = testing::internal::GetCapturedStderr();
  EXPECT_EQ(out.find("areas"), std::string::npos) << out;
  EXPECT_NE(out.find("] eigen factorisation   0 %  0.0 s\n"), std::string::npos) << out;
  const std::size_t end = out.find("] eigen factorisation 100 %  ");
  EXPECT_NE(end, std::string::npos) << out;
  EXPECT_EQ(out.find("eigen iterations"), std::string::npos) << out;
  EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 2) << out;

  // A stage slower than the interval prints lines while it runs and a final 100 % line.
  testing::internal::CaptureStderr();
  {
    Progress p("assembly", 4.0, false, 0.01);
    for (int i = 1; i <= 4; ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(15));
      p.update(i - 0.5);
    }
    p.finish(true);
  }
  out = testing::internal::GetCapturedStderr();
  EXPECT_GE(std::count(out.begin(), out.end(), '\n'), 3) << out;
  EXPECT_NE(out.find("] assembly  88 %  "), std::string::npos) << out;
  EXPECT_NE(out.find("] assembly 100 %  "), std::string::npos) << out;

  // -quiet: nothing at all.
  testing::internal::CaptureStderr();
  {
    StageProgress display(true);
    display.announce("eigen factorisation");
    display.report("eigen iterations", 0.5);
  }
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
}
