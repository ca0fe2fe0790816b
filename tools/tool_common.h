/*
 * pcl_pbmh: conventions and helpers shared by every pcl_pbmh_* command-line tool.
 *
 * Header-only on purpose: the tools are thin programs and must not need another library target.
 * The conventions implemented here are documented in docs/TOOLS.md:
 *  - every tool takes -h / --help (usage with defaults), -quiet (errors only), -ascii (ASCII PCD);
 *  - errors are one line, "Error: <reason>", on stderr, and the exit code is 1;
 *  - inputs are validated before PCL reads them (a truncated or garbage PCD never crashes a tool);
 *  - outputs are written to a temporary file in the destination directory and renamed over the
 *    destination only on success, so a failed run never leaves a partial file nor touches an
 *    existing output; an output that is the same file as an input is refused; a symbolic link
 *    is followed (the link stays), and a device or FIFO (/dev/null, /dev/stdout) is written
 *    through, never replaced (see OutputTarget);
 *  - the input's fields are kept, in their order, and new fields are appended after them.
 */
#pragma once

#include <pcl/PCLPointCloud2.h>
#include <pcl/common/io.h>
#include <pcl/console/parse.h>
#include <pcl/console/print.h>
#include <pcl/console/time.h>
#include <pcl/conversions.h>
#include <pcl/io/pcd_io.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <pcl_pbmh/curvature_resolution.h>
#include <pcl_pbmh/laplace_operator.h>
#include <pcl_pbmh/point_laplacian.h>
#include <pcl_pbmh/process_memory.h>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <memory>
#include <mutex>
#include <sstream>
#include <string>
#include <system_error>
#include <vector>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

namespace pcl_pbmh {
namespace tools {

// ------------------------------------------------------------------------------------------------
// Progress console state (used by fail() and the progress lines below)
// ------------------------------------------------------------------------------------------------

namespace detail {

/** \brief What the progress lines of one tool run share: the tool's name (the "[tool]" prefix,
 *  set by parseCommonOptions from argv[0]), whether stderr is a terminal, and whether a
 *  carriage-return progress line is open there (it must be ended before any other stderr text). */
struct ProgressConsole
{
  std::string tool = "pcl_pbmh";
  bool tty = ::isatty(::fileno(stderr)) == 1;
  bool line_open = false;
  std::mutex mutex;
};

inline ProgressConsole&
progressConsole()
{
  static ProgressConsole console;
  return console;
}

/** \brief End an open terminal progress line, so that what follows starts on its own line. */
inline void
closeProgressLine()
{
  ProgressConsole& c = progressConsole();
  std::lock_guard<std::mutex> lock(c.mutex);
  if (c.line_open) {
    std::fputc('\n', stderr);
    c.line_open = false;
  }
}

} // namespace detail

// ------------------------------------------------------------------------------------------------
// Errors
// ------------------------------------------------------------------------------------------------

/** \brief Collapse a message to one line (newlines and tabs become spaces, trailing blanks cut),
 *  so every error a tool prints is exactly one line. */
inline std::string
oneLine(const std::string& message)
{
  std::string s = message;
  std::replace_if(s.begin(), s.end(), [](char c) { return c == '\n' || c == '\r' || c == '\t'; }, ' ');
  while (!s.empty() && s.back() == ' ')
    s.pop_back();
  return s;
}

/** \brief Print "Error: <message>" (one line) with pcl::console::print_error and return 1.
 *
 * Use as `return pcl_pbmh::tools::fail("...");` from main(): the exit code of every failing tool
 * is 1. Errors are printed even with -quiet.
 */
inline int
fail(const std::string& message)
{
  // print_error obeys the verbosity level; an error must always reach the user.
  if (!pcl::console::isVerbosityLevelEnabled(pcl::console::L_ERROR))
    pcl::console::setVerbosityLevel(pcl::console::L_ERROR);
  detail::closeProgressLine(); // the error starts its own line, even after a terminal progress line
  pcl::console::print_error("Error: %s\n", oneLine(message).c_str());
  return 1;
}

/** \brief Human-readable text of an errno value. */
inline std::string
errnoText(int err)
{
  return std::error_code(err, std::generic_category()).message();
}

// ------------------------------------------------------------------------------------------------
// Command-line conventions
// ------------------------------------------------------------------------------------------------

/** \brief Options every tool understands. */
struct CommonOptions
{
  bool help = false;  ///< -h or --help given: print usage (with defaults) and exit 0
  bool quiet = false; ///< -quiet: only errors are printed (no progress, no timings, no PCL warnings)
  bool ascii = false; ///< -ascii: write ASCII PCD instead of binary compressed
};

/** \brief The switches handled by parseCommonOptions(), for checkOptions(). */
inline std::vector<std::string>
commonSwitches()
{
  return {"-h", "--help", "-help", "-quiet", "-ascii"};
}

/** \brief Parse -h/--help, -quiet and -ascii. With -quiet the PCL console verbosity is lowered to
 *  L_ERROR, so PCL's own warnings are silenced too. */
inline CommonOptions
parseCommonOptions(int argc, char** argv)
{
  CommonOptions o;
  o.help = pcl::console::find_switch(argc, argv, "-h") || pcl::console::find_switch(argc, argv, "--help") ||
           pcl::console::find_switch(argc, argv, "-help");
  o.quiet = pcl::console::find_switch(argc, argv, "-quiet");
  o.ascii = pcl::console::find_switch(argc, argv, "-ascii");
  if (argc > 0 && argv[0] != nullptr)
    detail::progressConsole().tool = std::filesystem::path(argv[0]).filename().string();
  if (o.quiet)
    pcl::console::setVerbosityLevel(pcl::console::L_ERROR);
  return o;
}

/** \brief Whether argv[i] looks like an option ("-x", "--x") rather than a value or a file.
 *  Negative numbers ("-1", "-.5") are values, not options. */
inline bool
looksLikeOption(const char* arg)
{
  if (arg == nullptr || arg[0] != '-' || arg[1] == '\0')
    return false;
  const char c = arg[1];
  if ((c >= '0' && c <= '9') || c == '.')
    return false;
  return true;
}

/** \brief Reject unknown options, options missing their value and options given twice.
 *
 * pcl::console silently ignores what it does not know; a mistyped option would then run with the
 * default value. This makes a typo an error instead. An option given twice (`-n 5 -n 6`) is an
 * error too: which one wins would otherwise be a property of the parser, not of the command.
 * \param[in] value_options options followed by a value (e.g. "-n", "-seed")
 * \param[in] switches options without a value (commonSwitches() are always accepted)
 * \param[out] error one-line reason on failure
 */
inline bool
checkOptions(int argc,
             char** argv,
             const std::vector<std::string>& value_options,
             const std::vector<std::string>& switches,
             std::string& error)
{
  std::vector<std::string> all_switches = commonSwitches();
  all_switches.insert(all_switches.end(), switches.begin(), switches.end());
  std::vector<std::string> seen;
  const auto once = [&seen, &error](const std::string& option) {
    if (std::find(seen.begin(), seen.end(), option) != seen.end()) {
      error = "option " + option + " given twice";
      return false;
    }
    seen.push_back(option);
    return true;
  };
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (std::find(value_options.begin(), value_options.end(), a) != value_options.end()) {
      if (i + 1 >= argc) {
        error = "option " + a + " needs a value";
        return false;
      }
      if (!once(a))
        return false;
      ++i; // its value, whatever it looks like
      continue;
    }
    if (std::find(all_switches.begin(), all_switches.end(), a) != all_switches.end()) {
      if (!once(a))
        return false;
      continue;
    }
    if (looksLikeOption(argv[i])) {
      error = "unknown option " + a + " (see -h)";
      return false;
    }
  }
  return true;
}

/** \brief The positional arguments (neither options nor option values), in order. */
inline std::vector<std::string>
positionalArguments(int argc, char** argv, const std::vector<std::string>& value_options)
{
  std::vector<std::string> out;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (std::find(value_options.begin(), value_options.end(), a) != value_options.end()) {
      ++i;
      continue;
    }
    if (looksLikeOption(argv[i]))
      continue;
    out.push_back(a);
  }
  return out;
}

/** \brief Whether a path names a .pcd file (case-insensitive extension). */
inline bool
hasPcdExtension(const std::string& path)
{
  if (path.size() < 5)
    return false;
  std::string ext = path.substr(path.size() - 4);
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext == ".pcd";
}

/** \brief The start of every `TOOL IN.pcd OUT.pcd [options]` tool: -h (usage, exit 0), unknown or
 *  incomplete options, exactly two file arguments, an output named .pcd. Errors are printed
 *  (fail()).
 * \param[in] print_help prints the usage, given argv[0]
 * \param[out] common the common options (-quiet, -ascii)
 * \param[out] in_path, out_path the two file arguments
 * \param[out] exit_code when false is returned: what main() returns (0 after -h, 1 after an error)
 * \return true: go on */
inline bool
startInOutTool(int argc, char** argv, const std::vector<std::string>& value_options,
               const std::vector<std::string>& switches, void (*print_help)(const char*), CommonOptions& common,
               std::string& in_path, std::string& out_path, int& exit_code)
{
  common = parseCommonOptions(argc, argv);
  if (common.help) {
    print_help(argv[0]);
    exit_code = 0;
    return false;
  }
  std::string error;
  exit_code = 1;
  if (!checkOptions(argc, argv, value_options, switches, error)) {
    fail(error);
    return false;
  }
  const std::vector<std::string> pos = positionalArguments(argc, argv, value_options);
  if (pos.size() != 2) {
    fail("expected IN.pcd OUT.pcd, got " + std::to_string(pos.size()) + " file argument(s) (see -h)");
    return false;
  }
  in_path = pos[0];
  out_path = pos[1];
  if (!hasPcdExtension(out_path)) {
    fail(out_path + ": the output must be a .pcd file");
    return false;
  }
  return true;
}

/** \brief Index of the value of option `name` in argv (the last occurrence wins, as in
 *  pcl::console::parse_argument), or -1 if the option is absent or has no value. */
inline int
optionValueIndex(int argc, char** argv, const std::string& name)
{
  int found = -1;
  for (int i = 1; i + 1 < argc; ++i)
    if (name == argv[i])
      found = i + 1;
  return found;
}

/** \brief Result of parsing one option. */
enum class ParseResult {
  kAbsent, ///< option not given: the default stays
  kOk,     ///< parsed and in range
  kError,  ///< given but malformed or out of range (see error)
};

/** \brief Parse a double option strictly (the whole value must be a finite number in [min, max]).
 *
 * pcl::console::parse_argument uses atof, which turns "abc" into 0; this does not.
 */
inline ParseResult
parseDouble(int argc, char** argv, const std::string& name, double& value, double min, double max, std::string& error)
{
  const int i = optionValueIndex(argc, argv, name);
  if (i < 0)
    return ParseResult::kAbsent;
  const char* s = argv[i];
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(s, &end);
  if (end == s || *end != '\0' || errno == ERANGE || !std::isfinite(v)) {
    error = "option " + name + ": '" + s + "' is not a number";
    return ParseResult::kError;
  }
  if (v < min || v > max) {
    std::ostringstream os;
    os << "option " << name << ": " << s << " is out of range [" << min << ", " << max << "]";
    error = os.str();
    return ParseResult::kError;
  }
  value = v;
  return ParseResult::kOk;
}

/** \brief Parse an integer option strictly (decimal, whole value, in [min, max]). */
inline ParseResult
parseInt64(int argc,
           char** argv,
           const std::string& name,
           std::int64_t& value,
           std::int64_t min,
           std::int64_t max,
           std::string& error)
{
  const int i = optionValueIndex(argc, argv, name);
  if (i < 0)
    return ParseResult::kAbsent;
  const char* s = argv[i];
  char* end = nullptr;
  errno = 0;
  const long long v = std::strtoll(s, &end, 10);
  if (end == s || *end != '\0' || errno == ERANGE) {
    error = "option " + name + ": '" + s + "' is not an integer";
    return ParseResult::kError;
  }
  if (v < min || v > max) {
    error = "option " + name + ": " + s + " is out of range [" + std::to_string(min) + ", " +
            std::to_string(max) + "]";
    return ParseResult::kError;
  }
  value = v;
  return ParseResult::kOk;
}

