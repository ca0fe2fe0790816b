/*
 * ManifoldHarmonics: the paper's Table 2 as assertions, exact identities, filtering, components,
 * basis files and solver failure behaviour.
 */
#include "support/pipeline.h"
#include "support/scratch_directory.h"

#include <pcl_pbmh/generalized_eigensolver.h>
#include <pcl_pbmh/spectral_transform.h>

#include <Eigen/Dense>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <random>
#include <sstream>
#include <thread>

#include <sys/stat.h>
#include <unistd.h>

using namespace pcl_pbmh;
using namespace pcl_pbmh::test;

namespace {

Eigen::Matrix3Xd
basisPositions(const Cloud& cloud, const HarmonicBasis& basis)
{
  Eigen::Matrix3Xd p(3, basis.vectors.rows());
  for (Eigen::Index r = 0; r < p.cols(); ++r)
    p.col(r) = cloud[basis.point_indices[r]].getVector3fMap().cast<double>();
  return p;
}

/// Paper section 5.2: E_inf of H against its least-squares fit a x + b y + c z, divided by...
/// nothing: H is M-normalised (range ~ [-0.49, 0.49] on the unit sphere, as the paper's).
double
linearFitError(const Eigen::Matrix3Xd& p, const Eigen::VectorXd& h)
{
  const Eigen::MatrixXd X = p.transpose();
  const Eigen::Vector3d abc = X.colPivHouseholderQr().solve(h);
  return (X * abc - h).cwiseAbs().maxCoeff();
}

struct Table2Row
{
  const char* name;
  Cloud::Ptr cloud;
  double eigenvalue_tolerance; // relative, on lambda_1..3
  double einf[3];              // the paper's E_inf for H^1..H^3
};

} // namespace

// Paper Table 2 on the unit sphere: reported lambda_1..3 within 0.1 %, 0.06 % and 0.5 % of 2
// (the paper: 1.9882, 1.9952 and 1.9779 at worst) and E_inf no worse than the paper's.
TEST(ManifoldHarmonics, PaperTable2)
{
  std::vector<Table2Row> rows = {
      {"Fibonacci 1000", positions(makeSphere(1000, Sampling::kFibonacci)), 0.001, {0.0006, 0.0004, 0.0004}},
      {"Fibonacci 4000", positions(makeSphere(4000, Sampling::kFibonacci)), 0.0006, {0.0003, 0.0003, 0.0003}},
      {"non-uniform 2475", positions(makeSphere(2475, Sampling::kNonUniform)), 0.005, {0.0058, 0.0007, 0.0013}},
  };
  for (const Table2Row& row : rows) {
    const HarmonicBasis basis = defaultBasis(row.cloud, 16);
    ASSERT_EQ(basis.size(), 16);
    const Eigen::VectorXd& lambda = basis.reportedEigenvalues();
    EXPECT_LE(lambda(0), 1e-9);
    const Eigen::Matrix3Xd p = basisPositions(*row.cloud, basis);
    double worst_einf = 0.0;
    for (int i = 1; i <= 3; ++i) {
      EXPECT_NEAR(lambda(i), 2.0, 2.0 * row.eigenvalue_tolerance) << row.name << " lambda_" << i;
      const double einf = linearFitError(p, basis.vectors.col(i));
      worst_einf = std::max(worst_einf, einf);
      std::printf("%-18s lambda_%d = %.5f (raw %.5f, corrected %.5f)  E_inf %.5f\n", row.name, i, lambda(i),
                  basis.eigenvalues(i), basis.corrected_eigenvalues(i), einf);
    }
    // The triple is an eigenspace: compare the worst vector against the paper's worst.
    EXPECT_LE(worst_einf, std::max({row.einf[0], row.einf[1], row.einf[2]})) << row.name;
  }
}

// Bands 2 and 3 (eigenvalues 6 and 12) within 0.2 % on Fibonacci 4000.
TEST(ManifoldHarmonics, HigherBandsOnFibonacci4000)
{
  const HarmonicBasis basis = defaultBasis(positions(makeSphere(4000, Sampling::kFibonacci)), 16);
  const Eigen::VectorXd& lambda = basis.reportedEigenvalues();
  for (int i = 4; i < 16; ++i) {
    const double exact = sphereEigenvalue(i);
    EXPECT_NEAR(lambda(i), exact, 0.002 * exact) << "index " << i;
  }
  // The raw eigenvalues carry the heat-kernel bias the estimates remove: they are worse here.
  EXPECT_GT(std::abs(basis.eigenvalues(15) / 12.0 - 1.0), std::abs(lambda(15) / 12.0 - 1.0));
}

