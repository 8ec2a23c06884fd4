#include "analysis/kernels.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <stdexcept>
#include <vector>

namespace hopper {

namespace {

constexpr double kPi = std::numbers::pi;

// The exponent of the S_B kernels (eq. 24, 25) at |s| < L, by logs so that it stays finite up
// to the support's edge: -y^2/2 - log((L - s)/L) - log((L + s)/L), y = log((L + s)/(L - s)).
double sb_exponent(double s, double L) {
  const double a = L - s, b = L + s;
  const double y = std::log1p(2 * s / a);
  return -0.5 * y * y - std::log(a / L) - std::log(b / L);
}

// Line integrals and the S_B table ignore the kernel where it is below this fraction of its peak:
// an absolute error of at most kTail g(0) |b - a| per segment.
constexpr double kTail = 1e-16;

// Gauss-Legendre nodes and weights on [-1, 1] (Newton on the Legendre recurrence).
struct GaussLegendre {
  std::vector<double> x, w;
  explicit GaussLegendre(int n) : x(n), w(n) {
    for (int i = 0; i < n; ++i) {
      double z = std::cos(kPi * (i + 0.75) / (n + 0.5)), dp = 1;
      for (int it = 0; it < 100; ++it) {
        double p0 = 1, p1 = z;
        for (int k = 2; k <= n; ++k) {
          const double p2 = ((2.0 * k - 1) * z * p1 - (k - 1.0) * p0) / k;
          p0 = p1;
          p1 = p2;
        }
        dp = n * (z * p1 - p0) / (z * z - 1);
        const double dz = p1 / dp;
        z -= dz;
        if (std::abs(dz) < 1e-16) break;
      }
      x[i] = z;
      w[i] = 2.0 / ((1 - z * z) * dp * dp);
    }
  }
};

template <class F>
double integrate(F f, double a, double b, int panels, const GaussLegendre& q) {
  double sum = 0;
  const double h = (b - a) / panels;
  for (int p = 0; p < panels; ++p) {
    const double mid = a + (p + 0.5) * h;
    for (std::size_t k = 0; k < q.x.size(); ++k) sum += q.w[k] * f(mid + 0.5 * h * q.x[k]);
  }
  return 0.5 * h * sum;
}

// The constant c of eq. 25. With y = log((L+s)/(L-s)), i.e. s = L tanh(y/2), one has
// ds / (L^2 - s^2) = dy / (2 L), so 4 pi int_0^L s^2 g ds = c int_0^inf tanh^2(y/2) exp(-y^2/2)/2
// dy: c is a pure number, the same for every L_p. The integrand is smooth and below 1e-300
// beyond y = 38.
double sb_constant() {
  static const double c = [] {
    const GaussLegendre q(20);
    const double i = integrate(
        [](double y) { return 0.5 * std::pow(std::tanh(0.5 * y), 2) * std::exp(-0.5 * y * y); },
        0.0, 40.0, 80, q);
    return 1.0 / i;
  }();
  return c;
}

// int_0^3 t^2 exp(-t^2/2) dt, for the Gaussian cut at three standard deviations.
double gaussian_moment3() {
  return std::sqrt(kPi / 2) * std::erf(3 / std::sqrt(2.0)) - 3 * std::exp(-4.5);
}

// The kernels in units of their support R: g(s) = shape(v) / R^3 with v = s^2 / R^2.
double exact_shape(KernelKind k, double v) {
  if (!(v < 1)) return 0;
  switch (k) {
    case KernelKind::SB: {
      const double q = std::sqrt(v);
      const double y = std::log1p(2 * q / (1 - q));
      const double e = -0.5 * y * y - std::log1p(-v);
      return e < -700 ? 0 : sb_constant() / (4 * kPi) * std::exp(e);
    }
    case KernelKind::Gaussian:
      return 27 / (4 * kPi * gaussian_moment3()) * std::exp(-4.5 * v);
    case KernelKind::Lucy: {
      const double q = std::sqrt(v);
      return 105 / (16 * kPi) * (1 + 3 * q) * std::pow(1 - q, 3);
    }
    case KernelKind::Heaviside:
      return 3 / (4 * kPi);
  }
  return 0;
}

// d shape / dv of the S_B kernel: shape = K exp(-2 a^2) / (1 - v) with a = atanh(sqrt v),
// so d log shape / dv = (1 - 2 a / sqrt v) / (1 - v).
double sb_shape_slope(double v) {
  const double q = std::sqrt(v);
  const double a_over_q = v < 1e-8 ? 1 + v / 3 : std::atanh(q) / q;
  return exact_shape(KernelKind::SB, v) * (1 - 2 * a_over_q) / (1 - v);
}

// The S_B kernel tabulated for speed: cubic Hermite on segments where e = 1 - v lies in
// [2^-(k+1), 2^-k], each with kNodes intervals, so the cells shrink towards the edge where the
// kernel steepens (within 5e-10 of the local value, see test_kernels.cpp).
constexpr int kNodes = 256;
// Bounds of |d log g / dv| and |d^2 log g / dv^2| over [0, v], on kSlopeBins bins of v.
constexpr int kSlopeBins = 4096;

// Gauss-Legendre rules with 1..kMaxPoints points, and the leading error of each relative to the
// integral: for exp(a x) on [-1, 1], exp_error[n] (2a)^(2n); for exp(-b x^2), bump_error[n] b^n
// (from the remainder (b-a)^(2n+1) (n!)^4 / ((2n+1) ((2n)!)^3) f^(2n)).
constexpr int kMaxPoints = 10;
struct Rules {
  std::array<GaussLegendre, kMaxPoints + 1> rule{
      GaussLegendre(1), GaussLegendre(1), GaussLegendre(2), GaussLegendre(3),
      GaussLegendre(4), GaussLegendre(5), GaussLegendre(6), GaussLegendre(7),
      GaussLegendre(8), GaussLegendre(9), GaussLegendre(10)};
  std::array<double, kMaxPoints + 1> exp_error{}, bump_error{};
  Rules() {
    for (int n = 1; n <= kMaxPoints; ++n) {
      const double f = std::tgamma(n + 1.0), f2 = std::tgamma(2.0 * n + 1);
      exp_error[n] = std::pow(f, 4) / ((2 * n + 1) * f2 * f2 * f2);
      bump_error[n] = std::pow(4.0, n) * f * f * f / ((2 * n + 1) * f2 * f2);
    }
  }
};
const Rules& rules() {
  static const Rules r;
  return r;
}

}  // namespace

struct KernelShape {
  KernelKind kind;
  double peak = 0;   // shape(0)
  double v_cut = 1;  // beyond, shape < kTail * peak; line integrals stop there
  // S_B only: shells (in v) for the line integral, the table, the slope bounds.
  std::vector<double> shells, shell_value;  // shell_value: the table at the shell
  int segments = 0;
  const Rules* rules_ = &rules();
  std::vector<double> table;  // per segment kNodes cells of 4 cubic coefficients
  std::vector<double> slope1, slope2;