/** \brief Parse an unsigned 64-bit option (e.g. a seed) strictly: decimal, no sign. */
inline ParseResult
parseUInt64(int argc, char** argv, const std::string& name, std::uint64_t& value, std::string& error)
{
  const int i = optionValueIndex(argc, argv, name);
  if (i < 0)
    return ParseResult::kAbsent;
  const char* s = argv[i];
  char* end = nullptr;
  errno = 0;
  const unsigned long long v = std::strtoull(s, &end, 10);
  if (end == s || *end != '\0' || errno == ERANGE || s[0] == '-' || s[0] == '+') {
    error = "option " + name + ": '" + s + "' is not a non-negative integer";
    return ParseResult::kError;
  }
  value = v;
  return ParseResult::kOk;
}

/** \brief Parse a string option; kAbsent if not given. */
inline ParseResult
parseString(int argc, char** argv, const std::string& name, std::string& value)
{
  const int i = optionValueIndex(argc, argv, name);
  if (i < 0)
    return ParseResult::kAbsent;
  value = argv[i];
  return ParseResult::kOk;
}

// ------------------------------------------------------------------------------------------------
// Console verbosity guard (so PCL's own messages do not replace our one-line reason)
// ------------------------------------------------------------------------------------------------

/** \brief Lowers the PCL console verbosity for a scope and restores it afterwards.
 *
 * Used around PCL's PCD reader: it prints its own, sometimes misleading, errors for bad files;
 * the tool prints one clear reason instead. With -verbose/-debug level already set (L_DEBUG or
 * more) PCL's messages are kept, which helps diagnosing odd files.
 */
class ScopedVerbosity
{
public:
  explicit ScopedVerbosity(pcl::console::VERBOSITY_LEVEL level) : saved_(pcl::console::getVerbosityLevel())
  {
    if (saved_ < pcl::console::L_DEBUG)
      pcl::console::setVerbosityLevel(level);
  }
  ~ScopedVerbosity() { pcl::console::setVerbosityLevel(saved_); }
  ScopedVerbosity(const ScopedVerbosity&) = delete;
  ScopedVerbosity&
  operator=(const ScopedVerbosity&) = delete;

private:
  pcl::console::VERBOSITY_LEVEL saved_;
};

// ------------------------------------------------------------------------------------------------
// Fields
// ------------------------------------------------------------------------------------------------

/** \brief Index of field `name` in cloud.fields, or -1. */
inline int
fieldIndex(const pcl::PCLPointCloud2& cloud, const std::string& name)
{
  for (std::size_t i = 0; i < cloud.fields.size(); ++i)
    if (cloud.fields[i].name == name)
      return static_cast<int>(i);
  return -1;
}

/** \brief Whether the cloud has a field called `name`. */
inline bool
hasField(const pcl::PCLPointCloud2& cloud, const std::string& name)
{
  return fieldIndex(cloud, name) >= 0;
}

/** \brief Whether the cloud has normal_x, normal_y and normal_z. */
inline bool
hasNormals(const pcl::PCLPointCloud2& cloud)
{
  return hasField(cloud, "normal_x") && hasField(cloud, "normal_y") && hasField(cloud, "normal_z");
}

/** \brief Size in bytes of a PCLPointField datatype, 0 for an unknown one (PCL reads a TYPE/SIZE
 *  pair PCD does not define, e.g. "TYPE D" or "SIZE 3", as such). */
inline std::size_t
datatypeSize(std::uint8_t datatype)
{
  switch (datatype) {
  case pcl::PCLPointField::BOOL:
  case pcl::PCLPointField::INT8:
  case pcl::PCLPointField::UINT8: return 1;
  case pcl::PCLPointField::INT16:
  case pcl::PCLPointField::UINT16: return 2;
  case pcl::PCLPointField::INT32:
  case pcl::PCLPointField::UINT32:
  case pcl::PCLPointField::FLOAT32: return 4;
  case pcl::PCLPointField::INT64:
  case pcl::PCLPointField::UINT64:
  case pcl::PCLPointField::FLOAT64: return 8;
  default: return 0;
  }
}

/** \brief Number of points of a cloud (width x height), 64-bit. */
inline std::uint64_t
pointCount(const pcl::PCLPointCloud2& cloud)
{
  return static_cast<std::uint64_t>(cloud.width) * static_cast<std::uint64_t>(cloud.height);
}

/** \brief Check that a cloud's layout is self-consistent: data holds width x height points of
 *  point_step bytes, every field fits inside a point. */
inline bool
checkLayout(const pcl::PCLPointCloud2& cloud, std::string& error)
{
  const std::uint64_t n = pointCount(cloud);
  if (cloud.fields.empty() && cloud.data.empty())
    return true; // a bare cloud (only width x height), e.g. before the first appendFields()
  if (cloud.point_step == 0 && n > 0) {
    error = "cloud has a zero point step";
    return false;
  }
  if (static_cast<std::uint64_t>(cloud.row_step) * cloud.height != cloud.data.size() ||
      static_cast<std::uint64_t>(cloud.point_step) * n != cloud.data.size()) {
    error = "cloud data size (" + std::to_string(cloud.data.size()) + " bytes) does not match " +
            std::to_string(n) + " points of " + std::to_string(cloud.point_step) + " bytes";
    return false;
  }
  for (const auto& f : cloud.fields) {
    const std::size_t sz = datatypeSize(f.datatype);
    if (sz == 0) {
      error = "field '" + f.name + "' has an unknown data type";
      return false;
    }
    if (static_cast<std::uint64_t>(f.offset) + sz * std::max<std::uint32_t>(f.count, 1) > cloud.point_step) {
      error = "field '" + f.name + "' lies outside the point";
      return false;
    }
  }
  return true;
}

/** \brief Read element 0 of field `name` of every point as double, whatever its stored type.
 * \param[out] values N values (NaN stays NaN)
 * \return false (with error) if the field is missing or the layout is inconsistent
 */
inline bool
getFieldAsDouble(const pcl::PCLPointCloud2& cloud,
                 const std::string& name,
                 std::vector<double>& values,
                 std::string& error)
{
  const int fi = fieldIndex(cloud, name);
  if (fi < 0) {
    error = "cloud has no field '" + name + "'";
    return false;
  }
  if (!checkLayout(cloud, error))
    return false;
  const pcl::PCLPointField& f = cloud.fields[fi];
  const std::size_t n = static_cast<std::size_t>(pointCount(cloud));
  values.resize(n);
  const std::uint8_t* base = cloud.data.data() + f.offset;
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint8_t* p = base + i * cloud.point_step;
    double v = 0.0;
    // memcpy, not reinterpret_cast: PCD data need not be aligned for the field's type.
    switch (f.datatype) {
    case pcl::PCLPointField::BOOL: { std::uint8_t x; std::memcpy(&x, p, 1); v = x != 0 ? 1.0 : 0.0; break; }
    case pcl::PCLPointField::INT8: { std::int8_t x; std::memcpy(&x, p, 1); v = x; break; }
    case pcl::PCLPointField::UINT8: { std::uint8_t x; std::memcpy(&x, p, 1); v = x; break; }
    case pcl::PCLPointField::INT16: { std::int16_t x; std::memcpy(&x, p, 2); v = x; break; }
    case pcl::PCLPointField::UINT16: { std::uint16_t x; std::memcpy(&x, p, 2); v = x; break; }
    case pcl::PCLPointField::INT32: { std::int32_t x; std::memcpy(&x, p, 4); v = x; break; }
    case pcl::PCLPointField::UINT32: { std::uint32_t x; std::memcpy(&x, p, 4); v = x; break; }
    // 64-bit integers: exact up to 2^53 (larger ones, e.g. timestamps in ns, round to 2^-53 of their value)
    case pcl::PCLPointField::INT64: { std::int64_t x; std::memcpy(&x, p, 8); v = static_cast<double>(x); break; }
    case pcl::PCLPointField::UINT64: { std::uint64_t x; std::memcpy(&x, p, 8); v = static_cast<double>(x); break; }
    case pcl::PCLPointField::FLOAT32: { float x; std::memcpy(&x, p, 4); v = x; break; }
    case pcl::PCLPointField::FLOAT64: { std::memcpy(&v, p, 8); break; }
    default: break;
    }
    values[i] = v;
  }
  return true;
}

/** \brief x, y, z of every point as a 3 x N double matrix (input units; NaN points stay NaN). */
inline bool
toMatrix3Xd(const pcl::PCLPointCloud2& cloud, Eigen::Matrix3Xd& points, std::string& error)
{
  std::vector<double> c[3];
  const char* names[3] = {"x", "y", "z"};
  for (int k = 0; k < 3; ++k)
    if (!getFieldAsDouble(cloud, names[k], c[k], error))
      return false;
  points.resize(3, static_cast<Eigen::Index>(c[0].size()));
  for (std::size_t i = 0; i < c[0].size(); ++i)
    points.col(static_cast<Eigen::Index>(i)) << c[0][i], c[1][i], c[2][i];
  return true;
}

/** \brief Bounding box of the finite columns of a 3 x N matrix (lo = +inf, hi = -inf without one). */
struct FiniteBox
{
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = Eigen::Vector3d::Constant(-std::numeric_limits<double>::infinity());
  /// Largest side (-inf without a finite column, inf for a side that overflows).
  double extent() const { return (hi - lo).maxCoeff(); }
};

inline FiniteBox
finiteBox(const Eigen::Matrix3Xd& points)
{
  FiniteBox box;
  for (Eigen::Index i = 0; i < points.cols(); ++i)
    if (points.col(i).allFinite()) {
      box.lo = box.lo.cwiseMin(points.col(i));
      box.hi = box.hi.cwiseMax(points.col(i));
    }
  return box;
}

/** \brief The point the tools subtract from x, y, z before PCL's point types hold them as float,
 *  and add back to the positions of the result (LaplaceOperator::points).
 *
 *  Float keeps 24 bits, so a cloud far from the origin (a scan in georeferenced coordinates,
 *  |p| ~ 1e6) would be rounded to a grid comparable to its point spacing, although the file holds
 *  the coordinates as double. Everything the tools compute from positions is translation
 *  invariant, so they compute relative to this origin instead. Per axis: 0 when the centre c of
 *  the finite points' bounding box is within 2 g of 0, g the smallest power of two at least the
 *  box's largest side E; else c rounded to a multiple of g. On a moved axis every coordinate has
 *  |p| > 1.5 g > g >= |p - origin| (half the box's side plus half of g), so float's quantum at p - origin is
 *  at most the one at p: nothing is lost, not even for a file that stores float (its values shift
 *  exactly), and the rounding becomes relative to the cloud's size instead of its distance. A cloud
 *  around, at or near the origin (a box [0, 1]^3, say) gets exactly 0: its results do not change.
 *  \param[in] points 3 x N, input units; NaN columns ignored
 *  \return input units; 0 without two distinct finite points or when the box is not finite */
inline Eigen::Vector3d
floatOrigin(const Eigen::Matrix3Xd& points)
{
  const FiniteBox box = finiteBox(points);
  const double extent = box.extent(); // -inf without a finite point
  if (!(extent > 0.0) || !std::isfinite(extent) || !(0.5 * (box.lo + box.hi)).allFinite())
    return Eigen::Vector3d::Zero(); // nothing to resolve: no point, one position, or no finite box
  const double grid = std::exp2(std::ceil(std::log2(extent)));
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  for (int a = 0; a < 3; ++a) {
    const double centre = 0.5 * (box.lo(a) + box.hi(a));
    if (std::abs(centre) > 2.0 * grid)
      origin(a) = grid * std::round(centre / grid);
  }
  return origin.allFinite() ? origin : Eigen::Vector3d::Zero();
}

/** \brief Whether coordinates below float's normal range (|v| < FLT_MIN, 1.2e-38) may be stored
 *  as 0 in a cloud whose bounding box's largest side is `extent`: the change, under FLT_MIN, is
 *  then below float's quantum at the cloud's own size (extent x 2^-24), i.e. below what the cloud
 *  resolves anyway (a plane at z = 0 whose file holds z = 1e-40 round-off). A cloud that small
 *  itself (every coordinate subnormal) is refused instead: it must be rescaled. */
inline bool
subnormalCoordinatesAreNegligible(double extent)
{
  return extent >= std::ldexp(static_cast<double>(std::numeric_limits<float>::min()), 24);
}

