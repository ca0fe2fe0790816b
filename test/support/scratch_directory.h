/*
 * Test support: a fresh, empty directory under the system's temporary directory, removed with
 * everything in it when the object goes away. Tests that write files write them here, never into
 * the working directory (a test run from the source tree would otherwise leave files there).
 */
#pragma once

#include <algorithm>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <system_error>
#include <vector>

#include <stdlib.h> // mkdtemp

namespace pcl_pbmh {
namespace test {

class ScratchDirectory
{
public:
  /// Creates <temp>/pbmh_<purpose>_XXXXXX; throws std::runtime_error when it cannot.
  explicit ScratchDirectory(const std::string& purpose = "test")
  {
    std::string pattern = (std::filesystem::temp_directory_path() / ("pbmh_" + purpose + "_XXXXXX")).string();
    std::vector<char> buffer(pattern.begin(), pattern.end());
    buffer.push_back('\0');
    if (::mkdtemp(buffer.data()) == nullptr)
      throw std::runtime_error("cannot create a scratch directory from " + pattern);
    path_ = buffer.data();
  }
  ~ScratchDirectory()
  {
    // Tests take permissions away to provoke write errors: give them back (to the directory and
    // every directory inside it) so removal works.
    namespace fs = std::filesystem;
    std::error_code ec;
    fs::permissions(path_, fs::perms::owner_all, fs::perm_options::add, ec);
    for (auto it = fs::recursive_directory_iterator(path_, ec); !ec && it != fs::recursive_directory_iterator();
         it.increment(ec))
      if (it->is_directory(ec) && !it->is_symlink(ec))
        fs::permissions(it->path(), fs::perms::owner_all, fs::perm_options::add, ec);
    fs::remove_all(path_, ec);
  }
  ScratchDirectory(const ScratchDirectory&) = delete;
  ScratchDirectory&
  operator=(const ScratchDirectory&) = delete;

  /// The path of `name` inside the directory (nothing is created).
  std::string
  file(const std::string& name) const
  {
    return (std::filesystem::path(path_) / name).string();
  }
  const std::string&
  path() const
  {
    return path_;
  }
  /// Names of all entries (hidden ones included), sorted.
  std::vector<std::string>
  entries() const
  {
    std::vector<std::string> names;
    for (const auto& entry : std::filesystem::directory_iterator(path_))
      names.push_back(entry.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
  }

private:
  std::string path_;
};

} // namespace test
} // namespace pcl_pbmh