  explicit KernelShape(KernelKind k) : kind(k) {
    peak = exact_shape(k, 0);
    if (k != KernelKind::SB) return;
    double lo = 0.5, hi = 1;  // the shape falls monotonically to 0 at v = 1
    for (int it = 0; it < 200; ++it) {
      const double mid = 0.5 * (lo + hi);
      (exact_shape(k, mid) < kTail * peak ? hi : lo) = mid;
    }
    v_cut = lo;
    // The first shell where log g has fallen by 4, each further one by 1.6 times the last:
    // farther out a piece needs less accuracy relative to the segment, so it may span more
    // (fewest kernel evaluations on the paper's bed: 8.9 per line integral against 11.3 for
    // equal drops of 3).
    double drop = 4;
    for (double v0 = 0;; drop *= 1.6) {
      const double target = std::log(exact_shape(k, v0)) - drop;
      if (std::log(exact_shape(k, v_cut)) >= target) break;
      double a = v0, b = v_cut;
      for (int it = 0; it < 200; ++it) {
        const double mid = 0.5 * (a + b);
        (std::log(exact_shape(k, mid)) < target ? b : a) = mid;
      }
      shells.push_back(a);
      v0 = a;
    }
    if (shells.size() > 64) throw std::logic_error("S_B kernel: too many shells");
    while (std::ldexp(1.0, -segments) > 1 - v_cut) ++segments;
    // Per cell the cubic c0 + c1 x + c2 x^2 + c3 x^3 (x in [0, 1]) of the Hermite interpolant
    // of the values and slopes at its ends.
    table.resize(static_cast<std::size_t>(segments) * kNodes * 4);
    for (int s = 0; s < segments; ++s) {
      const double width = std::ldexp(1.0, -s - 1);  // dv/dt across the segment
      for (int i = 0; i < kNodes; ++i) {
        const double v0 = 1 - width * (2 - static_cast<double>(i) / kNodes);
        const double v1 = 1 - width * (2 - static_cast<double>(i + 1) / kNodes);
        const double p0 = exact_shape(k, v0), p1 = exact_shape(k, v1);
        const double m0 = sb_shape_slope(v0) * width / kNodes;
        const double m1 = sb_shape_slope(v1) * width / kNodes;
        double* c = &table[(static_cast<std::size_t>(s) * kNodes + i) * 4];
        c[0] = p0;
        c[1] = m0;
        c[2] = 3 * (p1 - p0) - 2 * m0 - m1;
        c[3] = 2 * (p0 - p1) + m0 + m1;
      }
    }
    for (double v : shells) shell_value.push_back(sb_value(v));
    // log shape = log K - 2 atanh(sqrt v)^2 - log(1 - v); its derivatives by differences of
    // the exact first derivative, sampled finely, as running maxima (with 10% to spare).
    auto d1 = [](double v) {
      const double q = std::sqrt(v);
      const double a_over_q = v < 1e-8 ? 1 + v / 3 : std::atanh(q) / q;
      return (1 - 2 * a_over_q) / (1 - v);
    };
    slope1.assign(kSlopeBins, 0);
    slope2.assign(kSlopeBins, 0);
    double m1 = 0, m2 = 0;
    for (int b = 0; b < kSlopeBins; ++b) {
      for (int j = 0; j <= 16; ++j) {
        const double v = std::min((b + j / 16.0) / kSlopeBins, v_cut);
        const double dv = 1e-6 * (1 - v);
        m1 = std::max(m1, std::abs(d1(v)));
        m2 = std::max(m2, std::abs(d1(v + dv) - d1(std::max(0.0, v - dv))) /
                              (v + dv - std::max(0.0, v - dv)));
      }
      slope1[b] = 1.1 * m1;
      slope2[b] = 1.1 * m2;
    }
  }