TEST(ManifoldHarmonics, MassOrthonormalAndFullReconstruction)
{
  const Cloud::Ptr cloud = positions(makeSphere(600, Sampling::kRandom, 4));
  const HarmonicBasis basis = defaultBasis(cloud, 600); // full basis (dense path)
  ASSERT_EQ(basis.size(), 600);
  const Eigen::MatrixXd G = basis.vectors.transpose() * basis.mass.asDiagonal() * basis.vectors;
  EXPECT_LE((G - Eigen::MatrixXd::Identity(600, 600)).cwiseAbs().maxCoeff(), 1e-8);
  // any field is reconstructed exactly by the inverse transform of its full transform
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  Eigen::MatrixXd fields(600, 2);
  for (Eigen::Index i = 0; i < fields.size(); ++i)
    fields.data()[i] = uniform(rng);
  const Eigen::MatrixXd back = inverseTransform(basis, forwardTransform(basis, fields));
  EXPECT_LE((back - fields).cwiseAbs().maxCoeff(), 1e-9);

  // sparse path (shift-invert Lanczos) is M-orthonormal too, and eigenvalues ascend from 0
  const HarmonicBasis sparse = defaultBasis(positions(makeSphere(3000, Sampling::kRandom, 4)), 40);
  const Eigen::MatrixXd Gs = sparse.vectors.transpose() * sparse.mass.asDiagonal() * sparse.vectors;
  EXPECT_LE((Gs - Eigen::MatrixXd::Identity(40, 40)).cwiseAbs().maxCoeff(), 1e-8);
  for (int i = 1; i < 40; ++i)
    EXPECT_LE(sparse.eigenvalues(i - 1), sparse.eigenvalues(i));
  EXPECT_LE(sparse.eigenvalues(0), 1e-9);
  EXPECT_EQ(sparse.component_count, 1);
}

// Bands: many bases computed band by band (deflation) equal a single Lanczos run.
TEST(ManifoldHarmonics, BandByBandMatchesSingleRun)
{
  const Cloud::Ptr cloud = positions(makeSphere(2500, Sampling::kFibonacci));
  const LaplaceOperator op = defaultOperator(cloud);
  EigenSolverOptions single, bands;
  single.band_size = 200;
  bands.band_size = 40;
  single.dense_limit = bands.dense_limit = 100;
  EigenSolverResult a, b;
  std::string error;
  ASSERT_TRUE(solveSmallestEigenpairs(op.stiffness, op.mass, 120, single, a, error)) << error;
  ASSERT_TRUE(solveSmallestEigenpairs(op.stiffness, op.mass, 120, bands, b, error)) << error;
  EXPECT_GT(b.lanczos_runs, 2);
  EXPECT_LE((a.eigenvalues - b.eigenvalues).cwiseAbs().maxCoeff(), 1e-8 * a.eigenvalues.maxCoeff());
  const Eigen::MatrixXd G = b.vectors.transpose() * op.mass.asDiagonal() * b.vectors;
  EXPECT_LE((G - Eigen::MatrixXd::Identity(120, 120)).cwiseAbs().maxCoeff(), 1e-8);
  // both factorisations agree
  EigenSolverOptions eigen_ldlt = single;
  eigen_ldlt.factorization = Factorization::kEigenSimplicial;
  EigenSolverResult c;
  ASSERT_TRUE(solveSmallestEigenpairs(op.stiffness, op.mass, 20, eigen_ldlt, c, error)) << error;
  EXPECT_LE((a.eigenvalues.head(20) - c.eigenvalues).cwiseAbs().maxCoeff(), 1e-8 * a.eigenvalues(19));
  EXPECT_LT(a.shift, 0.0);
}

