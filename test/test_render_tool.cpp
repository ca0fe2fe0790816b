/*
 * Tests of the pcl_pbmh_render tool, run as a program (under xvfb-run where a picture is drawn).
 *
 * The pictures are read back with a small PNG decoder written here (zlib inflate + PNG row
 * filters), so the test needs neither VTK nor zlib on its link line. The properties checked:
 *  - the PNG has the requested size and its pixels are not uniform;
 *  - the picture of h1 = z on the unit sphere holds both ends of the diverging map, in the views
 *    themselves (rendered with -no_legend, so not from the colour bar);
 *  - colours follow the field: the picture of -h1 is the picture of h1 with the map reversed,
 *    pixel by pixel, and a constant 0 field is drawn in the map's exact centre colour;
 *  - positive fields get the sequential map (both of its ends appear), NaN values are grey;
 *  - bad input or arguments exit non-zero with one "Error:" line and leave the output untouched.
 */
#include "support/scratch_directory.h"

#include <pcl_pbmh/colormap.h>

#include <pcl/PCLPointCloud2.h>
#include <pcl/io/pcd_io.h>

#include <gtest/gtest.h>

#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <random>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

// ------------------------------------------------------------------------------------------------
// A minimal PNG reader: 8-bit RGB / RGBA, non-interlaced (what VTK's PNG writer produces).
// ------------------------------------------------------------------------------------------------

