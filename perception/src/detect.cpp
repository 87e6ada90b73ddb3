#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <deque>
#include <limits>
#include <numeric>
#include <optional>

#include <Eigen/Eigenvalues>

#include <binpick/hw/pose.hpp>
#include <binpick/perception/detect.hpp>

namespace binpick::perception {

namespace {

constexpr float kEmpty = std::numeric_limits<float>::quiet_NaN();

// The height map over the boat interior, in the boat frame.
struct HeightMap {
  int w = 0;
  int h = 0;
  double cell = 0.0;
  double x0 = 0.0;  // boat-frame x, y of cell (0, 0)'s corner
  double y0 = 0.0;
  std::vector<float> z;                 // highest point per cell, NaN where none
  std::vector<Eigen::Vector3f> normal;  // unit, up; zero where unknown
  std::vector<std::uint8_t> edge;       // at a height step or beside an empty cell
  std::vector<int> label;               // region, -1 none
  std::vector<Eigen::Vector2f> xy;      // where in the cell its point is (NaN: filled, the centre)

  std::size_t Index(int u, int v) const {
    return static_cast<std::size_t>(v) * static_cast<std::size_t>(w) + static_cast<std::size_t>(u);
  }
  bool Inside(int u, int v) const { return u >= 0 && v >= 0 && u < w && v < h; }
  bool Valid(int u, int v) const { return Inside(u, v) && !std::isnan(z[Index(u, v)]); }
  Eigen::Vector3d Point(int u, int v) const {
    const std::size_t i = Index(u, v);
    if (std::isnan(xy[i].x()))
      return {x0 + (u + 0.5) * cell, y0 + (v + 0.5) * cell, static_cast<double>(z[i])};
    return {static_cast<double>(xy[i].x()), static_cast<double>(xy[i].y()),
            static_cast<double>(z[i])};
  }
};

HeightMap MakeHeightMap(const Cloud& cloud, const hw::BoatConfig& boat, const DetectOptions& o) {
  HeightMap m;
  m.cell = o.cell_m;
  const double half_l = 0.5 * boat.interior_length_m - o.wall_margin_m;
  const double half_w = 0.5 * boat.interior_width_m - o.wall_margin_m;
  m.w = std::max(1, static_cast<int>(std::ceil(2 * half_l / m.cell)));
  m.h = std::max(1, static_cast<int>(std::ceil(2 * half_w / m.cell)));
  m.x0 = -half_l;
  m.y0 = -half_w;
  const std::size_t n = static_cast<std::size_t>(m.w) * static_cast<std::size_t>(m.h);
  m.z.assign(n, kEmpty);
  // The point's own position, not the cell's centre: a cell-sized quantisation of the rims
  // would shift the fitted ends by tenths of a millimetre.
  m.xy.assign(n, Eigen::Vector2f(kEmpty, kEmpty));
  const Eigen::Isometry3f X_BoatBase = boat.X_BaseBoat.inverse().cast<float>();
  for (const Eigen::Vector3f& p : cloud.points_m) {
    if (!p.allFinite()) continue;
    const Eigen::Vector3f q = X_BoatBase * p;
    if (q.z() < o.floor_clearance_m) continue;  // the floor
    // In double and range-checked before the cast: a wild point must not overflow an int.
    const double fu = std::floor((q.x() - m.x0) / m.cell);
    const double fv = std::floor((q.y() - m.y0) / m.cell);
    if (!(fu >= 0 && fv >= 0 && fu < m.w && fv < m.h)) continue;  // outside the interior
    const int u = static_cast<int>(fu);
    const int v = static_cast<int>(fv);
    float& cell = m.z[m.Index(u, v)];
    if (std::isnan(cell) || q.z() > cell) {
      cell = q.z();
      m.xy[m.Index(u, v)] = q.head<2>();
    }
  }
  // The sweep leaves a profile every v / rate along it (0.5 mm at 50 mm/s and 100 Hz): columns
  // of cells between profiles stay empty. A gap of one or two cells between two of the same
  // surface is filled from them; wider gaps (shadows, edges) stay.
  std::vector<float> filled = m.z;
  const float step = static_cast<float>(o.step_m);
  for (int v = 0; v < m.h; ++v) {
    for (int u = 1; u + 1 < m.w; ++u) {
      const float zl = m.z[m.Index(u - 1, v)];
      if (!std::isnan(m.z[m.Index(u, v)]) || std::isnan(zl)) continue;
      for (int right = u + 1; right <= std::min(u + 2, m.w - 1); ++right) {
        const float zr = m.z[m.Index(right, v)];
        if (std::isnan(zr)) continue;
        if (std::abs(zl - zr) <= step) {
          for (int k = u; k < right; ++k) {
            filled[m.Index(k, v)] =
                zl + (zr - zl) * static_cast<float>(k - u + 1) / static_cast<float>(right - u + 1);
          }
        }
        break;
      }
    }
  }
  m.z = std::move(filled);
  // Dropouts on black surfaces leave single empty cells inside a surface: filled from their
  // neighbours when most of those are there and agree.
  for (int pass = 0; pass < 2; ++pass) {
    filled = m.z;
    for (int v = 1; v + 1 < m.h; ++v) {
      for (int u = 1; u + 1 < m.w; ++u) {
        if (!std::isnan(m.z[m.Index(u, v)])) continue;
        float lo = std::numeric_limits<float>::infinity();
        float hi = -lo;
        float sum = 0.0f;
        int count = 0;
        for (int dv = -1; dv <= 1; ++dv) {
          for (int du = -1; du <= 1; ++du) {
            const float zn = m.z[m.Index(u + du, v + dv)];
            if (std::isnan(zn)) continue;
            lo = std::min(lo, zn);
            hi = std::max(hi, zn);
            sum += zn;
            ++count;
          }
        }
        if (count >= 6 && hi - lo <= 2.0f * step)
          filled[m.Index(u, v)] = sum / static_cast<float>(count);
      }
    }
    m.z.swap(filled);
  }
  // Outliers: a cell that stands alone, or apart from every neighbour it has, is dropped.
  filled = m.z;
  for (int v = 1; v + 1 < m.h; ++v) {
    for (int u = 1; u + 1 < m.w; ++u) {
      const float z0 = m.z[m.Index(u, v)];
      if (std::isnan(z0)) continue;
      int neighbours = 0;
      int agree = 0;
      for (int dv = -1; dv <= 1; ++dv) {
        for (int du = -1; du <= 1; ++du) {
          if (!du && !dv) continue;
          const float zn = m.z[m.Index(u + du, v + dv)];
          if (std::isnan(zn)) continue;
          ++neighbours;
          agree += std::abs(zn - z0) <= 2.0f * step;
        }
      }
      if (neighbours == 0 || agree == 0) filled[m.Index(u, v)] = kEmpty;
    }
  }
  m.z.swap(filled);
  return m;
}

void ComputeNormalsAndEdges(HeightMap& m, const DetectOptions& o) {
  const std::size_t n = m.z.size();
  m.normal.assign(n, Eigen::Vector3f::Zero());
  m.edge.assign(n, 0);
  constexpr int kR = 2;  // a 5 x 5 window
  const float accept = static_cast<float>(2.5 * o.step_m);
  for (int v = 0; v < m.h; ++v) {
    for (int u = 0; u < m.w; ++u) {
      const std::size_t i = m.Index(u, v);
      const float z0 = m.z[i];
      if (std::isnan(z0)) continue;
      // Edge: an empty neighbour or a step to one.
      for (int dv = -1; dv <= 1 && !m.edge[i]; ++dv) {
        for (int du = -1; du <= 1; ++du) {
          if (!du && !dv) continue;
          if (!m.Valid(u + du, v + dv) ||
              std::abs(m.z[m.Index(u + du, v + dv)] - z0) > static_cast<float>(o.step_m)) {
            m.edge[i] = 1;
            break;
          }
        }
      }
      // Normal: least-squares plane z = a x + b y + c over the window, across no step.
      double sxx = 0, sxy = 0, syy = 0, sx = 0, sy = 0, sz = 0, sxz = 0, syz = 0;
      int count = 0;
      for (int dv = -kR; dv <= kR; ++dv) {
        for (int du = -kR; du <= kR; ++du) {
          if (!m.Valid(u + du, v + dv)) continue;
          const float zi = m.z[m.Index(u + du, v + dv)];
          if (std::abs(zi - z0) > accept * static_cast<float>(std::max(std::abs(du), std::abs(dv))))
            continue;
          const double x = du * m.cell;
          const double y = dv * m.cell;
          const double dz = zi - z0;
          sxx += x * x;
          sxy += x * y;
          syy += y * y;
          sx += x;
          sy += y;
          sz += dz;
          sxz += x * dz;
          syz += y * dz;
          ++count;
        }
      }
      if (count < 6) continue;
      Eigen::Matrix3d A;
      A << sxx, sxy, sx, sxy, syy, sy, sx, sy, count;
      const Eigen::Vector3d b(sxz, syz, sz);
      const Eigen::Vector3d abc = A.ldlt().solve(b);
      if (!abc.allFinite()) continue;
      m.normal[i] =
          Eigen::Vector3f(static_cast<float>(-abc.x()), static_cast<float>(-abc.y()), 1.0f)
              .normalized();
    }
  }
}

// Region growing in two passes. First the planes (pellet ends): from the highest cells, across
// neighbours whose normal is within a few degrees of the region's mean normal - a plane cannot
// leak into the side it meets at its rim, however smooth the height map makes that rim; a
// "plane" too narrow to be an end (a strip along the top of a lying pellet) is given back. Then
// the curved surfaces, across neighbours whose normals agree with each other.
// Returns, per region, whether it is a plane.
std::vector<bool> GrowRegions(HeightMap& m, const DetectOptions& o) {
  const std::size_t n = m.z.size();
  m.label.assign(n, -1);
  std::vector<std::size_t> seeds;
  for (std::size_t i = 0; i < n; ++i)
    if (!std::isnan(m.z[i]) && !m.edge[i] && m.normal[i].squaredNorm() > 0.5f) seeds.push_back(i);
  std::sort(seeds.begin(), seeds.end(),
            [&](std::size_t a, std::size_t b) { return m.z[a] > m.z[b]; });
  const float cos_local = static_cast<float>(std::cos(hw::DegToRad(o.normal_angle_deg)));
  const float cos_plane = static_cast<float>(std::cos(hw::DegToRad(o.plane_angle_deg)));
  const float step = static_cast<float>(o.step_m);
  std::vector<bool> planar;
  std::deque<std::size_t> queue;
  const int du[4] = {1, -1, 0, 0};
  const int dv[4] = {0, 0, 1, -1};
  auto neighbours = [&](std::size_t i, auto&& visit) {
    const int u = static_cast<int>(i % static_cast<std::size_t>(m.w));
    const int v = static_cast<int>(i / static_cast<std::size_t>(m.w));
    for (int k = 0; k < 4; ++k)
      if (m.Inside(u + du[k], v + dv[k])) visit(m.Index(u + du[k], v + dv[k]));
  };
  auto attach_rim = [&](const std::vector<std::size_t>& members, int id, bool plane) {
    // Edge cells next to the region at its height join it (not grown from): on a plane the band
    // of edge cells round it, whatever their normals (those of rim cells lean over the edge), on
    // a curved surface one layer whose normals agree.
    std::vector<std::size_t> layer = members;
    for (int depth = 0; depth < (plane ? 3 : 1) && !layer.empty(); ++depth) {
      std::vector<std::size_t> added;
      for (const std::size_t i : layer) {
        neighbours(i, [&](std::size_t j) {
          if (m.label[j] >= 0 || !m.edge[j] || std::isnan(m.z[j])) return;
          if (std::abs(m.z[j] - m.z[i]) > step) return;
          if (!plane && m.normal[j].squaredNorm() > 0.5f &&
              m.normal[j].dot(m.normal[i]) < cos_local)
            return;
          m.label[j] = id;
          added.push_back(j);
        });
      }
      layer.swap(added);
    }
  };
  const double min_width = o.min_end_width_m;
  std::vector<std::uint8_t> tried(n, 0);  // grown from in the first pass and given back
  for (int pass = 0; pass < 2; ++pass) {
    for (const std::size_t seed : seeds) {
      if (m.label[seed] >= 0 || (pass == 0 && tried[seed])) continue;
      const int id = static_cast<int>(planar.size());
      m.label[seed] = id;
      queue.push_back(seed);
      std::vector<std::size_t> members;
      Eigen::Vector3f normal_sum = Eigen::Vector3f::Zero();
      while (!queue.empty()) {
        const std::size_t i = queue.front();
        queue.pop_front();
        members.push_back(i);
        normal_sum += m.normal[i];
        const Eigen::Vector3f mean_normal = normal_sum.normalized();
        neighbours(i, [&](std::size_t j) {
          if (m.label[j] >= 0 || m.edge[j] || std::isnan(m.z[j])) return;
          if (m.normal[j].squaredNorm() < 0.5f || std::abs(m.z[j] - m.z[i]) > step) return;
          if (pass == 0 ? m.normal[j].dot(mean_normal) < cos_plane
                        : m.normal[j].dot(m.normal[i]) < cos_local)
            return;
          m.label[j] = id;
          queue.push_back(j);
        });
      }
      if (pass == 0) {
        // Wide enough to be an end: the narrower spread of its cells.
        Eigen::Vector2d mean = Eigen::Vector2d::Zero();
        for (const std::size_t i : members)
          mean += Eigen::Vector2d(static_cast<double>(i % static_cast<std::size_t>(m.w)),
                                  static_cast<double>(i / static_cast<std::size_t>(m.w)));
        mean /= static_cast<double>(members.size());
        Eigen::Matrix2d C = Eigen::Matrix2d::Zero();
        for (const std::size_t i : members) {
          const Eigen::Vector2d d(
              static_cast<double>(i % static_cast<std::size_t>(m.w)) - mean.x(),
              static_cast<double>(i / static_cast<std::size_t>(m.w)) - mean.y());
          C += d * d.transpose();
        }
        C /= static_cast<double>(members.size());
        const double narrow =
            std::sqrt(
                std::max(0.0, Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(C).eigenvalues()(0))) *
            m.cell;
        const double area = static_cast<double>(members.size()) * m.cell * m.cell;
        if (narrow < min_width || area < o.min_area_m2) {
          for (const std::size_t i : members) {
            m.label[i] = -1;  // back for the second pass
            tried[i] = 1;
          }
          continue;
        }
      }
      planar.push_back(pass == 0);
      attach_rim(members, id, pass == 0);
    }
  }
  return planar;
}

// Gauss-Newton for the centre of a circle of known radius through 2D points.
Eigen::Vector2d FitCircle(const std::vector<Eigen::Vector2d>& p, double r, Eigen::Vector2d c,
                          double* rms) {
  for (int iteration = 0; iteration < 15; ++iteration) {
    Eigen::Matrix2d JtJ = Eigen::Matrix2d::Zero();
    Eigen::Vector2d Jtr = Eigen::Vector2d::Zero();
    for (const Eigen::Vector2d& q : p) {
      const Eigen::Vector2d d = q - c;
      const double dist = d.norm();
      if (dist < 1e-9) continue;
      const Eigen::Vector2d J = -d / dist;  // d(dist - r)/dc
      JtJ += J * J.transpose();
      Jtr += J * (dist - r);
    }
    const Eigen::Vector2d step = JtJ.ldlt().solve(-Jtr);
    if (!step.allFinite()) break;
    c += step;
    if (step.norm() < 1e-7) break;
  }
  double sum = 0.0;
  for (const Eigen::Vector2d& q : p) sum += std::pow((q - c).norm() - r, 2);
  *rms = p.empty() ? 0.0 : std::sqrt(sum / static_cast<double>(p.size()));
  return c;
}

// Gauss-Newton for the centre and radius of a circle through 2D points.
Eigen::Vector2d FitCircleFreeRadius(const std::vector<Eigen::Vector2d>& p, Eigen::Vector2d c,
                                    double* radius, double* rms) {
  double r = *radius;
  for (int iteration = 0; iteration < 20; ++iteration) {
    Eigen::Matrix3d JtJ = Eigen::Matrix3d::Zero();
    Eigen::Vector3d Jtr = Eigen::Vector3d::Zero();
    for (const Eigen::Vector2d& q : p) {
      const Eigen::Vector2d d = q - c;
      const double dist = d.norm();
      if (dist < 1e-9) continue;
      const Eigen::Vector3d J(-d.x() / dist, -d.y() / dist, -1.0);
      JtJ += J * J.transpose();
      Jtr += J * (dist - r);
    }
    const Eigen::Vector3d step = JtJ.ldlt().solve(-Jtr);
    if (!step.allFinite()) break;
    c += step.head<2>();
    r += step.z();
    if (step.norm() < 1e-8) break;
  }
  double sum = 0.0;
  for (const Eigen::Vector2d& q : p) sum += std::pow((q - c).norm() - r, 2);
  *rms = p.empty() ? 0.0 : std::sqrt(sum / static_cast<double>(p.size()));
  *radius = r;
  return c;
}

// The fraction of the directions round c that the points cover (in 10 deg sectors).
double ArcCoverage(const std::vector<Eigen::Vector2d>& p, const Eigen::Vector2d& c) {
  std::array<bool, 36> seen{};
  for (const Eigen::Vector2d& q : p) {
    const double a = std::atan2(q.y() - c.y(), q.x() - c.x()) + hw::kPi;
    seen[static_cast<std::size_t>(std::min(35.0, a / (2 * hw::kPi) * 36.0))] = true;
  }
  return static_cast<double>(std::count(seen.begin(), seen.end(), true)) / 36.0;
}

// An orthonormal pair spanning the plane normal to a.
std::pair<Eigen::Vector3d, Eigen::Vector3d> Basis(const Eigen::Vector3d& a) {
  const Eigen::Vector3d helper =
      std::abs(a.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  const Eigen::Vector3d e1 = a.cross(helper).normalized();
  return {e1, a.cross(e1)};
}

struct Region {
  std::vector<Eigen::Vector3d> points;  // boat frame
  std::vector<Eigen::Vector3d> normals;
  std::vector<Eigen::Vector3d> rim;  // cells whose neighbour outside drops away or is empty
  double top = -1.0;
};

std::vector<Region> CollectRegions(const HeightMap& m, int count) {
  std::vector<Region> regions(static_cast<std::size_t>(count));
  const int du[4] = {1, -1, 0, 0};
  const int dv[4] = {0, 0, 1, -1};
  for (int v = 0; v < m.h; ++v) {
    for (int u = 0; u < m.w; ++u) {
      const std::size_t i = m.Index(u, v);
      const int id = m.label[i];
      if (id < 0) continue;
      Region& r = regions[static_cast<std::size_t>(id)];
      const Eigen::Vector3d p = m.Point(u, v);
      r.points.push_back(p);
      r.normals.push_back(m.normal[i].squaredNorm() > 0.5f
                              ? Eigen::Vector3d(m.normal[i].cast<double>())
                              : Eigen::Vector3d(Eigen::Vector3d::UnitZ()));
      r.top = std::max(r.top, p.z());
      bool drop = false;
      bool occluded = false;
      for (int k = 0; k < 4; ++k) {
        const int uu = u + du[k];
        const int vv = v + dv[k];
        if (!m.Inside(uu, vv)) {
          occluded = true;  // the wall: unknown
          continue;
        }
        const std::size_t j = m.Index(uu, vv);
        if (m.label[j] == id) continue;
        if (std::isnan(m.z[j]) || m.z[j] < m.z[i] - 0.0015f) {
          drop = true;
        } else {
          occluded = true;  // something as high or higher: it may hide the rim
        }
      }
      if (drop && !occluded) r.rim.push_back(p);
    }
  }
  return regions;
}

struct Candidate {
  Detection d;
  bool removed = false;
};

// A flat region: one pellet's end, or several at one height that touch (their tops merge in
// the height map where they meet). The ends are found as circles of the pellet's radius through
// the region's rim (a Hough vote for centres inside the region), one after another, each refined
// by least squares on the rim points near it.
std::vector<Detection> FitEnds(const Region& r, const hw::PelletConfig& pellet, double cell) {
  const double radius = pellet.diameter_m / 2;
  const double half = pellet.length_m / 2;
  const std::size_t n = r.points.size();
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : r.points) mean += p;
  mean /= static_cast<double>(n);
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& p : r.points) C += (p - mean) * (p - mean).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(C);
  Eigen::Vector3d normal = eig.eigenvectors().col(0);
  if (normal.z() < 0) normal = -normal;
  const auto [e1, e2] = Basis(normal);
  auto in_plane = [&](const Eigen::Vector3d& p) {
    return Eigen::Vector2d((p - mean).dot(e1), (p - mean).dot(e2));
  };
  // The region in the plane, on a grid, to tell whether a centre lies on it.
  constexpr double kBin = 0.25e-3;
  Eigen::Vector2d lo(1e9, 1e9);
  Eigen::Vector2d hi(-1e9, -1e9);
  std::vector<Eigen::Vector2d> all;
  all.reserve(n);
  for (const Eigen::Vector3d& p : r.points) {
    all.push_back(in_plane(p));
    lo = lo.cwiseMin(all.back());
    hi = hi.cwiseMax(all.back());
  }
  const int gw = static_cast<int>((hi.x() - lo.x()) / kBin) + 2;
  const int gh = static_cast<int>((hi.y() - lo.y()) / kBin) + 2;
  auto bin = [&](const Eigen::Vector2d& q, int* i, int* j) {
    const double fi = std::floor((q.x() - lo.x()) / kBin);
    const double fj = std::floor((q.y() - lo.y()) / kBin);
    if (!(fi >= 0 && fj >= 0 && fi < gw && fj < gh)) return false;
    *i = static_cast<int>(fi);
    *j = static_cast<int>(fj);
    return true;
  };
  std::vector<std::uint8_t> covered(static_cast<std::size_t>(gw) * static_cast<std::size_t>(gh), 0);
  const int spread = static_cast<int>(std::ceil(0.6 * cell / kBin));
  for (const Eigen::Vector2d& q : all) {
    int i = 0;
    int j = 0;
    if (!bin(q, &i, &j)) continue;
    for (int dj = -spread; dj <= spread; ++dj)
      for (int di = -spread; di <= spread; ++di)
        if (i + di >= 0 && j + dj >= 0 && i + di < gw && j + dj < gh)
          covered[static_cast<std::size_t>(j + dj) * static_cast<std::size_t>(gw) +
                  static_cast<std::size_t>(i + di)] = 1;
  }
  std::vector<Eigen::Vector2d> rim;
  for (const Eigen::Vector3d& p : r.rim) rim.push_back(in_plane(p));