namespace detail {

/** \brief One coordinate as PCL's point types store it (float). A finite value above float's range
 *  would become inf without a word, so it is refused: the cloud must be rescaled first
 *  (eigenvalues scale exactly as 1/s^2). A value below float's normal range would lose its digits
 *  (subnormal): it becomes 0 where that is below the cloud's resolution (flush_subnormal, see
 *  subnormalCoordinatesAreNegligible()), and is refused in a cloud that small. */
inline bool
coordinateToFloat(double v, bool flush_subnormal, std::size_t point, float& out, std::string& error)
{
  const double a = std::abs(v);
  const bool subnormal = a != 0.0 && a < static_cast<double>(std::numeric_limits<float>::min());
  if (std::isfinite(v) && (a > static_cast<double>(std::numeric_limits<float>::max()) ||
                           (subnormal && !flush_subnormal))) {
    char text[200];
    std::snprintf(text, sizeof(text),
                  "coordinate %.6g of point %zu is outside the range of float (%.3g to %.3g in magnitude), "
                  "which PCL's point types use: rescale the cloud",
                  v, point, static_cast<double>(std::numeric_limits<float>::min()),
                  static_cast<double>(std::numeric_limits<float>::max()));
    error = text;
    return false;
  }
  out = subnormal ? 0.0f : static_cast<float>(v);
  return true;
}

/** \brief One coordinate v - o as float: v itself must pass coordinateToFloat (the message names
 *  the value in the file), and v - o, computed in double, is rounded to float; a difference below
 *  float's normal range is far below the cloud's own resolution there and becomes 0. */
inline bool
shiftedCoordinateToFloat(double v, double o, bool flush_subnormal, std::size_t point, float& out, std::string& error)
{
  if (!coordinateToFloat(v, flush_subnormal, point, out, error))
    return false;
  if (o == 0.0)
    return true;
  const double shifted = v - o;
  out = std::abs(shifted) < static_cast<double>(std::numeric_limits<float>::min()) ? 0.0f
                                                                                    : static_cast<float>(shifted);
  return true;
}

/** \brief (x, y, z) - origin of point `point` into q (any PCL point type), each through
 *  shiftedCoordinateToFloat. */
template <typename PointT>
inline bool
setCoordinates(double x, double y, double z, const Eigen::Vector3d& origin, bool flush_subnormal, std::size_t point,
               PointT& q, std::string& error)
{
  return shiftedCoordinateToFloat(x, origin(0), flush_subnormal, point, q.x, error) &&
         shiftedCoordinateToFloat(y, origin(1), flush_subnormal, point, q.y, error) &&
         shiftedCoordinateToFloat(z, origin(2), flush_subnormal, point, q.z, error);
}

} // namespace detail

/** \brief pcl::PointCloud<pcl::PointXYZ> of width x height points from x, y, z as a 3 x N matrix
 *  (toMatrix3Xd()), each minus `origin` in double before the float cast (floatOrigin()). */
inline bool
toPointXYZ(const Eigen::Matrix3Xd& p, std::uint32_t width, std::uint32_t height, pcl::PointCloud<pcl::PointXYZ>& out,
           std::string& error, const Eigen::Vector3d& origin = Eigen::Vector3d::Zero())
{
  out.clear();
  out.resize(static_cast<std::size_t>(p.cols()));
  const bool flush = subnormalCoordinatesAreNegligible(finiteBox(p).extent());
  bool dense = true;
  for (Eigen::Index i = 0; i < p.cols(); ++i) {
    pcl::PointXYZ& q = out[static_cast<std::size_t>(i)];
    if (!detail::setCoordinates(p(0, i), p(1, i), p(2, i), origin, flush, static_cast<std::size_t>(i), q, error))
      return false;
    dense = dense && std::isfinite(q.x) && std::isfinite(q.y) && std::isfinite(q.z);
  }
  out.width = width;
  out.height = height;
  out.is_dense = dense;
  return true;
}

/** \brief Convert to pcl::PointCloud<pcl::PointXYZ>, whatever the stored type of x, y, z
 *  (pcl::fromPCLPointCloud2 silently leaves fields of another type unset, e.g. double x).
 *  \param[in] origin subtracted from every point in double before the float cast (floatOrigin()) */
inline bool
toPointXYZ(const pcl::PCLPointCloud2& cloud, pcl::PointCloud<pcl::PointXYZ>& out, std::string& error,
           const Eigen::Vector3d& origin = Eigen::Vector3d::Zero())
{
  Eigen::Matrix3Xd p;
  return toMatrix3Xd(cloud, p, error) && toPointXYZ(p, cloud.width, cloud.height, out, error, origin);
}

/** \brief Convert to pcl::PointCloud<pcl::PointNormal>; requires normal_x/y/z (curvature is copied
 *  when present, else 0). Normals are taken as stored (not renormalised).
 *  \param[in] points the cloud's x, y, z (toMatrix3Xd(cloud)), passed by a caller that holds them
 *  \param[in] origin subtracted from every point in double before the float cast (floatOrigin()) */
inline bool
toPointNormal(const pcl::PCLPointCloud2& cloud, const Eigen::Matrix3Xd& p, pcl::PointCloud<pcl::PointNormal>& out,
              std::string& error, const Eigen::Vector3d& origin = Eigen::Vector3d::Zero())
{
  if (!hasNormals(cloud)) {
    error = "cloud has no normal_x, normal_y, normal_z fields";
    return false;
  }
  if (static_cast<std::uint64_t>(p.cols()) != pointCount(cloud)) {
    error = "x, y, z matrix has " + std::to_string(p.cols()) + " columns for " + std::to_string(pointCount(cloud)) +
            " points";
    return false;
  }
  const bool flush = subnormalCoordinatesAreNegligible(finiteBox(p).extent());
  const char* names[7] = {"x", "y", "z", "normal_x", "normal_y", "normal_z", "curvature"};
  std::vector<double> c[7];
  for (int k = 3; k < 6; ++k)
    if (!getFieldAsDouble(cloud, names[k], c[k], error))
      return false;
  if (hasField(cloud, "curvature")) {
    if (!getFieldAsDouble(cloud, "curvature", c[6], error))
      return false;
  }
  else
    c[6].assign(c[3].size(), 0.0);
  out.clear();
  out.resize(c[3].size());
  bool dense = true;
  for (std::size_t i = 0; i < c[3].size(); ++i) {
    pcl::PointNormal& q = out[i];
    const Eigen::Index col = static_cast<Eigen::Index>(i);
    if (!detail::setCoordinates(p(0, col), p(1, col), p(2, col), origin, flush, i, q, error))
      return false;
    q.normal_x = static_cast<float>(c[3][i]);
    q.normal_y = static_cast<float>(c[4][i]);
    q.normal_z = static_cast<float>(c[5][i]);
    q.curvature = static_cast<float>(c[6][i]);
    dense = dense && std::isfinite(q.x) && std::isfinite(q.y) && std::isfinite(q.z);
  }
  out.width = cloud.width;
  out.height = cloud.height;
  out.is_dense = dense;
  return true;
}

/** \brief toPointNormal() reading x, y, z from the cloud itself. */
inline bool
toPointNormal(const pcl::PCLPointCloud2& cloud, pcl::PointCloud<pcl::PointNormal>& out, std::string& error,
              const Eigen::Vector3d& origin = Eigen::Vector3d::Zero())
{
  Eigen::Matrix3Xd p;
  return toMatrix3Xd(cloud, p, error) && toPointNormal(cloud, p, out, error, origin);
}

namespace detail {

/** \brief Store v at p as integer type T if v is finite, integral and in T's range. The upper
 *  bound is max + 1 exclusive: for 64-bit T, max rounds up to 2^63 (2^64) in double, so
 *  `v <= max` would let 2^63 through, whose conversion is undefined. */
template <typename T>
inline bool
storeInteger(double v, std::uint8_t* p)
{
  if (!(std::isfinite(v) && v == std::floor(v) && v >= static_cast<double>(std::numeric_limits<T>::min()) &&
        v < static_cast<double>(std::numeric_limits<T>::max()) + 1.0))
    return false;
  const T x = static_cast<T>(v);
  std::memcpy(p, &x, sizeof(T)); // memcpy: PCD data need not be aligned for T
  return true;
}

/** \brief Store v at p as a value of PCL datatype `datatype`. FLOAT32 rounds, FLOAT64 is exact,
 *  integer types need a finite integral v inside the type's range. Returns false if v does not fit. */
inline bool
storeAs(std::uint8_t datatype, double v, std::uint8_t* p)
{
  switch (datatype) {
  case pcl::PCLPointField::FLOAT32: {
    const float x = static_cast<float>(v);
    std::memcpy(p, &x, 4);
    return true;
  }
  case pcl::PCLPointField::FLOAT64: std::memcpy(p, &v, 8); return true;
  case pcl::PCLPointField::INT8: return storeInteger<std::int8_t>(v, p);
  case pcl::PCLPointField::UINT8: return storeInteger<std::uint8_t>(v, p);
  case pcl::PCLPointField::INT16: return storeInteger<std::int16_t>(v, p);
  case pcl::PCLPointField::UINT16: return storeInteger<std::uint16_t>(v, p);
  case pcl::PCLPointField::INT32: return storeInteger<std::int32_t>(v, p);
  case pcl::PCLPointField::UINT32: return storeInteger<std::uint32_t>(v, p);
  case pcl::PCLPointField::INT64: return storeInteger<std::int64_t>(v, p);
  case pcl::PCLPointField::UINT64: return storeInteger<std::uint64_t>(v, p);
  case pcl::PCLPointField::BOOL: {
    if (!(v == 0.0 || v == 1.0))
      return false;
    const std::uint8_t x = v == 1.0 ? 1 : 0;
    std::memcpy(p, &x, 1);
    return true;
  }
  default: return false;
  }
}

/** \brief PCD type letter and size of a datatype, for messages ("F4", "I4", ...). */
inline std::string
datatypeName(std::uint8_t datatype)
{
  switch (datatype) {
  case pcl::PCLPointField::INT8: return "I1";
  case pcl::PCLPointField::UINT8: return "U1";
  case pcl::PCLPointField::INT16: return "I2";
  case pcl::PCLPointField::UINT16: return "U2";
  case pcl::PCLPointField::INT32: return "I4";
  case pcl::PCLPointField::UINT32: return "U4";
  case pcl::PCLPointField::INT64: return "I8";
  case pcl::PCLPointField::UINT64: return "U8";
  case pcl::PCLPointField::BOOL: return "B1";
  case pcl::PCLPointField::FLOAT32: return "F4";
  case pcl::PCLPointField::FLOAT64: return "F8";
  default: return "unknown";
  }
}

} // namespace detail

/** \brief Append (or replace) scalar fields on a cloud, keeping every other input field.
 *
 * The result keeps the input's fields in their order, packed (padding bytes dropped), followed by
 * the new fields in the given order, all of type `datatype`, COUNT 1.
 * \param[in,out] cloud the cloud; on success it holds its old fields plus the new ones
 * \param[in] names F field names (e.g. "h0", "h1", "area"); a name that already exists is replaced
 * \param[in] values N x F matrix, row i = point i (N = width x height of the cloud). Doubles hold
 *            every value of every PCD type exactly (32-bit integers included)
 * \param[in] datatype any pcl::PCLPointField type: FLOAT32 (values rounded), FLOAT64, an integer
 *            type (INT8 ... UINT64), for which every value must be integral and in range (status
 *            codes, counts), or BOOL (0 or 1); NaN does not fit an integer field
 * \param[out] error one-line reason on failure (cloud unchanged)
 */