/// Raw DEFLATE (RFC 1951) decoder.
class Inflater
{
public:
  Inflater(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {}

  std::vector<std::uint8_t>
  run()
  {
    std::vector<std::uint8_t> out;
    bool last = false;
    while (!last) {
      last = bits(1) != 0;
      const unsigned type = bits(2);
      if (type == 0)
        stored(out);
      else if (type == 1)
        fixedBlock(out);
      else if (type == 2)
        dynamicBlock(out);
      else
        throw std::runtime_error("inflate: invalid block type");
    }
    return out;
  }

private:
  struct Huffman
  {
    std::array<std::uint16_t, 16> count{};
    std::vector<std::uint16_t> symbol;
  };

  unsigned
  bits(int n)
  {
    unsigned v = 0;
    for (int i = 0; i < n; ++i) {
      if (byte_ >= size_)
        throw std::runtime_error("inflate: unexpected end of data");
      v |= static_cast<unsigned>((data_[byte_] >> bit_) & 1u) << i;
      if (++bit_ == 8) {
        bit_ = 0;
        ++byte_;
      }
    }
    return v;
  }

  static Huffman
  build(const std::vector<std::uint8_t>& lengths)
  {
    Huffman h;
    for (std::uint8_t l : lengths)
      ++h.count[l];
    h.count[0] = 0;
    std::array<std::uint16_t, 16> offset{};
    for (int l = 1; l < 16; ++l)
      offset[l] = static_cast<std::uint16_t>(offset[l - 1] + h.count[l - 1]);
    h.symbol.resize(lengths.size());
    for (std::size_t s = 0; s < lengths.size(); ++s)
      if (lengths[s] != 0)
        h.symbol[offset[lengths[s]]++] = static_cast<std::uint16_t>(s);
    return h;
  }

  // Canonical Huffman decoding, one bit at a time (codes are read most significant bit first).
  int
  decode(const Huffman& h)
  {
    int code = 0, first = 0, index = 0;
    for (int len = 1; len < 16; ++len) {
      code |= static_cast<int>(bits(1));
      const int count = h.count[len];
      if (code - count < first)
        return h.symbol[static_cast<std::size_t>(index + (code - first))];
      index += count;
      first += count;
      first <<= 1;
      code <<= 1;
    }
    throw std::runtime_error("inflate: invalid Huffman code");
  }

  void
  stored(std::vector<std::uint8_t>& out)
  {
    if (bit_ != 0) {
      bit_ = 0;
      ++byte_;
    }
    if (byte_ + 4 > size_)
      throw std::runtime_error("inflate: truncated stored block");
    const unsigned len = data_[byte_] | (data_[byte_ + 1] << 8);
    const unsigned nlen = data_[byte_ + 2] | (data_[byte_ + 3] << 8);
    if ((len ^ 0xffffu) != nlen)
      throw std::runtime_error("inflate: stored block length check failed");
    byte_ += 4;
    if (byte_ + len > size_)
      throw std::runtime_error("inflate: truncated stored block");
    out.insert(out.end(), data_ + byte_, data_ + byte_ + len);
    byte_ += len;
  }

  void
  codes(std::vector<std::uint8_t>& out, const Huffman& lit, const Huffman& dist)
  {
    static const std::uint16_t kLenBase[29] = {3,  4,  5,  6,  7,  8,  9,  10, 11,  13,  15,  17,  19,  23, 27,
                                               31, 35, 43, 51, 59, 67, 83, 99, 115, 131, 163, 195, 227, 258};
    static const std::uint8_t kLenExtra[29] = {0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2,
                                               2, 3, 3, 3, 3, 4, 4, 4, 4, 5, 5, 5, 5, 0};
    static const std::uint16_t kDistBase[30] = {1,   2,   3,   4,   5,   7,    9,    13,   17,   25,
                                                33,  49,  65,  97,  129, 193,  257,  385,  513,  769,
                                                1025, 1537, 2049, 3073, 4097, 6145, 8193, 12289, 16385, 24577};
    static const std::uint8_t kDistExtra[30] = {0, 0, 0, 0, 1, 1, 2, 2,  3,  3,  4,  4,  5,  5,  6,
                                                6, 7, 7, 8, 8, 9, 9, 10, 10, 11, 11, 12, 12, 13, 13};
    for (;;) {
      const int sym = decode(lit);
      if (sym < 256) {
        out.push_back(static_cast<std::uint8_t>(sym));
        continue;
      }
      if (sym == 256)
        return;
      const int li = sym - 257;
      if (li >= 29)
        throw std::runtime_error("inflate: invalid length symbol");
      const std::size_t len = kLenBase[li] + bits(kLenExtra[li]);
      const int di = decode(dist);
      if (di >= 30)
        throw std::runtime_error("inflate: invalid distance symbol");
      const std::size_t d = kDistBase[di] + bits(kDistExtra[di]);
      if (d > out.size())
        throw std::runtime_error("inflate: distance too far back");
      const std::size_t from = out.size() - d;
      for (std::size_t k = 0; k < len; ++k)
        out.push_back(out[from + k]);
    }
  }

  void
  fixedBlock(std::vector<std::uint8_t>& out)
  {
    std::vector<std::uint8_t> l(288);
    for (int s = 0; s < 288; ++s)
      l[s] = s < 144 ? 8 : s < 256 ? 9 : s < 280 ? 7 : 8;
    const Huffman lit = build(l);
    const Huffman dist = build(std::vector<std::uint8_t>(30, 5));
    codes(out, lit, dist);
  }

  void
  dynamicBlock(std::vector<std::uint8_t>& out)
  {
    const unsigned nlen = bits(5) + 257, ndist = bits(5) + 1, ncode = bits(4) + 4;
    static const int kOrder[19] = {16, 17, 18, 0, 8, 7, 9, 6, 10, 5, 11, 4, 12, 3, 13, 2, 14, 1, 15};
    std::vector<std::uint8_t> cl(19, 0);
    for (unsigned i = 0; i < ncode; ++i)
      cl[kOrder[i]] = static_cast<std::uint8_t>(bits(3));
    const Huffman lencode = build(cl);
    std::vector<std::uint8_t> lengths;
    while (lengths.size() < nlen + ndist) {
      const int sym = decode(lencode);
      if (sym < 16) {
        lengths.push_back(static_cast<std::uint8_t>(sym));
        continue;
      }
      std::uint8_t value = 0;
      unsigned repeat = 0;
      if (sym == 16) {
        if (lengths.empty())
          throw std::runtime_error("inflate: repeat with no previous length");
        value = lengths.back();
        repeat = 3 + bits(2);
      }
      else if (sym == 17)
        repeat = 3 + bits(3);
      else
        repeat = 11 + bits(7);
      lengths.insert(lengths.end(), repeat, value);
    }
    if (lengths.size() != nlen + ndist)
      throw std::runtime_error("inflate: too many code lengths");
    const Huffman lit = build(std::vector<std::uint8_t>(lengths.begin(), lengths.begin() + nlen));
    const Huffman dist = build(std::vector<std::uint8_t>(lengths.begin() + nlen, lengths.end()));
    codes(out, lit, dist);
  }

  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t byte_ = 0;
  int bit_ = 0;
};

struct Rgb
{
  int r = 0, g = 0, b = 0;
  bool
  operator<(const Rgb& o) const
  {
    return r != o.r ? r < o.r : g != o.g ? g < o.g : b < o.b;
  }
  bool
  operator==(const Rgb& o) const
  {
    return r == o.r && g == o.g && b == o.b;
  }
};

struct Image
{
  int width = 0, height = 0;
  std::vector<Rgb> pixels; // row-major, top row first

