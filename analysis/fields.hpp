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
// At each grid point (r, z) the fields are evaluated at the probes x_k = (r cos th_k,
// r sin th_k, z), th_k = 2 pi k / azimuthal_samples (th in {0, pi} for symmetric_two_point),
// each Cartesian value is turned into the basis at th_k (eq. 20-22), and the results are
// averaged over k. u = P / rho and omega = (sum h I w) / lambda (0 where rho or lambda is 0),
// and the kinetic parts use v' = v_i - u(x_k), per probe. Stress parts: kinetic
// -sum h m v' v'; contact sum g_ij d_ij (x) f_ij with d_ij = x_j - x_i and f_ij the record's
// force on i; wall sum g^b (point - x_i) (x) f^b; `stress` is their sum, exactly (the same
// for the couple stress: kinetic -sum h I v' (x) w, contact 1/2 sum g_ij d_ij (x) (m_ij - m_ji),
// wall sum g^b d^b (x) m^b). Spin supply 1/2 sum (m_ij + m_ji)(h_i + h_j).
//
// On the axis (r = 0) the probes coincide and the value is, by the same rule, the average over
// th_k of the basis at th_k applied to the one Cartesian value: with azimuthal_samples >= 3,
// u_r = u_theta = 0, T_rr = T_thth = (T_xx + T_yy) / 2, T_rth = -T_thr = (T_xy - T_yx) / 2,
// T_rz = T_zr = T_thz = T_zth = 0, u_z and T_zz unchanged; with two samples (and the
// symmetric two points) T_rr = T_xx, T_thth = T_yy, T_rth = T_xy, T_thr = T_yx and the
// r-z, theta-z couplings and u_r, u_theta are 0; with one sample, the basis at th = 0 (x, y, z).
//
// Cost: the particles and contact branches (by midpoint) of each sample sit in cell grids, so
// each probe visits only what lies near its support; probe points run in parallel (OpenMP),
// each written by one iteration, so the result does not depend on the thread count.
//
// Cancel: when `cancel` is given and becomes true, the grid points not yet begun are skipped and
// the probe loop of each one under way ends at its next azimuth; compute_frame then throws
// FrameCancelled (a stop or a delete of the run: the frame is not written, within one probe's
// work of the flag).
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