inline bool
appendFields(pcl::PCLPointCloud2& cloud,
             const std::vector<std::string>& names,
             const Eigen::MatrixXd& values,
             std::uint8_t datatype,
             std::string& error)
{
  const std::size_t sz = datatypeSize(datatype);
  if (sz == 0) {
    error = "appendFields: unknown datatype " + std::to_string(datatype);
    return false;
  }
  const std::uint64_t n = pointCount(cloud);
  if (static_cast<std::uint64_t>(values.rows()) != n || static_cast<std::size_t>(values.cols()) != names.size()) {
    error = "appendFields: values are " + std::to_string(values.rows()) + " x " + std::to_string(values.cols()) +
            ", expected " + std::to_string(n) + " x " + std::to_string(names.size());
    return false;
  }
  if (names.empty())
    return true;
  for (std::size_t k = 0; k < names.size(); ++k) {
    if (names[k].empty() || names[k].find_first_of(" \t\r\n") != std::string::npos) {
      error = "appendFields: invalid field name '" + names[k] + "'";
      return false;
    }
    for (std::size_t j = 0; j < k; ++j)
      if (names[j] == names[k]) {
        error = "appendFields: duplicate field name '" + names[k] + "'";
        return false;
      }
  }
  if (!checkLayout(cloud, error))
    return false;
  // Output layout: the input's fields in their order (minus those being replaced), packed, then
  // the new fields. Done here rather than with pcl::concatenateFields, which puts the second
  // cloud's fields first (new fields before x, y, z in the PCD header and in pcl_viewer's keys)
  // and keeps an old field when its type differs from the new one.
  pcl::PCLPointCloud2 out;
  out.header = cloud.header;
  out.width = cloud.width;
  out.height = cloud.height;
  out.is_bigendian = cloud.is_bigendian;
  out.is_dense = cloud.is_dense;
  std::vector<const pcl::PCLPointField*> kept;
  std::uint32_t step = 0;
  for (const auto& f : cloud.fields) {
    if (std::find(names.begin(), names.end(), f.name) != names.end())
      continue;
    pcl::PCLPointField g = f;
    g.offset = step;
    step += static_cast<std::uint32_t>(datatypeSize(f.datatype) * std::max<std::uint32_t>(f.count, 1));
    out.fields.push_back(g);
    kept.push_back(&f);
  }
  const std::uint32_t first_new = step;
  for (std::size_t k = 0; k < names.size(); ++k) {
    pcl::PCLPointField f;
    f.name = names[k];
    f.offset = step;
    f.datatype = datatype;
    f.count = 1;
    out.fields.push_back(f);
    step += static_cast<std::uint32_t>(sz);
  }
  out.point_step = step;
  out.row_step = step * out.width;
  out.data.resize(static_cast<std::size_t>(n) * step);
  for (std::size_t i = 0; i < n; ++i) {
    std::uint8_t* dst = out.data.data() + i * step;
    for (std::size_t k = 0; k < kept.size(); ++k) {
      const std::size_t len = datatypeSize(kept[k]->datatype) * std::max<std::uint32_t>(kept[k]->count, 1);
      std::memcpy(dst + out.fields[k].offset, cloud.data.data() + i * cloud.point_step + kept[k]->offset, len);
    }
    for (std::size_t k = 0; k < names.size(); ++k) {
      const double v = values(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(k));
      if (!detail::storeAs(datatype, v, dst + first_new + k * sz)) {
        std::ostringstream os;
        os << "appendFields: value " << v << " of field '" << names[k] << "' at point " << i << " does not fit type "
           << detail::datatypeName(datatype);
        error = os.str();
        return false;
      }
    }
  }
  cloud = std::move(out);
  return true;
}

/** \brief Build a PCLPointCloud2 from a PointCloud<PointT> (pcl::toPCLPointCloud2). */
template <typename PointT>
inline pcl::PCLPointCloud2
toCloud2(const pcl::PointCloud<PointT>& cloud)
{
  pcl::PCLPointCloud2 out;
  pcl::toPCLPointCloud2(cloud, out);
  return out;
}

// ------------------------------------------------------------------------------------------------
// Loading
// ------------------------------------------------------------------------------------------------

/** \brief Check the point count a PCD header claims against the size of the file, before PCL reads
 *  the header: pcl::PCDReader::readHeader allocates POINTS x point_step bytes for the data at
 *  once, so a 200-byte file claiming 4e9 points would ask for 48 GB (found by the ASan run) and be
 *  killed or zero-fill that much memory. The header text is scanned here (SIZE, COUNT, WIDTH,
 *  HEIGHT, POINTS, DATA); the data must fit the file: binary n x point_step bytes, ASCII at least
 *  two characters per point, binary_compressed at most 128x smaller than its raw size (LZF, PCL's
 *  compressor, cannot reach 100:1: a back reference of at most 264 bytes costs 3 bytes).
 *  Returns true when the claim fits or the header cannot be read (readHeader then says why);
 *  false for a DATA line that names no PCD data format.
 */
inline bool
headerFitsFile(const std::string& path, std::uintmax_t file_size, std::string& error)
{
  std::ifstream in(path, std::ios::binary);
  std::string line, data;
  std::uint64_t point_step = 0, width = 0, height = 1, points = 0;
  bool have_points = false;
  std::vector<std::uint64_t> sizes, counts;
  for (int lines = 0; lines < 64 && data.empty() && std::getline(in, line); ++lines) {
    std::istringstream words(line);
    std::string key;
    words >> key;
    std::uint64_t value = 0;
    if (key == "SIZE" || key == "COUNT") {
      std::vector<std::uint64_t>& list = key == "SIZE" ? sizes : counts;
      while (words >> value)
        list.push_back(value);
    }
    else if (key == "WIDTH")
      words >> width;
    else if (key == "HEIGHT")
      words >> height;
    else if (key == "POINTS") {
      have_points = static_cast<bool>(words >> points);
    }
    else if (key == "DATA")
      words >> data;
  }
  if (data.empty() || sizes.empty())
    return true;
  for (std::size_t i = 0; i < sizes.size(); ++i)
    point_step += std::min<std::uint64_t>(sizes[i], 1u << 16) *
                  std::min<std::uint64_t>(i < counts.size() ? std::max<std::uint64_t>(counts[i], 1) : 1, 1u << 24);
  const long double n = have_points ? static_cast<long double>(points)
                                    : static_cast<long double>(width) * static_cast<long double>(height);
  long double needed = 0.0L;
  if (data == "ascii")
    needed = 2.0L * n;
  else if (data == "binary")
    needed = n * static_cast<long double>(point_step);
  else if (data == "binary_compressed")
    needed = n * static_cast<long double>(point_step) / 128.0L;
  else {
    // PCL's reader takes any other word for ascii.
    error = path + ": not a valid PCD file (DATA '" + oneLine(data.substr(0, 32)) +
            "' is not ascii, binary or binary_compressed)";
    return false;
  }
  if (needed > static_cast<long double>(file_size)) {
    error = path + ": corrupt or truncated PCD file (header says " + std::to_string(static_cast<unsigned long long>(n)) +
            " points, more than its " + std::to_string(file_size) + " bytes can hold)";
    return false;
  }
  return true;
}

/** \brief The sensor pose of a PCD file (its VIEWPOINT line), which PCLPointCloud2 does not hold:
 *  the tools read it with the cloud and write it with their output, so a scan keeps its sensor
 *  position. */
struct SensorPose
{
  Eigen::Vector4f origin = Eigen::Vector4f::Zero();
  Eigen::Quaternionf orientation = Eigen::Quaternionf::Identity();
};

namespace detail {

/** \brief Whether one value of an ASCII PCD data line is a number of PCL datatype `datatype`: the
 *  whole token must parse (strtod / strtoll / strtoull), a float may be nan or inf (PCL writes
 *  NaN as "nan"), an integer must be inside its type's range. */
inline bool
asciiValueFits(const std::string& token, std::uint8_t datatype)
{
  const char* begin = token.c_str();
  char* end = nullptr;
  errno = 0;
  if (datatype == pcl::PCLPointField::FLOAT32 || datatype == pcl::PCLPointField::FLOAT64) {
    (void)std::strtod(begin, &end);
    return end == begin + token.size() && !token.empty(); // overflow to inf is PCL's reading too
  }
  const bool is_signed = datatype == pcl::PCLPointField::INT8 || datatype == pcl::PCLPointField::INT16 ||
                         datatype == pcl::PCLPointField::INT32 || datatype == pcl::PCLPointField::INT64;
  const std::size_t bytes = datatypeSize(datatype);
  if (bytes == 0 || token.empty())
    return false;
  if (is_signed) {
    const long long v = std::strtoll(begin, &end, 10);
    const long long hi = bytes >= 8 ? std::numeric_limits<long long>::max() : (1LL << (8 * bytes - 1)) - 1;
    return end == begin + token.size() && errno != ERANGE && v >= -hi - 1 && v <= hi;
  }
  if (token[0] == '-')
    return token == "-0";
  const unsigned long long v = std::strtoull(begin, &end, 10);
  const unsigned long long hi = datatype == pcl::PCLPointField::BOOL ? 1ULL
                                : bytes >= 8                        ? ~0ULL
                                                                    : (1ULL << (8 * bytes)) - 1;
  return end == begin + token.size() && errno != ERANGE && v <= hi;
}

} // namespace detail

/** \brief Load a PCD file into a PCLPointCloud2, validating it first.
 *
 * Fails, with a one-line reason, for: a missing path, a directory, an unreadable file, a file that
 * is not a PCD (bad header), a binary or binary-compressed file shorter than its header says
 * (truncated), a corrupt compressed block, a cloud without x, y and z, and an empty cloud.
 * PCL's reader can throw or read out of bounds on truncated data, so the sizes are checked here
 * before it runs, and anything it throws is caught. PCL's own console messages are silenced
 * during the read (unless the verbosity is L_DEBUG or higher) so the reason printed is ours.
 *
 * \param[in] path file name
 * \param[out] out the cloud (unchanged on failure)
 * \param[out] error reason on failure, starting with the path
 * \param[out] pose optional: the file's VIEWPOINT (unchanged on failure)
 */
