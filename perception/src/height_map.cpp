// The height map of a cloud over the boat, its normals and edges, and its regions.
#include "height_map.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <deque>
#include <limits>
#include <numeric>

#include <Eigen/Eigenvalues>

namespace binpick::perception::internal {

namespace {

constexpr float kEmpty = std::numeric_limits<float>::quiet_NaN();

}  // namespace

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
  const Eigen::Matrix3f R = X_BoatBase.linear();
  const Eigen::Vector3f t = X_BoatBase.translation();
  const float inverse_cell = static_cast<float>(1.0 / m.cell);
  const float x0 = static_cast<float>(m.x0);
  const float y0 = static_cast<float>(m.y0);
  const float floor_z = static_cast<float>(o.floor_clearance_m);
  const float w = static_cast<float>(m.w);
  const float h = static_cast<float>(m.h);
  for (const Eigen::Vector3f& p : cloud.points_m) {
    // Every test is written so that NaN fails it, and an infinite coordinate makes another one
    // NaN or out of range: no point that is not finite gets past them.
    const float z = R.row(2).dot(p) + t.z();
    if (!(z >= floor_z)) continue;  // the floor
    const float x = R.row(0).dot(p) + t.x();
    const float y = R.row(1).dot(p) + t.y();
    const float fu = (x - x0) * inverse_cell;
    const float fv = (y - y0) * inverse_cell;
    // Range-checked before the cast: a wild point must not overflow an int.
    if (!(fu >= 0.0f && fv >= 0.0f && fu < w && fv < h)) continue;  // outside the interior
    const std::size_t i = m.Index(static_cast<int>(fu), static_cast<int>(fv));
    float& cell = m.z[i];
    if (!(z <= cell)) {  // an empty cell (NaN) or a higher point
      cell = z;
      m.xy[i] = Eigen::Vector2f(x, y);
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

}  // namespace binpick::perception::internal
