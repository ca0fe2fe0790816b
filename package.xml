<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pcl_pbmh</name>
  <!-- Must equal project(VERSION) in CMakeLists.txt: checked by the ctest package.xml test. -->
  <version>0.1.0</version>
  <description>
    Point-Based Manifold Harmonics for the Point Cloud Library: a symmetrizable heat-kernel
    Laplace-Beltrami operator on tangent-plane Voronoi areas of a point cloud, its orthogonal
    manifold harmonic bases, spectral transform and filtering, and the comparison operators of
    Liu, Prabhakaran and Guo, "Point-Based Manifold Harmonics" (IEEE TVCG 2012).
  </description>
  <maintainer email="pcl_pbmh@example.org">pcl_pbmh maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>cmake</buildtool_depend>

  <!-- rosdep keys. libpcl-all-dev resolves to libpcl-dev on Debian/Ubuntu (PCL with VTK, so
       pcl_visualization is available for the optional render tool). -->
  <depend>libpcl-all-dev</depend>
  <depend>eigen</depend>
  <depend>boost</depend>
  <depend>suitesparse</depend>
  <!-- Spectra 1.0 (header-only; Debian libspectra-dev) is also required. No rosdep key is known
       for it, and an unknown key makes `rosdep install` fail, so it is not listed here:
       install it with scripts/install_deps.sh (or `apt-get install libspectra-dev`).
       OpenMP comes with the compiler (GCC libgomp). -->

  <test_depend>gtest</test_depend>

  <export>
    <build_type>cmake</build_type>
  </export>
</package>