inline bool
loadCloud(const std::string& path, pcl::PCLPointCloud2& out, std::string& error, SensorPose* pose = nullptr)
{
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (ec || !fs::exists(st)) {
    error = path + ": no such file";
    return false;
  }
  if (fs::is_directory(st)) {
    error = path + ": is a directory, not a PCD file";
    return false;
  }
  if (!fs::is_regular_file(st)) {
    error = path + ": not a regular file";
    return false;
  }
  const std::uintmax_t file_size = fs::file_size(path, ec);
  if (ec) {
    error = path + ": cannot read its size (" + ec.message() + ")";
    return false;
  }
  {
    std::ifstream probe(path, std::ios::binary);
    if (!probe) {
      error = path + ": cannot open for reading (" + errnoText(errno) + ")";
      return false;
    }
    char c;
    if (!probe.get(c)) {
      error = path + ": empty file, not a PCD";
      return false;
    }
  }

  if (!headerFitsFile(path, file_size, error))
    return false;

  ScopedVerbosity silence(pcl::console::L_ALWAYS);
  pcl::PCDReader reader;
  pcl::PCLPointCloud2 header;
  Eigen::Vector4f origin;
  Eigen::Quaternionf orientation;
  int version = 0, data_type = 0;
  unsigned int data_idx = 0;
  try {
    if (reader.readHeader(path, header, origin, orientation, version, data_type, data_idx) < 0) {
      error = path + ": not a valid PCD file (unreadable header)";
      return false;
    }
  }
  catch (const std::exception& e) {
    error = path + ": not a valid PCD file (" + oneLine(e.what()) + ")";
    return false;
  }
  catch (...) {
    error = path + ": not a valid PCD file (unreadable header)";
    return false;
  }
  const std::uint64_t n = pointCount(header);
  if (!hasField(header, "x") || !hasField(header, "y") || !hasField(header, "z")) {
    error = path + ": cloud has no x, y, z fields";
    return false;
  }
  if (n == 0) {
    error = path + ": empty cloud (0 points)";
    return false;
  }
  for (const pcl::PCLPointField& field : header.fields)
    if (datatypeSize(field.datatype) == 0) { // PCL's reading of e.g. "TYPE D" or "SIZE 3"
      error = path + ": invalid PCD header (field " + oneLine(field.name) +
              " has a TYPE and SIZE PCD does not define: F 4 or 8, I or U 1, 2, 4 or 8, B 1)";
      return false;
    }
  if (header.point_step == 0) {
    error = path + ": invalid PCD header (zero-size points)";
    return false;
  }
  if (data_idx > file_size) {
    error = path + ": truncated PCD file (no data section)";
    return false;
  }
  const std::uint64_t available = file_size - data_idx;
  std::vector<std::pair<std::uint64_t, std::uint64_t>> exact_64bit_values; // (byte in data, value bits), ASCII only
  // n <= file size first, so the products below cannot overflow (point_step < 2^32).
  if (data_type == 0) {
    // ASCII: every point needs at least one character and a separator.
    if (n > available / 2 + 1) {
      error = path + ": truncated PCD file (header says " + std::to_string(n) + " points, the file is too short)";
      return false;
    }
    // PCL's ASCII reader accepts a last line with missing values (a file cut mid-line) and fills
    // the rest with zeros, reads a value that is not a number ("abc", "1.5.6") as 0 or its valid
    // prefix, wraps an integer outside its type, and ignores lines beyond POINTS: every data line
    // is checked here, its count of values and each value against its field's type. It also reads
    // 64-bit integers through atof (PCL 1.13's copyStringValue): 2^53 + 1 rounds, 2^64 - 1 wraps to
    // 0; their tokens are parsed here and written over PCL's values after its read.
    std::vector<std::uint8_t> token_type;
    std::vector<std::uint32_t> token_offset; // byte offset of the token's value in a point
    for (const auto& f : header.fields)
      for (std::uint32_t c = 0; c < std::max<std::uint32_t>(f.count, 1); ++c) {
        token_type.push_back(f.datatype);
        token_offset.push_back(f.offset + c * static_cast<std::uint32_t>(datatypeSize(f.datatype)));
      }
    const std::size_t values_per_point = token_type.size();
    std::ifstream in(path, std::ios::binary);
    in.seekg(static_cast<std::streamoff>(data_idx));
    std::string line;
    std::uint64_t lines = 0;
    std::vector<std::pair<std::size_t, std::size_t>> tokens; // (begin, length) in line
    while (std::getline(in, line)) {
      tokens.clear();
      for (std::size_t c = 0; c < line.size();) {
        while (c < line.size() && (line[c] == ' ' || line[c] == '\t' || line[c] == '\r'))
          ++c;
        const std::size_t begin = c;
        while (c < line.size() && line[c] != ' ' && line[c] != '\t' && line[c] != '\r')
          ++c;
        if (c > begin)
          tokens.emplace_back(begin, c - begin);
      }
      if (tokens.empty())
        continue; // PCL skips blank lines
      if (lines == n) {
        error = path + ": corrupt PCD file (more data lines than the header's " + std::to_string(n) + " points)";
        return false;
      }
      if (tokens.size() != values_per_point) {
        error = path + ": corrupt or truncated PCD file (data line " + std::to_string(lines + 1) + " has " +
                std::to_string(tokens.size()) + " values, expected " + std::to_string(values_per_point) + ")";
        return false;
      }
      for (std::size_t t = 0; t < tokens.size(); ++t) {
        const std::string value = line.substr(tokens[t].first, tokens[t].second);
        if (!detail::asciiValueFits(value, token_type[t])) {
          error = path + ": corrupt PCD file (data line " + std::to_string(lines + 1) + ", value " +
                  std::to_string(t + 1) + " '" + oneLine(value.substr(0, 32)) + "' is not a " +
                  detail::datatypeName(token_type[t]) + " number)";
          return false;
        }
        if (token_type[t] == pcl::PCLPointField::INT64 || token_type[t] == pcl::PCLPointField::UINT64) {
          std::uint64_t bits = 0;
          if (token_type[t] == pcl::PCLPointField::INT64) {
            const long long v = std::strtoll(value.c_str(), nullptr, 10);
            std::memcpy(&bits, &v, 8);
          }
          else
            bits = std::strtoull(value.c_str(), nullptr, 10); // "-0" is 0
          exact_64bit_values.push_back({lines * header.point_step + token_offset[t], bits});
        }
      }
      ++lines;
    }
    if (lines < n) {
      error = path + ": truncated PCD file (header says " + std::to_string(n) + " points, " +
              std::to_string(lines) + " data lines present)";
      return false;
    }
  }
  else if (data_type == 1) {
    if (n > available || n * header.point_step > available) {
      error = path + ": truncated PCD file (header says " + std::to_string(n) + " points of " +
              std::to_string(header.point_step) + " bytes, " + std::to_string(available) +
              " bytes of data present)";
      return false;
    }
  }
  else if (data_type == 2) {
    std::uint32_t sizes[2] = {0, 0};
    std::ifstream in(path, std::ios::binary);
    in.seekg(static_cast<std::streamoff>(data_idx));
    if (available < 8 || !in.read(reinterpret_cast<char*>(sizes), 8)) {
      error = path + ": truncated PCD file (compressed block header missing)";
      return false;
    }
    const std::uint64_t compressed = sizes[0], uncompressed = sizes[1];
    if (compressed + 8 > available) {
      error = path + ": truncated PCD file (compressed block of " + std::to_string(compressed) + " bytes, " +
              std::to_string(available - 8) + " present)";
      return false;
    }
    if (n > uncompressed || uncompressed != n * header.point_step) {
      error = path + ": corrupt PCD file (compressed block does not hold " + std::to_string(n) + " points)";
      return false;
    }
  }
  else {
    error = path + ": unknown PCD data type";
    return false;
  }

  pcl::PCLPointCloud2 cloud;
  int rc = -1;
  try {
    rc = reader.read(path, cloud, origin, orientation, version);
  }
  catch (const std::bad_alloc&) {
    error = path + ": out of memory while reading";
    return false;
  }
  catch (const std::exception& e) {
    error = path + ": corrupt PCD file (" + oneLine(e.what()) + ")";
    return false;
  }
  catch (...) {
    error = path + ": corrupt PCD file";
    return false;
  }
  if (rc < 0) {
    error = path + ": corrupt or truncated PCD file (PCL reader failed)";
    return false;
  }
  std::string layout_error;
  if (pointCount(cloud) == 0) {
    error = path + ": empty cloud (0 points)";
    return false;
  }
  if (!checkLayout(cloud, layout_error)) {
    error = path + ": corrupt PCD file (" + layout_error + ")";
    return false;
  }
  for (const auto& [byte, bits] : exact_64bit_values)
    if (byte + 8 <= cloud.data.size())
      std::memcpy(&cloud.data[byte], &bits, 8);
  out = std::move(cloud);
  if (pose) {
    pose->origin = origin;
    pose->orientation = orientation;
  }
  return true;
}

// ------------------------------------------------------------------------------------------------
// Atomic output
// ------------------------------------------------------------------------------------------------

/** \brief Whether two paths name the same existing file (same device and inode), or the same
 *  canonical path when the first does not exist yet. */
inline bool
sameFile(const std::string& a, const std::string& b)
{
  namespace fs = std::filesystem;
  if (a.empty() || b.empty())
    return false;
  std::error_code ec;
  if (fs::exists(a, ec) && fs::exists(b, ec)) {
    const bool eq = fs::equivalent(a, b, ec);
    return !ec && eq;
  }
  const fs::path ca = fs::weakly_canonical(a, ec);
  if (ec)
    return false;
  const fs::path cb = fs::weakly_canonical(b, ec);
  if (ec)
    return false;
  return ca == cb;
}

/** \brief Where an output path really writes.
 *
 * A symbolic link is followed: the link stays and the file it names is replaced (atomically,
 * like any output). A path that names an existing non-regular file (a character device such as
 * /dev/null, a FIFO, /dev/stdout on a pipe) is written through instead: renaming a file over it
 * would replace the device node or FIFO itself. */
struct OutputTarget
{
  std::string path;           ///< the file that gets replaced (the link's target for a symlink)
  bool write_through = false; ///< an existing device or FIFO: opened and written, never replaced
};

/** \brief Resolve `out` into an OutputTarget (see there). False, with a one-line reason, for an
 *  empty path, a directory, or a link that cannot be resolved. */
inline bool
resolveOutputTarget(const std::string& out, OutputTarget& target, std::string& error)
{
  namespace fs = std::filesystem;
  if (out.empty()) {
    error = "empty output path";
    return false;
  }
  std::error_code ec;
  const fs::file_status st = fs::status(out, ec); // follows links
  if (fs::is_directory(st)) {
    error = out + ": output is an existing directory";
    return false;
  }
  target = OutputTarget();
  if (fs::exists(st) && !fs::is_regular_file(st)) {
    target.path = out;
    target.write_through = true;
    return true;
  }
  target.path = out;
  if (fs::is_symlink(fs::symlink_status(out, ec))) {
    // An existing target: its canonical path. A dangling link: the path it names (as a shell's
    // `>` would create it), relative to the link's directory.
    fs::path resolved;
    if (fs::exists(st))
      resolved = fs::canonical(out, ec);
    else {
      fs::path named = fs::read_symlink(out, ec);
      if (!ec && named.is_relative())
        named = fs::path(out).parent_path() / named;
      if (!ec)
        resolved = fs::weakly_canonical(named, ec);
    }
    if (ec) {
      error = out + ": cannot resolve the symbolic link (" + ec.message() + ")";
      return false;
    }
    target.path = resolved.string();
  }
  return true;
}

/** \brief Whether `out` can be written: not one of `inputs` (same inode or canonical path), not
 *  a directory, its directory exists, is a directory and is writable, and an existing output is
 *  not write-protected (for a device or FIFO: it is writable itself; see OutputTarget). The tools
 *  call it for every output before any work, so that a long computation is not wasted on an
 *  output that cannot be written; saveCloudAtomic() and writeFileAtomic() call it again when they
 *  write.
 * \param[out] error one-line reason, starting with the output path */
inline bool
checkOutputPath(const std::string& out, const std::vector<std::string>& inputs, std::string& error)
{
  namespace fs = std::filesystem;
  if (out.empty()) {
    error = "empty output path";
    return false;
  }
  for (const auto& in : inputs)
    if (sameFile(out, in)) {
      error = out + ": output is the same file as input " + in + "; refusing to overwrite the input";
      return false;
    }
  OutputTarget target;
  if (!resolveOutputTarget(out, target, error))
    return false;
  if (target.write_through) {
    if (::access(out.c_str(), W_OK) != 0) {
      error = out + ": cannot write to it (" + errnoText(errno) + ")";
      return false;
    }
    return true;
  }
  std::error_code ec;
  fs::path dir = fs::path(target.path).parent_path();
  if (dir.empty())
    dir = ".";
  if (!fs::exists(dir, ec)) {
    error = out + ": output directory " + dir.string() + " does not exist";
    return false;
  }
  if (!fs::is_directory(dir, ec)) {
    error = out + ": " + dir.string() + " is not a directory";
    return false;
  }
  if (::access(dir.c_str(), W_OK) != 0) {
    error = out + ": cannot write to directory " + dir.string() + " (" + errnoText(errno) + ")";
    return false;
  }
  // The rename would replace a write-protected file too; its protection says it should stay.
  if (fs::exists(target.path, ec) && ::access(target.path.c_str(), W_OK) != 0) {
    error = out + ": the existing output is write-protected (" + errnoText(errno) + ")";
    return false;
  }
  return true;
}

namespace detail {

/** \brief Validate an output path and create a temporary file for it: beside the file it
 *  replaces (same file system, so the final rename is atomic), or in the system's temporary
 *  directory for a device or FIFO (whose own directory, e.g. /dev, is no place for it). */
inline bool
makeTemporaryBeside(const std::string& path,
                    const std::vector<std::string>& inputs,
                    std::string& tmp_path,
                    std::string& error)
{
  namespace fs = std::filesystem;
  if (!checkOutputPath(path, inputs, error))
    return false;
  OutputTarget target;
  if (!resolveOutputTarget(path, target, error))
    return false;
  std::error_code ec;
  fs::path dir = target.write_through ? fs::temp_directory_path(ec) : fs::path(target.path).parent_path();
  if (ec || dir.empty())
    dir = target.write_through ? fs::path("/tmp") : fs::path(".");
  // Hidden name, so that a crashed run's leftover does not look like an output.
  std::string tmpl = (dir / ("." + fs::path(target.path).filename().string() + ".tmpXXXXXX")).string();
  std::vector<char> buf(tmpl.begin(), tmpl.end());
  buf.push_back('\0');
  const int fd = ::mkstemp(buf.data());
  if (fd < 0) {
    error = path + ": cannot write to directory " + dir.string() + " (" + errnoText(errno) + ")";
    return false;
  }
  // mkstemp creates mode 0600; give the output the permissions a plain create would (0666 & ~umask).
  const mode_t mask = ::umask(0);
  ::umask(mask);
  (void)::fchmod(fd, 0666 & ~mask);
  ::close(fd);
  tmp_path = buf.data();
  return true;
}

/** \brief Copy the finished temporary into a device or FIFO (see OutputTarget). A FIFO without a
 *  reader is an error, not a wait: it is opened non-blocking first. */
inline bool
writeThrough(const std::string& tmp_path, const std::string& path, std::string& error)
{
  std::ifstream in(tmp_path, std::ios::binary);
  const int fd = ::open(path.c_str(), O_WRONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    const int err = errno;
    error = path + (err == ENXIO ? std::string(": no process reads this FIFO")
                                 : ": cannot open for writing (" + errnoText(err) + ")");
    return false;
  }
  const int flags = ::fcntl(fd, F_GETFL);
  if (flags >= 0)
    (void)::fcntl(fd, F_SETFL, flags & ~O_NONBLOCK);
  std::vector<char> chunk(1 << 16);
  bool ok = static_cast<bool>(in);
  while (ok && in) {
    in.read(chunk.data(), static_cast<std::streamsize>(chunk.size()));
    const char* p = chunk.data();
    std::size_t left = static_cast<std::size_t>(in.gcount());
    while (ok && left > 0) {
      const ssize_t written = ::write(fd, p, left);
      if (written < 0 && errno == EINTR)
        continue;
      if (written <= 0) {
        error = path + ": write failed (" + errnoText(errno) + ")";
        ok = false;
        break;
      }
      p += written;
      left -= static_cast<std::size_t>(written);
    }
  }
  if (::close(fd) != 0 && ok) {
    error = path + ": write failed on close (" + errnoText(errno) + ")";
    ok = false;
  }
  return ok;
}

/** \brief Rename the finished temporary over the destination (or, for a device or FIFO, write it
 *  there), then remove the temporary. */
inline bool
commitTemporary(const std::string& tmp_path, const std::string& path, std::string& error)
{
  OutputTarget target;
  if (!resolveOutputTarget(path, target, error)) {
    std::remove(tmp_path.c_str());
    return false;
  }
  if (target.write_through) {
    const bool ok = writeThrough(tmp_path, path, error);
    std::remove(tmp_path.c_str());
    return ok;
  }
  // Flush the data to disk before the rename, so a crash cannot leave an empty destination.
  const int fd = ::open(tmp_path.c_str(), O_RDONLY);
  if (fd >= 0) {
    (void)::fsync(fd);
    ::close(fd);
  }
  if (std::rename(tmp_path.c_str(), target.path.c_str()) != 0) {
    const int err = errno;
    std::remove(tmp_path.c_str());
    error = path + ": cannot replace the output file (" + errnoText(err) + ")";
    return false;
  }
  return true;
}

} // namespace detail

