/*
 * pcl_pbmh_render: an off-screen PNG picture of one scalar field of a point cloud.
 *
 *   pcl_pbmh_render IN.pcd OUT.png -field NAME [-views K] [-size WxH] [options]
 *
 * The field (a basis function h<i>, area, status, a Laplacian Lf, any numeric PCD field with
 * COUNT 1) is mapped with pcl_pbmh's diverging (signed fields, symmetric range [-m, m]) or
 * sequential colour map and drawn from K directions chosen from the cloud's principal axes, one
 * pcl::visualization viewport each, with a colour bar and a title. Rendering is off-screen (an
 * OpenGL frame buffer object), so the picture may be larger than the X screen; an X server is
 * still needed for the OpenGL context: run under `xvfb-run -a` where there is no display.
 * See docs/RENDERING.md.
 */
#include "tool_common.h"

#include <pcl_pbmh/colormap.h>

#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/visualization/pcl_visualizer.h>

#include <vtkCamera.h>
#include <vtkImageData.h>
#include <vtkLookupTable.h>
#include <vtkPNGWriter.h>
#include <vtkRenderWindow.h>
#include <vtkRenderer.h>
#include <vtkRendererCollection.h>
#include <vtkScalarBarActor.h>
#include <vtkSmartPointer.h>
#include <vtkTextActor.h>
#include <vtkTextProperty.h>
#include <vtkUnsignedCharArray.h>
#include <vtkWindowToImageFilter.h>

#include <Eigen/Eigenvalues>

#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

