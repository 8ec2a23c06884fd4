// Averaging kernels (weighting functions): the paper's S_B functions f (time) and g (space),
// eq. 23-25, and the usual alternatives (Gaussian cut at 3 widths and renormalised, Lucy,
// Heaviside), so results can be compared with MercuryCG on the same data.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "scene/averaging.hpp"
#include "sim/vec.hpp"

namespace hopper {

struct KernelShape;  // kernels.cpp: a kernel in units of its support, with its tables

// KernelKind and its names (kernel_name, kernel_from_name): scene/averaging.hpp.

// A radially symmetric spatial kernel g(|r|) with 4 pi int_0^support s^2 g(s) ds = 1.
// width: L_p for sb, lucy and heaviside (the support radius); the standard deviation for
// gaussian (support 3 widths, renormalised so that the truncated kernel integrates to 1).
// For sb the constant c of eq. 25 is a pure number, c = 9.19666... (the substitution
// s = L tanh(y/2) turns 4 pi int s^2 g ds into c int_0^inf tanh^2(y/2) exp(-y^2/2) / 2 dy, free
// of L), computed once by Gauss-Legendre quadrature to ~1e-15.
// Throws std::invalid_argument unless width > 0.
class SpatialKernel {
 public:
  SpatialKernel(KernelKind kind, double width);
  double operator()(double s) const;  // g(s) [1/d^3] from the formula; 0 for s >= support
  // g as a function of s^2, fast: for sb a table (cubic Hermite, cells shrinking towards the
  // edge) within 1e-9 g(s) + 1e-15 g(0) of operator(), and 0 where g < 1e-16 g(0), i.e. for
  // s > 0.99985 L_p; the other kernels from their formulas. The fields use this one.
  double at_squared(double s2) const;
  double support() const { return support_; }
  KernelKind kind() const { return kind_; }
  double width() const { return width_; }
  // The line integral int_0^1 g(|a + t (b - a)|) dt of the kernel along the segment from a to
  // b (both relative to the probe point): the weight g_ij of a branch vector (eq. 15) or of a
  // wall ray (eq. 18). Accurate to 1e-6 relative (measured worst 1e-7 for sb, 1e-9 lucy, 1e-11
  // gaussian; plus 1e-16 g(0) absolute for sb, whose part below 1e-16 g(0) is left out); 0 when
  // the segment misses the support. The segment is clipped to the support sphere analytically;
  // then heaviside: exactly (clipped length / length) * value; gaussian: closed form (erf);
  // lucy: closed form inside 0.9 c, 8-point Gauss-Legendre of the factored form beyond; sb: cut
  // where it crosses shells (log g down by 4, 10.4 and 20.6), each piece Gauss-Legendre with
  // the fewest points (1-10) whose error estimate meets 1e-7, pieces farther out to a looser
  // share of the largest piece or left out (about 9 kernel evaluations per segment on the
  // paper's bed). Zero length: g(|a|).
  double line_integral(const Vec3& a, const Vec3& b) const;
  // The kernel's azimuthal harmonics on a ring (the continuous azimuthal average of
  // analysis/fields.hpp): for a point at radius r_p and a ring of radius r whose squared
  // distances to the point are s^2(alpha) = w + b sin^2(alpha / 2) (alpha the azimuth from the
  // point's, w = (r - r_p)^2 + (z - z_p)^2 the closest, b = 4 r r_p >= 0),
  // H_m = (1 / 2 pi) int_0^2pi g(s(alpha)) cos(m alpha) d alpha for m = 0, 1, 2. Composite
  // 8-point Gauss-Legendre in alpha on pieces cut where s^2 / support^2 crosses k / 16 and
  // 1 - 2^-k (the edge, where S_B and Lucy steepen), none longer than pi / 8, ending at the
  // support (S_B: at its cut, as line_integral): within 1e-9 g(0) of the integral
  // (test_kernels.cpp). b = 0: H_0 = g(sqrt w), H_1 = H_2 = 0.
  std::array<double, 3> ring_harmonics(double w, double b) const;

 private:
  KernelKind kind_;
  double width_, support_, norm_;  // norm_: the constant c of eq. 25 (or the prefactor)
  const KernelShape* shape_;       // shared, immutable, one per kind
  double inv_support2_, scale_;    // 1 / support^2, 1 / support^3
};

// The n-point Gauss-Legendre rule on [-1, 1]: nodes x and weights w (Newton on the Legendre
// recurrence, to round-off).
void gauss_legendre(int n, std::vector<double>& x, std::vector<double>& w);

// A temporal kernel f(s) with int f(s) ds = 1: the S_B function of eq. 24 for sb, and the
// one-dimensional analogues of the others (gaussian cut at 3 widths and renormalised, Lucy
// (5/(4c))(1+3|s|/c)(1-|s|/c)^3, heaviside 1/(2c)). width: L_t (or the standard deviation);
// width 0 is allowed and gives f = 0 everywhere (temporal_weights treats it as one instant).
class TemporalKernel {
 public:
  TemporalKernel(KernelKind kind, double width);
  double operator()(double s) const;  // f(s) [1/sqrt(d/g)]; 0 for |s| >= support
  double support() const { return support_; }
  KernelKind kind() const { return kind_; }
  double width() const { return width_; }

 private:
  KernelKind kind_;
  double width_, support_, norm_;
};

}  // namespace hopper