/** \brief Write a PCD file atomically.
 *
 * The cloud is written to a temporary file in the destination's directory and renamed over the
 * destination only when writing succeeded: on failure nothing is left behind and an existing
 * output is untouched.
 * \param[in] path destination
 * \param[in] cloud the cloud (its layout is validated first)
 * \param[in] ascii true: ASCII PCD (9 significant digits for float fields' round trip, 17 when the
 *            cloud has double fields); false: binary compressed (the default of every tool)
 * \param[in] inputs input files of the tool; an output that is the same file is refused
 * \param[out] error one-line reason on failure
 * \param[in] pose the VIEWPOINT written (the input's, from loadCloud(); default: origin, identity)
 */
inline bool
saveCloudAtomic(const std::string& path,
                const pcl::PCLPointCloud2& cloud,
                bool ascii,
                const std::vector<std::string>& inputs,
                std::string& error,
                const SensorPose& pose = SensorPose())
{
  if (!checkLayout(cloud, error)) {
    error = path + ": not written, " + error;
    return false;
  }
  std::string tmp;
  if (!detail::makeTemporaryBeside(path, inputs, tmp, error))
    return false;
  int rc = -1;
  {
    ScopedVerbosity silence(pcl::console::L_ALWAYS);
    try {
      pcl::PCDWriter writer;
      if (ascii) {
        bool has_double = false;
        for (const auto& f : cloud.fields)
          has_double = has_double || f.datatype == pcl::PCLPointField::FLOAT64;
        rc = writer.writeASCII(tmp, cloud, pose.origin, pose.orientation, has_double ? 17 : 9);
      }
      else
        rc = writer.writeBinaryCompressed(tmp, cloud, pose.origin, pose.orientation);
    }
    catch (const std::exception& e) {
      error = path + ": write failed (" + oneLine(e.what()) + ")";
      rc = -2;
    }
    catch (...) {
      rc = -2;
    }
  }
  if (rc != 0) {
    std::remove(tmp.c_str());
    if (rc != -2 || error.empty())
      error = path + ": write failed (PCL writer error; disk full or not writable?)";
    return false;
  }
  return detail::commitTemporary(tmp, path, error);
}

/** \brief saveCloudAtomic() with a single input path ("" = none). */
inline bool
saveCloudAtomic(const std::string& path,
                const pcl::PCLPointCloud2& cloud,
                bool ascii,
                const std::string& input_path,
                std::string& error,
                const SensorPose& pose = SensorPose())
{
  std::vector<std::string> inputs;
  if (!input_path.empty())
    inputs.push_back(input_path);
  return saveCloudAtomic(path, cloud, ascii, inputs, error, pose);
}

/** \brief Write any file (text, matrix, ...) atomically, like saveCloudAtomic().
 *
 * \param[in] path destination
 * \param[in] writer called once with a stream on the temporary file; returns false to abort (the
 *            destination is then untouched). A stream failure also aborts.
 * \param[in] inputs input files of the tool; an output that is the same file is refused
 * \param[out] error one-line reason on failure
 */
inline bool
writeFileAtomic(const std::string& path,
                const std::function<bool(std::ostream&)>& writer,
                const std::vector<std::string>& inputs,
                std::string& error)
{
  std::string tmp;
  if (!detail::makeTemporaryBeside(path, inputs, tmp, error))
    return false;
  bool ok = false;
  {
    std::ofstream os(tmp, std::ios::binary | std::ios::trunc);
    if (os) {
      try {
        ok = writer(os);
      }
      catch (const std::exception& e) {
        error = path + ": write failed (" + oneLine(e.what()) + ")";
      }
      os.flush();
      if (ok && !os) {
        ok = false;
        error = path + ": write failed (disk full or not writable?)";
      }
      os.close();
      if (ok && os.fail()) {
        ok = false;
        error = path + ": write failed on close";
      }
    }
    else
      error = path + ": cannot open temporary file " + tmp;
  }
  if (!ok) {
    std::remove(tmp.c_str());
    if (error.empty())
      error = path + ": not written (writer reported failure)";
    return false;
  }
  return detail::commitTemporary(tmp, path, error);
}

/** \brief writeFileAtomic() with a single input path ("" = none). */
inline bool
writeFileAtomic(const std::string& path,
                const std::function<bool(std::ostream&)>& writer,
                const std::string& input_path,
                std::string& error)
{
  std::vector<std::string> inputs;
  if (!input_path.empty())
    inputs.push_back(input_path);
  return writeFileAtomic(path, writer, inputs, error);
}

// ------------------------------------------------------------------------------------------------
// Progress and timing (stderr, so stdout stays free for data a tool may print)
// ------------------------------------------------------------------------------------------------


/** \brief Rate-limited progress of one long stage on stderr: "[tool] stage  43 %  1.2 s".
 *
 * On a terminal the line is rewritten in place (carriage return) at most every 0.25 s and ended
 * by finish(); otherwise (a log file, a pipe) one line is written at most every second. The time
 * is the stage's elapsed wall-clock time. update() may be called from many threads and as often
 * as wanted: it never blocks (a thread that finds another one printing skips). Nothing is printed
 * when quiet. Construct one per stage.
 */
class Progress
{
public:
  /** \param[in] stage name printed after the tool's name
   *  \param[in] total the amount of work that is 100 % (> 0)
   *  \param[in] quiet print nothing
   *  \param[in] interval_s minimal seconds between two prints; 0 = 0.25 s on a terminal, 1 s otherwise */
  Progress(std::string stage, double total, bool quiet, double interval_s = 0.0)
  : stage_(std::move(stage))
  , total_(total > 0 ? total : 1.0)
  , quiet_(quiet)
  , interval_(interval_s > 0.0 ? interval_s : (detail::progressConsole().tty ? 0.25 : 1.0))
  , start_(Clock::now())
  , last_(start_)
  {}

  /** \brief Report that `done` of `total` is finished (printed if the interval has passed). */
  void
  update(double done)
  {
    if (quiet_)
      return;
    std::unique_lock<std::mutex> lock(mutex_, std::try_to_lock);
    if (!lock.owns_lock())
      return;
    const Clock::time_point now = Clock::now();
    if (std::chrono::duration<double>(now - last_).count() < interval_)
      return;
    last_ = now;
    print(done, now, false);
  }

  /** \brief Print the current state now, whatever the interval (e.g. the 0 % line of a stage
   *  that reports nothing until it ends, such as a factorisation). */
  void
  show(double done = 0.0)
  {
    if (quiet_)
      return;
    std::lock_guard<std::mutex> lock(mutex_);
    last_ = Clock::now();
    print(done, last_, false);
  }

  /** \brief Print the final 100 % line (once), unless quiet; with only_if_shown, only when a line
   *  of this stage was printed before (a short stage then prints nothing at all). */
  void
  finish(bool only_if_shown = false)
  {
    if (quiet_ || finished_ || (only_if_shown && !shown_))
      return;
    std::lock_guard<std::mutex> lock(mutex_);
    finished_ = true;
    // A log line at 100 % was already written: do not repeat it (a terminal line is rewritten
    // once more, to end it).
    if (only_if_shown && last_done_ >= total_ && !detail::progressConsole().tty)
      return;
    print(total_, Clock::now(), true);
  }

  /** \brief A callback for library code that reports a fraction in [0, 1]. */
  std::function<void(double)>
  callback()
  {
    return [this](double fraction) { update(fraction * total_); };
  }

  /** \brief Seconds since construction. */
  double
  elapsed() const
  {
    return std::chrono::duration<double>(Clock::now() - start_).count();
  }

private:
  using Clock = std::chrono::steady_clock;
  void
  print(double done, Clock::time_point now, bool last)
  {
    double pct = 100.0 * done / total_;
    pct = std::min(100.0, std::max(0.0, pct));
    const double seconds = std::chrono::duration<double>(now - start_).count();
    detail::ProgressConsole& c = detail::progressConsole();
    std::lock_guard<std::mutex> lock(c.mutex);
    if (c.tty) {
      // Rewrite the line in place; erase what a longer previous line left (ANSI erase to end).
      std::fprintf(stderr, "\r[%s] %s %3.0f %%  %.1f s\033[K%s", c.tool.c_str(), stage_.c_str(), pct, seconds,
                   last ? "\n" : "");
      c.line_open = !last;
    }
    else
      std::fprintf(stderr, "[%s] %s %3.0f %%  %.1f s\n", c.tool.c_str(), stage_.c_str(), pct, seconds);
    std::fflush(stderr);
    shown_ = true;
    last_done_ = done;
  }

  std::string stage_;
  double total_;
  bool quiet_;
  double interval_;
  Clock::time_point start_, last_;
  std::mutex mutex_;
  bool finished_ = false;
  bool shown_ = false;
  double last_done_ = 0.0;
};

/** \brief Progress of a library computation that reports (stage, fraction) pairs, stage after
 *  stage (PointLaplacian, the eigen solver): one Progress per stage, a new stage name ends the
 *  previous stage (its 100 % line when any of its lines was shown). Call from one thread (the
 *  library reports on the calling thread). */
class StageProgress
{
public:
  explicit StageProgress(bool quiet) : quiet_(quiet) {}
  StageProgress(const StageProgress&) = delete;
  StageProgress&
  operator=(const StageProgress&) = delete;
  ~StageProgress() { finish(); }

  /** \brief `fraction` in [0, 1] of stage `stage` is done. */
  void
  report(const std::string& stage, double fraction)
  {
    if (quiet_)
      return;
    if (!current_ || stage != stage_) {
      finish();
      stage_ = stage;
      current_ = std::make_unique<Progress>(stage, 1.0, quiet_);
    }
    current_->update(fraction);
  }

  /** \brief Start stage `stage` with its 0 % line printed now: for a stage with no progress of its
   *  own, so that its start and (with finish()) its end and duration are shown. */
  void
  announce(const std::string& stage)
  {
    if (quiet_)
      return;
    report(stage, 0.0);
    current_->show(0.0);
  }

  /** \brief Whether `stage` is the stage being shown now. */
  bool
  showing(const std::string& stage) const
  {
    return current_ && stage_ == stage;
  }

  /** \brief End the current stage: its 100 % line if any of its lines was shown. */
  void
  finish()
  {
    if (current_)
      current_->finish(true);
    current_.reset();
  }

private:
  bool quiet_;
  std::string stage_;
  std::unique_ptr<Progress> current_;
};

/** \brief Times consecutive stages and prints "stage: 1.234 s" for each on stderr (unless quiet).
 *
 * \code
 * StageTimer timer(opts.quiet);
 * timer.start("load");  ...  timer.start("areas");  ...  timer.stop();
 * \endcode
 * start() ends the running stage (if any) and begins a new one; stop() ends it (call it after
 * the last stage: a stage still running when the timer is destroyed is not reported).
 */
class StageTimer
{
public:
  explicit StageTimer(bool quiet) : quiet_(quiet) {}
  /// A stage still running at destruction is not printed: that happens when a tool returns
  /// fail(), and nothing should follow the "Error:" line.
  ~StageTimer() = default;
  StageTimer(const StageTimer&) = delete;
  StageTimer&
  operator=(const StageTimer&) = delete;

  /** \brief End the running stage and start a new one called `stage`. */
  void
  start(const std::string& stage)
  {
    stop();
    stage_ = stage;
    running_ = true;
    tic_.tic();
  }

