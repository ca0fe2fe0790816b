/*
 * The pcl_viewer key the quick-start demo prints (issue 6): `pcl_viewer_color_key` and
 * `pcd_fields` of scripts/quickstart_demo.sh, sourced (the demo itself does not run).
 *
 * pcl_viewer (PCL 1.13, tools/pcd_viewer.cpp) adds a random colour handler first, then one colour
 * handler per field in file order, skipping "_" and the viewpoint fields vp_x vp_y vp_z vx vy vz;
 * its interactor (visualization/src/interactor_style.cpp) maps key 1..9 to handler 0..8, key 0 to
 * handler 9, and Ctrl + the same keys to handlers 10..19. The reference below restates that rule
 * in C++ and the script must agree with it, on field lists and on files the tools wrote.
 */
#include "support/scratch_directory.h"

#include <pcl/PCLPointCloud2.h>
#include <pcl/io/pcd_io.h>

#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

std::string
env(const char* name)
{
  const char* v = std::getenv(name);
  return v ? v : "";
}

/// Reference: the key of `field` for a PCD with `fields` in file order, "" when none reaches it.
std::string
referenceKey(const std::vector<std::string>& fields, const std::string& field)
{
  int handler = 1; // 0 is the random colour
  for (const auto& f : fields) {
    if (f == "_" || f == "vp_x" || f == "vp_y" || f == "vp_z" || f == "vx" || f == "vy" || f == "vz")
      continue;
    if (f == field) {
      if (handler > 19)
        return "";
      const std::string digit = std::to_string((handler % 10 + 1) % 10);
      return handler >= 10 ? "Ctrl+" + digit : digit;
    }
    ++handler;
  }
  return "";
}

class ViewerKey : public ::testing::Test
{
protected:
  void
  SetUp() override
  {
    // The repository root: PCL_PBMH_SOURCE_DIR, else two levels above this file (CMake compiles
    // it with its absolute path).
    source_dir_ = env("PCL_PBMH_SOURCE_DIR");
    if (source_dir_.empty())
      source_dir_ = fs::path(__FILE__).parent_path().parent_path().string();
    tool_dir_ = env("PCL_PBMH_TOOL_DIR");
    if (!fs::exists(fs::path(source_dir_) / "scripts" / "quickstart_demo.sh"))
      GTEST_SKIP() << "scripts/quickstart_demo.sh not found under " << source_dir_;
    scratch_ = std::make_unique<pcl_pbmh::test::ScratchDirectory>("viewer_key");
    dir_ = scratch_->path();
  }

  /// Run `snippet` in bash after sourcing the demo script; returns its exit code, stdout in out_.
  int
  shell(const std::string& snippet)
  {
    const fs::path script = dir_ / "snippet.sh";
    {
      std::ofstream os(script);
      os << "source '" << (fs::path(source_dir_) / "scripts" / "quickstart_demo.sh").string() << "'\nset +e\n"
         << snippet << "\n";
    }
    const fs::path out = dir_ / "out.txt";
    const std::string cmd = "bash '" + script.string() + "' > '" + out.string() + "' 2>&1";
    const int status = std::system(cmd.c_str());
    std::ifstream is(out);
    std::stringstream ss;
    ss << is.rdbuf();
    out_ = ss.str();
    while (!out_.empty() && out_.back() == '\n')
      out_.pop_back();
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }

  /// The script's key for `field` over `fields` (checks its exit status against the reference).
  std::string
  scriptKey(const std::vector<std::string>& fields, const std::string& field)
  {
    std::string words;
    for (const auto& f : fields)
      words += " " + f;
    const int rc = shell("pcl_viewer_color_key " + field + words);
    const std::string ref = referenceKey(fields, field);
    EXPECT_EQ(rc, ref.empty() ? 1 : 0) << field << " in" << words << ": " << out_;
    return rc == 0 ? out_ : "";
  }

  std::string source_dir_, tool_dir_, out_;
  std::unique_ptr<pcl_pbmh::test::ScratchDirectory> scratch_;
  fs::path dir_; // scratch_'s path
};

std::vector<std::string>
withBases(std::vector<std::string> fields, int count)
{
  for (int i = 0; i < count; ++i)
    fields.push_back("h" + std::to_string(i));
  return fields;
}

} // namespace

TEST_F(ViewerKey, KeysFollowPclViewersHandlerOrder)
{
  const std::vector<std::string> demo =
      withBases({"x", "y", "z", "normal_x", "normal_y", "normal_z", "curvature", "u", "v"}, 16);
  // The demo file: h1 is the 12th handler (random, 9 input fields, h0): Ctrl+2.
  EXPECT_EQ(scriptKey(demo, "h1"), "Ctrl+2");
  EXPECT_EQ(scriptKey(demo, "x"), "2");
  EXPECT_EQ(scriptKey(demo, "u"), "9");
  EXPECT_EQ(scriptKey(demo, "v"), "0");
  EXPECT_EQ(scriptKey(demo, "h0"), "Ctrl+1");
  EXPECT_EQ(scriptKey(demo, "h9"), "Ctrl+0");
  EXPECT_EQ(scriptKey(demo, "h10"), ""); // the 21st handler: no key
  EXPECT_EQ(scriptKey(demo, "missing"), "");
  // x y z + bases: h1 on a plain digit.
  EXPECT_EQ(scriptKey(withBases({"x", "y", "z"}, 4), "h1"), "6");
  // Padding and viewpoint fields get no handler.
  EXPECT_EQ(scriptKey({"x", "y", "z", "_", "vp_x", "vp_y", "vp_z", "h0", "h1"}, "h1"), "6");
  // Every position agrees with the reference.
  const std::vector<std::string> many = withBases({}, 25);
  for (const auto& f : many)
    EXPECT_EQ(scriptKey(many, f), referenceKey(many, f)) << f;
}

TEST_F(ViewerKey, FieldsReadFromFilesTheToolsWrote)
{
  if (tool_dir_.empty() || !fs::exists(fs::path(tool_dir_) / "pcl_pbmh_harmonics") ||
      !fs::exists(fs::path(tool_dir_) / "pcl_pbmh_generate"))
    GTEST_SKIP() << "pcl_pbmh_generate / pcl_pbmh_harmonics not built";
  const std::string in = (dir_ / "in.pcd").string(), out = (dir_ / "h.pcd").string();
  const std::string tools = fs::path(tool_dir_).string();
  ASSERT_EQ(shell("'" + tools + "/pcl_pbmh_generate' sphere '" + in + "' -n 400 -quiet && '" + tools +
                  "/pcl_pbmh_harmonics' '" + in + "' '" + out + "' -n 12 -fields 12 -quiet"),
            0)
      << out_;
  pcl::PCLPointCloud2 cloud;
  ASSERT_EQ(pcl::io::loadPCDFile(out, cloud), 0);
  std::vector<std::string> fields;
  for (const auto& f : cloud.fields)
    fields.push_back(f.name);
  // pcd_fields reads the same list from the binary compressed file's header.
  ASSERT_EQ(shell("pcd_fields '" + out + "'"), 0);
  std::string joined;
  for (const auto& f : fields)
    joined += (joined.empty() ? "" : " ") + f;
  EXPECT_EQ(out_, joined);
  ASSERT_EQ(shell("pcl_viewer_color_key h1 $(pcd_fields '" + out + "')"), 0) << out_;
  EXPECT_EQ(out_, referenceKey(fields, "h1"));
  EXPECT_EQ(out_, "Ctrl+2"); // x y z normal_x normal_y normal_z curvature u v h0 h1
}