// Paper section 5.4 / Fig. 9: low-pass filtering a sphere with radial noise.
TEST(ManifoldHarmonics, LowPassRemovesRadialNoise)
{
  // radial noise of 9 % of the point spacing (0.056)
  const ShapeSample noisy = makeNoisySphere(4000, 0.005, 3);
  const Cloud::Ptr cloud = positions(noisy);
  const HarmonicBasis basis = defaultBasis(cloud, 36);
  const Eigen::Matrix3Xd p = basisPositions(*cloud, basis);
  auto radial_rms = [](const Eigen::Matrix3Xd& q) {
    return std::sqrt((q.colwise().norm().array() - 1.0).square().mean());
  };
  const Eigen::MatrixXd filtered = spectralFilter(basis, p.transpose(), sharpLowPass(25), 0.0);
  const Eigen::Matrix3Xd q = filtered.transpose();
  const double before = radial_rms(p), after = radial_rms(q);
  std::printf("radial rms %.5f -> %.5f, mean radius %.5f\n", before, after, q.colwise().norm().mean());
  EXPECT_LE(after, before / 5.0);
  EXPECT_NEAR(q.colwise().norm().mean(), 1.0, 0.01);
  // a smooth low-pass and a band enhancement keep the shape's size
  const Eigen::MatrixXd smooth = spectralFilter(basis, p.transpose(), smoothLowPass(20.0), 0.0);
  EXPECT_NEAR(Eigen::Matrix3Xd(smooth.transpose()).colwise().norm().mean(), 1.0, 0.02);
  const Eigen::MatrixXd enhanced = spectralFilter(basis, p.transpose(), bandEnhancement(4, 15, 1.0), 1.0);
  EXPECT_GT(radial_rms(enhanced.transpose()), before) << "exaggerating bands 4-15 adds relief";
}

// Two separate spheres: two zero eigenvalues, and the basis says so.
TEST(ManifoldHarmonics, DisconnectedCloudHasOneZeroPerComponent)
{
  ShapeSample a = makeSphere(2000, Sampling::kFibonacci);
  ShapeSample b = makeSphere(2000, Sampling::kFibonacci);
  for (auto& p : b.cloud)
    p.x += 3.0f;
  a.cloud += b.cloud;
  const HarmonicBasis basis = defaultBasis(positions(a), 8);
  EXPECT_EQ(basis.component_count, 2);
  EXPECT_LE(basis.eigenvalues(1), 1e-9);
  EXPECT_GT(basis.eigenvalues(2), 1.5);
}

