// The averaging kernels (eq. 23-25 and the alternatives): normalisation, the S_B formulas
// evaluated independently here, behaviour at the edge of the support, the fast table, and the
// line integral g_ij against brute-force quadrature.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

#include "analysis/kernels.hpp"
#include "sim/sources.hpp"

namespace hopper {
namespace {

constexpr double kPi = std::numbers::pi;
const KernelKind kAll[] = {KernelKind::SB, KernelKind::Gaussian, KernelKind::Lucy,
                           KernelKind::Heaviside};

// Composite Simpson on [a, b] with n (even) intervals.
double simpson(const std::function<double(double)>& f, double a, double b, int n) {
  const double h = (b - a) / n;
  double s = f(a) + f(b);
  for (int i = 1; i < n; ++i) s += (i % 2 ? 4 : 2) * f(a + i * h);
  return s * h / 3;
}

// c of eq. 25 from its definition, 4 pi int_0^L s^2 g ds = 1, by Simpson in s = L tanh(y/2).
double sb_c_here(double L) {
  auto integrand = [L](double y) {
    const double s = L * std::tanh(0.5 * y), ds = 0.5 * L / std::pow(std::cosh(0.5 * y), 2);
    const double shape = 1 / (4 * kPi * L * (L * L - s * s)) *
                         std::exp(-0.5 * std::pow(std::log((L + s) / (L - s)), 2));
    return 4 * kPi * s * s * shape * ds;
  };
  return 1 / simpson(integrand, 0, 30, 200000);
}

double sb_g_here(double s, double L, double c) {
  return c / (4 * kPi * L * (L * L - s * s)) *
         std::exp(-0.5 * std::pow(std::log((L + s) / (L - s)), 2));
}

double sb_f_here(double s, double L) {
  return 1 / std::sqrt(2 * kPi) * 2 * L / (L * L - s * s) *
         std::exp(-0.5 * std::pow(std::log((L + s) / (L - s)), 2));
}

// 4 pi int_0^support s^2 g(s) ds. For S_B in s = L tanh(y/2), where the integrand is smooth.
double volume_integral(const SpatialKernel& g, bool table) {
  auto value = [&](double s) { return table ? g.at_squared(s * s) : g(s); };
  if (g.kind() == KernelKind::SB) {
    const double L = g.width();
    return simpson(
        [&](double y) {
          const double s = L * std::tanh(0.5 * y), ds = 0.5 * L / std::pow(std::cosh(0.5 * y), 2);
          return 4 * kPi * s * s * value(s) * ds;
        },
        0, 30, 200000);
  }
  const double R = g.support();
  // Just inside the support: the Gaussian and Heaviside kernels jump to 0 there.
  return simpson([&](double s) { return 4 * kPi * s * s * value(std::min(s, R * (1 - 1e-15))); }, 0,
                 R, 200000);
}

TEST(KernelNormalisation, EverySpatialKernelIntegratesToOne) {
  for (KernelKind k : kAll)
    for (double w : {0.7, 4.0}) {
      const SpatialKernel g(k, w);
      EXPECT_NEAR(volume_integral(g, false), 1, 1e-8) << kernel_name(k) << " width " << w;
      EXPECT_NEAR(volume_integral(g, true), 1, 1e-8) << kernel_name(k) << " table, width " << w;
    }
}

TEST(KernelNormalisation, EveryTemporalKernelIntegratesToOne) {
  for (KernelKind k : kAll)
    for (double w : {0.5, 4.0}) {
      const TemporalKernel f(k, w);
      double integral;
      if (k == KernelKind::SB) {  // f ds is the standard normal density in y
        integral = simpson(
            [&](double y) {
              const double s = w * std::tanh(0.5 * y);
              return f(s) * 0.5 * w / std::pow(std::cosh(0.5 * y), 2);
            },
            -30, 30, 200000);
      } else {
        const double R = f.support() * (1 - 1e-15);
        integral = simpson([&](double s) { return f(s); }, -R, R, 200000);
      }
      EXPECT_NEAR(integral, 1, 1e-8) << kernel_name(k) << " width " << w;
    }
}

TEST(KernelSB, SpatialAndTemporalMatchTheFormulasOfEq24And25) {
  for (double L : {4.0, 1.5}) {
    const double c = sb_c_here(L);
    const SpatialKernel g(KernelKind::SB, L);
    const TemporalKernel f(KernelKind::SB, L);
    for (double q : {0.0, 0.1, 0.25, 0.5, 0.75, 0.875, 0.95, 0.99}) {
      const double s = q * L;
      EXPECT_NEAR(g(s), sb_g_here(s, L, c), 1e-10 * sb_g_here(s, L, c)) << "L " << L << " s " << s;
      EXPECT_NEAR(f(s), sb_f_here(s, L), 1e-12 * sb_f_here(s, L)) << "L " << L << " s " << s;
      EXPECT_NEAR(f(-s), f(s), 1e-15 * f(s));
    }
  }
}

TEST(KernelShapes, GaussianLucyHeavisideFollowTheirFormulas) {
  const double c = 2.5;
  const SpatialKernel lucy(KernelKind::Lucy, c);
  EXPECT_NEAR(lucy(0), 105 / (16 * kPi * c * c * c), 1e-15);
  EXPECT_NEAR(lucy(0.5 * c) / lucy(0), 2.5 * 0.125, 1e-14);
  const SpatialKernel heaviside(KernelKind::Heaviside, c);
  EXPECT_NEAR(heaviside(0.99 * c), 3 / (4 * kPi * c * c * c), 1e-15);
  const SpatialKernel gauss(KernelKind::Gaussian, c);
  EXPECT_DOUBLE_EQ(gauss.support(), 3 * c);
  EXPECT_NEAR(gauss(c) / gauss(0), std::exp(-0.5), 1e-14);
  const TemporalKernel tl(KernelKind::Lucy, c), th(KernelKind::Heaviside, c);
  EXPECT_NEAR(tl(0.5 * c), 5 / (4 * c) * 2.5 * 0.125, 1e-15);
  EXPECT_NEAR(th(-0.9 * c), 1 / (2 * c), 1e-15);
}

TEST(KernelEdge, ZeroAtAndBeyondTheSupportFiniteJustInside) {
  for (KernelKind k : kAll)
    for (double w : {1.0, 4.0}) {
      const SpatialKernel g(k, w);
      const TemporalKernel f(k, w);
      const double R = g.support(), T = f.support();
      EXPECT_EQ(g(R), 0) << kernel_name(k);
      EXPECT_EQ(g(1.5 * R), 0);
      EXPECT_EQ(g(1e300), 0);
      EXPECT_EQ(g.at_squared(R * R), 0);
      EXPECT_EQ(g.at_squared(4 * R * R), 0);
      EXPECT_EQ(f(T), 0);
      EXPECT_EQ(f(-T), 0);
      EXPECT_EQ(f(2 * T), 0);
      const double in = R * (1 - 1e-12), tin = T * (1 - 1e-12);
      for (double v : {g(in), g.at_squared(in * in), f(tin), f(-tin)}) {
        EXPECT_TRUE(std::isfinite(v)) << kernel_name(k);
        EXPECT_GE(v, 0);
      }
    }
}

TEST(KernelTable, FastEvaluationAgreesWithTheFormula) {
  for (KernelKind k : kAll) {
    const SpatialKernel g(k, 4.0);
    const double g0 = g(0);
    for (int i = 0; i < 200000; ++i) {
      const double s = g.support() * i / 200000.0;
      const double exact = g(s), fast = g.at_squared(s * s);
      ASSERT_NEAR(fast, exact, 1e-9 * exact + 1e-15 * g0) << kernel_name(k) << " s " << s;
    }
  }
}

// int_0^1 g(|a + t (b - a)|) dt, brute force: the segment clipped to the support sphere here
// (the Gaussian and Heaviside kernels jump there), then 5000 Simpson intervals.
double line_brute(const SpatialKernel& g, const Vec3& a, const Vec3& b) {
  const Vec3 d = b - a;
  const double A = d.squaredNorm(), B = a.dot(d), C = a.squaredNorm() - g.support() * g.support();
  const double disc = B * B - A * C;
  if (disc <= 0) return 0;
  const double t0 = std::max(0.0, (-B - std::sqrt(disc)) / A);
  const double t1 = std::min(1.0, (-B + std::sqrt(disc)) / A);
  if (t1 <= t0) return 0;
  // Nodes at the ends may round to just outside the sphere, where a jumping kernel reads 0.
  const double inside = g.support() * (1 - 1e-15);
  return simpson([&](double t) { return g(std::min((a + t * d).norm(), inside)); }, t0, t1, 5000);
}

TEST(KernelLine, AgreesWithBruteForceQuadrature) {
  Random rng(11);
  for (KernelKind k : kAll)
    for (double w : {4.0, 1.0}) {
      const SpatialKernel g(k, w);
      const double R = g.support(), g0 = g(0);
      double worst = 0;
      for (int n = 0; n < 1500; ++n) {
        // Starts in a ball of 1.2 R, random directions and lengths 0.001 R .. 2 R, some through
        // the centre and some grazing the edge.
        Vec3 a;
        do a = Vec3(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1));
        while (a.norm() > 1);
        a *= 1.2 * R;
        if (n % 13 == 0) a *= 1e-3;
        if (n % 17 == 0) a = a.normalized() * R * rng.uniform(0.97, 1.0);
        Vec3 dir(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1));
        dir.normalize();
        const double len = n % 7 == 0 ? 1e-3 * R : rng.uniform(0.05, 2.0) * R;
        const Vec3 b = a + len * dir;
        const double got = g.line_integral(a, b), want = line_brute(g, a, b);
        const double allowed = 1e-6 * std::abs(want) + 1e-16 * g0;
        worst = std::max(worst, std::abs(got - want) / allowed);
        ASSERT_NEAR(got, want, allowed)
            << kernel_name(k) << " width " << w << " a " << a.transpose() << " b " << b.transpose();
      }
      RecordProperty(std::string("worst_") + kernel_name(k), std::to_string(worst));
    }
}

