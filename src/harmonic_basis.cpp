/*
 * pcl_pbmh: basis file format and eigenvalue correction (see harmonic_basis.h).
 *
 * File layout, little-endian, version 1:
 *   char[8]  magic "PBMHBAS1"
 *   u32      version (1)
 *   u32      header bytes that follow before the arrays (for forward-compatible readers)
 *   i64      N rows, i64 n bases, i64 cloud_size, i32 component_count, i32 reported
 *   i32      operator type, i32 parameter rule, f64 t, f64 delta, f64 spacing,
 *   f64      cutoff correction, i32 normal_consistent, i32 reserved
 *   f64[n]   raw eigenvalues, f64[n] corrected eigenvalues, f64[n] extrapolated eigenvalues, f64[N] mass, i32[N] point indices,
 *   f64[N*n] H column-major
 *   u64      FNV-1a checksum of everything before it
 */
#include <pcl_pbmh/harmonic_basis.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <cerrno>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

namespace pcl_pbmh {
namespace {

constexpr char kMagic[8] = {'P', 'B', 'M', 'H', 'B', 'A', 'S', '1'};
constexpr std::uint32_t kVersion = 1;

struct Fnv1a
{
  std::uint64_t hash = 1469598103934665603ull;
  void
  add(const void* data, std::size_t bytes)
  {
    const auto* p = static_cast<const unsigned char*>(data);
    for (std::size_t i = 0; i < bytes; ++i) {
      hash ^= p[i];
      hash *= 1099511628211ull;
    }
  }
};

/// The shape a basis file may have: N rows of a cloud of cloud_size points, 1 <= n <= N bases
/// (and bounds that keep a corrupt header from asking for absurd allocations).
bool
storableShape(std::int64_t N, std::int64_t n, std::int64_t cloud_size)
{
  return N > 0 && n > 0 && n <= N && cloud_size >= N && N <= (std::int64_t(1) << 31) && n <= 1000000;
}

class Writer
{
public:
  explicit Writer(std::ostream& out) : out_(out) {}
  template <typename T>
  void
  put(const T& v)
  {
    raw(&v, sizeof(T));
  }
  void
  raw(const void* data, std::size_t bytes)
  {
    out_.write(static_cast<const char*>(data), static_cast<std::streamsize>(bytes));
    sum_.add(data, bytes);
  }
  std::uint64_t checksum() const { return sum_.hash; }

private:
  std::ostream& out_;
  Fnv1a sum_;
};

class Reader
{
public:
  explicit Reader(std::istream& in) : in_(in) {}
  template <typename T>
  bool
  get(T& v)
  {
    return raw(&v, sizeof(T));
  }
  bool
  raw(void* data, std::size_t bytes)
  {
    in_.read(static_cast<char*>(data), static_cast<std::streamsize>(bytes));
    if (static_cast<std::size_t>(in_.gcount()) != bytes)
      return false;
    sum_.add(data, bytes);
    return true;
  }
  std::uint64_t checksum() const { return sum_.hash; }

private:
  std::istream& in_;
  Fnv1a sum_;
};

} // namespace

const char*
eigenvalueEstimateName(EigenvalueEstimate e)
{
  switch (e) {
  case EigenvalueEstimate::kRaw: return "raw";
  case EigenvalueEstimate::kCorrected: return "corrected";
  case EigenvalueEstimate::kExtrapolated: return "extrapolated";
  }
  return "unknown";
}

double
correctHeatKernelEigenvalue(double mu, double t)
{
  if (!(t > 0.0))
    return mu;
  const double x = mu * t;
  if (x >= 1.0)
    return std::numeric_limits<double>::quiet_NaN();
  return -std::log1p(-x) / t;
}

bool
writeHarmonicBasis(std::ostream& out, const HarmonicBasis& basis, std::string& error)
{
  const std::int64_t N = basis.vectors.rows(), n = basis.vectors.cols();
  if (basis.eigenvalues.size() != n || basis.corrected_eigenvalues.size() != n || basis.mass.size() != N ||
      static_cast<std::int64_t>(basis.point_indices.size()) != N) {
    error = "inconsistent basis sizes";
    return false;
  }
  // What loadHarmonicBasis() checks, checked before writing: a file it would refuse is not written.
  if (!storableShape(N, n, basis.cloud_size)) {
    error = "not a basis that can be stored (N = " + std::to_string(N) + " rows, n = " + std::to_string(n) +
            " bases, cloud_size = " + std::to_string(basis.cloud_size) + ")";
    return false;
  }
  for (const int i : basis.point_indices)
    if (i < 0 || i >= basis.cloud_size) {
      error = "point index " + std::to_string(i) + " outside the cloud of " + std::to_string(basis.cloud_size) +
              " points";
      return false;
    }
  Eigen::VectorXd extrapolated = basis.extrapolated_eigenvalues;
  if (extrapolated.size() != n)
    extrapolated = Eigen::VectorXd::Constant(n, std::numeric_limits<double>::quiet_NaN());
  Writer w(out);
  w.raw(kMagic, sizeof(kMagic));
  w.put(kVersion);
  const std::uint32_t header_bytes = 3 * 8 + 2 * 4 + 2 * 4 + 4 * 8 + 2 * 4;
  w.put(header_bytes);
  w.put(N);
  w.put(n);
  w.put(static_cast<std::int64_t>(basis.cloud_size));
  w.put(static_cast<std::int32_t>(basis.component_count));
  w.put(static_cast<std::int32_t>(basis.reported));
  const OperatorParameters& p = basis.parameters;
  w.put(static_cast<std::int32_t>(p.type));
  w.put(static_cast<std::int32_t>(p.rule));
  w.put(p.t);
  w.put(p.delta);
  w.put(p.spacing);
  w.put(p.cutoff_correction);
  w.put(static_cast<std::int32_t>(p.normal_consistent ? 1 : 0));
  w.put(static_cast<std::int32_t>(0));
  w.raw(basis.eigenvalues.data(), sizeof(double) * n);
  w.raw(basis.corrected_eigenvalues.data(), sizeof(double) * n);
  w.raw(extrapolated.data(), sizeof(double) * n);
  w.raw(basis.mass.data(), sizeof(double) * N);
  std::vector<std::int32_t> idx(basis.point_indices.begin(), basis.point_indices.end());
  w.raw(idx.data(), sizeof(std::int32_t) * N);
  w.raw(basis.vectors.data(), sizeof(double) * N * n);
  const std::uint64_t sum = w.checksum();
  out.write(reinterpret_cast<const char*>(&sum), sizeof(sum));
  out.flush();
  if (!out) {
    error = "write error (disk full?)";
    return false;
  }
  return true;
}

bool
saveHarmonicBasis(const std::string& path, const HarmonicBasis& basis, std::string& error)
{
  // An existing device or FIFO (/dev/null, a pipe) is written to, not replaced by the rename. A
  // FIFO without a reader is an error, not a wait: a non-blocking open finds that out, and holding
  // it open while the stream opens keeps the stream's own open from blocking.
  struct stat st;
  if (::stat(path.c_str(), &st) == 0 && !S_ISREG(st.st_mode) && !S_ISDIR(st.st_mode)) {
    const int probe = ::open(path.c_str(), O_WRONLY | O_NONBLOCK | O_CLOEXEC);
    if (probe < 0) {
      error = errno == ENXIO ? "no process reads the FIFO '" + path + "'" : "cannot write '" + path + "'";
      return false;
    }
    bool ok = false;
    {
      std::ofstream out(path, std::ios::binary);
      ok = out && writeHarmonicBasis(out, basis, error);
      if (!out && error.empty())
        error = "cannot write '" + path + "'";
    }
    ::close(probe);
    if (!ok)
      error = "'" + path + "': " + error;
    return ok;
  }
  // A symbolic link stays: the file it names is replaced (or created, for a dangling link).
  std::string target = path;
  std::error_code ec;
  if (std::filesystem::is_symlink(std::filesystem::symlink_status(path, ec))) {
    const std::filesystem::path named = std::filesystem::read_symlink(path, ec);
    if (!ec)
      target = std::filesystem::weakly_canonical(std::filesystem::path(path).parent_path() / named, ec).string();
    if (ec) {
      error = "cannot resolve the symbolic link '" + path + "'";
      return false;
    }
  }
  const std::string tmp = target + ".tmp." + std::to_string(::getpid());
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) {
      error = "cannot write '" + path + "'";
      return false;
    }
    if (!writeHarmonicBasis(out, basis, error)) {
      out.close();
      std::remove(tmp.c_str());
      error = "'" + path + "': " + error;
      return false;
    }
  }
  if (std::rename(tmp.c_str(), target.c_str()) != 0) {
    std::remove(tmp.c_str());
    error = "cannot rename temporary file onto '" + path + "'";
    return false;
  }
  return true;
}