  const Rgb&
  at(int x, int y) const
  {
    return pixels[static_cast<std::size_t>(y) * width + x];
  }
};

std::uint32_t
bigEndian32(const std::uint8_t* p)
{
  return (std::uint32_t(p[0]) << 24) | (std::uint32_t(p[1]) << 16) | (std::uint32_t(p[2]) << 8) | p[3];
}

/// Decode a PNG file; throws std::runtime_error on anything unexpected.
Image
readPng(const std::string& path)
{
  std::ifstream in(path, std::ios::binary);
  const std::vector<std::uint8_t> file((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  static const std::uint8_t kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (file.size() < 8 || std::memcmp(file.data(), kSignature, 8) != 0)
    throw std::runtime_error("not a PNG file");
  Image img;
  int channels = 0;
  std::vector<std::uint8_t> idat;
  std::size_t pos = 8;
  bool end = false;
  while (!end) {
    if (pos + 12 > file.size())
      throw std::runtime_error("truncated PNG chunk");
    const std::uint32_t len = bigEndian32(&file[pos]);
    const std::string type(reinterpret_cast<const char*>(&file[pos + 4]), 4);
    if (pos + 12 + len > file.size())
      throw std::runtime_error("truncated PNG chunk data");
    const std::uint8_t* d = &file[pos + 8];
    if (type == "IHDR") {
      img.width = static_cast<int>(bigEndian32(d));
      img.height = static_cast<int>(bigEndian32(d + 4));
      const int depth = d[8], color = d[9], interlace = d[12];
      if (depth != 8 || (color != 2 && color != 6) || interlace != 0)
        throw std::runtime_error("unsupported PNG format (want 8-bit RGB/RGBA, not interlaced)");
      channels = color == 2 ? 3 : 4;
    }
    else if (type == "IDAT")
      idat.insert(idat.end(), d, d + len);
    else if (type == "IEND")
      end = true;
    pos += 12 + len;
  }
  if (channels == 0 || idat.size() < 2)
    throw std::runtime_error("PNG without IHDR or IDAT");
  // zlib stream: 2 header bytes, DEFLATE data, 4-byte Adler-32 (not checked).
  const std::vector<std::uint8_t> raw = Inflater(idat.data() + 2, idat.size() - 2).run();
  const std::size_t stride = static_cast<std::size_t>(img.width) * channels;
  if (raw.size() < (stride + 1) * img.height)
    throw std::runtime_error("PNG image data too short");
  std::vector<std::uint8_t> prev(stride, 0), cur(stride);
  img.pixels.resize(static_cast<std::size_t>(img.width) * img.height);
  for (int y = 0; y < img.height; ++y) {
    const std::uint8_t* row = &raw[y * (stride + 1)];
    const int filter = row[0];
    for (std::size_t i = 0; i < stride; ++i) {
      const int a = i >= static_cast<std::size_t>(channels) ? cur[i - channels] : 0;
      const int b = prev[i];
      const int c = i >= static_cast<std::size_t>(channels) ? prev[i - channels] : 0;
      int predictor = 0;
      switch (filter) {
      case 0: predictor = 0; break;
      case 1: predictor = a; break;
      case 2: predictor = b; break;
      case 3: predictor = (a + b) / 2; break;
      case 4: {
        const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
        predictor = (pa <= pb && pa <= pc) ? a : (pb <= pc ? b : c);
        break;
      }
      default: throw std::runtime_error("invalid PNG row filter");
      }
      cur[i] = static_cast<std::uint8_t>(row[1 + i] + predictor);
    }
    for (int x = 0; x < img.width; ++x)
      img.pixels[static_cast<std::size_t>(y) * img.width + x] = {cur[x * channels], cur[x * channels + 1],
                                                                 cur[x * channels + 2]};
    std::swap(prev, cur);
  }
  return img;
}

int
distance(const Rgb& a, const pcl_pbmh::Rgb8& b)
{
  return std::max({std::abs(a.r - b.r), std::abs(a.g - b.g), std::abs(a.b - b.b)});
}

/// Number of pixels within `tolerance` (per channel) of colour c.
std::size_t
countNear(const Image& img, const pcl_pbmh::Rgb8& c, int tolerance)
{
  std::size_t n = 0;
  for (const Rgb& p : img.pixels)
    n += distance(p, c) <= tolerance ? 1 : 0;
  return n;
}

const pcl_pbmh::Rgb8 kWhite{255, 255, 255};

// ------------------------------------------------------------------------------------------------
// Test fixture: data written in code, the tool run as a process.
// ------------------------------------------------------------------------------------------------

bool
onPath(const std::string& program)
{
  const char* path = std::getenv("PATH");
  std::stringstream ss(path ? path : "");
  std::string dir;
  while (std::getline(ss, dir, ':'))
    if (!dir.empty() && ::access((fs::path(dir) / program).c_str(), X_OK) == 0)
      return true;
  return false;
}

std::string
quote(const std::string& s)
{
  std::string out = "'";
  for (char c : s)
    out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

std::string
readText(const fs::path& path)
{
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

std::vector<std::string>
nonEmptyLines(const std::string& text)
{
  std::vector<std::string> lines;
  std::stringstream ss(text);
  std::string line;
  while (std::getline(ss, line))
    if (!line.empty())
      lines.push_back(line);
  return lines;
}

struct RunResult
{
  int exit_code = -1;
  std::string out, err;
};

/// A float field of a cloud, one value per point.
struct Field
{
  std::string name;
  std::vector<float> values;
};

/// Write a PCLPointCloud2 with float x, y, z and the given float fields.
void
writeCloud(const fs::path& path, const std::vector<std::array<float, 3>>& xyz, const std::vector<Field>& fields,
           bool binary = true)
{
  pcl::PCLPointCloud2 cloud;
  std::vector<std::string> names{"x", "y", "z"};
  for (const Field& f : fields)
    names.push_back(f.name);
  for (std::size_t k = 0; k < names.size(); ++k) {
    pcl::PCLPointField pf;
    pf.name = names[k];
    pf.offset = static_cast<std::uint32_t>(4 * k);
    pf.datatype = pcl::PCLPointField::FLOAT32;
    pf.count = 1;
    cloud.fields.push_back(pf);
  }
  cloud.width = static_cast<std::uint32_t>(xyz.size());
  cloud.height = 1;
  cloud.point_step = static_cast<std::uint32_t>(4 * names.size());
  cloud.row_step = cloud.point_step * cloud.width;
  cloud.is_dense = false;
  cloud.data.resize(static_cast<std::size_t>(cloud.row_step));
  for (std::size_t i = 0; i < xyz.size(); ++i) {
    std::uint8_t* p = cloud.data.data() + i * cloud.point_step;
    std::memcpy(p, xyz[i].data(), 12);
    for (std::size_t k = 0; k < fields.size(); ++k)
      std::memcpy(p + 12 + 4 * k, &fields[k].values[i], 4);
  }
  ASSERT_EQ(pcl::io::savePCDFile(path.string(), cloud, Eigen::Vector4f::Zero(), Eigen::Quaternionf::Identity(),
                                 binary),
            0);
}

class RenderTool : public ::testing::Test
{
protected:
  void
  SetUp() override
  {
    const char* tool_dir = std::getenv("PCL_PBMH_TOOL_DIR");
    if (tool_dir == nullptr)
      GTEST_SKIP() << "PCL_PBMH_TOOL_DIR is not set (run through ctest)";
    tool_ = (fs::path(tool_dir) / "pcl_pbmh_render").string();
    ASSERT_EQ(::access(tool_.c_str(), X_OK), 0) << tool_ << " is not an executable";
    scratch_ = std::make_unique<pcl_pbmh::test::ScratchDirectory>("render_test");
    dir_ = scratch_->path();

    // Unit sphere, Fibonacci lattice of 2000 points; h1 = z is a degree-1 harmonic.
    const int n = 2000;
    const double golden = 3.14159265358979323846 * (3.0 - std::sqrt(5.0));
    std::vector<std::array<float, 3>> xyz;
    Field h1{"h1", {}}, minus_h1{"minus_h1", {}}, zero{"zero", {}}, positive{"positive", {}},
        holes{"holes", {}};
    for (int i = 0; i < n; ++i) {
      const double z = 1.0 - 2.0 * (i + 0.5) / n;
      const double r = std::sqrt(1.0 - z * z);
      xyz.push_back({static_cast<float>(r * std::cos(golden * i)), static_cast<float>(r * std::sin(golden * i)),
                     static_cast<float>(z)});
      h1.values.push_back(static_cast<float>(z));
      minus_h1.values.push_back(static_cast<float>(-z));
      zero.values.push_back(0.0f);
      positive.values.push_back(static_cast<float>(2.0 + z)); // in [1, 3]: an area-like field
      holes.values.push_back(z > 0.5 ? std::numeric_limits<float>::quiet_NaN() : static_cast<float>(z));
    }
    sphere_ = dir_ / "sphere.pcd";
    writeCloud(sphere_, xyz, {h1, minus_h1, zero, positive, holes});
  }

  /// Run the tool with arguments `args` (already quoted), optionally under xvfb-run. Under
  /// xvfb-run the tool is started through $PCL_PBMH_DISPLAY_WRAPPER when that is set: the
  /// sanitizer run (scripts/sanitize.sh) uses it to keep Mesa's GL driver loaded until exit,
  /// see docs/RELIABILITY.md.
  RunResult
  run(const std::string& args, bool with_display = true)
  {
    static int counter = 0;
    const fs::path out = dir_ / ("stdout" + std::to_string(counter));
    const fs::path err = dir_ / ("stderr" + std::to_string(counter));
    ++counter;
    std::string cmd;
    if (with_display) {
      cmd = "xvfb-run -a -s \"-screen 0 1280x1024x24\" ";
      if (const char* wrapper = std::getenv("PCL_PBMH_DISPLAY_WRAPPER"))
        cmd += std::string(wrapper) + " ";
    }
    cmd += quote(tool_) + " " + args + " >" + quote(out.string()) + " 2>" + quote(err.string());
    RunResult r;
    const int status = std::system(cmd.c_str());
    r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    r.out = readText(out);
    r.err = readText(err);
    fs::remove(out);
    fs::remove(err);
    return r;
  }

  /// Render `field` of the sphere to a PNG and decode it.
  Image
  render(const std::string& field, const std::string& extra_args, const std::string& name = "picture.png")
  {
    if (!onPath("xvfb-run"))
      throw std::runtime_error("xvfb-run missing");
    const fs::path png = dir_ / name;
    const RunResult r = run(quote(sphere_.string()) + " " + quote(png.string()) + " -field " + field + " " + extra_args);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return readPng(png.string());
  }

  /// Expect a failure, with and without -quiet: exit code 1, exactly one "Error:" line, last.
  void
  expectFailure(const std::string& args, const std::string& reason_fragment)
  {
    for (const bool quiet : {false, true}) {
      const RunResult r = run(args + (quiet ? " -quiet" : ""), /*with_display=*/false);
      EXPECT_EQ(r.exit_code, 1) << args << "\n" << r.err;
      const std::vector<std::string> lines = nonEmptyLines(r.err);
      int errors = 0;
      for (const std::string& l : lines)
        errors += l.rfind("Error: ", 0) == 0 ? 1 : 0;
      EXPECT_EQ(errors, 1) << args << "\n" << r.err;
      // The reason is the last line (timings of stages that finished may come before it); with
      // -quiet it is the only one.
      ASSERT_FALSE(lines.empty()) << args;
      EXPECT_EQ(lines.back().rfind("Error: ", 0), 0u) << args << "\n" << r.err;
      if (quiet) {
        EXPECT_EQ(lines.size(), 1u) << args << "\n" << r.err;
      }
      EXPECT_NE(r.err.find(reason_fragment), std::string::npos)
          << args << ": expected '" << reason_fragment << "' in\n" << r.err;
      EXPECT_TRUE(r.out.empty()) << r.out;
    }
  }

  /// Files in the test directory other than the sphere (no temporaries may be left behind).
  std::set<std::string>
  otherFiles() const
  {
    std::set<std::string> names;
    for (const auto& e : fs::directory_iterator(dir_))
      if (e.path() != sphere_)
        names.insert(e.path().filename().string());
    return names;
  }

  void
  skipWithoutXvfb()
  {
    if (!onPath("xvfb-run"))
      GTEST_SKIP() << "xvfb-run is not installed";
  }

  std::string tool_;
  std::unique_ptr<pcl_pbmh::test::ScratchDirectory> scratch_;
  fs::path dir_; // scratch_'s path
  fs::path sphere_;
};

TEST_F(RenderTool, WritesAPictureOfTheRequestedSizeWithALegend)
{
  skipWithoutXvfb();
  const Image img = render("h1", "-views 4 -size 640x480");
  EXPECT_EQ(img.width, 640);
  EXPECT_EQ(img.height, 480);
  std::set<Rgb> colours(img.pixels.begin(), img.pixels.end());
  EXPECT_GT(colours.size(), 100u) << "a smooth field on a sphere gives many colours";
  // Light background: white is the most frequent colour.
  std::map<Rgb, std::size_t> histogram;
  for (const Rgb& p : img.pixels)
    ++histogram[p];
  Rgb most{};
  std::size_t most_count = 0;
  for (const auto& [c, n] : histogram)
    if (n > most_count) {
      most = c;
      most_count = n;
    }
  EXPECT_EQ(most, (Rgb{255, 255, 255}));
  // Title and labels are black text somewhere.
  EXPECT_GT(countNear(img, pcl_pbmh::Rgb8{0, 0, 0}, 40), 50u);
  EXPECT_EQ(otherFiles(), (std::set<std::string>{"picture.png"}));
}

TEST_F(RenderTool, OtherSizesAndViewCounts)
{
  skipWithoutXvfb();
  const Image one = render("h1", "-views 1 -size 300x200", "one.png");
  EXPECT_EQ(one.width, 300);
  EXPECT_EQ(one.height, 200);
  // Larger than the X screen (1280x1024): rendering is off-screen.
  const Image six = render("h1", "-views 6 -size 1600x1100", "six.png");
  EXPECT_EQ(six.width, 1600);
  EXPECT_EQ(six.height, 1100);
  EXPECT_GT(countNear(six, pcl_pbmh::divergingColor(0.0), 24), 100u);
}

TEST_F(RenderTool, HarmonicOnTheSphereShowsBothEndsOfTheMap)
{
  skipWithoutXvfb();
  // -no_legend: the colour bar would contain both ends whatever the views show.
  const Image img = render("h1", "-views 4 -size 640x480 -no_legend");
  const pcl_pbmh::Rgb8 cool = pcl_pbmh::divergingColor(0.0), warm = pcl_pbmh::divergingColor(1.0);
  EXPECT_GT(countNear(img, cool, 24), 100u) << "blue end (h1 = -1, south pole) missing";
  EXPECT_GT(countNear(img, warm, 24), 100u) << "red end (h1 = +1, north pole) missing";
  // Both hemispheres are equally large: the blue-ish and red-ish areas balance.
  std::size_t blueish = 0, reddish = 0;
  for (const Rgb& p : img.pixels) {
    blueish += p.b > p.r + 30 ? 1 : 0;
    reddish += p.r > p.b + 30 ? 1 : 0;
  }
  EXPECT_GT(blueish, 5000u);
  EXPECT_GT(reddish, 5000u);
  EXPECT_NEAR(static_cast<double>(blueish) / static_cast<double>(reddish), 1.0, 0.25);
  // No shading, blending or multisampling: every pixel is the background or a colour of the map.
  std::vector<pcl_pbmh::Rgb8> map;
  for (int k = 0; k <= 4000; ++k)
    map.push_back(pcl_pbmh::divergingColor(k / 4000.0));
  std::size_t foreign = 0;
  for (const Rgb& c : std::set<Rgb>(img.pixels.begin(), img.pixels.end())) {
    if (distance(c, kWhite) == 0)
      continue;
    int best = 255;
    for (const pcl_pbmh::Rgb8& m : map)
      best = std::min(best, distance(c, m));
    foreign += best <= 1 ? 0 : 1;
  }
  EXPECT_EQ(foreign, 0u) << "colours that are not in the map";
}

TEST_F(RenderTool, NegatedFieldReversesTheMapPixelByPixel)
{
  skipWithoutXvfb();
  const Image a = render("h1", "-views 4 -size 480x360 -no_legend", "a.png");
  const Image b = render("minus_h1", "-views 4 -size 480x360 -no_legend", "b.png");
  ASSERT_EQ(a.pixels.size(), b.pixels.size());
  const pcl_pbmh::Rgb8 cool = pcl_pbmh::divergingColor(0.0), warm = pcl_pbmh::divergingColor(1.0);
  std::size_t swapped = 0, same_end = 0, background_mismatch = 0;
  for (std::size_t i = 0; i < a.pixels.size(); ++i) {
    const bool a_cool = distance(a.pixels[i], cool) <= 24, a_warm = distance(a.pixels[i], warm) <= 24;
    const bool b_cool = distance(b.pixels[i], cool) <= 24, b_warm = distance(b.pixels[i], warm) <= 24;
    swapped += (a_cool && b_warm) || (a_warm && b_cool) ? 1 : 0;
    same_end += (a_cool && b_cool) || (a_warm && b_warm) ? 1 : 0;
    // The geometry does not depend on the field: background pixels coincide.
    background_mismatch += (distance(a.pixels[i], kWhite) == 0) != (distance(b.pixels[i], kWhite) == 0) ? 1 : 0;
  }
  EXPECT_GT(swapped, 200u);
  EXPECT_EQ(same_end, 0u);
  EXPECT_EQ(background_mismatch, 0u);
}

TEST_F(RenderTool, ZeroFieldIsDrawnInTheExactCentreColour)
{
  skipWithoutXvfb();
  const Image img = render("zero", "-map diverging -views 2 -size 400x300 -no_legend");
  const pcl_pbmh::Rgb8 centre = pcl_pbmh::divergingColor(0.5);
  std::size_t centre_pixels = 0, other = 0;
  for (const Rgb& p : img.pixels) {
    if (distance(p, centre) == 0)
      ++centre_pixels;
    else if (distance(p, kWhite) != 0)
      ++other;
  }
  EXPECT_GT(centre_pixels, 10000u);
  EXPECT_EQ(other, 0u);
}

TEST_F(RenderTool, PositiveFieldGetsTheSequentialMapAndNaNIsGrey)
{
  skipWithoutXvfb();
  const Image seq = render("positive", "-views 4 -size 480x360 -no_legend", "seq.png");
  EXPECT_GT(countNear(seq, pcl_pbmh::sequentialColor(0.0), 24), 50u);
  EXPECT_GT(countNear(seq, pcl_pbmh::sequentialColor(1.0), 24), 50u);
  EXPECT_EQ(countNear(seq, pcl_pbmh::divergingColor(1.0), 24), 0u);

  const Image holes = render("holes", "-views 4 -size 480x360 -no_legend", "holes.png");
  EXPECT_GT(countNear(holes, pcl_pbmh::kNanColor, 0), 1000u) << "NaN values (z > 0.5) must be grey";
  EXPECT_GT(countNear(holes, pcl_pbmh::divergingColor(0.0), 24), 100u);
}

TEST_F(RenderTool, IntegerAndDoubleFieldsAreRendered)
{
  skipWithoutXvfb();
  // The same sphere with fields of other PCD types: s (I4, a status-like 0 / 1 / 2 by latitude),
  // u (U1), d (F8, = z).
  const int n = 2000;
  const double golden = 3.14159265358979323846 * (3.0 - std::sqrt(5.0));
  std::ostringstream pcd;
  pcd << "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z s u d\nSIZE 4 4 4 4 1 8\nTYPE F F F I U F\n"
      << "COUNT 1 1 1 1 1 1\nWIDTH " << n << "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " << n
      << "\nDATA ascii\n";
  pcd.precision(9);
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - 2.0 * (i + 0.5) / n, r = std::sqrt(1.0 - z * z);
    pcd << r * std::cos(golden * i) << " " << r * std::sin(golden * i) << " " << z << " "
        << (z < -0.3 ? 0 : z < 0.3 ? 1 : 2) << " " << static_cast<int>(std::lround(100.0 * (z + 1.0))) << " " << z
        << "\n";
  }
  const fs::path typed = dir_ / "typed.pcd";
  { std::ofstream(typed) << pcd.str(); }
  for (const char* field : {"s", "u", "d"}) {
    const fs::path png = dir_ / (std::string(field) + ".png");
    const RunResult r = run(quote(typed.string()) + " " + quote(png.string()) + " -field " + field +
                            " -views 4 -size 320x240 -no_legend");
    ASSERT_EQ(r.exit_code, 0) << field << ": " << r.err;
    const Image img = readPng(png.string());
    const bool diverging = std::string(field) == "d";
    const pcl_pbmh::Rgb8 lo = diverging ? pcl_pbmh::divergingColor(0.0) : pcl_pbmh::sequentialColor(0.0);
    const pcl_pbmh::Rgb8 hi = diverging ? pcl_pbmh::divergingColor(1.0) : pcl_pbmh::sequentialColor(1.0);
    EXPECT_GT(countNear(img, lo, 24), 50u) << field;
    EXPECT_GT(countNear(img, hi, 24), 50u) << field;
  }
  // The three status values are exactly the two ends and the centre of the sequential map.
  const Image s = readPng((dir_ / "s.png").string());
  EXPECT_GT(countNear(s, pcl_pbmh::sequentialColor(0.5), 0), 500u);
}

TEST_F(RenderTool, BadInputFailsWithOneLineAndLeavesTheOutputUntouched)
{
  const std::string in = quote(sphere_.string());
  const fs::path out = dir_ / "out.png";
  const std::string o = quote(out.string());

  // An existing output that must survive every failure.
  { std::ofstream(out) << "previous picture"; }

  expectFailure(quote((dir_ / "missing.pcd").string()) + " " + o + " -field h1", "no such file");
  {
    std::ofstream(dir_ / "garbage.pcd") << "this is not a point cloud\n\x01\x02\x03";
  }
  expectFailure(quote((dir_ / "garbage.pcd").string()) + " " + o + " -field h1", "garbage.pcd");
  {
    std::ofstream(dir_ / "empty.pcd") << "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\n"
                                         "COUNT 1 1 1\nWIDTH 0\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 0\n"
                                         "DATA ascii\n";
  }
  expectFailure(quote((dir_ / "empty.pcd").string()) + " " + o + " -field x", "empty cloud");
  {
    std::ofstream(dir_ / "noxyz.pcd") << "# .PCD v0.7\nVERSION 0.7\nFIELDS a b\nSIZE 4 4\nTYPE F F\n"
                                         "COUNT 1 1\nWIDTH 2\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\n"
                                         "DATA ascii\n1 2\n3 4\n";
  }
  expectFailure(quote((dir_ / "noxyz.pcd").string()) + " " + o + " -field a", "no x, y, z");
  {
    std::ofstream(dir_ / "vector.pcd") << "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z v\nSIZE 4 4 4 4\nTYPE F F F F\n"
                                          "COUNT 1 1 1 3\nWIDTH 2\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\n"
                                          "DATA ascii\n0 0 0 1 2 3\n1 0 0 4 5 6\n";
  }
  expectFailure(quote((dir_ / "vector.pcd").string()) + " " + o + " -field v", "COUNT 3");
  {
    std::ofstream(dir_ / "nanxyz.pcd") << "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z f\nSIZE 4 4 4 4\nTYPE F F F F\n"
                                          "COUNT 1 1 1 1\nWIDTH 2\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\n"
                                          "DATA ascii\nnan nan nan 1\nnan 0 0 2\n";
  }
  expectFailure(quote((dir_ / "nanxyz.pcd").string()) + " " + o + " -field f", "no point has finite");

  expectFailure(in + " " + o + " -field nosuchfield", "unknown field 'nosuchfield'");
  expectFailure(in + " " + o, "-field");
  expectFailure(in + " " + o + " -field h1 -size 10x10", "-size");
  expectFailure(in + " " + o + " -field h1 -size 640", "-size");
  expectFailure(in + " " + o + " -field h1 -size 640xabc", "-size");
  expectFailure(in + " " + o + " -field h1 -size 99999x480", "-size");
  expectFailure(in + " " + o + " -field h1 -views 0", "-views");
  expectFailure(in + " " + o + " -field h1 -views 7", "-views");
  expectFailure(in + " " + o + " -field h1 -views two", "-views");
  expectFailure(in + " " + o + " -field h1 -map rainbow", "-map");
  expectFailure(in + " " + o + " -field h1 -ascii", "-ascii"); // the PCD tools' switch: no meaning here
  expectFailure(in + " " + o + " -field h1 -range 1,1", "-range");
  expectFailure(in + " " + o + " -field h1 -percentile 40", "-percentile");
  expectFailure(in + " " + o + " -field h1 -feild h1", "unknown option -feild");
  expectFailure(in + " " + quote((dir_ / "out.jpg").string()) + " -field h1", "usage");
  expectFailure(in + " " + quote((dir_ / "no_such_dir" / "out.png").string()) + " -field h1", "does not exist");
  fs::create_directories(dir_ / "a_directory.png");
  expectFailure(in + " " + quote((dir_ / "a_directory.png").string()) + " -field h1", "directory");

  // The input is never overwritten, whatever the output's spelling: a link to the input.
  fs::create_symlink(sphere_, dir_ / "link_to_input.png");
  const std::string before = readText(sphere_);
  expectFailure(in + " " + quote((dir_ / "link_to_input.png").string()) + " -field h1", "same file");
  EXPECT_EQ(readText(sphere_), before);

  // Rendering needs an X display; without one the reason says how to get one.
  {
    const std::string cmd = "env -u DISPLAY " + quote(tool_) + " " + in + " " + o + " -field h1 -quiet 2>" +
                            quote((dir_ / "nodisplay.txt").string());
    const int status = std::system(cmd.c_str());
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 1);
    const std::vector<std::string> lines = nonEmptyLines(readText(dir_ / "nodisplay.txt"));
    ASSERT_EQ(lines.size(), 1u);
    EXPECT_NE(lines[0].find("xvfb-run"), std::string::npos) << lines[0];
    fs::remove(dir_ / "nodisplay.txt");
  }

  EXPECT_EQ(readText(out), "previous picture");
  // No temporary file left behind by any failure.
  for (const std::string& name : otherFiles())
    EXPECT_EQ(name.find(".tmp"), std::string::npos) << name;
}

TEST_F(RenderTool, HelpListsTheDefaults)
{
  const RunResult r = run("-h", /*with_display=*/false);
  EXPECT_EQ(r.exit_code, 0);
  const std::string all = r.out + r.err;
  for (const char* s : {"-field", "-views", "-size", "1280x960", "-map", "-percentile", "xvfb-run"})
    EXPECT_NE(all.find(s), std::string::npos) << s;
}

} // namespace
