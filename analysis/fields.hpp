// Continuum fields from particles by the paper's space-time averaging (eq. 9-25), on the r-z
// grid of SPEC.md in the cylindrical basis (eq. 20-22), averaged over azimuths.
//
// The API here is shared by the field computation (analysis/fields.cpp), the averaging thread
// (analysis/averager.*) and the writers (io/fields_h5.*).
#pragma once

#include <Eigen/Core>
#include <array>
#include <atomic>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "analysis/kernels.hpp"
#include "scene/averaging.hpp"
#include "sim/snapshot.hpp"

namespace hopper {

// The settings (FieldSelection, FieldGrid, AveragingSettings) are the scene's averaging
// section: scene/averaging.hpp.

// One frame: every array is row-major over (z, r), i.e. index (iz * nr + ir), then the
// components. Vectors in the cylindrical basis (r, theta, z); tensors T_ab with a, b in
// (r, theta, z), stored as 9 doubles row-major (T_rr, T_rtheta, T_rz, T_thetar, ...).
// Units: density [m/d^3] (pi rho_p / 6 = 1 for rho_p = 6/pi), velocity [sqrt(g d)], angular
// velocity [1/sqrt(d/g)], stress [m g / d^2], couple stress [m g / d], spin supply [m g / d^2].
// Stress is Cauchy stress, tension positive: a packing at rest has T_zz < 0.
struct FieldFrame {
  double time = 0, discharge_time = 0;
  std::size_t nr = 0, nz = 0;
  std::vector<double> r, z;
  FieldSelection present;
  std::vector<double> density;                                              // nz*nr
  std::vector<double> velocity;                                             // nz*nr*3
  std::vector<double> angular_velocity;                                     // nz*nr*3
  std::vector<double> spin_supply;                                          // nz*nr*3
  std::vector<double> stress, stress_kinetic, stress_contact, stress_wall;  // nz*nr*9
  std::vector<double> couple_stress, couple_stress_kinetic, couple_stress_contact,
      couple_stress_wall;  // nz*nr*9
};

// Every array of a frame by its name in fields.h5 and the VTU files (SPEC.md), in FieldFrame's
// order: the one list the writers and the tests walk.
inline std::vector<std::pair<const char*, const std::vector<double>*>> frame_arrays(
    const FieldFrame& f) {
  return {{"density", &f.density},
          {"velocity", &f.velocity},
          {"angular_velocity", &f.angular_velocity},
          {"spin_supply", &f.spin_supply},
          {"stress", &f.stress},
          {"stress_kinetic", &f.stress_kinetic},
          {"stress_contact", &f.stress_contact},
          {"stress_wall", &f.stress_wall},
          {"couple_stress", &f.couple_stress},
          {"couple_stress_kinetic", &f.couple_stress_kinetic},
          {"couple_stress_contact", &f.couple_stress_contact},
          {"couple_stress_wall", &f.couple_stress_wall}};
}

// A time-weighted sample: a snapshot with contacts, and its weight in the time integral
// (f(s - t) ds, summing to 1 over the window; 1 for one instant).
struct WeightedSample {
  std::shared_ptr<const Snapshot> snapshot;
  double weight = 1;
};

// Computes one frame from the samples of its time window. The snapshots must carry contacts
// (Snapshot::has_contacts) when stress, couple stress or spin supply are asked for. Particle
// masses and moments of inertia follow from the radii and `density` (rho_p): m = rho_p 4/3 pi
// r^3, I = 2/5 m r^2. Only the fields of s.fields are computed (and their arrays filled; the
// others stay empty); without a contact field the contacts are never read.
//
// How the fields at a grid point (r, z) are averaged around the axis (s.azimuthal_samples):
//
// N >= 1 probes (and symmetric_two_point): the fields are evaluated at the probes x_k =
// (r cos th_k, r sin th_k, z), th_k = 2 pi k / N (th in {0, pi} for symmetric_two_point),
// each Cartesian value is turned into the basis at th_k (eq. 20-22), and the results are
// averaged over k. u = P / rho and omega = (sum h I w) / lambda (0 where rho or lambda is 0),
// and the kinetic parts use v' = v_i - u(x_k), per probe. Stress parts: kinetic
// -sum h m v' v'; contact sum g_ij d_ij (x) f_ij with d_ij = x_j - x_i and f_ij the record's
// force on i; wall sum g^b (point - x_i) (x) f^b; `stress` is their sum, exactly (the same
// for the couple stress: kinetic -sum h I v' (x) w, contact 1/2 sum g_ij d_ij (x) (m_ij - m_ji),
// wall sum g^b d^b (x) m^b). Spin supply 1/2 sum (m_ij + m_ji)(h_i + h_j).
//
// 0 (the default): the continuous average over theta, the limit the probes converge to as N
// grows, computed exactly in theta through the kernel's ring harmonics H_0, H_1, H_2
// (SpatialKernel::ring_harmonics; fields.cpp says how): the sums of eq. 9-19 (rho, P, lambda,
// sum h I w, sum h m v v, sum h I v w, the contact, wall and spin sums) are averaged over the
// ring in the basis at each theta, and the fields follow from the averaged sums: u = <P> /
// <rho>, omega = <sum h I w> / <lambda>, kinetic stress -(<sum h m v v> - <P> u), kinetic couple
// stress -(<sum h I v w> - u <sum h I w>) (the fluctuations about the ring's mean motion),
// where the probes take P / rho at each probe and average that: a different quantity. Where
// the ring is dense the two differ at second order in the fluctuations along it; where a probe
// sees one or two particles (the sparse top of a bed, by the wall) at first order: a lone
// particle's velocity averages to u_r = 0 over the probes, to v_r H_1 / H_0 on the ring. The
// density, spin supply and the contact and wall parts are linear, the probes' limit itself.
// limit. Branches and wall rays are integrated by Gauss-Legendre points (one per support / 16 of
// their length, at least 2) instead of line_integral; the points are spread onto a lattice in
// (r, z) of spacing at most support / 64 by cubic weights. Against 256 probes the linear fields
// are within 2e-4 of their scale (the density 1e-5; 16 probes 2e-3 to 9e-2), on a small bed and
// on the paper's (test_fields.cpp FieldRing, tests/physics/test_ring_average.cpp). The motion's
// fields, on a small bed moving as a hopper does, within 1e-3 (the kinetic parts 3e-3 and 4e-2
// of theirs), closer than 16 probes; on the paper's bed up to 0.14 (velocity) and 0.22 (angular
// velocity) of their scale at its sparse top corner, 16 probes 0.03 and 0.06: there ask for
// probes (azimuthal_samples N) to get the probes' quantity.
// Cost: the points of each sample once, plus the grid points times the lattice nodes within
// reach, whatever N; about 1/40 of 16 probes on the paper's bed
// (bench/results/averaging-fast-*.md).
//
// On the axis (r = 0) the probes coincide and the value is, by the same rule, the average over
// th_k of the basis at th_k applied to the one Cartesian value: with azimuthal_samples >= 3
// (and 0, the continuous average, exactly), u_r = u_theta = 0, T_rr = T_thth = (T_xx + T_yy) / 2,
// T_rth = -T_thr = (T_xy - T_yx) / 2, T_rz = T_zr = T_thz = T_zth = 0, u_z and T_zz unchanged;
// with two samples (and the symmetric two points) T_rr = T_xx, T_thth = T_yy, T_rth = T_xy,
// T_thr = T_yx and the r-z, theta-z couplings and u_r, u_theta are 0; with one sample, the basis
// at th = 0 (x, y, z).
//
// Cost of the probes: the particles and contact branches (by midpoint) of each sample sit in
// cell grids, so each probe visits only what lies near its support; probe points run in
// parallel (OpenMP), each written by one iteration. The continuous average spreads in parallel
// over blocks of lattice columns (each node summed in the order of the points) and gathers each
// grid point in one iteration. Either way the result does not depend on the thread count.
//
// Cancel: when `cancel` is given and becomes true, the work not yet begun is skipped (grid
// points, azimuths, table rows, lattice blocks) and compute_frame throws FrameCancelled (a stop
// or a delete of the run: the frame is not written, within one probe's or one block's work of
// the flag).
FieldFrame compute_frame(const std::vector<WeightedSample>& samples, const AveragingSettings& s,
                         double density, double time, double discharge_time,
                         const std::atomic<bool>* cancel = nullptr);

// compute_frame gave up because its cancel flag was set.
struct FrameCancelled : std::runtime_error {
  FrameCancelled() : std::runtime_error("the frame was cancelled") {}
};

// The fields at arbitrary points in the Cartesian basis (x, y, z), without transform or
// azimuthal average: what compute_frame evaluates at each probe. Arrays as in FieldFrame, one
// entry per point; uses s.kernel, s.spatial_width and s.fields only.
struct PointFields {
  FieldSelection present;
  std::vector<double> density, velocity, angular_velocity, spin_supply;
  std::vector<double> stress, stress_kinetic, stress_contact, stress_wall;
  std::vector<double> couple_stress, couple_stress_kinetic, couple_stress_contact,
      couple_stress_wall;
};
PointFields compute_points(const std::vector<WeightedSample>& samples,
                           const std::vector<Vec3>& points, const AveragingSettings& s,
                           double density);

// eq. 20-22: the components in the cylindrical basis at azimuth theta, u_cyl = A^T u and
// T_cyl = A^T T A with A the rotation about z by theta.
Vec3 to_cylindrical(const Vec3& v, double theta);
Eigen::Matrix3d to_cylindrical(const Eigen::Matrix3d& t, double theta);

// The weights of samples at times t_k for a frame at time t: f(t_k - t) * sample_interval,
// renormalised to sum 1 (exact for the S_B kernel in the limit of small intervals). Samples
// outside the support get weight 0; when no sample lies inside it, all weights are 0. With
// temporal_width 0 the sample nearest t gets 1 (the first of a tie), the others 0.
std::vector<double> temporal_weights(const std::vector<double>& sample_times, double t,
                                     const AveragingSettings& s);

}  // namespace hopper
