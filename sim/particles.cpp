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
void permute_one(std::vector<T>& a, std::vector<T>& scratch,
                 const std::vector<std::uint32_t>& order) {
  scratch.resize(order.size());
  for (std::size_t k = 0; k < order.size(); ++k) scratch[k] = a[order[k]];
  a.swap(scratch);
}
}  // namespace

void Particles::permute(const std::vector<std::uint32_t>& order) {
  permute_one(id, scratch_id_, order);
  permute_one(x, scratch_vec_, order);
  permute_one(v, scratch_vec_, order);
  permute_one(w, scratch_vec_, order);
  permute_one(f, scratch_vec_, order);
  permute_one(t, scratch_vec_, order);
  permute_one(radius, scratch_scalar_, order);
  permute_one(mass, scratch_scalar_, order);
  permute_one(inv_mass, scratch_scalar_, order);
  permute_one(inv_inertia, scratch_scalar_, order);
}

}  // namespace hopper