bool
loadHarmonicBasis(const std::string& path, HarmonicBasis& basis, std::string& error)
{
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    error = "cannot open basis file '" + path + "'";
    return false;
  }
  Reader r(in);
  char magic[8];
  std::uint32_t version = 0, header_bytes = 0;
  if (!r.raw(magic, 8) || std::memcmp(magic, kMagic, 8) != 0) {
    error = "'" + path + "' is not a pcl_pbmh basis file";
    return false;
  }
  if (!r.get(version) || version != kVersion) {
    error = "'" + path + "' has unsupported basis file version " + std::to_string(version);
    return false;
  }
  std::int64_t N = 0, n = 0, cloud_size = 0;
  std::int32_t components = 0, reported = 0, type = 0, rule = 0, consistent = 0, reserved = 0;
  OperatorParameters p;
  bool ok = r.get(header_bytes) && r.get(N) && r.get(n) && r.get(cloud_size) && r.get(components) &&
            r.get(reported) && r.get(type) && r.get(rule) && r.get(p.t) && r.get(p.delta) && r.get(p.spacing) &&
            r.get(p.cutoff_correction) && r.get(consistent) && r.get(reserved);
  if (!ok) {
    error = "basis file '" + path + "' is truncated";
    return false;
  }
  if (!storableShape(N, n, cloud_size) || type < 0 || type > 5 || rule < 0 || rule > 3 || reported < 0 ||
      reported > 2) {
    error = "basis file '" + path + "' has an invalid header";
    return false;
  }
  // Check the file holds the promised arrays before allocating them.
  const std::streampos here = in.tellg();
  in.seekg(0, std::ios::end);
  const std::streamoff remaining = in.tellg() - here;
  in.seekg(here);
  const double expected = 8.0 * (3.0 * n + N + double(N) * double(n)) + 4.0 * N + 8.0;
  if (static_cast<double>(remaining) != expected) {
    error = "basis file '" + path + "' is truncated or has trailing data";
    return false;
  }
  HarmonicBasis b;
  b.eigenvalues.resize(n);
  b.corrected_eigenvalues.resize(n);
  b.extrapolated_eigenvalues.resize(n);
  b.mass.resize(N);
  b.vectors.resize(N, n);
  std::vector<std::int32_t> idx(N);
  ok = r.raw(b.eigenvalues.data(), 8 * n) && r.raw(b.corrected_eigenvalues.data(), 8 * n) &&
       r.raw(b.extrapolated_eigenvalues.data(), 8 * n) &&
       r.raw(b.mass.data(), 8 * N) && r.raw(idx.data(), 4 * N) && r.raw(b.vectors.data(), 8 * N * n);
  std::uint64_t stored = 0;
  const std::uint64_t computed = r.checksum();
  if (!ok || !in.read(reinterpret_cast<char*>(&stored), sizeof(stored))) {
    error = "basis file '" + path + "' is truncated";
    return false;
  }
  if (stored != computed) {
    error = "basis file '" + path + "' is corrupt (checksum mismatch)";
    return false;
  }
  for (std::int32_t i : idx)
    if (i < 0 || i >= cloud_size) {
      error = "basis file '" + path + "' has point indices out of range";
      return false;
    }
  b.point_indices.assign(idx.begin(), idx.end());
  b.cloud_size = static_cast<int>(cloud_size);
  b.component_count = components;
  b.reported = static_cast<EigenvalueEstimate>(reported);
  p.type = static_cast<OperatorType>(type);
  p.rule = static_cast<ParameterRule>(rule);
  p.normal_consistent = consistent != 0;
  b.parameters = p;
  basis = std::move(b);
  return true;
}

} // namespace pcl_pbmh