TEST(ManifoldHarmonics, BasisFileRoundTripAndCorruption)
{
  const Cloud::Ptr cloud = positions(makeSphere(800, Sampling::kFibonacci));
  const HarmonicBasis basis = defaultBasis(cloud, 10);
  const ScratchDirectory dir("basis_roundtrip");
  const std::string path = dir.file("basis.pbmh");
  std::string error;
  ASSERT_TRUE(saveHarmonicBasis(path, basis, error)) << error;
  HarmonicBasis loaded;
  ASSERT_TRUE(loadHarmonicBasis(path, loaded, error)) << error;
  EXPECT_EQ(loaded.vectors, basis.vectors);
  EXPECT_EQ(loaded.eigenvalues, basis.eigenvalues);
  EXPECT_EQ(loaded.mass, basis.mass);
  EXPECT_EQ(loaded.point_indices, basis.point_indices);
  EXPECT_EQ(loaded.parameters.t, basis.parameters.t);
  EXPECT_EQ(loaded.reported, basis.reported);

  // flip one byte in the middle: checksum catches it; truncate: size check catches it
  std::string bytes;
  {
    std::ifstream in(path, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  std::string flipped = bytes;
  flipped[flipped.size() / 2] ^= 0x10;
  std::ofstream(path + ".bad", std::ios::binary) << flipped;
  EXPECT_FALSE(loadHarmonicBasis(path + ".bad", loaded, error));
  EXPECT_NE(error.find("corrupt"), std::string::npos) << error;
  std::ofstream(path + ".short", std::ios::binary) << bytes.substr(0, bytes.size() - 100);
  EXPECT_FALSE(loadHarmonicBasis(path + ".short", loaded, error));
  EXPECT_NE(error.find("truncated"), std::string::npos) << error;
  std::ofstream(path + ".junk", std::ios::binary) << "not a basis";
  EXPECT_FALSE(loadHarmonicBasis(path + ".junk", loaded, error));
  EXPECT_FALSE(loadHarmonicBasis(dir.file("does/not/exist.pbmh"), loaded, error));
  EXPECT_EQ(loaded.vectors, basis.vectors) << "a failed load leaves the target untouched";
}

TEST(ManifoldHarmonics, BasisFileThroughLinksAndFifos)
{
  // saveHarmonicBasis keeps a symbolic link (the file it names is replaced) and writes through a
  // FIFO instead of replacing it with a regular file; writeHarmonicBasis gives the same bytes.
  namespace fs = std::filesystem;
  const Cloud::Ptr cloud = positions(makeSphere(400, Sampling::kFibonacci));
  const HarmonicBasis basis = defaultBasis(cloud, 4);
  const ScratchDirectory scratch("basis_links");
  const fs::path dir = scratch.path();
  std::string error;
  std::ostringstream direct;
  ASSERT_TRUE(writeHarmonicBasis(direct, basis, error)) << error;
  const auto bytesOf = [](const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  fs::create_symlink("target.pbmh", dir / "link.pbmh");
  ASSERT_TRUE(saveHarmonicBasis((dir / "link.pbmh").string(), basis, error)) << error;
  EXPECT_TRUE(fs::is_symlink(dir / "link.pbmh"));
  EXPECT_EQ(bytesOf(dir / "target.pbmh"), direct.str());
  ASSERT_EQ(::mkfifo((dir / "fifo").c_str(), 0600), 0);
  EXPECT_FALSE(saveHarmonicBasis((dir / "fifo").string(), basis, error)); // no reader: an error, not a wait
  EXPECT_NE(error.find("no process reads"), std::string::npos) << error;
  std::string received;
  std::thread reader([&] { received = bytesOf(dir / "fifo"); });
  bool saved = false;
  for (int attempt = 0; attempt < 200 && !saved; ++attempt) { // until the reader has opened it
    saved = saveHarmonicBasis((dir / "fifo").string(), basis, error);
    if (!saved)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  reader.join();
  EXPECT_TRUE(saved) << error;
  EXPECT_EQ(received, direct.str());
  EXPECT_TRUE(fs::is_fifo(dir / "fifo"));
}

TEST(ManifoldHarmonics, WhatCannotBeLoadedIsNotSavedAndSizesAreChecked)
{
  const Cloud::Ptr cloud = positions(makeSphere(300, Sampling::kFibonacci));
  const HarmonicBasis basis = defaultBasis(cloud, 4);
  const ScratchDirectory dir("basis_unloadable");
  const std::string path = dir.file("basis.pbmh");
  std::string error;
  ASSERT_TRUE(saveHarmonicBasis(path, basis, error)) << error;
  std::ifstream before_in(path, std::ios::binary);
  const std::string before(std::istreambuf_iterator<char>(before_in), {});
  // Bases loadHarmonicBasis would refuse: not written, the existing file kept.
  HarmonicBasis small_cloud = basis, bad_index = basis, negative_index = basis;
  small_cloud.cloud_size = 5;
  bad_index.point_indices[0] = 99999;
  negative_index.point_indices[0] = -3;
  for (const HarmonicBasis* b : {&small_cloud, &bad_index, &negative_index}) {
    EXPECT_FALSE(saveHarmonicBasis(path, *b, error));
    EXPECT_FALSE(error.empty());
  }
  EXPECT_FALSE(saveHarmonicBasis(path, HarmonicBasis(), error)); // no basis at all
  std::ifstream after_in(path, std::ios::binary);
  EXPECT_EQ(std::string(std::istreambuf_iterator<char>(after_in), {}), before);
  // Transforms of the wrong size: an error, not a read out of bounds.
  EXPECT_THROW(forwardTransform(basis, Eigen::MatrixXd::Ones(10, 1)), std::invalid_argument);
  EXPECT_THROW(inverseTransform(basis, Eigen::MatrixXd::Ones(3, 1)), std::invalid_argument);
  EXPECT_THROW(spectralFilter(basis, Eigen::MatrixXd::Ones(10, 1), sharpLowPass(2), 0.0), std::invalid_argument);
  EXPECT_EQ(inverseTransform(basis, forwardTransform(basis, Eigen::MatrixXd::Ones(300, 1))).rows(), 300);
  // An operator whose point indices do not match its rows.
  LaplaceOperator op = defaultOperator(cloud);
  op.point_indices.assign(10, 0);
  HarmonicsOptions options;
  options.number_of_bases = 4;
  HarmonicBasis out;
  EXPECT_FALSE(computeManifoldHarmonics(op, options, out, error));
  EXPECT_NE(error.find("point indices"), std::string::npos) << error;
}

TEST(ManifoldHarmonics, SolverFailuresAreErrors)
{
  const LaplaceOperator op = defaultOperator(positions(makeSphere(2000, Sampling::kFibonacci)));
  EigenSolverOptions options;
  EigenSolverResult result;
  std::string error;
  EXPECT_FALSE(solveSmallestEigenpairs(op.stiffness, op.mass, 0, options, result, error));
  EXPECT_FALSE(solveSmallestEigenpairs(op.stiffness, op.mass, 2001, options, result, error));
  Eigen::VectorXd bad_mass = op.mass;
  bad_mass(3) = 0.0;
  EXPECT_FALSE(solveSmallestEigenpairs(op.stiffness, bad_mass, 5, options, result, error));
  Eigen::SparseMatrix<double> nan_stiffness = op.stiffness;
  nan_stiffness.valuePtr()[7] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(solveSmallestEigenpairs(nan_stiffness, op.mass, 5, options, result, error));
  // an indefinite "stiffness" makes the Cholesky factorisation fail, with a clear message
  Eigen::SparseMatrix<double> indefinite = op.stiffness;
  indefinite.diagonal()(17) = -indefinite.diagonal()(17);
  EXPECT_FALSE(solveSmallestEigenpairs(indefinite, op.mass, 5, options, result, error));
  EXPECT_NE(error.find("factoris"), std::string::npos) << error;
  // not enough convergence budget
  EigenSolverOptions starved = options;
  starved.max_iterations = 1;
  starved.tolerance = 1e-14;
  EXPECT_FALSE(solveSmallestEigenpairs(op.stiffness, op.mass, 60, starved, result, error));
  EXPECT_NE(error.find("converge"), std::string::npos) << error;
  // memory guard: refuse instead of being killed
  EigenSolverOptions tiny = options;
  tiny.memory_limit_bytes = 1024;
  EXPECT_FALSE(solveSmallestEigenpairs(op.stiffness, op.mass, 10, tiny, result, error));
  EXPECT_NE(error.find("GiB"), std::string::npos) << error;

  // non-symmetric operators are rejected for bases
  LaplaceOperator nonsymmetric = op;
  nonsymmetric.symmetric = false;
  HarmonicBasis basis;
  HarmonicsOptions h;
  h.number_of_bases = 5;
  EXPECT_FALSE(computeManifoldHarmonics(nonsymmetric, h, basis, error));
}

// computeManifoldHarmonics fills in the automatic preconditioner ratio from the operator's own
// t and h (a random cloud's automatic kernel, t ~ 2.8 h^2, gets e^-1 instead of e^-2), and the
// LOBPCG with it still returns the direct solve's eigenvalues; an explicit ratio is kept.
TEST(ManifoldHarmonics, PreconditionerRatioFollowsTheOperatorsKernelWidth)
{
  const LaplaceOperator op = defaultOperator(positions(makeSphere(3000, Sampling::kRandom, 3)));
  const double h2_over_t = op.parameters.spacing * op.parameters.spacing / op.parameters.t;
  ASSERT_LT(h2_over_t, 0.5); // the automatic rule widened the kernel (random sampling)
  HarmonicsOptions options;
  options.number_of_bases = 12;
  options.extrapolate = false;
  options.solver.method = EigenMethod::kBlockLanczos;
  HarmonicBasis direct, lobpcg;
  EigenSolverResult statistics;
  std::string error;
  ASSERT_TRUE(computeManifoldHarmonics(op, options, direct, error)) << error;
  options.solver.method = EigenMethod::kPreconditionedLobpcg;
  ASSERT_TRUE(computeManifoldHarmonics(op, options, lobpcg, error, &statistics)) << error;
  EXPECT_EQ(statistics.preconditioner_ratio, automaticPreconditionerRatio(op.parameters.t, op.parameters.spacing));
  EXPECT_DOUBLE_EQ(statistics.preconditioner_ratio, std::exp(-1.0));
  EXPECT_LE((lobpcg.eigenvalues - direct.eigenvalues).cwiseAbs().maxCoeff(), 1e-9 * direct.eigenvalues(11));

  options.solver.preconditioner_ratio = 0.25;
  ASSERT_TRUE(computeManifoldHarmonics(op, options, lobpcg, error, &statistics)) << error;
  EXPECT_EQ(statistics.preconditioner_ratio, 0.25);
}

// Scan lines: a unit sphere sampled on 20 rings of constant latitude, 10x denser along each ring
// than between rings (5,098 points, exact normals). The sparsified preconditioner of the default
// method's LOBPCG trial misses enough of the coupling across rings that the LOBPCG does not
// converge; the trial is then given up after its 40 iterations (before: the full 1,000, 37-165 s
// on an 11,000-point cloud of this kind, for a direct solve of 2 s) and the direct solve answers,
// with the eigenvalues it gives on its own.
TEST(ManifoldHarmonics, AGivenUpLobpcgTrialIsShortAndTheDirectSolveAnswers)
{
  pcl::PointCloud<pcl::PointNormal>::Ptr cloud(new pcl::PointCloud<pcl::PointNormal>);
  const int rings = 20;
  const double ring_spacing = M_PI / rings, along = ring_spacing / 10.0;
  for (int k = 0; k < rings; ++k) {
    const double theta = (k + 0.5) * ring_spacing;
    const int m = std::max(1, static_cast<int>(std::lround(2.0 * M_PI * std::sin(theta) / along)));
    for (int q = 0; q < m; ++q) {
      const double phi = 2.0 * M_PI * q / m;
      pcl::PointNormal p;
      p.x = p.normal_x = static_cast<float>(std::sin(theta) * std::cos(phi));
      p.y = p.normal_y = static_cast<float>(std::sin(theta) * std::sin(phi));
      p.z = p.normal_z = static_cast<float>(std::cos(theta));
      cloud->push_back(p);
    }
  }
  ASSERT_EQ(cloud->size(), 5098u);
  PointLaplacian<pcl::PointNormal, pcl::PointNormal> laplacian;
  laplacian.setInputCloud(cloud);
  laplacian.setInputNormals(cloud);
  LaplaceOperator op;
  ASSERT_TRUE(laplacian.compute(op)) << laplacian.getLastError();
  HarmonicsOptions options;
  options.number_of_bases = 10;
  options.extrapolate = false;
  HarmonicBasis automatic, direct;
  EigenSolverResult statistics, direct_statistics;
  std::string error;
  ASSERT_TRUE(computeManifoldHarmonics(op, options, automatic, error, &statistics)) << error;
  ASSERT_GT(statistics.abandoned_lobpcg_iterations, 0) << "the LOBPCG trial converged: the premise no longer holds";
  EXPECT_EQ(statistics.abandoned_lobpcg_iterations, 40);
  EXPECT_GT(statistics.abandoned_seconds, 0.0);
  EXPECT_EQ(statistics.lobpcg_iterations, 0); // the direct solve answered
  options.solver.method = EigenMethod::kBlockLanczos;
  ASSERT_TRUE(computeManifoldHarmonics(op, options, direct, error, &direct_statistics)) << error;
  EXPECT_EQ(direct_statistics.abandoned_seconds, 0.0);
  EXPECT_TRUE(automatic.eigenvalues == direct.eigenvalues);
}

TEST(ManifoldHarmonics, DeterministicAndSignRule)
{
  const Cloud::Ptr cloud = positions(makeSphere(3000, Sampling::kRandom, 8));
  const HarmonicBasis a = defaultBasis(cloud, 12), b = defaultBasis(cloud, 12);
  EXPECT_EQ(a.vectors, b.vectors);
  EXPECT_EQ(a.eigenvalues, b.eigenvalues);
  for (int i = 0; i < 12; ++i) {
    Eigen::Index arg;
    a.vectors.col(i).cwiseAbs().maxCoeff(&arg);
    EXPECT_GT(a.vectors(arg, i), 0.0);
  }
}

TEST(ManifoldHarmonics, ClearedIndicesAreNotKeptByTheOperatorInside)
{
  // The operator is global: a subset is refused. Cleared again (setIndices(nullptr)), the next
  // compute() uses the whole cloud; the inner PointLaplacian kept the subset before.
  const Cloud::Ptr cloud = positions(makeSphere(600, Sampling::kFibonacci));
  ManifoldHarmonics<pcl::PointXYZ> mh;
  mh.setInputCloud(cloud);
  mh.setNumberOfBases(4);
  HarmonicBasis whole, subset, again;
  ASSERT_TRUE(mh.compute(whole)) << mh.getLastError();
  pcl::IndicesPtr first_half(new pcl::Indices(300));
  std::iota(first_half->begin(), first_half->end(), 0);
  mh.setIndices(first_half);
  EXPECT_FALSE(mh.compute(subset));
  EXPECT_NE(mh.getLastError().find("global"), std::string::npos) << mh.getLastError();
  mh.setIndices(pcl::IndicesPtr());
  ASSERT_TRUE(mh.compute(again)) << mh.getLastError();
  EXPECT_EQ(again.eigenvalues, whole.eigenvalues);
  EXPECT_EQ(again.vectors, whole.vectors);
}