  // The S_B table at v (0 from v_cut on).
  double sb_value(double v) const {
    double pos;
    int s = 0;
    if (v <= 0.5) {  // the first segment, uniform in v
      if (!(v >= 0)) return 0;
      pos = v * (2 * kNodes);
    } else {
      if (!(v < v_cut)) return 0;
      const double e = 1 - v;  // in (1 - v_cut, 0.5)
      const auto bits = std::bit_cast<std::uint64_t>(e);
      const int exponent = static_cast<int>((bits >> 52) & 0x7ff) - 1023;  // e in [2^x, 2^(x+1))
      s = -1 - exponent;
      // t = 2 - e 2^(s+1) in [0, 1]
      pos =
          (2 - e * std::bit_cast<double>(static_cast<std::uint64_t>(1023 + s + 1) << 52)) * kNodes;
    }
    const int i = std::min(kNodes - 1, static_cast<int>(pos));
    const double x = pos - i;
    const double* c = &table[(static_cast<std::size_t>(s) * kNodes + i) * 4];
    return c[0] + x * (c[1] + x * (c[2] + x * c[3]));
  }

  // shape(v); the table for S_B.
  double operator()(double v) const {
    switch (kind) {
      case KernelKind::SB:
        return sb_value(v);
      case KernelKind::Gaussian:
        return v < 1 ? peak * std::exp(-4.5 * v) : 0;
      case KernelKind::Lucy: {
        if (!(v < 1)) return 0;
        const double q = std::sqrt(v), a = 1 - q;
        return peak * (1 + 3 * q) * a * a * a;
      }
      case KernelKind::Heaviside:
        return v < 1 ? peak : 0;
    }
    return 0;
  }

