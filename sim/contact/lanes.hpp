// What the contact law is written in, so that one text of it serves a single contact and a row
// of SIMD lanes alike (STYLE.md 3: one piece of code per idea).
//
// The law (contact_law.hpp and the sub-models it calls) is a template on its vector type V:
//   - Vec3 (Eigen, scalar double): one contact, for the wall loops, the outputs and the tests;
//   - LaneVec3 (three native_simd<double>): kLanes contacts at once, for the pair loop
//     (sim/pair_batch.hpp).
// It uses only what both provide: + - * on vectors and scalars, dot, cross, squaredNorm,
// and the functions below (sqrt, min, max, abs, select). A branch of the law is a `select`, so
// every lane computes both sides and keeps one; the side not kept may hold a NaN or an
// infinity (0/0 for a contact without displacement, say), never used.
#pragma once

#include <algorithm>
#include <cmath>
// GCC 12 warns of the deliberately undefined register (_mm512_undefined_pd) that the AVX-512
// masked operations of <experimental/simd> start from: a known false positive of its
// -Wmaybe-uninitialized, silenced for that header only.
#pragma GCC diagnostic push
#if !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#pragma GCC diagnostic ignored "-Wuninitialized"
#include <experimental/simd>
#pragma GCC diagnostic pop

#include "sim/vec.hpp"

namespace hopper {

namespace stdx = std::experimental;

// The widest vector of doubles this build's target has (8 with AVX-512, 4 with AVX2).
using LaneDouble = stdx::native_simd<double>;
using LaneMask = LaneDouble::mask_type;
inline constexpr int kLanes = static_cast<int>(LaneDouble::size());

// A 3-vector of lanes, with the part of Eigen's interface the contact law uses.
struct LaneVec3 {
  using Scalar = LaneDouble;
  LaneDouble xs, ys, zs;

  LaneVec3() = default;
  LaneVec3(const LaneDouble& a, const LaneDouble& b, const LaneDouble& c) : xs(a), ys(b), zs(c) {}
  static LaneVec3 Zero() { return {LaneDouble(0.0), LaneDouble(0.0), LaneDouble(0.0)}; }
  const LaneDouble& x() const { return xs; }
  const LaneDouble& y() const { return ys; }
  const LaneDouble& z() const { return zs; }
  // Lanes l .. l + kLanes of three arrays aligned to the vector size.
  static LaneVec3 load(const double* x, const double* y, const double* z) {
    return {LaneDouble(x, stdx::vector_aligned), LaneDouble(y, stdx::vector_aligned),
            LaneDouble(z, stdx::vector_aligned)};
  }
  void store(double* x, double* y, double* z) const {
    xs.copy_to(x, stdx::vector_aligned);
    ys.copy_to(y, stdx::vector_aligned);
    zs.copy_to(z, stdx::vector_aligned);
  }

  LaneDouble dot(const LaneVec3& o) const { return xs * o.xs + ys * o.ys + zs * o.zs; }
  LaneDouble squaredNorm() const { return dot(*this); }
  LaneVec3 cross(const LaneVec3& o) const {
    return {ys * o.zs - zs * o.ys, zs * o.xs - xs * o.zs, xs * o.ys - ys * o.xs};
  }
  LaneVec3& operator+=(const LaneVec3& o) { return *this = *this + o; }
  LaneVec3& operator-=(const LaneVec3& o) { return *this = *this - o; }
  LaneVec3& operator*=(const LaneDouble& s) { return *this = *this * s; }

  friend LaneVec3 operator+(const LaneVec3& a, const LaneVec3& b) {
    return {a.xs + b.xs, a.ys + b.ys, a.zs + b.zs};
  }
  friend LaneVec3 operator-(const LaneVec3& a, const LaneVec3& b) {
    return {a.xs - b.xs, a.ys - b.ys, a.zs - b.zs};
  }
  friend LaneVec3 operator-(const LaneVec3& a) { return {-a.xs, -a.ys, -a.zs}; }
  friend LaneVec3 operator*(const LaneDouble& s, const LaneVec3& a) {
    return {s * a.xs, s * a.ys, s * a.zs};
  }
  friend LaneVec3 operator*(const LaneVec3& a, const LaneDouble& s) { return s * a; }
};

// The scalar type of a vector type: double for Vec3, LaneDouble for LaneVec3.
template <class V>
using ScalarOf = typename V::Scalar;

namespace lane {

[[gnu::always_inline]] inline double sqrt(double x) { return std::sqrt(x); }
[[gnu::always_inline]] inline double min(double a, double b) { return std::min(a, b); }
[[gnu::always_inline]] inline double max(double a, double b) { return std::max(a, b); }
[[gnu::always_inline]] inline double abs(double x) { return std::abs(x); }
[[gnu::always_inline]] inline double select(bool m, double a, double b) { return m ? a : b; }
[[gnu::always_inline]] inline Vec3 select(bool m, const Vec3& a, const Vec3& b) {
  return m ? a : b;
}

[[gnu::always_inline]] inline LaneDouble sqrt(const LaneDouble& x) { return stdx::sqrt(x); }
[[gnu::always_inline]] inline LaneDouble min(const LaneDouble& a, const LaneDouble& b) {
  return stdx::min(a, b);
}
[[gnu::always_inline]] inline LaneDouble max(const LaneDouble& a, const LaneDouble& b) {
  return stdx::max(a, b);
}
[[gnu::always_inline]] inline LaneDouble abs(const LaneDouble& x) { return stdx::abs(x); }
// a where m, else b.
[[gnu::always_inline]] inline LaneDouble select(const LaneMask& m, LaneDouble a,
                                                const LaneDouble& b) {
  stdx::where(!m, a) = b;
  return a;
}
[[gnu::always_inline]] inline LaneVec3 select(const LaneMask& m, const LaneVec3& a,
                                              const LaneVec3& b) {
  return {select(m, a.xs, b.xs), select(m, a.ys, b.ys), select(m, a.zs, b.zs)};
}

}  // namespace lane

}  // namespace hopper