  std::vector<Detection> out;
  auto make = [&](const Eigen::Vector2d& c, double rms) {
    int inside = 0;
    for (const Eigen::Vector2d& q : all) inside += (q - c).norm() <= radius;
    const double coverage =
        inside * cell * cell / std::max(0.2, normal.z()) / (hw::kPi * radius * radius);
    Detection d;
    const Eigen::Vector3d face = mean + c.x() * e1 + c.y() * e2;
    d.axis_Base = normal;
    d.centre_Base = face - half * normal;
    d.grasp_Base = face;
    d.approach_Base = normal;
    d.seen = SurfaceKind::kEnd;
    d.fit_rms_m = rms;
    d.coverage = std::min(1.0, coverage);
    d.cells = inside;
    d.top_m = r.top;
    return d;
  };
  const double area = static_cast<double>(n) * cell * cell / std::max(0.2, normal.z());
  const double disc = hw::kPi * radius * radius;
  const int full_rim = static_cast<int>(2 * hw::kPi * radius / cell);
  std::vector<bool> used(rim.size(), false);
  for (int found = 0; found < 6; ++found) {
    // Votes: every unused rim point for the centres one radius away that lie on the region.
    std::vector<float> votes(covered.size(), 0.0f);
    constexpr int kAngles = 96;
    for (std::size_t k = 0; k < rim.size(); ++k) {
      if (used[k]) continue;
      for (int a = 0; a < kAngles; ++a) {
        const double t = 2 * hw::kPi * a / kAngles;
        int i = 0;
        int j = 0;
        if (!bin(rim[k] + radius * Eigen::Vector2d(std::cos(t), std::sin(t)), &i, &j)) continue;
        const std::size_t at = static_cast<std::size_t>(j) * static_cast<std::size_t>(gw) +
                               static_cast<std::size_t>(i);
        if (covered[at]) votes[at] += 1.0f;
      }
    }
    // The best centre, its votes summed over its neighbours (a centre falls between bins).
    float best = 0.0f;
    Eigen::Vector2d centre = Eigen::Vector2d::Zero();
    for (int j = 1; j + 1 < gh; ++j) {
      for (int i = 1; i + 1 < gw; ++i) {
        float sum = 0.0f;
        for (int dj = -1; dj <= 1; ++dj)
          for (int di = -1; di <= 1; ++di)
            sum += votes[static_cast<std::size_t>(j + dj) * static_cast<std::size_t>(gw) +
                         static_cast<std::size_t>(i + di)];
        if (sum > best) {
          best = sum;
          centre = lo + Eigen::Vector2d((i + 0.5) * kBin, (j + 0.5) * kBin);
        }
      }
    }
    // Each rim point votes once per angle bin it reaches: a rim seen all round gives about
    // full_rim x (3 bins) votes near the true centre. A quarter of a rim is enough.
    if (best < 0.25f * static_cast<float>(full_rim)) break;
    std::vector<Eigen::Vector2d> near;
    std::vector<std::size_t> near_index;
    for (std::size_t k = 0; k < rim.size(); ++k) {
      if (!used[k] && std::abs((rim[k] - centre).norm() - radius) < 1.0e-3) {
        near.push_back(rim[k]);
        near_index.push_back(k);
      }
    }
    if (near.size() < 8) break;
    double rms = 0.0;
    Eigen::Vector2d c = FitCircle(near, radius, centre, &rms);
    // With the rim seen nearly all round, its own radius is free: the rim cells lie a fraction
    // of a cell inside the true edge, which would bias a fixed-radius fit of a partial rim.
    if (ArcCoverage(near, c) > 0.75) {
      double free_radius = radius;
      double free_rms = 0.0;
      const Eigen::Vector2d free_c = FitCircleFreeRadius(near, c, &free_radius, &free_rms);
      if (std::abs(free_radius - radius) < 0.6e-3 && (free_c - c).norm() < 1e-3) {
        c = free_c;
        rms = free_rms;
      }
    }
    for (const std::size_t k : near_index) used[k] = true;
    if (rms > 0.4e-3) continue;
    out.push_back(make(c, rms));
  }
  // No rim to speak of (hidden all round), but the region is an end's size: its centroid.
  if (out.empty() && area > 0.7 * disc && area < 1.3 * disc) out.push_back(make({0, 0}, 0.3e-3));
  return out;
}

// A curved region: a pellet's side.
// Whether the pellet's side ends at its end face where the region stops at `t` along the axis
// (beyond it, the height map drops away or is empty), rather than disappearing under something.
bool EndIsFree(const HeightMap& m, const Region& r, const Eigen::Vector3d& c,
               const Eigen::Vector3d& a, double t, double outward) {
  double top = -1.0;
  for (const Eigen::Vector3d& p : r.points)
    if (std::abs((p - c).dot(a) - t) < 0.8e-3) top = std::max(top, p.z());
  if (top < 0) return false;
  Eigen::Vector3d across = a.cross(Eigen::Vector3d::UnitZ());
  if (across.norm() < 1e-6) return false;
  across.normalize();
  int free = 0;
  int total = 0;
  for (const double beyond : {0.8e-3, 1.6e-3}) {
    for (const double side : {-2e-3, -1e-3, 0.0, 1e-3, 2e-3}) {
      const Eigen::Vector3d q = c + (t + outward * beyond) * a + side * across;
      const int u = static_cast<int>(std::floor((q.x() - m.x0) / m.cell));
      const int v = static_cast<int>(std::floor((q.y() - m.y0) / m.cell));
      if (!m.Inside(u, v)) continue;
      ++total;
      const float z = m.z[m.Index(u, v)];
      free += std::isnan(z) || z < top - 1.5e-3;
    }
  }
  return total > 0 && free >= (total * 7) / 10;
}

std::vector<Detection> FitSide(const HeightMap& m, const Region& r, const hw::PelletConfig& pellet,
                               const Eigen::Vector3d& axis_guess, bool split = true) {
  const double radius = pellet.diameter_m / 2;
  const std::size_t n = r.points.size();
  Eigen::Vector3d a = axis_guess.normalized();
  // Surface points one radius in along their normals lie on the axis.
  Eigen::Vector3d on_axis = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < n; ++i) on_axis += r.points[i] - radius * r.normals[i];
  on_axis /= static_cast<double>(n);
  double rms = 0.0;
  Eigen::Vector3d c = on_axis;
  for (int round = 0; round < 2; ++round) {
    const auto [e1, e2] = Basis(a);
    std::vector<Eigen::Vector2d> q;
    q.reserve(n);
    for (const Eigen::Vector3d& p : r.points) q.emplace_back((p - c).dot(e1), (p - c).dot(e2));
    const Eigen::Vector2d c2 = FitCircle(q, radius, Eigen::Vector2d::Zero(), &rms);
    c = c + c2.x() * e1 + c2.y() * e2;
    // The axis again, from the points moved onto the axis line through c.
    Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
    std::vector<Eigen::Vector3d> axis_points;
    for (const Eigen::Vector3d& p : r.points) {
      const Eigen::Vector3d d = p - c;
      const Eigen::Vector3d radial = d - d.dot(a) * a;
      if (radial.norm() < 1e-9) continue;
      axis_points.push_back(p - radius * radial.normalized());
    }
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const Eigen::Vector3d& p : axis_points) mean += p;
    mean /= static_cast<double>(std::max<std::size_t>(1, axis_points.size()));
    for (const Eigen::Vector3d& p : axis_points) C += (p - mean) * (p - mean).transpose();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(C);
    const Eigen::Vector3d refined = eig.eigenvectors().col(2);
    // Only where the points spread along the axis enough to say so.
    if (eig.eigenvalues()(2) > 4.0 * std::max(eig.eigenvalues()(1), 1e-12) &&
        std::abs(refined.dot(a)) > std::cos(hw::DegToRad(10.0))) {
      a = refined.dot(a) > 0 ? refined : -refined;
    }
    c = mean;
  }
  if (a.z() < 0 || (std::abs(a.z()) < 1e-9 && a.x() < 0)) a = -a;
  double t_min = 1e9;
  double t_max = -1e9;
  double ang_min = 1e9;
  double ang_max = -1e9;
  const auto [e1, e2] = Basis(a);
  for (const Eigen::Vector3d& p : r.points) {
    const double t = (p - c).dot(a);
    t_min = std::min(t_min, t);
    t_max = std::max(t_max, t);
    const double ang = std::atan2((p - c).dot(e2), (p - c).dot(e1));
    ang_min = std::min(ang_min, ang);
    ang_max = std::max(ang_max, ang);
  }
  const double seen_length = t_max - t_min;
  // Pellets lying end to end make one side region: as many as its length holds. Each part is
  // fitted on its own, so that pellets beside each other's axis or turned against it are found
  // too; when a part does not fit, the whole is placed as a row on one axis below.
  const int parts = std::clamp(static_cast<int>(std::lround(seen_length / pellet.length_m)), 1, 3);
  if (split && parts > 1 && seen_length > pellet.length_m + 2e-3) {
    // The parts along the axis between cuts; each cut is moved (by up to 2 mm from an equal
    // division) to where the parts fit best: the junction of two pellets.
    const double each = seen_length / parts;
    const auto fit_part = [&](double from, double to) {
      Region part;
      for (std::size_t i = 0; i < n; ++i) {
        const double t = (r.points[i] - c).dot(a) - t_min;
        if (t < from || t >= to) continue;
        part.points.push_back(r.points[i]);
        part.normals.push_back(r.normals[i]);
        part.top = std::max(part.top, r.points[i].z());
      }
      if (part.points.size() < 20) return std::vector<Detection>{};
      // The part's own axis: the direction its normals are all square to.
      Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
      for (const Eigen::Vector3d& nrm : part.normals) S += nrm * nrm.transpose();
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> normals(S);
      return FitSide(m, part, pellet, normals.eigenvectors().col(0), false);
    };
    std::vector<Detection> row;
    double from = 0.0;
    for (int k = 0; k < parts && static_cast<int>(row.size()) == k; ++k) {
      if (k == parts - 1) {
        const std::vector<Detection> last = fit_part(from, seen_length + 1e-9);
        if (last.size() == 1) row.push_back(last[0]);
        break;
      }
      double best_rms = 1e9;
      double best_cut = 0.0;
      std::optional<Detection> best;
      for (double shift = -2e-3; shift <= 2e-3 + 1e-9; shift += 0.5e-3) {
        const double cut = (k + 1) * each + shift;
        const std::vector<Detection> one = fit_part(from, cut);
        if (one.size() == 1 && one[0].fit_rms_m < best_rms) {
          best_rms = one[0].fit_rms_m;
          best_cut = cut;
          best = one[0];
        }
      }
      if (!best) break;
      row.push_back(*best);
      from = best_cut;
    }
    if (static_cast<int>(row.size()) == parts) return row;
  }
  if (rms > 0.5e-3) return {};
  const int count = seen_length > pellet.length_m + 2e-3
                        ? static_cast<int>(std::lround(seen_length / pellet.length_m))
                        : 1;
  if (count > 3 || (count > 1 && std::abs(seen_length - count * pellet.length_m) > 2e-3)) return {};
  if (count > 1) {
    std::vector<Detection> row;
    Eigen::Vector3d up = Eigen::Vector3d::UnitZ() - a.z() * a;
    up = up.norm() > 1e-6 ? up.normalized() : e1;
    const double each = seen_length / count;
    for (int k = 0; k < count; ++k) {
      Detection d;
      d.axis_Base = a;
      d.centre_Base = c + (t_min + (k + 0.5) * each) * a;
      d.grasp_Base = d.centre_Base + radius * up;
      d.approach_Base = up;
      d.seen = SurfaceKind::kSide;
      d.fit_rms_m = rms;
      d.coverage = std::clamp(each / pellet.length_m, 0.0, 1.0);
      d.cells = static_cast<int>(n) / count;
      d.top_m = r.top;
      row.push_back(d);
    }
    return row;
  }
  Detection d;
  d.axis_Base = a;
  // Along the axis: from an end that is seen to end there, when only one is; else the middle.
  const bool low_free = EndIsFree(m, r, c, a, t_min, -1.0);
  const bool high_free = EndIsFree(m, r, c, a, t_max, +1.0);
  double t_centre = 0.5 * (t_min + t_max);
  if (high_free && !low_free) t_centre = t_max - 0.5 * pellet.length_m;
  if (low_free && !high_free) t_centre = t_min + 0.5 * pellet.length_m;
  d.centre_Base = c + t_centre * a;
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ() - a.z() * a;
  up = up.norm() > 1e-6 ? up.normalized() : e1;
  d.grasp_Base = d.centre_Base + radius * up;
  d.approach_Base = up;
  d.seen = SurfaceKind::kSide;
  d.fit_rms_m = rms;
  d.coverage = std::clamp(seen_length / pellet.length_m, 0.0, 1.0);
  d.cells = static_cast<int>(n);
  d.top_m = r.top;
  return {d};
}

}  // namespace