namespace {

namespace tools = pcl_pbmh::tools;
using pcl::console::print_info;
using pcl::console::print_value;

constexpr int kDefaultViews = 4;
constexpr int kMaxViews = 6;
constexpr int kDefaultWidth = 1280;
constexpr int kDefaultHeight = 960;
constexpr int kMinSide = 64;
constexpr int kMaxSide = 8192;
constexpr double kDefaultPercentile = 100.0;
constexpr int kMaxPointSize = 64;
// Side of a point's square in units of the sampling spacing: >= ~1.4 closes the gaps of a
// uniform sample seen head-on (neighbours are up to ~1.3 spacings apart); more blurs detail.
constexpr double kPointSizeInSpacings = 1.5;

void
printHelp(const char* program)
{
  print_info("Render one scalar field of a point cloud to a PNG picture, off-screen.\n\n");
  print_info("Usage: %s IN.pcd OUT.png -field NAME [options]\n\n", program);
  print_info("  -field NAME      the field to show (any numeric PCD field with COUNT 1), required\n");
  print_info("  -views K         number of views, 1..%d, from the principal axes: front, back, top,\n", kMaxViews);
  print_info("                   bottom, right, left (default: ");
  print_value("%d", kDefaultViews);
  print_info(")\n");
  print_info("  -size WxH        picture size in pixels, each side %d..%d (default: ", kMinSide, kMaxSide);
  print_value("%dx%d", kDefaultWidth, kDefaultHeight);
  print_info(")\n");
  print_info("  -map KIND        auto | diverging | sequential (default: ");
  print_value("auto");
  print_info(": diverging, symmetric\n");
  print_info("                   around 0, when the field takes both signs, else sequential)\n");
  print_info("  -range MIN,MAX   values mapped to the two ends of the map (default: fitted to the field)\n");
  print_info("  -percentile P    fit the range to the P-th percentile of |f| (diverging) or to the\n");
  print_info("                   [100-P, P] percentiles (sequential), P in (50, 100], to clip outliers\n");
  print_info("                   such as boundary values of Lf (default: ");
  print_value("%g", kDefaultPercentile);
  print_info(")\n");
  print_info("  -point_size PX   point size in pixels, 1..%d (default: ", kMaxPointSize);
  print_value("automatic");
  print_info(", %.1f x the sampling spacing)\n", kPointSizeInSpacings);
  print_info("  -title TEXT      title above the colour bar (default: the field and file names)\n");
  print_info("  -no_legend       no colour bar, title or view labels (a bare picture)\n");
  print_info("  -quiet           print errors only\n");
  print_info("  -h, --help       this help\n\n");
  print_info("Non-finite points are skipped; NaN field values are drawn in grey (128, 128, 128).\n");
  print_info("Needs an X server for OpenGL; without a display run it as\n");
  print_info("  xvfb-run -a -s \"-screen 0 1280x1024x24\" %s ...\n", program);
}

/// Print the one-line reason and exit 1 at once: std::exit skips the destructors of main's
/// locals, so the running StageTimer does not add a timing line after the error.
[[noreturn]] void
die(const std::string& reason)
{
  tools::fail(reason);
  std::exit(1);
}

bool
endsWithIgnoringCase(const std::string& s, const std::string& suffix)
{
  if (s.size() < suffix.size())
    return false;
  for (std::size_t i = 0; i < suffix.size(); ++i)
    if (std::tolower(static_cast<unsigned char>(s[s.size() - suffix.size() + i])) !=
        std::tolower(static_cast<unsigned char>(suffix[i])))
      return false;
  return true;
}

/// Parse "WxH" strictly (decimal integers, nothing else).
bool
parseSize(const std::string& text, int& width, int& height, std::string& error)
{
  const std::size_t x = text.find_first_of("xX");
  auto parse = [](const std::string& s, int& v) {
    if (s.empty() || s.size() > 6 || s.find_first_not_of("0123456789") != std::string::npos)
      return false;
    v = std::stoi(s);
    return true;
  };
  int w = 0, h = 0;
  if (x == std::string::npos || !parse(text.substr(0, x), w) || !parse(text.substr(x + 1), h)) {
    error = "option -size: '" + text + "' is not WxH (e.g. 1280x960)";
    return false;
  }
  if (w < kMinSide || w > kMaxSide || h < kMinSide || h > kMaxSide) {
    error = "option -size: " + text + " is out of range (each side " + std::to_string(kMinSide) + ".." +
            std::to_string(kMaxSide) + " pixels)";
    return false;
  }
  width = w;
  height = h;
  return true;
}

/// Parse "MIN,MAX" strictly (two finite numbers, MIN < MAX).
bool
parseRange(const std::string& text, double& lower, double& upper, std::string& error)
{
  const std::size_t comma = text.find(',');
  auto parse = [](const std::string& s, double& v) {
    if (s.empty())
      return false;
    char* end = nullptr;
    v = std::strtod(s.c_str(), &end);
    return end == s.c_str() + s.size() && std::isfinite(v);
  };
  double lo = 0.0, hi = 0.0;
  if (comma == std::string::npos || !parse(text.substr(0, comma), lo) || !parse(text.substr(comma + 1), hi)) {
    error = "option -range: '" + text + "' is not MIN,MAX (e.g. -1,1)";
    return false;
  }
  if (!(lo < hi)) {
    error = "option -range: " + text + " needs MIN < MAX";
    return false;
  }
  lower = lo;
  upper = hi;
  return true;
}

/// One camera: looks from `from` (unit, centre + from * distance) with screen-up `up`.
struct View
{
  const char* name;
  Eigen::Vector3d from;
  Eigen::Vector3d up;
};

/// Principal frame of the finite points: axes(:, 0) the largest spread, axes(:, 2) the smallest
/// (the normal of a flat cloud). Signs are fixed so the frame does not flip between runs:
/// a3 and a2 have a positive largest component, a1 = a2 x a3 (right-handed).
struct Frame
{
  Eigen::Vector3d centre;        // box centre in world coordinates
  Eigen::Matrix3d axes;          // columns a1, a2, a3
  Eigen::Vector3d half_extent;   // half box sizes along a1, a2, a3
};

Eigen::Vector3d
positiveLargestComponent(Eigen::Vector3d v)
{
  Eigen::Index k = 0;
  v.cwiseAbs().maxCoeff(&k);
  return v[k] < 0 ? Eigen::Vector3d(-v) : v;
}

Frame
principalFrame(const Eigen::Matrix3Xd& p)
{
  Frame f;
  const Eigen::Vector3d mean = p.rowwise().mean();
  const Eigen::Matrix3Xd c = p.colwise() - mean;
  const Eigen::Matrix3d cov = c * c.transpose() / static_cast<double>(std::max<Eigen::Index>(p.cols(), 1));
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
  // Eigen sorts ascending: column 2 has the largest variance.
  const Eigen::Vector3d a3 = positiveLargestComponent(es.eigenvectors().col(0));
  const Eigen::Vector3d a2 = positiveLargestComponent(es.eigenvectors().col(1));
  const Eigen::Vector3d a1 = a2.cross(a3).normalized();
  f.axes.col(0) = a1;
  f.axes.col(1) = a2;
  f.axes.col(2) = a3;
  const Eigen::Matrix3Xd local = f.axes.transpose() * c;
  const Eigen::Vector3d lo = local.rowwise().minCoeff();
  const Eigen::Vector3d hi = local.rowwise().maxCoeff();
  f.half_extent = 0.5 * (hi - lo);
  f.centre = mean + f.axes * (0.5 * (hi + lo));
  return f;
}

std::vector<View>
viewsFor(const Frame& f, int count)
{
  const Eigen::Vector3d a1 = f.axes.col(0), a2 = f.axes.col(1), a3 = f.axes.col(2);
  // Front/back look along the smallest spread, so a flat cloud is seen face-on first; with
  // up = a2 the largest spread (a1) runs horizontally.
  const std::array<View, kMaxViews> all{{{"front", a3, a2},
                                         {"back", -a3, a2},
                                         {"top", a2, -a3},
                                         {"bottom", -a2, a3},
                                         {"right", a1, a2},
                                         {"left", -a1, a2}}};
  return std::vector<View>(all.begin(), all.begin() + count);
}

/// 90th percentile of the distance from a point to its nearest other point (sampled for large
/// clouds).
double
samplingSpacing(const pcl::PointCloud<pcl::PointXYZ>::Ptr& cloud, double fallback)
{
  if (cloud->size() < 2)
    return fallback;
  pcl::KdTreeFLANN<pcl::PointXYZ> tree;
  tree.setInputCloud(cloud);
  const std::size_t samples = std::min<std::size_t>(cloud->size(), 4096);
  const std::size_t stride = cloud->size() / samples;
  std::vector<double> d;
  d.reserve(samples);
  pcl::Indices idx(3);
  std::vector<float> sq(3);
  for (std::size_t s = 0; s < samples; ++s) {
    const int n = tree.nearestKSearch((*cloud)[s * stride], 3, idx, sq);
    // The query itself (and exact duplicates) come back at distance 0: take the first > 0.
    for (int k = 0; k < n; ++k)
      if (sq[k] > 0.0f) {
        d.push_back(std::sqrt(static_cast<double>(sq[k])));
        break;
      }
  }
  if (d.empty())
    return fallback;
  // The 90th percentile rather than the median: where the density varies, the sparse parts
  // need the larger points (a 3:1 density ratio left holes with the median).
  const std::size_t q = d.size() * 9 / 10;
  std::nth_element(d.begin(), d.begin() + q, d.end());
  return d[q];
}

std::string
formatValue(double v)
{
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.4g", v);
  return buf;
}

struct Layout
{
  int rows = 1, cols = 1;
  int legend_height = 0; // pixels at the bottom
};

Layout
layoutFor(int views, int width, int height, bool legend)
{
  Layout l;
  static const int cols_landscape[kMaxViews + 1] = {1, 1, 2, 3, 2, 3, 3};
  l.cols = cols_landscape[views];
  l.rows = (views + l.cols - 1) / l.cols;
  if (legend)
    l.legend_height = std::clamp(static_cast<int>(std::lround(0.12 * height)), 48, std::max(48, height / 3));
  if (height - l.legend_height > width && l.cols > l.rows)
    std::swap(l.rows, l.cols); // a portrait picture stacks the views
  return l;
}

} // namespace

