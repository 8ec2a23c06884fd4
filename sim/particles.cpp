#include "sim/particles.hpp"

#include <cmath>

namespace hopper {

void Particles::add(std::int64_t pid, const Vec3& pos, const Vec3& vel, const Vec3& spin,
                    double r, double density) {
  const double m = density * 4.0 / 3.0 * M_PI * r * r * r;
  id.push_back(pid);
  x.push_back(pos);
  v.push_back(vel);
  w.push_back(spin);
  f.push_back(Vec3::Zero());
  t.push_back(Vec3::Zero());
  radius.push_back(r);
  mass.push_back(m);
  inv_mass.push_back(1.0 / m);
  inv_inertia.push_back(1.0 / (0.4 * m * r * r));
}

namespace {
template <class T>
void permute_one(std::vector<T>& a, const std::vector<std::uint32_t>& order) {
  std::vector<T> out(order.size());
  for (std::size_t k = 0; k < order.size(); ++k) out[k] = a[order[k]];
  a.swap(out);
}
}  // namespace

void Particles::permute(const std::vector<std::uint32_t>& order) {
  permute_one(id, order);
  permute_one(x, order);
  permute_one(v, order);
  permute_one(w, order);
  permute_one(f, order);
  permute_one(t, order);
  permute_one(radius, order);
  permute_one(mass, order);
  permute_one(inv_mass, order);
  permute_one(inv_inertia, order);
}

}  // namespace hopper