TEST(KernelLine, HeavisideChordIsTheClippedFraction) {
  const double c = 2;
  const SpatialKernel g(KernelKind::Heaviside, c);
  const double value = 3 / (4 * kPi * c * c * c);
  // Through the centre: 4 of 12 inside.
  EXPECT_NEAR(g.line_integral({-5, 0, 0}, {7, 0, 0}), value * 4 / 12, 1e-15);
  // A chord at distance 1: length 2 sqrt(3).
  EXPECT_NEAR(g.line_integral({-5, 1, 0}, {7, 1, 0}), value * 2 * std::sqrt(3.0) / 12, 1e-15);
  // Starting at the centre, ending outside: 2 of 3.
  EXPECT_NEAR(g.line_integral({0, 0, 0}, {0, 0, 3}), value * 2 / 3, 1e-15);
  // Wholly inside.
  EXPECT_NEAR(g.line_integral({0.1, 0.2, 0}, {-0.5, 0.3, 1}), value, 1e-15);
}

TEST(KernelLine, ZeroWhenTheSegmentMissesTheSupport) {
  for (KernelKind k : kAll) {
    const SpatialKernel g(k, 2.0);
    const double R = g.support();
    EXPECT_EQ(g.line_integral({R * 1.01, 0, -5}, {R * 1.01, 0, 5}), 0) << kernel_name(k);
    EXPECT_EQ(g.line_integral({R * 1.1, 0, 0}, {R * 3, 1, 0}), 0);
    // Zero length: the value at the point.
    EXPECT_EQ(g.line_integral({0.3, 0.1, 0.2}, {0.3, 0.1, 0.2}),
              g.at_squared(Vec3(0.3, 0.1, 0.2).squaredNorm()));
  }
}