int
main(int argc, char** argv)
{
  const tools::CommonOptions common = tools::parseCommonOptions(argc, argv);
  if (common.help) {
    printHelp(argv[0]);
    return 0;
  }
  const std::vector<std::string> value_options{"-field", "-views", "-size", "-map", "-range",
                                               "-percentile", "-point_size", "-title"};
  std::string error;
  if (!tools::checkOptions(argc, argv, value_options, {"-no_legend"}, error))
    die(error);
  if (common.ascii) // a common switch of the PCD-writing tools; accepting it here would ignore it
    die("option -ascii: pcl_pbmh_render writes a PNG, not a PCD");
  const std::vector<std::string> files = tools::positionalArguments(argc, argv, value_options);
  if (files.size() != 2 || !tools::hasPcdExtension(files[0]) || !endsWithIgnoringCase(files[1], ".png"))
    die("usage: pcl_pbmh_render IN.pcd OUT.png -field NAME [-views K] [-size WxH] (see -h)");
  const std::string& in_path = files[0];
  const std::string& out_path = files[1];

  // ---- options ----
  std::string field;
  if (tools::parseString(argc, argv, "-field", field) != tools::ParseResult::kOk || field.empty())
    die("option -field NAME is required (the field to render)");
  std::int64_t views = kDefaultViews;
  if (tools::parseInt64(argc, argv, "-views", views, 1, kMaxViews, error) == tools::ParseResult::kError)
    die(error);
  int width = kDefaultWidth, height = kDefaultHeight;
  std::string text;
  if (tools::parseString(argc, argv, "-size", text) == tools::ParseResult::kOk &&
      !parseSize(text, width, height, error))
    die(error);
  std::string map_name = "auto";
  tools::parseString(argc, argv, "-map", map_name);
  pcl_pbmh::ColorMapKind kind = pcl_pbmh::ColorMapKind::kDiverging;
  if (map_name != "auto" && !pcl_pbmh::parseColorMapKind(map_name, kind))
    die("option -map: '" + map_name + "' is not auto, diverging or sequential");
  bool explicit_range = false;
  double range_lo = 0.0, range_hi = 0.0;
  if (tools::parseString(argc, argv, "-range", text) == tools::ParseResult::kOk) {
    if (!parseRange(text, range_lo, range_hi, error))
      die(error);
    explicit_range = true;
  }
  double percentile = kDefaultPercentile;
  // Parsed without a range, so the range check below gives the real one, (50, 100].
  if (tools::parseDouble(argc, argv, "-percentile", percentile, -1e300, 1e300, error) == tools::ParseResult::kError)
    die(error);
  if (!(percentile > 50.0 && percentile <= 100.0))
    die("option -percentile: " + formatValue(percentile) + " is out of range (50, 100]");
  std::int64_t point_size_option = 0;
  if (tools::parseInt64(argc, argv, "-point_size", point_size_option, 1, kMaxPointSize, error) ==
      tools::ParseResult::kError)
    die(error);
  const bool legend = !pcl::console::find_switch(argc, argv, "-no_legend");
  std::string title = field + "  (" + std::filesystem::path(in_path).filename().string() + ")";
  tools::parseString(argc, argv, "-title", title);

  if (!tools::checkOutputPath(out_path, {in_path}, error))
    die(error);

  // ---- load ----
  tools::StageTimer timer(common.quiet);
  timer.start("load");
  pcl::PCLPointCloud2 cloud;
  if (!tools::loadCloud(in_path, cloud, error))
    die(error);
  const int fi = tools::fieldIndex(cloud, field);
  if (fi < 0) {
    std::string names;
    for (const auto& f : cloud.fields)
      names += (names.empty() ? "" : " ") + f.name;
    die(in_path + ": unknown field '" + field + "' (fields: " + names + ")");
  }
  if (cloud.fields[fi].count != 1)
    die(in_path + ": field '" + field + "' has COUNT " + std::to_string(cloud.fields[fi].count) +
                       "; only scalar fields (COUNT 1) can be rendered");
  Eigen::Matrix3Xd xyz;
  std::vector<double> values;
  if (!tools::toMatrix3Xd(cloud, xyz, error) || !tools::getFieldAsDouble(cloud, field, values, error))
    die(in_path + ": " + error);

  // ---- prepare: finite points, colours, frame, spacing ----
  timer.start("prepare");
  std::vector<Eigen::Index> kept;
  kept.reserve(static_cast<std::size_t>(xyz.cols()));
  for (Eigen::Index i = 0; i < xyz.cols(); ++i)
    if (xyz.col(i).allFinite())
      kept.push_back(i);
  if (kept.empty())
    die(in_path + ": no point has finite x, y, z");
  std::vector<double> kept_values(kept.size());
  Eigen::Matrix3Xd points(3, static_cast<Eigen::Index>(kept.size()));
  for (std::size_t k = 0; k < kept.size(); ++k) {
    points.col(static_cast<Eigen::Index>(k)) = xyz.col(kept[k]);
    kept_values[k] = values[static_cast<std::size_t>(kept[k])];
  }
  const std::size_t nan_values = static_cast<std::size_t>(
      std::count_if(kept_values.begin(), kept_values.end(), [](double v) { return !std::isfinite(v); }));
  if (nan_values == kept_values.size())
    die(in_path + ": field '" + field + "' has no finite value on the finite points");

  if (map_name == "auto")
    kind = pcl_pbmh::suggestColorMapKind(kept_values);
  pcl_pbmh::ColorMap colormap;
  {
    // The library reports through PCL_ERROR; the checks above make these calls succeed, and the
    // tool's own one-line reason is printed if they ever do not.
    tools::ScopedVerbosity silence(pcl::console::L_ALWAYS);
    const bool ok = explicit_range ? colormap.setRange(kind, range_lo, range_hi)
                                   : colormap.fit(kind, kept_values, percentile);
    if (!ok)
      die("cannot fit a colour range to field '" + field + "'");
  }

  const Frame frame = principalFrame(points);
  // Coordinates relative to the box centre: VTK renders in float, which would jitter clouds far
  // from the origin (geo-referenced scans).
  pcl::PointCloud<pcl::PointXYZRGB>::Ptr coloured(new pcl::PointCloud<pcl::PointXYZRGB>);
  pcl::PointCloud<pcl::PointXYZ>::Ptr plain(new pcl::PointCloud<pcl::PointXYZ>);
  coloured->resize(kept.size());
  plain->resize(kept.size());
  for (std::size_t k = 0; k < kept.size(); ++k) {
    const Eigen::Vector3d p = points.col(static_cast<Eigen::Index>(k)) - frame.centre;
    pcl::PointXYZRGB& q = (*coloured)[k];
    q.x = static_cast<float>(p.x());
    q.y = static_cast<float>(p.y());
    q.z = static_cast<float>(p.z());
    const pcl_pbmh::Rgb8 c = colormap.map(kept_values[k]);
    q.r = c.r;
    q.g = c.g;
    q.b = c.b;
    (*plain)[k].getVector3fMap() = q.getVector3fMap();
  }
  double radius = frame.half_extent.norm();
  if (!(radius > 0.0))
    radius = 1.0; // a single point, or coincident points: any scale shows them
  const double spacing = samplingSpacing(plain, radius / 50.0);

  // ---- render ----
  const char* display = std::getenv("DISPLAY");
  if (display == nullptr || display[0] == '\0')
    die("no X display (DISPLAY is unset): run under xvfb-run -a -s \"-screen 0 1280x1024x24\"");
  timer.start("render");
  const Layout layout = layoutFor(static_cast<int>(views), width, height, legend);
  const double legend_fraction = static_cast<double>(layout.legend_height) / height;

  vtkSmartPointer<vtkRenderWindow> window = vtkSmartPointer<vtkRenderWindow>::New();
  // Off-screen: drawn into a frame buffer object, never mapped, and not limited to the screen size.
  window->SetOffScreenRendering(1);
  // No multisampling: edge pixels blended with the background would show colours that are not
  // in the map (and values that are not in the field).
  window->SetMultiSamples(0);
  vtkSmartPointer<vtkRenderer> base_renderer = vtkSmartPointer<vtkRenderer>::New();
  pcl::visualization::PCLVisualizer viewer(base_renderer, window, "pcl_pbmh_render", false);
  viewer.setSize(width, height);
  viewer.setBackgroundColor(1.0, 1.0, 1.0);
  vtkRendererCollection* renderers = viewer.getRendererCollection();

  const std::vector<View> camera_views = viewsFor(frame, static_cast<int>(views));
  pcl::visualization::PointCloudColorHandlerRGBField<pcl::PointXYZRGB> rgb(coloured);
  const double view_w = 1.0 / layout.cols;
  const double view_h = (1.0 - legend_fraction) / layout.rows;
  const double view_px_w = view_w * width, view_px_h = view_h * height;
  std::vector<int> point_sizes;
  for (std::size_t v = 0; v < camera_views.size(); ++v) {
    const int row = static_cast<int>(v) / layout.cols, col = static_cast<int>(v) % layout.cols;
    const double x0 = col * view_w;
    const double y1 = 1.0 - row * view_h; // row 0 at the top
    int viewport = 0;
    viewer.createViewPort(x0, y1 - view_h, x0 + view_w, y1, viewport);
    viewer.createViewPortCamera(viewport); // PCL viewports share one camera unless told otherwise
    viewer.setBackgroundColor(1.0, 1.0, 1.0, viewport);
    const std::string id = "cloud" + std::to_string(v);
    viewer.addPointCloud<pcl::PointXYZRGB>(coloured, rgb, id, viewport);

    // Orthographic camera fitted to the cloud's box as seen from this side.
    const View& view = camera_views[v];
    const Eigen::Vector3d right = (-view.from).cross(view.up);
    auto projected_half = [&](const Eigen::Vector3d& dir) {
      return (frame.axes.transpose() * dir).cwiseAbs().dot(frame.half_extent);
    };
    const double aspect = view_px_w / view_px_h;
    double scale = std::max(projected_half(view.up), projected_half(right) / aspect);
    if (!(scale > 0.0))
      scale = radius;
    scale *= 1.08; // margin for the point squares and the view label
    const double pixels_per_unit = view_px_h / (2.0 * scale);
    const int point_size =
        point_size_option > 0
            ? static_cast<int>(point_size_option)
            : std::clamp(static_cast<int>(std::ceil(kPointSizeInSpacings * spacing * pixels_per_unit)), 1,
                         kMaxPointSize);
    point_sizes.push_back(point_size);
    viewer.setPointCloudRenderingProperties(pcl::visualization::PCL_VISUALIZER_POINT_SIZE, point_size, id,
                                            viewport);

    vtkRenderer* renderer = vtkRenderer::SafeDownCast(renderers->GetItemAsObject(viewport));
    if (renderer == nullptr)
      die("internal error: viewport " + std::to_string(viewport) + " has no renderer");
    vtkCamera* camera = renderer->GetActiveCamera();
    camera->ParallelProjectionOn();
    camera->SetFocalPoint(0.0, 0.0, 0.0); // the box centre (coordinates are centred)
    const Eigen::Vector3d eye = view.from * (3.0 * radius);
    camera->SetPosition(eye.x(), eye.y(), eye.z());
    camera->SetViewUp(view.up.x(), view.up.y(), view.up.z());
    camera->SetParallelScale(scale);
    renderer->ResetCameraClippingRange();

    if (legend) {
      const int font = std::clamp(static_cast<int>(view_px_h / 22.0), 10, 28);
      viewer.addText(view.name, 6, static_cast<int>(view_px_h) - font - 6, font, 0.3, 0.3, 0.3,
                     "label" + std::to_string(v), viewport);
    }
  }

  if (legend) {
    int viewport = 0;
    viewer.createViewPort(0.0, 0.0, 1.0, legend_fraction, viewport);
    viewer.setBackgroundColor(1.0, 1.0, 1.0, viewport);
    vtkRenderer* renderer = vtkRenderer::SafeDownCast(renderers->GetItemAsObject(viewport));
    if (renderer == nullptr)
      die("internal error: legend viewport has no renderer");

    const int entries = 256;
    const std::vector<pcl_pbmh::Rgb8> table = colormap.table(entries);
    vtkSmartPointer<vtkLookupTable> lut = vtkSmartPointer<vtkLookupTable>::New();
    lut->SetNumberOfTableValues(entries);
    lut->SetRange(colormap.lower(), colormap.upper());
    for (int i = 0; i < entries; ++i)
      lut->SetTableValue(i, table[i].r / 255.0, table[i].g / 255.0, table[i].b / 255.0, 1.0);
    lut->Build();

    const int font = std::clamp(layout.legend_height / 4, 10, 32);
    vtkSmartPointer<vtkScalarBarActor> bar = vtkSmartPointer<vtkScalarBarActor>::New();
    bar->SetLookupTable(lut);
    bar->SetOrientationToHorizontal();
    bar->SetNumberOfLabels(5);
    bar->SetLabelFormat("%-#.3g");
    bar->SetMaximumNumberOfColors(entries);
    bar->UnconstrainedFontSizeOn();
    bar->GetLabelTextProperty()->SetColor(0.0, 0.0, 0.0);
    bar->GetLabelTextProperty()->SetFontSize(font);
    bar->GetLabelTextProperty()->ShadowOff();
    bar->GetLabelTextProperty()->BoldOff();
    bar->GetLabelTextProperty()->ItalicOff();
    bar->SetTextPositionToPrecedeScalarBar(); // labels below the bar
    bar->GetPositionCoordinate()->SetCoordinateSystemToNormalizedViewport();
    bar->SetPosition(0.5, 0.08);
    bar->SetWidth(0.47);
    bar->SetHeight(0.86);
    bar->SetBarRatio(0.45);
    renderer->AddActor2D(bar);

    std::ostringstream info;
    info << pcl_pbmh::colorMapKindName(kind) << " map, " << (explicit_range ? "range " : "fitted range ")
         << "[" << formatValue(colormap.lower()) << ", " << formatValue(colormap.upper()) << "]";
    if (!explicit_range && percentile < 100.0)
      info << " (" << formatValue(percentile) << "th percentile)";
    info << ", " << kept.size() << " points";
    if (nan_values > 0)
      info << ", " << nan_values << " NaN (grey)";
    // Text of the left half: font sizes so that a line of c characters (about 0.6 c em wide)
    // fits in 47 % of the width.
    const double text_width = 0.47 * width;
    auto fitted_font = [&](const std::string& line, int preferred) {
      const int by_width = static_cast<int>(text_width / (0.6 * std::max<std::size_t>(line.size(), 1)));
      return std::clamp(std::min(preferred, by_width), 8, 40);
    };
    const std::string info_text = info.str();
    const int title_font = fitted_font(title, layout.legend_height * 2 / 5);
    const int info_font = fitted_font(info_text, layout.legend_height / 5);
    viewer.addText(title, 10, layout.legend_height / 2 + 2, title_font, 0.0, 0.0, 0.0, "title", viewport);
    viewer.addText(info_text, 10, std::max(2, layout.legend_height / 2 - info_font - 6), info_font, 0.2, 0.2, 0.2,
                   "info", viewport);
  }

  window->Render();
  const int* rendered_size = window->GetSize();
  if (rendered_size[0] != width || rendered_size[1] != height)
    die("the render window is " + std::to_string(rendered_size[0]) + "x" +
                       std::to_string(rendered_size[1]) + ", not the requested " + std::to_string(width) + "x" +
                       std::to_string(height));

  vtkSmartPointer<vtkWindowToImageFilter> grab = vtkSmartPointer<vtkWindowToImageFilter>::New();
  grab->SetInput(window);
  grab->SetInputBufferTypeToRGB();
  grab->ReadFrontBufferOff(); // the back buffer holds the finished off-screen frame
  grab->Update();
  int dims[3] = {0, 0, 0};
  grab->GetOutput()->GetDimensions(dims);
  if (dims[0] != width || dims[1] != height)
    die("captured image is " + std::to_string(dims[0]) + "x" + std::to_string(dims[1]) +
                       ", not the requested " + std::to_string(width) + "x" + std::to_string(height));

  // ---- write: PNG encoded in memory, then written to a temporary file and renamed ----
  timer.start("write");
  vtkSmartPointer<vtkPNGWriter> png = vtkSmartPointer<vtkPNGWriter>::New();
  png->SetInputConnection(grab->GetOutputPort());
  png->WriteToMemoryOn();
  png->Write();
  vtkUnsignedCharArray* bytes = png->GetResult();
  if (png->GetErrorCode() != 0 || bytes == nullptr || bytes->GetNumberOfValues() == 0)
    die(out_path + ": PNG encoding failed");
  const auto write = [bytes](std::ostream& os) {
    os.write(reinterpret_cast<const char*>(bytes->GetPointer(0)), static_cast<std::streamsize>(bytes->GetNumberOfValues()));
    return static_cast<bool>(os);
  };
  if (!tools::writeFileAtomic(out_path, write, in_path, error))
    die(error);
  timer.stop();

  if (!common.quiet) {
    print_info("Rendered field '");
    print_value("%s", field.c_str());
    print_info("' (%s, [%s, %s]) of ", pcl_pbmh::colorMapKindName(kind), formatValue(colormap.lower()).c_str(),
               formatValue(colormap.upper()).c_str());
    print_value("%zu", kept.size());
    print_info(" points, %d view(s), point size %d px, ", static_cast<int>(views), point_sizes.front());
    print_value("%dx%d", width, height);
    print_info(" -> %s\n", out_path.c_str());
  }
  return 0;
}