  // S_B: int_t0^t1 shape(p2 + t^2) dt to relative accuracy ~tol, Gauss-Legendre with the fewest
  // points whose leading error estimate is below tol: the integrand as exp(a x - b x^2) on x in
  // [-1, 1], a the slope of its log at the middle of the piece, b its curvature (both from the
  // slope tables, the curvature at the outer end and damped where the slope dominates; checked
  // against the error measured on 4.3 million pieces of the paper's bed and of random segments:
  // one piece needed a point more); halved when 10 points do not suffice. kRel = 1e-7 leaves a
  // factor 10 to the promised 1e-6.
  double sb_piece(double p2, double t0, double t1, double tol, int depth = 0) const {
    const double h = t1 - t0;
    const double tmax2 = std::max(t0 * t0, t1 * t1), tm = 0.5 * (t0 + t1);
    const int bin = std::min(kSlopeBins - 1, static_cast<int>((p2 + tmax2) * kSlopeBins));
    const int mid_bin = std::min(kSlopeBins - 1, static_cast<int>((p2 + tm * tm) * kSlopeBins));
    const double a_end = h * std::sqrt(tmax2) * slope1[bin];
    const double a = h * std::max(std::abs(tm), 0.5 * h) * slope1[mid_bin];
    const double b = 0.25 * h * h * (slope1[bin] + 2 * tmax2 * slope2[bin]) / (1 + a_end);
    const Rules& r = *rules_;
    const double a2 = 4 * a * a;
    double pa = a2, pb = b;
    int n = 1;
    while (n <= kMaxPoints && r.exp_error[n] * pa + r.bump_error[n] * pb > tol) {
      ++n;
      pa *= a2;
      pb *= b;
    }
    if (n > kMaxPoints && depth < 40) {
      const double mid = 0.5 * (t0 + t1);
      return sb_piece(p2, t0, mid, tol, depth + 1) + sb_piece(p2, mid, t1, tol, depth + 1);
    }
    n = std::min(n, kMaxPoints);
    const GaussLegendre& q = r.rule[n];
    const double mid = 0.5 * (t0 + t1), half = 0.5 * h;
    double sum = 0;
    for (int k = 0; k < n; ++k) {
      const double t = mid + half * q.x[k];
      sum += q.w[k] * sb_value(p2 + t * t);
    }
    return half * sum;
  }

