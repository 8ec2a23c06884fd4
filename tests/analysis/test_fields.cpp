// The continuum fields of eq. 9-22 against identities and closed forms: volume integrals of
// density and momentum, the virial of the contact stress, uniaxial compression of a cubic
// stack, the static balance div T + rho g = 0 in a column, invariance under rotation about the
// axis, the cylindrical transform and the convention on the axis, the split of the stress into
// parts, the time average, and the temporal weights.
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <memory>
#include <numbers>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "analysis/fields.hpp"
#include "analysis/kernels.hpp"
#include "io/snapshot_h5.hpp"
#include "tests/support/fields_packings.hpp"

namespace hopper {
namespace {

using test::kUnitDensity;
using Mat3 = Eigen::Matrix3d;
constexpr double kPi = std::numbers::pi;

AveragingSettings settings(KernelKind k, double width, FieldGrid grid, int azimuths = 16) {
  AveragingSettings s;
  s.kernel = k;
  s.spatial_width = width;
  s.temporal_width = 0;
  s.grid = grid;
  s.azimuthal_samples = azimuths;
  return s;
}

Vec3 vec(const std::vector<double>& a, std::size_t i) {
  return {a[3 * i], a[3 * i + 1], a[3 * i + 2]};
}

Mat3 mat(const std::vector<double>& a, std::size_t i) {
  Mat3 m;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m(r, c) = a[9 * i + 3 * r + c];
  return m;
}

double max_abs(const std::vector<double>& a) {
  double m = 0;
  for (double x : a) m = std::max(m, std::abs(x));
  return m;
}

// Points of a cubic lattice of spacing h covering [lo, hi]^3 componentwise.
std::vector<Vec3> box_points(const Vec3& lo, const Vec3& hi, double h) {
  std::vector<Vec3> p;
  for (double x = lo.x(); x <= hi.x() + 1e-9; x += h)
    for (double y = lo.y(); y <= hi.y() + 1e-9; y += h)
      for (double z = lo.z(); z <= hi.z() + 1e-9; z += h) p.emplace_back(x, y, z);
  return p;
}

double total_mass(const Snapshot& s) {
  double m = 0;
  for (double r : s.radius) m += test::sphere_mass(r);
  return m;
}

// The virial sums sum d_ij (x) f_ij + sum d^b (x) f^b of a snapshot.
Mat3 virial(const Snapshot& s) {
  std::unordered_map<std::int64_t, std::size_t> at;
  for (std::size_t k = 0; k < s.id.size(); ++k) at[s.id[k]] = k;
  Mat3 v = Mat3::Zero();
  for (const ContactRecord& c : s.contacts) {
    const Vec3& xi = s.position[at.at(c.i)];
    const Vec3 d = c.j >= 0 ? Vec3(s.position[at.at(c.j)] - xi) : Vec3(c.point - xi);
    v += d * c.force.transpose();
  }
  return v;
}

TEST(FieldGrid, PointsIncludeBothEnds) {
  FieldGrid g;
  g.r_max = 10;
  g.z_min = 0;
  g.z_max = 60;
  g.spacing = 0.5;
  const auto r = g.r(), z = g.z();
  ASSERT_EQ(r.size(), 21u);
  ASSERT_EQ(z.size(), 121u);
  EXPECT_EQ(r.front(), 0);
  EXPECT_DOUBLE_EQ(r.back(), 10);
  EXPECT_DOUBLE_EQ(z.back(), 60);
  g.spacing = 0;
  EXPECT_THROW(g.r(), std::invalid_argument);
}

TEST(FieldDensity, OneParticleGivesItsMassTimesTheKernel) {
  const Snapshot s = test::particles_at({Vec3(0.3, -0.2, 5)}, {0.5});
  FieldGrid grid{3, 3, 7, 0.5};
  for (KernelKind k : {KernelKind::SB, KernelKind::Gaussian, KernelKind::Lucy}) {
    AveragingSettings st = settings(k, 2.0, grid, 1);
    st.fields = FieldSelection{true, false, false, false, false, false};
    const PointFields f =
        compute_points(test::one_sample(s), {Vec3(0.5, 0.1, 5.7)}, st, kUnitDensity);
    const SpatialKernel g(k, 2.0);
    const double want = 1.0 * g((Vec3(0.5, 0.1, 5.7) - Vec3(0.3, -0.2, 5)).norm());
    EXPECT_NEAR(f.density[0], want, 1e-9 * want) << kernel_name(k);
  }
}

// int rho dV over all space: the azimuthal average on the r-z grid with weights 2 pi r dr dz
// (trapezoid, with the Euler-Maclaurin end term h^2/12 F'(0) = h^2/12 2 pi rho(0) in r, since
// the integrand 2 pi r rho vanishes at r = 0 but its slope does not), for an arrangement off the
// axis; and the sum over a 3-D lattice of points.
TEST(FieldDensity, VolumeIntegralIsTheTotalMass) {
  const Snapshot s = test::random_cloud(30, Vec3(0.7, -0.4, 10), 2.5, 5);
  const double mass = total_mass(s);
  const double h = 0.1;
  const FieldGrid grid{7.5, 4, 16, h};
  AveragingSettings st = settings(KernelKind::SB, 2.0, grid, 64);
  st.fields = FieldSelection{true, false, false, false, false, false};
  const FieldFrame f = compute_frame(test::one_sample(s), st, kUnitDensity, 0, 0);
  double integral = 0;
  for (std::size_t iz = 0; iz < f.nz; ++iz)
    for (std::size_t ir = 0; ir < f.nr; ++ir) {
      const double wr = ir == 0 ? 0.5 : 1;  // rho vanishes at the far ends of r and z
      integral += wr * 2 * kPi * f.r[ir] * f.density[iz * f.nr + ir] * h * h;
    }
  for (std::size_t iz = 0; iz < f.nz; ++iz)
    integral += h * h / 12 * 2 * kPi * f.density[iz * f.nr] * h;
  EXPECT_NEAR(integral, mass, 1e-4 * mass);

  const double h3 = 0.2;
  const auto pts = box_points(Vec3(-4, -5.1, 5.3), Vec3(5.4, 4.3, 14.7), h3);
  const PointFields p = compute_points(test::one_sample(s), pts, st, kUnitDensity);
  double sum = 0;
  for (double r : p.density) sum += r * h3 * h3 * h3;
  EXPECT_NEAR(sum, mass, 1e-5 * mass);  // measured 1.1e-6 at this spacing (h = L_p / 10)
}

TEST(FieldMomentum, VolumeIntegralIsTheTotalMomentum) {
  const Snapshot s = test::random_cloud(30, Vec3(0, 0, 10), 2.5, 6);
  Vec3 momentum = Vec3::Zero();
  double scale = 0;
  for (std::size_t k = 0; k < s.radius.size(); ++k) {
    momentum += test::sphere_mass(s.radius[k]) * s.velocity[k];
    scale += test::sphere_mass(s.radius[k]) * s.velocity[k].norm();
  }
  for (KernelKind k : {KernelKind::SB, KernelKind::Lucy}) {
    AveragingSettings st = settings(k, 2.0, FieldGrid{}, 1);
    st.fields = FieldSelection{true, true, false, false, false, false};
    const double h = 0.2;
    const auto pts = box_points(Vec3(-4.6, -4.6, 5.4), Vec3(4.6, 4.6, 14.6), h);
    const PointFields p = compute_points(test::one_sample(s), pts, st, kUnitDensity);
    Vec3 sum = Vec3::Zero();
    for (std::size_t i = 0; i < pts.size(); ++i)
      sum += p.density[i] * vec(p.velocity, i) * h * h * h;
    EXPECT_NEAR((sum - momentum).norm(), 0, 1e-5 * scale) << kernel_name(k);
  }
}

// A packing at rest: no kinetic stress; the volume integral of contact + wall stress is the
// virial sum (exactly in the continuum, since int g_ij dV = 1).
TEST(FieldStress, RestingPackingIntegratesToTheVirial) {
  const Snapshot s = test::random_cloud(40, Vec3(0.3, 0.2, 10), 2.8, 7, false);
  const Mat3 want = virial(s);
  const double scale = want.cwiseAbs().maxCoeff();
  AveragingSettings st = settings(KernelKind::SB, 2.0, FieldGrid{}, 1);
  st.fields = FieldSelection{true, true, false, true, false, false};
  // The support of the fields: 2.8 (cloud) + 0.5 (wall rays) + 2 (kernel) about the centre.
  const double h = 0.25;
  const auto pts = box_points(Vec3(-5.2, -5.2, 4.6), Vec3(5.8, 5.6, 15.4), h);
  const PointFields p = compute_points(test::one_sample(s), pts, st, kUnitDensity);
  EXPECT_EQ(max_abs(p.stress_kinetic), 0);
  EXPECT_GT(max_abs(p.stress_wall), 0);
  Mat3 sum = Mat3::Zero();
  for (std::size_t i = 0; i < pts.size(); ++i)
    sum += (mat(p.stress_contact, i) + mat(p.stress_wall, i)) * h * h * h;
  EXPECT_LT((sum - want).cwiseAbs().maxCoeff(), 1e-3 * scale) << sum << "\n\n" << want;

  // The frame on the r-z grid: T_zz and T_rr + T_thth (= T_xx + T_yy) integrate to the
  // invariant parts of the virial.
  const double hr = 0.2;
  AveragingSettings sf = settings(KernelKind::SB, 2.0, FieldGrid{6, 4.4, 15.6, hr}, 32);
  sf.fields = st.fields;
  const FieldFrame f = compute_frame(test::one_sample(s), sf, kUnitDensity, 0, 0);
  double zz = 0, plane = 0;
  for (std::size_t iz = 0; iz < f.nz; ++iz)
    for (std::size_t ir = 0; ir < f.nr; ++ir) {
      const Mat3 t = mat(f.stress, iz * f.nr + ir);
      const double w = (ir == 0 ? 0.5 : 1) * 2 * kPi * f.r[ir] * hr * hr;
      const double end = ir == 0 ? hr * hr / 12 * 2 * kPi * hr : 0;  // Euler-Maclaurin in r
      zz += (w + end) * t(2, 2);
      plane += (w + end) * (t(0, 0) + t(1, 1));
    }
  EXPECT_NEAR(zz, want(2, 2), 1e-3 * scale);
  EXPECT_NEAR(plane, want(0, 0) + want(1, 1), 1e-3 * scale);
}

// A 10 x 10 x 10 simple-cubic stack of unit spheres, each vertical neighbour pair pressed by F:
// T_zz = -F / d^2 in the interior (compression negative), every other component 0.
TEST(FieldStress, UniaxialCompressionOfACubicStack) {
  const double F = 3;
  Snapshot s = test::simple_cubic(10, 10, 10, 1.0, Vec3(-4.5, -4.5, 0.5));
  for (std::size_t k = 0; k < s.id.size(); ++k)
    if (k % 10 != 9) test::add_pair(s, k, k + 1, Vec3(0, 0, -F));  // force on the lower one
  for (KernelKind k : {KernelKind::SB, KernelKind::Gaussian, KernelKind::Lucy}) {
    const double w = k == KernelKind::Gaussian ? 1.0 : 3.0;  // support 3 < 4.5 from every edge
    AveragingSettings st = settings(k, w, FieldGrid{0.5, 4.5, 5.5, 0.25}, 16);
    st.fields = FieldSelection{true, false, false, true, false, false};
    const FieldFrame f = compute_frame(test::one_sample(s), st, kUnitDensity, 0, 0);
    for (std::size_t i = 0; i < f.nr * f.nz; ++i) {
      const Mat3 t = mat(f.stress, i);
      EXPECT_NEAR(t(2, 2), -F, 0.01 * F) << kernel_name(k) << " point " << i;
      Mat3 rest = t;
      rest(2, 2) = 0;
      EXPECT_EQ(rest.cwiseAbs().maxCoeff(), 0) << kernel_name(k);
      // A unit mass per unit cell, up to the ripple of a point lattice seen through a kernel
      // of 3 spacings (under 1% for S_B; the contact lines are continuous in z, which is why
      // T_zz comes out closer).
      if (k == KernelKind::SB) {
        EXPECT_NEAR(f.density[i], 1, 0.015);
      }
    }
  }
}

// A column of 9 x 9 x 40 unit spheres resting on a floor under g = -z: the contact between
// layers k and k+1 carries the weight of the layers above k, the floor the whole column. In the
// interior the balance div T + rho g = 0 reads dT_zz/dz = rho, exactly in the continuum.
TEST(FieldStress, StaticColumnBalancesGravity) {
  const int n = 9, layers = 40;
  Snapshot s = test::simple_cubic(n, n, layers, 1.0, Vec3(-4, -4, 0.5));
  for (std::size_t k = 0; k < s.id.size(); ++k) {
    const int layer = static_cast<int>(k % layers);
    if (layer + 1 < layers) test::add_pair(s, k, k + 1, Vec3(0, 0, -(layers - 1 - layer)));
    if (layer == 0) test::add_wall(s, k, s.position[k] - Vec3(0, 0, 0.5), Vec3(0, 0, layers));
  }
  AveragingSettings st = settings(KernelKind::SB, 3.0, FieldGrid{}, 1);
  st.fields = FieldSelection{true, false, false, true, false, false};
  const double dz = 0.05;
  std::vector<Vec3> pts;
  for (double z = 8; z <= 32; z += 0.5)
    for (double e : {-dz, 0.0, dz}) pts.emplace_back(0.3, -0.2, z + e);
  const PointFields p = compute_points(test::one_sample(s), pts, st, kUnitDensity);
  double worst = 0;
  for (std::size_t i = 0; i < pts.size(); i += 3) {
    const double tzz = mat(p.stress, i + 1)(2, 2);
    EXPECT_LT(tzz, 0);
    const double slope = (mat(p.stress, i + 2)(2, 2) - mat(p.stress, i)(2, 2)) / (2 * dz);
    const double rho = p.density[i + 1];
    worst = std::max(worst, std::abs(slope - rho) / rho);
    EXPECT_NEAR(slope, rho, 0.02 * rho) << "z " << pts[i + 1].z();
  }
  RecordProperty("worst_relative", std::to_string(worst));
  // Near the floor the wall part carries the load.
  const PointFields low = compute_points(test::one_sample(s), {Vec3(0, 0, 0.2)}, st, kUnitDensity);
  EXPECT_LT(mat(low.stress_wall, 0)(2, 2), 0);
}

// Rotating the whole packing about z leaves every cylindrical field unchanged: to round-off for
// a multiple of 2 pi / azimuths (the probes permute), to 1e-9 for any angle with 1024 azimuths
// (the azimuthal sum converges slowly for the S_B kernel, whose edge is flat only like
// exp(-log^2): 3e-7 at 256 azimuths, 1e-9 at 512, 5e-10 at 1024; and u = P / rho converges only
// where rho is well above 0, hence a probe grid inside a dense cloud).
double worst_rotation_change(const Snapshot& s, double angle, const AveragingSettings& st) {
  const FieldFrame a = compute_frame(test::one_sample(s), st, kUnitDensity, 0, 0);
  const FieldFrame b =
      compute_frame(test::one_sample(test::rotated(s, angle)), st, kUnitDensity, 0, 0);
  const auto fa = test::arrays_of(a), fb = test::arrays_of(b);
  double worst = 0;
  for (std::size_t q = 0; q < fa.size(); ++q) {
    const double scale = max_abs(*fa[q].second);
    EXPECT_GT(scale, 0) << fa[q].first;
    for (std::size_t i = 0; i < fa[q].second->size(); ++i)
      worst = std::max(worst, std::abs((*fb[q].second)[i] - (*fa[q].second)[i]) / scale);
  }
  return worst;
}

TEST(FieldCylindrical, RotationAboutTheAxisLeavesTheFieldsUnchanged) {
  const Snapshot sparse = test::random_cloud(60, Vec3(1.0, 0.5, 8), 3.5, 9);
  const AveragingSettings st16 = settings(KernelKind::SB, 2.5, FieldGrid{4, 6, 10, 0.5}, 16);
  EXPECT_LT(worst_rotation_change(sparse, 2 * kPi * 3 / 16, st16), 1e-12);
  EXPECT_LT(worst_rotation_change(sparse, -2 * kPi * 5 / 16, st16), 1e-12);
  const Snapshot dense = test::random_cloud(400, Vec3(0.5, 0.3, 8), 5.0, 9);
  const AveragingSettings st1024 = settings(KernelKind::SB, 2.5, FieldGrid{3, 7, 10, 1.5}, 1024);
  EXPECT_LT(worst_rotation_change(dense, 0.7, st1024), 1e-9);
}

TEST(FieldCylindrical, TransformOfAKnownTensorIsExact) {
  Random rng(3);
  Mat3 t;
  for (int i = 0; i < 9; ++i) t(i / 3, i % 3) = rng.uniform(-1, 1);
  const Vec3 u = test::random_vector(rng, 1);
  for (double th : {0.0, 0.3, 1.7, -2.9}) {
    const Vec3 er(std::cos(th), std::sin(th), 0), et(-std::sin(th), std::cos(th), 0), ez(0, 0, 1);
    const Vec3 basis[3] = {er, et, ez};
    const Mat3 c = to_cylindrical(t, th);
    const Vec3 v = to_cylindrical(u, th);
    for (int a = 0; a < 3; ++a) {
      EXPECT_NEAR(v[a], basis[a].dot(u), 1e-15);
      for (int b = 0; b < 3; ++b) EXPECT_NEAR(c(a, b), basis[a].dot(t * basis[b]), 1e-15);
    }
  }
  // Through the pipeline: a cubic stack pressed along x has T = -F e_x e_x; its azimuthal
  // average in the cylindrical basis is T_rr = T_thth = -F/2, T_rth = 0 (near the axis, where
  // the Cartesian field is uniform).
  const double F = 2;
  Snapshot s = test::simple_cubic(10, 10, 10, 1.0, Vec3(-4.5, -4.5, 0.5));
  for (std::size_t k = 0; k + 100 < s.id.size(); ++k) test::add_pair(s, k, k + 100, Vec3(-F, 0, 0));
  AveragingSettings st = settings(KernelKind::SB, 3.0, FieldGrid{0.5, 5, 5, 0.25}, 16);
  st.fields = FieldSelection{true, false, false, true, false, false};
  const FieldFrame f = compute_frame(test::one_sample(s), st, kUnitDensity, 0, 0);
  for (std::size_t i = 0; i < f.nr; ++i) {
    const Mat3 c = mat(f.stress, i);
    EXPECT_NEAR(c(0, 0), -F / 2, 0.01 * F);
    EXPECT_NEAR(c(1, 1), -F / 2, 0.01 * F);
    EXPECT_NEAR(c(0, 1), 0, 1e-12 * F);
    EXPECT_NEAR(c(2, 2), 0, 1e-12 * F);
  }
}

// On the axis the frame is the average over the azimuths of the one Cartesian value seen in
// each basis (fields.hpp): checked against compute_points at the same point.
TEST(FieldCylindrical, AxisValuesFollowTheStatedConvention) {
  const Snapshot s = test::random_cloud(50, Vec3(0.4, -0.3, 6), 3.0, 12);
  const Vec3 x(0, 0, 6);
  AveragingSettings st = settings(KernelKind::SB, 2.5, FieldGrid{0, 6, 6, 0.5}, 16);
  const PointFields p = compute_points(test::one_sample(s), {x}, st, kUnitDensity);
  const Mat3 t = mat(p.stress, 0), m = mat(p.couple_stress, 0);
  const Vec3 u = vec(p.velocity, 0);
  const double ts = t.cwiseAbs().maxCoeff(), ms = m.cwiseAbs().maxCoeff();
  for (int azimuths : {16, 3}) {
    st.azimuthal_samples = azimuths;
    const FieldFrame f = compute_frame(test::one_sample(s), st, kUnitDensity, 0, 0);
    ASSERT_EQ(f.nr * f.nz, 1u);
    const Mat3 c = mat(f.stress, 0), cm = mat(f.couple_stress, 0);
    const Vec3 cu = vec(f.velocity, 0);
    for (double v : f.stress) EXPECT_TRUE(std::isfinite(v));
    EXPECT_NEAR(f.density[0], p.density[0], 1e-14 * p.density[0]);
    EXPECT_NEAR(cu[0], 0, 1e-14);
    EXPECT_NEAR(cu[1], 0, 1e-14);
    EXPECT_NEAR(cu[2], u[2], 1e-14);
    EXPECT_NEAR(c(0, 0), (t(0, 0) + t(1, 1)) / 2, 1e-13 * ts);
    EXPECT_NEAR(c(1, 1), (t(0, 0) + t(1, 1)) / 2, 1e-13 * ts);
    EXPECT_NEAR(c(0, 1), (t(0, 1) - t(1, 0)) / 2, 1e-13 * ts);
    EXPECT_NEAR(c(1, 0), (t(1, 0) - t(0, 1)) / 2, 1e-13 * ts);
    EXPECT_NEAR(c(2, 2), t(2, 2), 1e-13 * ts);
    for (auto [a, b] : {std::pair{0, 2}, {1, 2}, {2, 0}, {2, 1}}) {
      EXPECT_NEAR(c(a, b), 0, 1e-13 * ts);
      EXPECT_NEAR(cm(a, b), 0, 1e-13 * ms);
    }
    EXPECT_NEAR(cm(0, 0), (m(0, 0) + m(1, 1)) / 2, 1e-13 * ms);
  }
  // The paper's two points (0 and pi): the basis at theta = 0, with the r-z couplings averaged
  // out; one azimuth: the Cartesian values themselves.
  st.symmetric_two_point = true;
  const FieldFrame two = compute_frame(test::one_sample(s), st, kUnitDensity, 0, 0);
  const Mat3 c2 = mat(two.stress, 0);
  EXPECT_NEAR(c2(0, 0), t(0, 0), 1e-13 * ts);
  EXPECT_NEAR(c2(1, 1), t(1, 1), 1e-13 * ts);
  EXPECT_NEAR(c2(0, 1), t(0, 1), 1e-13 * ts);
  EXPECT_NEAR(c2(0, 2), 0, 1e-13 * ts);
  st.symmetric_two_point = false;
  st.azimuthal_samples = 1;
  const FieldFrame one = compute_frame(test::one_sample(s), st, kUnitDensity, 0, 0);
  EXPECT_LT((mat(one.stress, 0) - t).cwiseAbs().maxCoeff(), 1e-13 * ts);
}

TEST(FieldParts, NonRotatingAssemblyHasNoCoupleStressAndPartsSumToTotals) {
  Snapshot still = test::random_cloud(40, Vec3(0, 0, 6), 3.0, 13);
  for (Vec3& w : still.angular_velocity) w.setZero();
  for (ContactRecord& c : still.contacts) c.torque_i = c.torque_j = Vec3::Zero();
  AveragingSettings st = settings(KernelKind::SB, 2.5, FieldGrid{4, 3, 9, 0.5}, 8);
  const FieldFrame f = compute_frame(test::one_sample(still), st, kUnitDensity, 0, 0);
  EXPECT_EQ(max_abs(f.couple_stress), 0);
  EXPECT_EQ(max_abs(f.spin_supply), 0);
  EXPECT_EQ(max_abs(f.angular_velocity), 0);
  EXPECT_GT(max_abs(f.stress_kinetic), 0);

  const Snapshot s = test::random_cloud(40, Vec3(0, 0, 6), 3.0, 14);
  const FieldFrame g = compute_frame(test::one_sample(s), st, kUnitDensity, 0, 0);
  const double ts = max_abs(g.stress), ms = max_abs(g.couple_stress);
  for (std::size_t i = 0; i < g.stress.size(); ++i) {
    EXPECT_NEAR(g.stress[i], g.stress_kinetic[i] + g.stress_contact[i] + g.stress_wall[i],
                1e-14 * ts);
    EXPECT_NEAR(g.couple_stress[i],
                g.couple_stress_kinetic[i] + g.couple_stress_contact[i] + g.couple_stress_wall[i],
                1e-14 * ms);
  }
  EXPECT_GT(max_abs(g.couple_stress_kinetic), 0);
  EXPECT_GT(max_abs(g.couple_stress_contact), 0);
  EXPECT_GT(max_abs(g.couple_stress_wall), 0);
}

// Closed forms for one particle at a probe, two samples: eq. 10, 11, 15, 16 with the
// time-averaged u, and the contact parts (eq. 15-17) of one pair and one wall contact.
TEST(FieldClosedForm, OneParticleTwoSamplesAndOneContact) {
  const Vec3 x0(0.2, 0.1, 3), xp(0.5, -0.3, 3.4);
  Snapshot a = test::particles_at({xp}, {0.45});
  Snapshot b = a;
  a.velocity[0] = Vec3(1, -2, 0.5);
  b.velocity[0] = Vec3(-0.3, 0.4, 2);
  a.angular_velocity[0] = Vec3(0.5, 1, -1);
  b.angular_velocity[0] = Vec3(2, 0, 1);
  const double wa = 0.25, wb = 0.75;
  const std::vector<WeightedSample> samples = {{std::make_shared<const Snapshot>(a), wa},
                                               {std::make_shared<const Snapshot>(b), wb}};
  AveragingSettings st = settings(KernelKind::SB, 2.0, FieldGrid{}, 1);
  st.fields = FieldSelection{true, true, true, true, true, false};
  const PointFields p = compute_points(samples, {x0}, st, kUnitDensity);
  const SpatialKernel g(KernelKind::SB, 2.0);
  const double h = g((xp - x0).norm()), m = test::sphere_mass(0.45), I = 0.4 * m * 0.45 * 0.45;
  const Vec3 u = wa * a.velocity[0] + wb * b.velocity[0];
  const Vec3 w = wa * a.angular_velocity[0] + wb * b.angular_velocity[0];
  Mat3 tk = Mat3::Zero(), mk = Mat3::Zero();
  for (const Snapshot* q : {&a, &b}) {
    const double ws = q == &a ? wa : wb;
    const Vec3 vp = q->velocity[0] - u;
    tk -= ws * h * m * vp * vp.transpose();
    mk -= ws * h * I * vp * q->angular_velocity[0].transpose();
  }
  EXPECT_NEAR(p.density[0], h * m, 1e-9 * h * m);
  EXPECT_LT((vec(p.velocity, 0) - u).norm(), 1e-12);
  EXPECT_LT((vec(p.angular_velocity, 0) - w).norm(), 1e-12);
  EXPECT_LT((mat(p.stress_kinetic, 0) - tk).norm(), 1e-9 * tk.norm());
  EXPECT_LT((mat(p.couple_stress_kinetic, 0) - mk).norm(), 1e-9 * mk.norm());

  // One pair and one wall contact, one sample.
  Snapshot c = test::particles_at({xp, xp + Vec3(0.6, 0.5, 0.3)}, {0.45, 0.45});
  const Vec3 f(1, 2, -3), ti(0.1, -0.2, 0.3), tj(-0.4, 0.2, 0.1), fw(0.5, 0, 2), tw(0, 0.3, 0);
  test::add_pair(c, 0, 1, f, ti, tj);
  const Vec3 point = xp + Vec3(0, 0, -0.45);
  test::add_wall(c, 0, point, fw, tw);
  st.fields = FieldSelection{true, false, false, true, true, true};
  const PointFields q = compute_points(test::one_sample(c), {x0}, st, kUnitDensity);
  const Vec3 d = c.position[1] - c.position[0], db = point - xp;
  const double gij = g.line_integral(xp - x0, c.position[1] - x0);
  const double gb = g.line_integral(xp - x0, point - x0);
  const double hi = g((xp - x0).norm()), hj = g((c.position[1] - x0).norm());
  EXPECT_LT((mat(q.stress_contact, 0) - gij * d * f.transpose()).norm(), 1e-12);
  EXPECT_LT((mat(q.stress_wall, 0) - gb * db * fw.transpose()).norm(), 1e-12);
  EXPECT_LT((mat(q.couple_stress_contact, 0) - 0.5 * gij * d * (ti - tj).transpose()).norm(),
            1e-12);
  EXPECT_LT((mat(q.couple_stress_wall, 0) - gb * db * tw.transpose()).norm(), 1e-12);
  EXPECT_LT((vec(q.spin_supply, 0) - 0.5 * (hi + hj) * (ti + tj)).norm(), 1e-10);
}

TEST(FieldSelection, OnlyTheSelectedFieldsAndContactsOnlyWhenNeeded) {
  Snapshot s = test::random_cloud(20, Vec3(0, 0, 5), 2.0, 15);
  AveragingSettings st = settings(KernelKind::SB, 2.0, FieldGrid{2, 4, 6, 1}, 4);
  st.fields = FieldSelection{true, true, false, false, false, false};
  s.has_contacts = false;
  const FieldFrame f = compute_frame(test::one_sample(s), st, kUnitDensity, 1.5, 0.5);
  EXPECT_EQ(f.density.size(), f.nr * f.nz);
  EXPECT_EQ(f.velocity.size(), 3 * f.nr * f.nz);
  EXPECT_TRUE(f.stress.empty());
  EXPECT_TRUE(f.couple_stress.empty());
  EXPECT_TRUE(f.spin_supply.empty());
  EXPECT_EQ(f.time, 1.5);
  EXPECT_EQ(f.discharge_time, 0.5);
  st.fields.spin_supply = true;
  EXPECT_THROW(compute_frame(test::one_sample(s), st, kUnitDensity, 0, 0), std::invalid_argument);
  s.has_contacts = true;
  s.contacts[0].j = 99999;  // not in the snapshot
  EXPECT_THROW(compute_frame(test::one_sample(s), st, kUnitDensity, 0, 0), std::invalid_argument);
}

// 8 probes and the continuous average (0): every array the same on 1 and 3 threads.
TEST(FieldDeterminism, SameBitsForAnyThreadCount) {
  const Snapshot s = test::random_cloud(200, Vec3(0, 0, 6), 4.0, 16);
  for (int azimuths : {8, 0}) {
    AveragingSettings st = settings(KernelKind::SB, 2.5, FieldGrid{4, 2, 10, 0.5}, azimuths);
    const int before = omp_get_max_threads();
    omp_set_num_threads(1);
    const FieldFrame a = compute_frame(test::one_sample(s), st, kUnitDensity, 0, 0);
    omp_set_num_threads(3);
    const FieldFrame b = compute_frame(test::one_sample(s), st, kUnitDensity, 0, 0);
    omp_set_num_threads(before);
    const auto fa = test::arrays_of(a), fb = test::arrays_of(b);
    for (std::size_t q = 0; q < fa.size(); ++q)
      EXPECT_EQ(*fa[q].second, *fb[q].second) << fa[q].first << " " << azimuths;
  }
}

// ---- The continuous azimuthal average (azimuthal_samples 0, the ring kernels) ----

// Against the converged reference, the direct computation on 256 azimuths with line integrals
// to 1e-7, on a bed of the paper's density moving as a hopper does (a smooth mean flow, 2 %
// fluctuations; a kernel of 2.5 d, rings out to 6 d): every field no farther than the direct
// computation on 16 azimuths (the default before the ring kernels) and within 1e-3 of its
// scale; the kinetic parts alone within 5e-2 of theirs: the ring takes the fluctuations about
// the ring's mean motion, the probes about each probe's (fields.hpp), which differ at second
// order in the fluctuations (measured 3.4e-3 and 4.0e-2, against 2.2e-2 and 0.14 for 16
// azimuths; the totals within 1.3e-4). With velocities that are noise alone (uniform in
// +-0.5, no mean flow) the velocity differs by 3e-2 of its scale, the kinetic parts by 4e-2
// and 1e-1: there the two definitions are different quantities (and on the paper's sparse top
// corner, tests/physics/test_ring_average.cpp).
TEST(FieldRing, AgreesWithTheConvergedReferenceBetterThanSixteenAzimuths) {
  Snapshot bed = test::synthetic_bed(3000, 6.0, 21);
  Random rng(22);
  for (std::size_t k = 0; k < bed.position.size(); ++k) {
    const Vec3& x = bed.position[k];
    bed.velocity[k] =
        Vec3(-0.1 * x.y(), 0.1 * x.x(), -0.3 - 0.01 * x.z()) + test::random_vector(rng, 0.02);
    bed.angular_velocity[k] = Vec3(0, 0, 0.3) + test::random_vector(rng, 0.05);
  }
  AveragingSettings st = settings(KernelKind::SB, 2.5, FieldGrid{6, 3, 13, 1.0}, 256);
  const FieldFrame ref = compute_frame(test::one_sample(bed), st, kUnitDensity, 0, 0);
  st.azimuthal_samples = 16;
  const FieldFrame old = compute_frame(test::one_sample(bed), st, kUnitDensity, 0, 0);
  st.azimuthal_samples = 0;
  const FieldFrame ring = compute_frame(test::one_sample(bed), st, kUnitDensity, 0, 0);
  test::expect_closer_than(ring, old, ref);
}

// The identities of the direct frames hold for the ring frames: the volume integrals of the
// density and momentum (the ring's momentum is its velocity times its density, exactly) and of
// the contact and wall stress (the virial); a rotation about the axis changes nothing beyond
// round-off (a point's ring kernels depend on its radius and height alone).
TEST(FieldRing, VolumeIntegralsAndRotationInvariance) {
  const Snapshot s = test::random_cloud(40, Vec3(0.7, -0.4, 10), 2.8, 7, false);
  Snapshot moving = test::random_cloud(30, Vec3(0.7, -0.4, 10), 2.5, 5);
  double mass = 0, pz = 0;
  for (std::size_t k = 0; k < moving.radius.size(); ++k) {
    mass += test::sphere_mass(moving.radius[k]);
    pz += test::sphere_mass(moving.radius[k]) * moving.velocity[k].z();
  }
  const double h = 0.1;
  AveragingSettings st = settings(KernelKind::SB, 2.0, FieldGrid{7.5, 4, 16, h}, 0);
  st.fields = FieldSelection{true, true, false, false, false, false};
  const FieldFrame f = compute_frame(test::one_sample(moving), st, kUnitDensity, 0, 0);
  double m_int = 0, p_int = 0;
  for (std::size_t iz = 0; iz < f.nz; ++iz)
    for (std::size_t ir = 0; ir < f.nr; ++ir) {
      const std::size_t i = iz * f.nr + ir;
      // trapezoid in r with the Euler-Maclaurin end term, as VolumeIntegralIsTheTotalMass
      const double w = (ir == 0 ? 0.5 : 1) * 2 * kPi * f.r[ir] * h * h +
                       (ir == 0 ? h * h / 12 * 2 * kPi * h : 0);
      m_int += w * f.density[i];
      p_int += w * f.density[i] * f.velocity[3 * i + 2];
    }
  EXPECT_NEAR(m_int, mass, 1e-4 * mass);
  double p_scale = 0;
  for (std::size_t k = 0; k < moving.radius.size(); ++k)
    p_scale += test::sphere_mass(moving.radius[k]) * moving.velocity[k].norm();
  EXPECT_NEAR(p_int, pz, 1e-4 * p_scale);

  const Mat3 want = virial(s);
  const double scale = want.cwiseAbs().maxCoeff();
  const double hr = 0.2;
  AveragingSettings sf = settings(KernelKind::SB, 2.0, FieldGrid{6, 4.4, 15.6, hr}, 0);
  sf.fields = FieldSelection{true, true, false, true, false, false};
  const FieldFrame v = compute_frame(test::one_sample(s), sf, kUnitDensity, 0, 0);
  double zz = 0, plane = 0;
  for (std::size_t iz = 0; iz < v.nz; ++iz)
    for (std::size_t ir = 0; ir < v.nr; ++ir) {
      const Mat3 t = mat(v.stress, iz * v.nr + ir);
      const double w = (ir == 0 ? 0.5 : 1) * 2 * kPi * v.r[ir] * hr * hr +
                       (ir == 0 ? hr * hr / 12 * 2 * kPi * hr : 0);
      zz += w * t(2, 2);
      plane += w * (t(0, 0) + t(1, 1));
    }
  EXPECT_NEAR(zz, want(2, 2), 1e-3 * scale);
  EXPECT_NEAR(plane, want(0, 0) + want(1, 1), 1e-3 * scale);

  const Snapshot cloud = test::random_cloud(60, Vec3(1.0, 0.5, 8), 3.5, 9);
  const AveragingSettings sr = settings(KernelKind::SB, 2.5, FieldGrid{4, 6, 10, 0.5}, 0);
  EXPECT_LT(worst_rotation_change(cloud, 0.7, sr), 1e-12);
}

// On the axis the ring frame follows the rule of three or more probes (fields.hpp), exactly:
// u_r = u_theta = 0, T_rr = T_thth, T_rth = -T_thr, no r-z or theta-z coupling.
TEST(FieldRing, AxisValuesFollowTheStatedConvention) {
  const Snapshot s = test::random_cloud(50, Vec3(0.4, -0.3, 6), 3.0, 12);
  const AveragingSettings st = settings(KernelKind::SB, 2.5, FieldGrid{1, 6, 6, 0.5}, 0);
  const FieldFrame f = compute_frame(test::one_sample(s), st, kUnitDensity, 0, 0);
  ASSERT_EQ(f.nr, 3u);
  const Vec3 u = vec(f.velocity, 0);
  EXPECT_EQ(u[0], 0);
  EXPECT_EQ(u[1], 0);
  EXPECT_NE(u[2], 0);
  for (const std::vector<double>* a : {&f.stress, &f.couple_stress, &f.stress_contact}) {
    const Mat3 c = mat(*a, 0);
    EXPECT_EQ(c(0, 0), c(1, 1));
    EXPECT_EQ(c(0, 1), -c(1, 0));
    for (auto [i, j] : {std::pair{0, 2}, {1, 2}, {2, 0}, {2, 1}}) EXPECT_EQ(c(i, j), 0);
  }
}

TEST(FieldRing, ACancelledFrameThrows) {
  const Snapshot s = test::random_cloud(200, Vec3(0, 0, 6), 4.0, 16);
  const AveragingSettings st = settings(KernelKind::SB, 2.5, FieldGrid{4, 2, 10, 0.5}, 0);
  const std::atomic<bool> stop{true};
  EXPECT_THROW(compute_frame(test::one_sample(s), st, kUnitDensity, 0, 0, &stop), FrameCancelled);
}

TEST(FieldTemporalWeights, SumToOneZeroOutsideAndOneInstant) {
  std::vector<double> times;
  for (int k = -20; k <= 20; ++k) times.push_back(0.5 * k);
  for (KernelKind k :
       {KernelKind::SB, KernelKind::Gaussian, KernelKind::Lucy, KernelKind::Heaviside}) {
    AveragingSettings st;
    st.kernel = k;
    st.temporal_width = 4;
    st.sample_interval = 0.5;
    const double t = 0.3;
    const auto w = temporal_weights(times, t, st);
    double sum = 0;
    const double support = TemporalKernel(k, 4).support();
    for (std::size_t i = 0; i < w.size(); ++i) {
      sum += w[i];
      EXPECT_GE(w[i], 0);
      if (std::abs(times[i] - t) >= support) {
        EXPECT_EQ(w[i], 0) << kernel_name(k) << " " << times[i];
      }
    }
    EXPECT_NEAR(sum, 1, 1e-14) << kernel_name(k);
  }
  AveragingSettings one;
  one.temporal_width = 0;
  const auto w = temporal_weights(times, 1.6, one);
  for (std::size_t i = 0; i < w.size(); ++i) EXPECT_EQ(w[i], times[i] == 1.5 ? 1 : 0);
  AveragingSettings narrow;
  narrow.temporal_width = 0.1;
  const auto none = temporal_weights({0.0, 1.0}, 0.5, narrow);
  EXPECT_EQ(none[0] + none[1], 0);
  EXPECT_TRUE(temporal_weights({}, 0, narrow).empty());
}

}  // namespace
}  // namespace hopper