DetectResult Detect(const Cloud& cloud, const hw::BoatConfig& boat, const hw::PelletConfig& pellet,
                    const DetectOptions& o) {
  const auto start = std::chrono::steady_clock::now();
  DetectResult result;
  auto finish = [&] {
    result.latency_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return result;
  };
  if (cloud.Size() == 0) {
    result.empty_reason = "the scan has no points";
    return finish();
  }
  if (!(o.cell_m > 0.0) || !(pellet.diameter_m > 0.0) || !(pellet.length_m > 0.0)) {
    result.empty_reason = "the cell size and the pellet's size must be positive";
    return finish();
  }
  HeightMap m = MakeHeightMap(cloud, boat, o);
  if (std::none_of(m.z.begin(), m.z.end(), [](float z) { return !std::isnan(z); })) {
    result.empty_reason = "no point of the scan is inside the boat above its floor";
    return finish();
  }
  ComputeNormalsAndEdges(m, o);
  const std::vector<bool> planar = GrowRegions(m, o);
  result.regions = static_cast<int>(planar.size());
  const std::vector<Region> regions = CollectRegions(m, result.regions);

  std::vector<Candidate> candidates;
  const double cell_area = o.cell_m * o.cell_m;
  for (std::size_t k = 0; k < regions.size(); ++k) {
    const Region& r = regions[k];
    if (static_cast<double>(r.points.size()) * cell_area < o.min_area_m2) continue;
    Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
    for (const Eigen::Vector3d& nrm : r.normals) S += nrm * nrm.transpose();
    S /= static_cast<double>(r.normals.size());
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(S);
    if (planar[k] || eig.eigenvalues()(2) > 0.985) {
      for (const Detection& d : FitEnds(r, pellet, o.cell_m)) candidates.push_back({d});
    } else {
      for (const Detection& d : FitSide(m, r, pellet, eig.eigenvectors().col(0)))
        candidates.push_back({d});
    }
  }

  // An end and a side of one pellet (slanted, or a standing pellet's visible side) are one
  // detection: the end places it better.
  const double cos_merge = std::cos(hw::DegToRad(15.0));
  for (Candidate& side : candidates) {
    if (side.d.seen != SurfaceKind::kSide) continue;
    for (Candidate& end : candidates) {
      if (end.removed || end.d.seen == SurfaceKind::kSide) continue;
      if (std::abs(end.d.axis_Base.dot(side.d.axis_Base)) < cos_merge) continue;
      const Eigen::Vector3d d = end.d.centre_Base - side.d.centre_Base;
      const double along = d.dot(side.d.axis_Base);
      const double across = (d - along * side.d.axis_Base).norm();
      if (across < 1.5e-3 && std::abs(along) < pellet.length_m) {
        side.removed = true;
        end.d.seen = SurfaceKind::kEndAndSide;
        end.d.top_m = std::max(end.d.top_m, side.d.top_m);
        break;
      }
    }
  }
  // Two hypotheses for one place: the better seen stays.
  for (Candidate& a : candidates) {
    for (Candidate& b : candidates) {
      if (&a == &b || a.removed || b.removed) continue;
      if ((a.d.centre_Base - b.d.centre_Base).norm() < 0.5 * pellet.diameter_m &&
          a.d.coverage * (a.d.seen != SurfaceKind::kSide ? 1.2 : 1.0) >=
              b.d.coverage * (b.d.seen != SurfaceKind::kSide ? 1.2 : 1.0)) {
        b.removed = true;
      }
    }
  }
  const hw::Pose& X_BaseBoat = boat.X_BaseBoat;
  for (Candidate& c : candidates) {
    if (c.removed) continue;
    Detection d = c.d;
    d.confidence = std::clamp(d.coverage, 0.0, 1.0) * std::exp(-d.fit_rms_m / 0.2e-3);
    // Into the base frame.
    d.centre_Base = X_BaseBoat * d.centre_Base;
    d.grasp_Base = X_BaseBoat * d.grasp_Base;
    d.axis_Base = X_BaseBoat.linear() * d.axis_Base;
    d.approach_Base = X_BaseBoat.linear() * d.approach_Base;
    d.posture = hw::PostureOfAxis(d.axis_Base);
    result.detections.push_back(d);
  }
  // The highest first; among pellets within a few millimetres of height, the better seen.
  std::sort(result.detections.begin(), result.detections.end(),
            [](const Detection& a, const Detection& b) {
              return a.top_m * 1e3 + 3.0 * a.confidence > b.top_m * 1e3 + 3.0 * b.confidence;
            });
  for (std::size_t i = 0; i < result.detections.size(); ++i)
    result.detections[i].rank = static_cast<int>(i) + 1;
  if (result.detections.empty()) result.empty_reason = "no region fitted a pellet";
  return finish();
}

}  // namespace binpick::perception