  // S_B: int shape(p2 + t^2) dt over [lo, hi] (|.| below the cut), cut where the line crosses
  // the shells. Pieces are bounded by the shape at their ends (it falls monotonically with
  // |x|). The piece with the largest lower bound is integrated to kRel; every other gets the
  // accuracy kRel of its own value or an equal share of kRel times the first piece's value,
  // whichever is looser, and pieces whose upper bound is below that share are left out.
  double sb_line(double p2, double lo, double hi) const {
    constexpr double kRel = 1e-7;
    std::array<double, 2 * 64 + 3> t;
    std::array<int, 2 * 64 + 3> shell_of;
    int n = 0;
    t[n++] = lo;
    const int m = static_cast<int>(shells.size());
    auto below = [&](double u) {  // the number of shells inside |x|^2 = u
      int k = 0;
      while (k < m && shells[k] < u) ++k;
      return k;
    };
    if (lo < 0) {  // crossings at t < 0, from |x|^2 = p2 + lo^2 inwards to p2 + min(hi,0)^2
      const double u_in = p2 + (hi < 0 ? hi * hi : 0);
      for (int k = below(p2 + lo * lo) - 1; k >= 0 && shells[k] > u_in; --k) {
        shell_of[n] = k;
        t[n++] = -std::sqrt(shells[k] - p2);
      }
    }
    if (hi > 0) {
      const double u_out = p2 + hi * hi;
      for (int k = below(p2 + (lo > 0 ? lo * lo : 0)); k < m && shells[k] < u_out; ++k) {
        shell_of[n] = k;
        t[n++] = std::sqrt(shells[k] - p2);
      }
    }
    t[n++] = hi;
    if (n == 2) return sb_piece(p2, lo, hi, kRel);

    std::array<double, 2 * 64 + 3> g;
    // The shape at the breakpoints: on a shell its tabulated value, at the ends the table.
    g[0] = sb_value(p2 + lo * lo);
    for (int i = 1; i + 1 < n; ++i) g[i] = shell_value[shell_of[i]];
    g[n - 1] = sb_value(p2 + hi * hi);
    const double g_closest = lo < 0 && hi > 0 ? sb_value(p2) : 0;
    // The piece with the largest lower bound first, to kRel; the others share kRel of its value.
    int first_piece = 0;
    double best = -1;
    for (int i = 0; i + 1 < n; ++i) {
      const double lower = (t[i + 1] - t[i]) * std::min(g[i], g[i + 1]);
      if (lower > best) {
        best = lower;
        first_piece = i;
      }
    }
    const double first = sb_piece(p2, t[first_piece], t[first_piece + 1], kRel);
    const double share = kRel * first / (n - 2);
    double sum = 0;
    for (int i = 0; i + 1 < n; ++i) {
      if (i == first_piece) {
        sum += first;
        continue;
      }
      const double upper =
          (t[i + 1] - t[i]) * (t[i] < 0 && t[i + 1] > 0 ? g_closest : std::max(g[i], g[i + 1]));
      if (upper <= share) continue;
      sum += sb_piece(p2, t[i], t[i + 1], std::max(kRel, share / upper));
    }
    return sum;
  }
};

namespace {

const KernelShape& shape_of(KernelKind k) {
  static const std::array<KernelShape, 4> shapes{
      KernelShape(KernelKind::SB), KernelShape(KernelKind::Gaussian), KernelShape(KernelKind::Lucy),
      KernelShape(KernelKind::Heaviside)};
  return shapes[static_cast<std::size_t>(k)];
}

// Lucy, (1 + 3q)(1 - q)^3 = 1 - 6 q^2 + 8 q^3 - 3 q^4 with q^2 = p2 + t^2 (support 1): the
// antiderivative in t, exact (int (p2 + t^2)^(3/2) dt has a closed form).
double lucy_antiderivative(double p2, double t) {
  const double t2 = t * t, w = std::sqrt(p2 + t2);
  double q3 = t * (2 * t2 + 5 * p2) * w / 8;
  if (p2 > 0) q3 += 3 * p2 * p2 / 8 * std::asinh(t / std::sqrt(p2));
  const double q2 = p2 * t + t * t2 / 3;
  const double q4 = p2 * p2 * t + 2 * p2 * t * t2 / 3 + t * t2 * t2 / 5;
  return t - 6 * q2 + 8 * q3 - 3 * q4;
}

// Lucy on [lo, hi]: the closed form where q < 0.9 (there it loses at most ~1e-12 to
// cancellation), 8-point Gauss-Legendre of the factored form in the outer shell, where the
// closed form would cancel and the integrand is smooth.
double lucy_line(const KernelShape& sh, double p2, double lo, double hi) {
  constexpr double kInner = 0.81;
  const GaussLegendre& q = rules().rule[8];
  auto gl = [&](double a, double b) {
    double sum = 0;
    for (int k = 0; k < 8; ++k) {
      const double t = 0.5 * (a + b) + 0.5 * (b - a) * q.x[k];
      sum += q.w[k] * sh(p2 + t * t);
    }
    return 0.5 * (b - a) * sum / sh.peak;
  };
  auto inner = [&](double a, double b) {
    if (b - a < 1e-3) {  // short: no cancellation to fear, and no need for the closed form
      if (a < 0 && b > 0) return gl(a, 0) + gl(0, b);
      return gl(a, b);
    }
    return lucy_antiderivative(p2, b) - lucy_antiderivative(p2, a);
  };
  double sum = 0;
  if (p2 >= kInner) return sh.peak * gl(lo, hi);
  const double c = std::sqrt(kInner - p2);  // where the line crosses q = 0.9
  if (lo < -c) sum += gl(lo, std::min(hi, -c));
  if (hi > c) sum += gl(std::max(lo, c), hi);
  const double a = std::max(lo, -c), b = std::min(hi, c);
  if (b > a) sum += inner(a, b);
  return sh.peak * sum;
}

// Gaussian exp(-4.5 (p2 + t^2)) (support 1) on [lo, hi], by erf (erfc for both ends on one
// side far out, to keep the difference accurate); 4 points on very short pieces.
double gaussian_line(const KernelShape& sh, double p2, double lo, double hi) {
  constexpr double k = 4.5;
  const double rk = std::sqrt(k);
  if ((hi - lo) * rk < 1e-3) {
    const GaussLegendre& q = rules().rule[4];
    double sum = 0;
    for (int j = 0; j < 4; ++j) {
      const double t = 0.5 * (lo + hi) + 0.5 * (hi - lo) * q.x[j];
      sum += q.w[j] * std::exp(-k * (p2 + t * t));
    }
    return sh.peak * 0.5 * (hi - lo) * sum;
  }
  double d;
  if (lo > 0)
    d = std::erfc(rk * lo) - std::erfc(rk * hi);
  else if (hi < 0)
    d = std::erfc(-rk * hi) - std::erfc(-rk * lo);
  else
    d = std::erf(rk * hi) - std::erf(rk * lo);
  return sh.peak * std::exp(-k * p2) * 0.5 * std::sqrt(kPi / k) * d;
}

}  // namespace

SpatialKernel::SpatialKernel(KernelKind kind, double width) : kind_(kind), width_(width) {
  if (!(width > 0) || !std::isfinite(width))
    throw std::invalid_argument("spatial kernel width must be positive and finite");
  support_ = kind == KernelKind::Gaussian ? 3 * width : width;
  shape_ = &shape_of(kind);
  inv_support2_ = 1 / (support_ * support_);
  scale_ = 1 / (support_ * support_ * support_);
  switch (kind) {
    case KernelKind::SB:
      norm_ = sb_constant();
      break;
    case KernelKind::Gaussian:
      norm_ = 1 / (4 * kPi * width * width * width * gaussian_moment3());
      break;
    case KernelKind::Lucy:
      norm_ = 105 / (16 * kPi * width * width * width);
      break;
    case KernelKind::Heaviside:
      norm_ = 3 / (4 * kPi * width * width * width);
      break;
  }
}

double SpatialKernel::operator()(double s) const {
  s = std::abs(s);
  if (!(s < support_)) return 0;
  switch (kind_) {
    case KernelKind::SB: {
      // eq. 25 through logs: the exponent reaches -inf faster than 1/(L^2 - s^2) grows.
      const double L = width_, e = sb_exponent(s, L);
      return e < -700 ? 0 : norm_ / (4 * kPi * L * L * L) * std::exp(e);
    }
    case KernelKind::Gaussian:
      return norm_ * std::exp(-0.5 * s * s / (width_ * width_));
    case KernelKind::Lucy: {
      const double q = s / width_;
      return norm_ * (1 + 3 * q) * std::pow(1 - q, 3);
    }
    case KernelKind::Heaviside:
      return norm_;
  }
  return 0;
}

double SpatialKernel::at_squared(double s2) const { return scale_ * (*shape_)(s2 * inv_support2_); }

double SpatialKernel::line_integral(const Vec3& a, const Vec3& b) const {
  const Vec3 d = b - a;
  const double l2 = d.squaredNorm();
  if (!(l2 > 0)) return at_squared(a.squaredNorm());
  const KernelShape& shape = *shape_;
  // In units of the support: the segment as t in [ta, ta + l] along the line, t = 0 at the
  // point nearest the probe, |x|^2 = p2 + t^2; clipped to the sphere |x|^2 < v_cut.
  const double p2 = a.cross(d).squaredNorm() / l2 * inv_support2_;
  if (!(p2 < shape.v_cut)) return 0;
  const double l = std::sqrt(l2 * inv_support2_);
  const double ta = a.dot(d) / std::sqrt(l2) / support_;
  const double half = std::sqrt(shape.v_cut - p2);
  const double lo = std::max(ta, -half), hi = std::min(ta + l, half);
  if (!(hi > lo)) return 0;
  double integral = 0;  // int shape dt over the clipped part, t in units of the support
  switch (kind_) {
    case KernelKind::SB:
      integral = shape.sb_line(p2, lo, hi);
      break;
    case KernelKind::Gaussian:
      integral = gaussian_line(shape, p2, lo, hi);
      break;
    case KernelKind::Lucy:
      integral = lucy_line(shape, p2, lo, hi);
      break;
    case KernelKind::Heaviside:
      return (hi - lo) / l * norm_;
  }
  return scale_ * integral / l;
}

std::array<double, 3> SpatialKernel::ring_harmonics(double w, double b) const {
  std::array<double, 3> h{0, 0, 0};
  const double v0 = w * inv_support2_;
  const double v_end = kind_ == KernelKind::SB ? shape_->v_cut : 1.0;
  if (!(v0 < v_end)) return h;
  if (!(b > 0)) {
    h[0] = at_squared(w);
    return h;
  }
  // In units of the support: v(alpha) = v0 + vb sin^2(alpha / 2) rises from v0 at alpha = 0
  // to v0 + vb at pi; the integrand vanishes from v_end on.
  const double vb = b * inv_support2_;
  const double v1 = std::min(v0 + vb, v_end);
  auto alpha_at = [&](double v) {  // v(alpha) = v, for v in [v0, v0 + vb]
    return 2 * std::asin(std::sqrt(std::clamp((v - v0) / vb, 0.0, 1.0)));
  };
  std::array<double, 64> cut;
  int n = 0;
  cut[n++] = 0;
  for (int k = 1; k < 16; ++k)
    if (k / 16.0 > v0 && k / 16.0 < v1) cut[n++] = alpha_at(k / 16.0);
  for (int k = 5; k < 40 && n < 62; ++k) {
    const double v = 1 - std::ldexp(1.0, -k);
    if (v > v0 && v < v1) cut[n++] = alpha_at(v);
  }
  cut[n++] = v0 + vb > v_end ? alpha_at(v_end) : kPi;
  const GaussLegendre& q = rules().rule[8];
  for (int i = 0; i + 1 < n; ++i) {
    const double len = cut[i + 1] - cut[i];
    if (!(len > 0)) continue;
    const int pieces = static_cast<int>(std::ceil(len / (kPi / 8)));
    const double step = len / pieces;
    for (int p = 0; p < pieces; ++p) {
      const double mid = cut[i] + (p + 0.5) * step;
      for (int k = 0; k < 8; ++k) {
        const double a = mid + 0.5 * step * q.x[k];
        const double s = std::sin(0.5 * a);
        const double gw = q.w[k] * 0.5 * step * at_squared(w + b * s * s);
        const double c = 1 - 2 * s * s;  // cos alpha
        h[0] += gw;
        h[1] += gw * c;
        h[2] += gw * (2 * c * c - 1);
      }
    }
  }
  for (double& x : h) x /= kPi;  // (1 / 2 pi) int_0^2pi = (1 / pi) int_0^pi for an even integrand
  return h;
}

void gauss_legendre(int n, std::vector<double>& x, std::vector<double>& w) {
  const GaussLegendre q(n);
  x = q.x;
  w = q.w;
}

TemporalKernel::TemporalKernel(KernelKind kind, double width) : kind_(kind), width_(width) {
  if (!(width >= 0) || !std::isfinite(width))
    throw std::invalid_argument("temporal kernel width must be non-negative and finite");
  support_ = kind == KernelKind::Gaussian ? 3 * width : width;
  norm_ = 0;
  if (width == 0) return;
  switch (kind) {
    case KernelKind::SB:
      norm_ = 1 / std::sqrt(2 * kPi);
      break;
    case KernelKind::Gaussian:
      norm_ = 1 / (width * std::sqrt(2 * kPi) * std::erf(3 / std::sqrt(2.0)));
      break;
    case KernelKind::Lucy:
      norm_ = 5 / (4 * width);
      break;
    case KernelKind::Heaviside:
      norm_ = 1 / (2 * width);
      break;
  }
}

double TemporalKernel::operator()(double s) const {
  s = std::abs(s);
  if (!(s < support_)) return 0;
  switch (kind_) {
    case KernelKind::SB: {
      // eq. 24; f ds is the standard normal density in y = log((L+s)/(L-s)).
      const double L = width_, e = sb_exponent(s, L);
      return e < -700 ? 0 : norm_ * 2 / L * std::exp(e);
    }
    case KernelKind::Gaussian:
      return norm_ * std::exp(-0.5 * s * s / (width_ * width_));
    case KernelKind::Lucy: {
      const double q = s / width_;
      return norm_ * (1 + 3 * q) * std::pow(1 - q, 3);
    }
    case KernelKind::Heaviside:
      return norm_;
  }
  return 0;
}

}  // namespace hopper