  /** \brief End the running stage; returns its seconds (0 if none was running). */
  double
  stop()
  {
    if (!running_)
      return 0.0;
    running_ = false;
    const double s = tic_.toc() / 1000.0;
    total_ += s;
    if (!quiet_) {
      detail::closeProgressLine();
      std::fprintf(stderr, "%s: %.3f s\n", stage_.c_str(), s);
      std::fflush(stderr);
    }
    return s;
  }

  /** \brief Seconds of all finished stages. */
  double
  total() const
  {
    return total_;
  }

private:
  bool quiet_;
  bool running_ = false;
  std::string stage_;
  pcl::console::TicToc tic_;
  double total_ = 0.0;
};

/** \brief "name: 1.234 s" on stderr (the StageTimer format) for a stage timed inside the library
 *  (seconds measured there, e.g. PointLaplacian::getStageSeconds()); nothing when quiet. */
inline void
printStage(bool quiet, const char* name, double seconds)
{
  if (quiet)
    return;
  detail::closeProgressLine();
  std::fprintf(stderr, "%s: %.3f s\n", name, seconds);
  std::fflush(stderr);
}

// ------------------------------------------------------------------------------------------------
// Points
// ------------------------------------------------------------------------------------------------

/** \brief Cloud indices of the finite columns of a 3 x N matrix, ascending: the rows of every
 *  operator and basis the library builds for that cloud (PointLaplacian's point_indices). */
inline std::vector<int>
finiteRows(const Eigen::Matrix3Xd& points)
{
  std::vector<int> rows;
  rows.reserve(static_cast<std::size_t>(points.cols()));
  for (Eigen::Index i = 0; i < points.cols(); ++i)
    if (points.col(i).allFinite())
      rows.push_back(static_cast<int>(i));
  return rows;
}

/** \brief Load a tool's input (loadCloud) with its x, y, z as a 3 x N matrix (toMatrix3Xd),
 *  refusing a cloud without any finite point. Messages start with the path. */
inline bool
loadCloudPoints(const std::string& path, pcl::PCLPointCloud2& cloud, Eigen::Matrix3Xd& points, std::string& error,
                SensorPose* pose = nullptr)
{
  if (!loadCloud(path, cloud, error, pose))
    return false;
  if (!toMatrix3Xd(cloud, points, error)) {
    error = path + ": " + error;
    return false;
  }
  if (finiteRows(points).empty()) {
    error = path + ": the cloud has no finite point";
    return false;
  }
  return true;
}

// ------------------------------------------------------------------------------------------------
// Operator options (-operator, -t, -delta, -t_factor, -estimate_normals, -threads) and building
// the operator of a PCD cloud: shared by pcl_pbmh_laplacian, pcl_pbmh_harmonics and the tools that
// compute a basis on the fly (basis_source.h)
// ------------------------------------------------------------------------------------------------

/// 1 GiB in bytes (-memory_limit is given in GiB).
constexpr double kGiB = 1024.0 * 1024.0 * 1024.0;
/// Default of -memory_limit: this fraction of the memory this process can get
/// (pcl_pbmh::processMemoryBytes(): physical memory, cgroup limit or ulimit, whichever is lowest).
constexpr double kDefaultMemoryFraction = 0.8;

/** \brief The default of -memory_limit, in GiB: kDefaultMemoryFraction of processMemoryBytes(). */
inline double
defaultMemoryLimitGiB()
{
  return kDefaultMemoryFraction * static_cast<double>(pcl_pbmh::processMemoryBytes()) / kGiB;
}

/** \brief The operator a tool builds, as given on its command line. */
struct OperatorChoice
{
  OperatorType type = OperatorType::kPbmhb;
  bool explicit_t = false; ///< -t given: t (squared input units) and delta (input units, 0 = default)
  double t = 0.0, delta = 0.0;
  bool relative = false; ///< -t_factor given: t = t_factor h^2
  double t_factor = 0.5;
  bool estimate_normals = false; ///< -estimate_normals: ignore the input's normals
  bool local_t = false;          ///< -local_t: heat time following the local density (HeatKernelOptions::local_heat_time)
  unsigned int threads = 0;      ///< -threads, 0 = all cores
};

/** \brief The operator options that take no value (-estimate_normals, -local_t). */
inline std::vector<std::string>
operatorSwitches()
{
  return {"-estimate_normals", "-local_t"};
}

/** \brief The operator options that take a value (for checkOptions / positionalArguments). */
inline std::vector<std::string>
operatorValueOptions()
{
  return {"-operator", "-t", "-delta", "-t_factor", "-threads"};
}

/** \brief The -h lines of -t, -delta, -t_factor, -estimate_normals and -threads (with defaults). */
inline void
printOperatorOptionsHelp()
{
  using pcl::console::print_info;
  using pcl::console::print_value;
  print_info("  -t T                explicit heat time, squared input units  [automatic, from the cloud]\n");
  print_info("  -delta D            explicit kernel cutoff (with -t), input units  [");
  print_value("%g", HeatKernelOptions().cutoff_factor);
  print_info(" sqrt(t)]\n  -t_factor F         heat time relative to the sampling spacing: t = F h^2  [automatic]\n");
  print_info("  -local_t            heat time following the local sampling density (off: one t; docs/OPERATOR.md)\n");
  print_info("  -estimate_normals   ignore normals in the input and estimate them\n");
  print_info("  -threads T          threads, 0 = all cores (results do not depend on it)  [");
  print_value("0");
  print_info("]\n");
}

/** \brief Parse -operator, -t, -delta, -t_factor, -estimate_normals and -threads strictly.
 * \param[in] symmetric_only refuse -operator belkin (not symmetric: no orthonormal eigenbasis),
 *            for the tools that compute a basis
 * \param[out] error one-line reason */
inline bool
parseOperatorChoice(int argc, char** argv, bool symmetric_only, OperatorChoice& c, std::string& error)
{
  c.estimate_normals = pcl::console::find_switch(argc, argv, "-estimate_normals");
  c.local_t = pcl::console::find_switch(argc, argv, "-local_t");
  std::string op_name;
  if (parseString(argc, argv, "-operator", op_name) == ParseResult::kOk) {
    if (!parseOperatorType(op_name, c.type)) {
      error = "option -operator: '" + op_name + "' is not one of pbmhb, " + (symmetric_only ? "" : "belkin, ") +
              "belkin_sym, graph, kirchhoff, tutte";
      return false;
    }
    if (symmetric_only && c.type == OperatorType::kBelkin) {
      error = "option -operator: belkin (L_P^t) is not symmetric, its eigenvectors are no orthonormal basis; "
              "use belkin_sym";
      return false;
    }
  }
  const ParseResult t_given = parseDouble(argc, argv, "-t", c.t, 1e-300, 1e300, error);
  if (t_given == ParseResult::kError)
    return false;
  const ParseResult delta_given = parseDouble(argc, argv, "-delta", c.delta, 1e-300, 1e300, error);
  if (delta_given == ParseResult::kError)
    return false;
  const ParseResult factor_given = parseDouble(argc, argv, "-t_factor", c.t_factor, 1e-6, 1e6, error);
  if (factor_given == ParseResult::kError)
    return false;
  if (delta_given == ParseResult::kOk && t_given != ParseResult::kOk) {
    error = "option -delta needs -t (an explicit heat time)";
    return false;
  }
  if (factor_given == ParseResult::kOk && t_given == ParseResult::kOk) {
    error = "options -t and -t_factor exclude each other";
    return false;
  }
  if (c.local_t && t_given == ParseResult::kOk) {
    error = "options -t and -local_t exclude each other (an explicit heat time is one t)";
    return false;
  }
  c.explicit_t = t_given == ParseResult::kOk;
  c.relative = factor_given == ParseResult::kOk;
  std::int64_t threads = 0;
  if (parseInt64(argc, argv, "-threads", threads, 0, 4096, error) == ParseResult::kError)
    return false;
  c.threads = static_cast<unsigned int>(threads);
  return true;
}

/** \brief An operator built by buildOperator(), with what the tools report about it. */
struct BuiltOperator
{
  LaplaceOperator op;                                 ///< rows: the finite points, in cloud order
  HeatTimeSelection selection;                        ///< how the automatic rule chose t
  std::size_t recomputed_normals = 0; ///< input normals that were unusable (NaN, zero) and re-estimated
  std::array<double, 3> seconds{};                    ///< areas, parameters, assembly (wall clock)
  std::array<std::size_t, kCellStatusCount> status{}; ///< cell status counts of the area estimation
  bool used_input_normals = false;                    ///< false: PCA normals were estimated
  /// floatOrigin() of the input: PointLaplacian got x, y, z minus this (op.points have it added back)
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  CurvatureResolution curvature; ///< curvatureResolution(op) (no samples for operators without a heat time)
};

namespace detail {

/// The stage names of PointLaplacian's progress as the tools print them (matching the timings).
inline std::string
operatorStageName(const char* stage)
{
  const std::string s = stage;
  return s == "heat time" ? "parameters" : s;
}

template <typename PointT, typename NormalT>
bool
buildOperatorWith(const typename pcl::PointCloud<PointT>::Ptr& cloud,
                  const typename pcl::PointCloud<NormalT>::Ptr& normals, const OperatorChoice& c, bool quiet,
                  BuiltOperator& out, std::string& error)
{
  PointLaplacian<PointT, NormalT> laplacian;
  // Progress of the areas (kNN, normals, cells) and the assembly from inside their loops; none
  // is counted with -quiet (an empty callback).
  StageProgress display(quiet);
  if (!quiet)
    laplacian.setProgressCallback(
        [&display](const char* stage, double fraction) { display.report(operatorStageName(stage), fraction); });
  laplacian.setInputCloud(cloud);
  if (normals)
    laplacian.setInputNormals(normals);
  laplacian.setOperatorType(c.type);
  if (c.local_t) {
    HeatKernelOptions options = laplacian.getHeatKernelOptions();
    options.local_heat_time = true;
    laplacian.setHeatKernelOptions(options);
  }
  if (c.explicit_t)
    laplacian.setHeatTime(c.t, c.delta);
  else if (c.relative)
    laplacian.setRelativeHeatTime(c.t_factor);
  laplacian.setNumberOfThreads(c.threads);
  bool ok = false;
  {
    // The library's own messages would precede ours; the reason comes back in getLastError().
    ScopedVerbosity silence(pcl::console::L_ALWAYS);
    ok = laplacian.compute(out.op);
  }
  display.finish();
  if (!ok) {
    error = "cannot build the operator: " + laplacian.getLastError();
    return false;
  }
  out.selection = laplacian.getHeatTimeSelection();
  out.seconds = laplacian.getStageSeconds();
  out.status = laplacian.getStatusCounts();
  out.recomputed_normals = laplacian.getRecomputedNormalCount();
  return true;
}

} // namespace detail

/** \brief The largest coordinate magnitudes that float rounds, for warnIfCoordinatesAreCoarse:
 *  taken before the operator is built, so the 3 x N matrix need not live through the assembly. */
struct CoordinateMagnitudes
{
  double in_float_file = 0.0; ///< max |p_a| over the axes the file itself stores as float (input units)
  double held = 0.0;          ///< max |p_a - origin_a| over all axes: what PCL's float point types hold
};

/** \brief CoordinateMagnitudes of the finite points of a loaded cloud (NaN columns ignored).
 *  \param[in] cloud the input as loaded (the types of its x, y, z fields)
 *  \param[in] points 3 x N, input units
 *  \param[in] origin what is subtracted before the float cast (floatOrigin()) */
inline CoordinateMagnitudes
coordinateMagnitudes(const pcl::PCLPointCloud2& cloud, const Eigen::Matrix3Xd& points, const Eigen::Vector3d& origin)
{
  bool float_axis[3] = {false, false, false};
  const char* names[3] = {"x", "y", "z"};
  for (int a = 0; a < 3; ++a) {
    const int f = fieldIndex(cloud, names[a]);
    float_axis[a] = f >= 0 && cloud.fields[f].datatype == pcl::PCLPointField::FLOAT32;
  }
  CoordinateMagnitudes m;
  for (Eigen::Index i = 0; i < points.cols(); ++i)
    if (points.col(i).allFinite())
      for (int a = 0; a < 3; ++a) {
        if (float_axis[a])
          m.in_float_file = std::max(m.in_float_file, std::abs(points(a, i)));
        m.held = std::max(m.held, std::abs(points(a, i) - origin(a)));
      }
  return m;
}