TEST(KernelLine, IntegratesThroughTheWholeSupportToTheRadialProfile) {
  // A line through the centre, from -R to R: int g(|s|) ds / (2R), independent of direction.
  for (KernelKind k : kAll) {
    const SpatialKernel g(k, 3.0);
    const double R = g.support();
    const double want = line_brute(g, {-R, 0, 0}, {R, 0, 0});
    const Vec3 dir = Vec3(1, -2, 0.5).normalized();
    EXPECT_NEAR(g.line_integral(-R * dir, R * dir), want, 1e-6 * want) << kernel_name(k);
  }
}

// The ring harmonics (1/2pi) int g(|x(alpha) - x_p|) cos(m alpha) d alpha against the trapezoid
// rule on 2^16 azimuths of the formula (spectrally accurate for the smooth periodic integrand of
// S_B and Lucy; the cut Gaussian's step at the support costs it ~1e-7 g(0)), and Heaviside's
// closed form, over rings and points on the axis, inside the support, near and beyond its edge.
TEST(KernelRing, HarmonicsMatchADenseAzimuthalSum) {
  for (KernelKind k : kAll) {
    const double width = k == KernelKind::Gaussian ? 4.0 / 3 : 4.0;
    const SpatialKernel g(k, width);
    const double R = g.support(), peak = g(0);
    double worst = 0;
    for (double r : {0.0, 0.4, 2.0, 6.0, 10.0})
      for (double rp : {0.0, 0.1, 1.5, 5.7, 9.7})
        for (double dz : {0.0, 0.7, 2.5, 3.9, 4.1}) {
          const double w = (r - rp) * (r - rp) + dz * dz, b = 4 * r * rp;
          const std::array<double, 3> h = g.ring_harmonics(w, b);
          std::array<double, 3> want{0, 0, 0};
          if (k == KernelKind::Heaviside) {
            // g(0) on the arc |alpha| < a_max: (1/pi) int_0^a_max cos(m alpha) d alpha.
            double a_max = 0;
            if (w < R * R)
              a_max = b > 0 && w + b > R * R ? 2 * std::asin(std::sqrt((R * R - w) / b)) : kPi;
            want = {peak * a_max / kPi, peak * std::sin(a_max) / kPi,
                    peak * std::sin(2 * a_max) / (2 * kPi)};
          } else {
            constexpr int kN = 1 << 16;
            for (int i = 0; i < kN; ++i) {
              const double a = 2 * kPi * i / kN;
              const double v = g(std::sqrt(r * r + rp * rp - 2 * r * rp * std::cos(a) + dz * dz));
              for (int m = 0; m < 3; ++m) want[m] += v * std::cos(m * a) / kN;
            }
          }
          for (int m = 0; m < 3; ++m) worst = std::max(worst, std::abs(h[m] - want[m]) / peak);
          if (b == 0) {
            EXPECT_EQ(h[1], 0);
            EXPECT_EQ(h[2], 0);
          }
        }
    RecordProperty(std::string(kernel_name(k)) + "_worst", std::to_string(worst));
    EXPECT_LT(worst, k == KernelKind::Gaussian ? 1e-6 : 1e-8) << kernel_name(k);
  }
}

TEST(KernelNames, RoundTripAndRejectUnknown) {
  for (KernelKind k : kAll) EXPECT_EQ(kernel_from_name(kernel_name(k)), k);
  EXPECT_THROW(kernel_from_name("cubic"), std::invalid_argument);
  EXPECT_THROW(SpatialKernel(KernelKind::SB, 0), std::invalid_argument);
  EXPECT_THROW(SpatialKernel(KernelKind::SB, -1), std::invalid_argument);
  EXPECT_THROW(TemporalKernel(KernelKind::SB, -1), std::invalid_argument);
  EXPECT_EQ(TemporalKernel(KernelKind::SB, 0)(0), 0);
}

}  // namespace
}  // namespace hopper