/** \brief Warn when float coordinates are too coarse for the sampling. Float's spacing at |p| is
 *  about |p| 2^-23, so a coordinate rounded to float far from the origin lies on a grid that may be
 *  comparable to the point spacing h. Measured on a 1,000-point unit sphere moved away from the
 *  origin (float file): lambda_1 off by 7.6e-5 at a quantum of 0.9 % of h (|p| = 1e4), 7e-4 at 7 %
 *  (1e5), 3.7 % at 56 % (1e6); warned from 5 %. Two roundings count: the file's own, where it
 *  stores an axis as float (at |p|, done before the tools see it), and PCL's point types' (at
 *  |p - origin|, the tools subtract floatOrigin() in double first), which only a cloud spanning
 *  some 4e5 point spacings reaches, whatever its storage.
 *  \param[in] magnitudes coordinateMagnitudes() of the input
 *  \param[in] spacing h, input units */
inline void
warnIfCoordinatesAreCoarse(const CoordinateMagnitudes& magnitudes, double spacing)
{
  const auto floatQuantum = [](double magnitude) {
    const float stored = static_cast<float>(magnitude);
    return static_cast<double>(std::nextafter(stored, std::numeric_limits<float>::infinity()) - stored);
  };
  const bool file_is_coarser = magnitudes.in_float_file > magnitudes.held;
  const double largest = file_is_coarser ? magnitudes.in_float_file : magnitudes.held;
  const double quantum = floatQuantum(largest);
  if (spacing > 0.0 && quantum > 0.05 * spacing)
    pcl::console::print_warn("Warning: coordinates up to %.6g %s float, to %.3g, %.0f %% of the point spacing h = %.3g; "
                             "eigenvalue errors grow with it (a unit sphere: 0.07 %% at 7 %%, 3.7 %% at 56 %%): %s\n",
                             largest,
                             file_is_coarser ? "are stored in the file as" : "(relative to an origin near the cloud) are held as",
                             quantum, 100.0 * quantum / spacing, spacing,
                             file_is_coarser ? "store x, y, z as double, or subtract the centroid before storing them"
                                             : "the cloud spans too many point spacings for float (PCL's point types)");
}

/** \brief Warn when most finite points got no valid Voronoi cell (open, slim, uncertified or
 *  isolated): their areas are substitutes (InvalidCellPolicy), so the operator, and anything
 *  computed from it, describes the substitutes more than the cloud. A surface has invalid cells
 *  only at its boundary and in defects; most of them invalid means it is not sampled as a surface
 *  (collinear or planar-degenerate points, or far too few neighbours). */
inline void
warnIfMostCellsAreInvalid(const std::array<std::size_t, kCellStatusCount>& status)
{
  const std::size_t invalid = invalidCellCount(status);
  const std::size_t finite = status[static_cast<int>(CellStatus::kValid)] + invalid;
  if (mostCellsAreInvalid(status))
    pcl::console::print_warn("Warning: %zu of %zu cells are not valid Voronoi cells (open, slim, uncertified or "
                             "isolated): the cloud does not look like a sampled surface (collinear points, or too "
                             "few neighbours), and results built on it are not meaningful\n",
                             invalid, finite);
}

/** \brief Warn when the heat kernel is wide against the surface's radius of curvature: the median
 *  of sqrt(t) kappa_max (curvatureResolution) above kUnresolvedCurvature, where even the
 *  extrapolated eigenvalues carry errors of a few percent or more (a thin tube sampled with ~16
 *  points around: 0.38, 3.6-8.4 %); L f, which nothing extrapolates, carries an O(t kappa^2) bias
 *  below it too (docs/OPERATOR.md). Nothing for operators without a heat time (no samples). */
inline void
warnIfCurvatureIsUnresolved(const CurvatureResolution& r)
{
  if (r.samples > 0 && r.median > kUnresolvedCurvature)
    pcl::console::print_warn("Warning: the surface curves faster than the heat kernel resolves: sqrt(t) x curvature "
                             "is %.2f at the median point (above %.2f; a thin tube with 16 points around it has 0.38 and "
                             "eigenvalues 3.6-8.4 %% off): more points across the most curved parts help\n",
                             r.median, kUnresolvedCurvature);
}

/** \brief Build the operator of a loaded cloud with PointLaplacian: the input's normals define the
 *  tangent planes when it has normal_x/y/z (unless c.estimate_normals), else PCA normals are
 *  estimated. Prints progress lines of the areas and the assembly while they run (Progress,
 *  StageProgress) and then the stage timings "areas (kNN, normals, cells)", "parameters" and
 *  "assembly" (nothing of it when quiet). Library messages are silenced: the one-line reason comes back in `error`.
 *  The operator is built from x, y, z relative to floatOrigin() (out.origin), so that double
 *  coordinates far from the origin keep their precision; out.op.points are in input units. */
inline bool
buildOperator(const pcl::PCLPointCloud2& cloud2, const Eigen::Matrix3Xd& points, const std::string& in_path,
              const OperatorChoice& c, bool quiet, BuiltOperator& out, std::string& error)
{
  out.used_input_normals = hasNormals(cloud2) && !c.estimate_normals;
  out.origin = floatOrigin(points);
  const CoordinateMagnitudes magnitudes = coordinateMagnitudes(cloud2, points, out.origin);
  pcl::PointCloud<pcl::PointXYZ>::Ptr xyz;
  pcl::PointCloud<pcl::PointNormal>::Ptr pn;
  bool converted = false;
  if (out.used_input_normals) {
    pn.reset(new pcl::PointCloud<pcl::PointNormal>);
    converted = toPointNormal(cloud2, points, *pn, error, out.origin);
  }
  else {
    xyz.reset(new pcl::PointCloud<pcl::PointXYZ>);
    converted = toPointXYZ(points, cloud2.width, cloud2.height, *xyz, error, out.origin);
  }
  if (!converted) {
    error = in_path + ": " + error;
    return false;
  }
  bool ok = false;
  if (out.used_input_normals)
    ok = detail::buildOperatorWith<pcl::PointNormal, pcl::PointNormal>(pn, pn, c, quiet, out, error);
  else
    ok = detail::buildOperatorWith<pcl::PointXYZ, pcl::Normal>(xyz, nullptr, c, quiet, out, error);
  if (!ok)
    return false;
  out.op.points.colwise() += out.origin; // positions in input units again (the operator is translation invariant)
  out.curvature = curvatureResolution(out.op);
  if (!quiet) {
    warnIfCoordinatesAreCoarse(magnitudes, out.op.parameters.spacing);
    warnIfMostCellsAreInvalid(out.status);
    warnIfCurvatureIsUnresolved(out.curvature);
  }
  printStage(quiet, "areas (kNN, normals, cells)", out.seconds[0]);
  printStage(quiet, "parameters", out.seconds[1]);
  printStage(quiet, "assembly", out.seconds[2]);
  return true;
}

/** \brief buildOperator() reading x, y, z from the cloud itself (for a caller that does not hold
 *  them; their double copy, 24 bytes per point, lives through the assembly). */
inline bool
buildOperator(const pcl::PCLPointCloud2& cloud2, const std::string& in_path, const OperatorChoice& c, bool quiet,
              BuiltOperator& out, std::string& error)
{
  Eigen::Matrix3Xd points;
  if (!toMatrix3Xd(cloud2, points, error)) {
    error = in_path + ": " + error;
    return false;
  }
  return buildOperator(cloud2, points, in_path, c, quiet, out, error);
}

/** \brief "  t T  delta D  h H  (t = c h^2, delta = d sqrt(t))" (no newline) on stdout: the heat
 *  kernel parameters of an operator in input units, as the tools report them. */
inline void
printKernelParameters(const OperatorParameters& p)
{
  pcl::console::print_info("  t ");
  pcl::console::print_value("%.6g", p.t);
  pcl::console::print_info("  delta ");
  pcl::console::print_value("%.6g", p.delta);
  pcl::console::print_info("  h ");
  pcl::console::print_value("%.6g", p.spacing);
  if (p.spacing > 0.0 && p.t > 0.0)
    pcl::console::print_info("  (t = %.3g h^2, delta = %.3g sqrt(t))", p.t / (p.spacing * p.spacing),
                             p.delta / std::sqrt(p.t));
}

/** \brief How the operator's normals were obtained, for the tools' summaries: "from the input",
 *  "from the input (K of them re-estimated by PCA: zero or non-finite there)" or "estimated (PCA)". */
inline std::string
normalsSource(bool used_input_normals, std::size_t recomputed)
{
  if (!used_input_normals)
    return "estimated (PCA)";
  if (recomputed == 0)
    return "from the input";
  return "from the input (" + std::to_string(recomputed) + " of them re-estimated by PCA: zero or non-finite there)";
}

/** \brief "local heat time: t_i = t rho_i, rho A to B" and a newline, if the operator has a local
 *  heat time (LaplaceOperator::heat_time_scale not empty), saying why when the automatic rule
 *  turned to it (HeatTimeSelection::switched_to_local_heat_time); nothing otherwise. */
inline void
printLocalHeatTime(const Eigen::VectorXd& heat_time_scale, const HeatTimeSelection& selection)
{
  if (heat_time_scale.size() == 0)
    return;
  pcl::console::print_info("local heat time: t_i = t rho_i, rho ");
  pcl::console::print_value("%.3g", heat_time_scale.minCoeff());
  pcl::console::print_info(" to ");
  pcl::console::print_value("%.3g", heat_time_scale.maxCoeff());
  if (selection.switched_to_local_heat_time)
    pcl::console::print_info(" (chosen automatically: a part sampled far more coarsely than the rest, density "
                             "contrast %.3g at the sampled points, from %.3g on; one t left %.1f %% of the sampled "
                             "points unresolved)",
                             selection.sampled_density_ratio, kSampledDensityRatio,
                             100.0 * selection.one_t_unresolved_share);
  pcl::console::print_info("\n");
}

/** \brief "heat time candidates (...): f error second-moment, ..." and a newline: every t / h^2 the
 *  automatic rule measured (ladder, refinement and aliasing steps, in that order) with the 90th
 *  percentile of its moment error and its median second-moment error; then a line with the
 *  sampled density contrast (HeatTimeSelection::sampled_density_ratio). Nothing for the other rules. */
inline void
printHeatTimeCandidates(const HeatTimeSelection& selection)
{
  if (selection.factors.empty() || selection.factors.size() != selection.moment_error.size() ||
      selection.factors.size() != selection.trace_error.size())
    return;
  pcl::console::print_info("heat time candidates (t / h^2: moment error 90 %%, median second-moment error):");
  for (std::size_t k = 0; k < selection.factors.size(); ++k)
    pcl::console::print_info("%s %.3g: %.3g, %+.2f %%", k == 0 ? "" : ";", selection.factors[k],
                             selection.moment_error[k], 100.0 * selection.trace_error[k]);
  pcl::console::print_info("\nsampled density contrast %.3g (local mean cell area, coarsest 1 %% of the sampled "
                           "points over the median)\n",
                           selection.sampled_density_ratio);
}

/** \brief "heat time raised for directional aliasing: ..." and a newline, if the automatic rule
 *  raised t above the moment test's choice (HeatTimeSelection::aliasing_steps > 0): the two t and
 *  their median second-moment errors, and a warning if the largest step was reached still
 *  aliased; nothing otherwise. */
inline void
printAliasingRaise(const HeatTimeSelection& selection)
{
  if (selection.aliasing_steps <= 0 || selection.factors.size() != selection.trace_error.size())
    return;
  // Second-moment error at a factor the rule measured (NaN if it did not).
  auto traceErrorAt = [&](double factor) {
    for (std::size_t k = 0; k < selection.factors.size(); ++k)
      if (std::abs(selection.factors[k] - factor) <= 1e-9 * factor)
        return selection.trace_error[k];
    return std::numeric_limits<double>::quiet_NaN();
  };
  const double first_factor = selection.chosen_factor / std::pow(std::sqrt(2.0), selection.aliasing_steps);
  const double chosen_error = traceErrorAt(selection.chosen_factor);
  pcl::console::print_info("heat time raised for directional aliasing (sampling much coarser across one "
                           "direction): t = %.3g h^2 -> %.3g h^2, median second-moment error %.2f %% -> %.2f %%\n",
                           first_factor, selection.chosen_factor, 100.0 * traceErrorAt(first_factor),
                           100.0 * chosen_error);
  if (selection.aliasing_unresolved)
    pcl::console::print_warn("Warning: the sampling is still aliased at the largest heat time tried (%.3g h^2, "
                             "median second-moment error %.1f %%); eigenvalues may be several percent low (a "
                             "larger -t_factor resolves it)\n",
                             selection.chosen_factor, 100.0 * chosen_error);
}

} // namespace tools
} // namespace pcl_pbmh
