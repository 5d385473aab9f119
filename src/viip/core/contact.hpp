// viip.core._core's laws of a contact tick: the horizontal law's common case
// (viip.laws.zmp.HorizontalLaw.step, Core.horizontal) and the contact tick of a scheme
// standing on both soles (Core.contact): the VIIP vertical law (Eq. 8, 15), the horizontal
// law with its clamp into the support polygon (Eq. 16-19), the SRV (Eq. 20's right-hand
// side) and the plan's contact writes, as viip.schemes.stand.StandScheme.step computes them
// without reactive steps (viip.schemes.base.Scheme.plan_contact, contact_feedforward).
//
// The jump's phases add their reference, online gain and transition test before that law
// (JumpTick, Core.jump).
//
// Everything is told at bind time by the Python laws themselves (VerticalImpedance,
// HorizontalLaw, SrvIntegrator .twin_params / .twin_buffers): the gains, the margin, the
// polygon's edges and its clamp target, the SRV's source, the plan's buffers.
#pragma once

#include "buffers.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace viip {

// The horizontal law's common case, compiled as it always was (floating-point contraction
// allowed): ZMP manipulation x_Z = x_ref + k1 (x - x_ref) + (qsum / omega) x', omega from
// Eq. (19) with ref f_z; the ZMP inside the support polygon shrunk by `margin` (edges: rows
// (ax, ay, ex, ey, |e|), counter-clockwise); then the ref COG acceleration of Eq. (16-18)
// with n_x = n_y = 0. Returns false, writing nothing, when the ZMP must be clamped or an
// input is out of the law's domain.
struct HorizontalConstants {
  double mass = 0, g = 0, min_height = 0, min_omega_force = 0;
};

__attribute__((noinline)) inline bool horizontal_inside(const HorizontalConstants& c, const double* com,
                                                        const double* com_vel, double fz_ref, double floor_z,
                                                        double xr, double yr, double k1, double qsum, double margin,
                                                        const double* edges, long n_edges, int n_vertices,
                                                        double* zmp, double* acc) {
  const double xG = com[0], yG = com[1], zG = com[2];
  const double h = zG - floor_z;
  if (!(h >= c.min_height) || !(fz_ref >= 0.0) || !std::isfinite(fz_ref) || n_vertices < 3) return false;
  const double omega = std::sqrt(std::max(fz_ref, c.min_omega_force) / (c.mass * h));
  if (!(omega > 0.0)) return false;
  const double k2 = qsum / omega;
  const double zx = xr + k1 * (xG - xr) + k2 * com_vel[0];
  const double zy = yr + k1 * (yG - yr) + k2 * com_vel[1];
  const double* e = edges;
  for (long i = 0; i < n_edges; ++i, e += 5)
    if (e[2] * (zy - e[1]) - e[3] * (zx - e[0]) < margin * e[4]) return false;
  zmp[0] = zx;
  zmp[1] = zy;
  const double w2 = fz_ref / (c.mass * h);
  acc[0] = w2 * (xG - zx);       // Eq. (16)
  acc[1] = w2 * (yG - zy);       // Eq. (17)
  acc[2] = fz_ref / c.mass - c.g;  // Eq. (18)
  return true;
}

// Below, what the Python reference computes in Python is computed in its order, operation
// by operation, without floating-point contraction: the same numbers as the Python path.
#pragma GCC push_options
#pragma GCC optimize("fp-contract=off")

// viip.laws.vertical.VerticalImpedance's fields (told by its twin_params)
struct Impedance {
  double K_Pz = 0, K_Dz = 0, zd_ref = 0, fz_min = 0, fz_min_ratio = 0;
};

// VerticalImpedance.fz_ref: Eq. (8), raised to max(fz_min, fz_min_ratio m g, 0) (Eq. 7, 15);
// a NaN f stays NaN.
inline double vertical_fz_ref(const Impedance& p, double z_ref, double z, double zd, double m, double g) {
  const double f = m * (p.K_Pz * (z_ref - z) + p.K_Dz * (p.zd_ref - zd) + g);  // Eq. (8)
  double floor = p.fz_min;
  const double r = p.fz_min_ratio * m * g;  // Eq. (15)
  if (r > floor) floor = r;
  if (floor < 0.0) floor = 0.0;  // Eq. (7)
  return f < floor ? floor : f;
}

// viip.laws.support: the squared distance from p to the segment ab and its nearest point
inline double point_segment_dist2(double px, double py, double ax, double ay, double bx, double by, double& qx,
                                  double& qy) {
  const double ex = bx - ax, ey = by - ay;
  const double L2 = ex * ex + ey * ey;
  double t = L2 == 0.0 ? 0.0 : ((px - ax) * ex + (py - ay) * ey) / L2;
  if (t < 0.0) t = 0.0;
  else if (t > 1.0) t = 1.0;
  qx = ax + t * ex;
  qy = ay + t * ey;
  const double dx = px - qx, dy = py - qy;
  return dx * dx + dy * dy;
}

// viip.laws.support: the nearest point of the closed polyline through vs (n vertices)
inline void nearest_on_boundary(double px, double py, const double* vs, long n, double& qx, double& qy) {
  if (n == 1) {
    qx = vs[0];
    qy = vs[1];
    return;
  }
  double best = std::numeric_limits<double>::infinity(), bx = 0.0, by = 0.0;
  for (long i = 0; i < n; ++i) {
    const double* a = vs + 2 * i;
    const double* b = vs + 2 * ((i + 1) % n);
    double x, y;
    const double d2 = point_segment_dist2(px, py, a[0], a[1], b[0], b[1], x, y);
    if (d2 < best) { best = d2; bx = x; by = y; }
  }
  qx = bx;
  qy = by;
}

// The contact tick (Core.contact). Bound buffers are the Python objects' own arrays.
struct ContactLaw {
  bool bound = false;
  double mass = 0, g = 0;  // the robot's mass and gravity, as the scheme reads them
  Impedance imp;
  // the horizontal law (HorizontalLaw.twin_buffers)
  double k1 = 0, qsum = 0, margin = 0;
  std::vector<double> edges, target;  // (k, 5) edges; (t, 2) clamp target (empty: centroid)
  long n_edges = 0, n_target = 0;
  int n_vertices = 0;
  double centroid[2] = {0, 0};
  Buf xy_ref, zmp, accel;
  // the SRV (SrvIntegrator.twin_buffers)
  Buf srv_v;
  double srv_dt = 0, srv_alpha = 0;
  bool srv_measured = false;
  // the plan (its contact buffers) and the support sole
  IBuf support;
  bool* ff_soles = nullptr;
  py::object ff_ref;
  Buf force_ref, zmp_ref, com_ref, cog_velocity;
  long support_side = 0;

  // HorizontalLaw.step where the common case declined: the ZMP manipulation in Python's
  // order, clamp_to_polygon onto the bound target, cog_accel_ref (Eq. 16-19). Returns
  // false, writing nothing, where the Python path raises (it then runs and raises).
  bool clamped(const HorizontalConstants& c, const double* com, const double* com_vel, double fz, double floor_z,
               double xr, double yr) {
    const double xG = com[0], yG = com[1], zG = com[2];
    const double h = zG - floor_z;
    if (!(h >= c.min_height) || !(fz >= 0.0) || !std::isfinite(fz) || n_vertices < 3) return false;
    const double omega = std::sqrt(std::max(fz, c.min_omega_force) / (c.mass * h));  // Eq. (19), ref force
    if (!(omega > 0.0)) return false;
    const double k2 = qsum / omega;
    double px = xr + k1 * (xG - xr) + k2 * com_vel[0];
    double py = yr + k1 * (yG - yr) + k2 * com_vel[1];
    if (!std::isfinite(px) || !std::isfinite(py)) return false;
    bool inside = true;
    const double* e = edges.data();
    for (long i = 0; i < n_edges; ++i, e += 5)
      if ((e[2] * (py - e[1]) - e[3] * (px - e[0])) < margin * e[4]) {
        inside = false;
        break;
      }
    if (!inside) {
      if (n_target == 0) {
        px = centroid[0];
        py = centroid[1];
      } else {
        double qx, qy;
        nearest_on_boundary(px, py, target.data(), n_target, qx, qy);
        px = qx;
        py = qy;
      }
    }
    zmp.p[0] = px;
    zmp.p[1] = py;
    const double mh = c.mass * h;
    const double w2 = fz / mh;  // Eq. (19)
    const double nx = 0.0, ny = 0.0;  // taken as zero (docs/control.md)
    accel.p[0] = w2 * (xG - px) - ny / mh;  // Eq. (16)
    accel.p[1] = w2 * (yG - py) + nx / mh;  // Eq. (17)
    accel.p[2] = fz / c.mass - c.g;         // Eq. (18)
    return true;
  }

  // SrvIntegrator.step(accel, com_vel, out=cog velocity)
  void srv_step(const double* a, const double* vm) {
    const double dt = srv_dt;
    double v[3];
    for (int i = 0; i < 3; ++i) {
      if (srv_measured) {
        v[i] = vm[i] + a[i] * dt;
      } else {
        v[i] = srv_v.p[i];
        v[i] += a[i] * dt;
        if (srv_alpha > 0.0) v[i] += srv_alpha * (vm[i] - v[i]);
      }
    }
    for (int i = 0; i < 3; ++i) srv_v.p[i] = cog_velocity.p[i] = v[i];
  }

  // Scheme.plan_contact (the support sole, the SRV) and contact_feedforward (the ground
  // force m (a + g) at the referential ZMP on both soles, the COG reference)
  void write_plan(const double* vm, double z_ref) {
    support.p[0] = support_side;
    srv_step(accel.p, vm);
    const double ax = accel.p[0], ay = accel.p[1], az = accel.p[2];
    force_ref.p[0] = mass * ax;
    force_ref.p[1] = mass * ay;
    force_ref.p[2] = mass * (az + g);
    zmp_ref.p[0] = zmp.p[0];
    zmp_ref.p[1] = zmp.p[1];
    ff_soles[0] = ff_soles[1] = true;
    com_ref.p[0] = xy_ref.p[0];
    com_ref.p[1] = xy_ref.p[1];
    com_ref.p[2] = z_ref;
  }
};

// The jump's tick before its contact law (Core.jump): what viip.schemes.jump.JumpScheme.step
// computes on an ordinary tick of a contact phase without reactive steps -- the COG height
// and speed from the core's state, the stoop's minimum-jerk reference, the lift-off's online
// gain (viip.laws.vertical.liftoff_gain_online, Eq. 11 re-derived) and the phase's
// transition test. Told at bind time by the scheme (JumpScheme._jump_params): the phase's
// mode by its name, the stoop's profile and thresholds, the lift-off's design and gain cap,
// and its impedance, whose per-tick fields (ref z_G, ref z_G', K_Pz) Core.jump reads each
// tick, as the reference does, and writes back where the tick retunes them. A
// transition that is due is reported, nothing changed: the scheme runs its Python
// reference for that tick.
struct JumpTick {
  enum Mode { Stoop, Liftoff, Landing, Stand };
  Mode mode = Stand;
  // the stoop: t0 (s, the reset's clock), its duration, the start height h0 and the design
  // heights (m above the floor), the bottom's tolerances (m, m/s)
  double t0 = 0, stoop_time = 1, h0 = 0, z_lo = 0, z_d = 0, bottom_tol = 0, rest_speed = 0;
  // the lift-off: the planned jump height z_H (m), gravity (m/s^2), the gain's cap ratio
  double z_H = 0, g = 0, cap_ratio = 0;
  bool online_gain = false;
  // the exponents of the minimum-jerk polynomial, kept where the compiler cannot fold
  // pow(u, 2.0) into u * u: Python's u**k is libm's pow, which this calls likewise
  double e2 = 2.0, e3 = 3.0, e4 = 4.0, e5 = 5.0;

  // viip.schemes.jump._min_jerk: s(u), ds/du on u in [0, 1] (clamped)
  __attribute__((noinline)) void min_jerk(double u, double& s, double& sd) const {
    if (u >= 1.0) {
      s = 1.0;
      sd = 0.0;
      return;
    }
    if (u <= 0.0) {
      s = sd = 0.0;
      return;
    }
    s = 10 * std::pow(u, e3) - 15 * std::pow(u, e4) + 6 * std::pow(u, e5);
    sd = 30 * std::pow(u, e2) - 60 * std::pow(u, e3) + 30 * std::pow(u, e4);
  }

  // viip.laws.vertical.liftoff_gain_online(z, zd, z_lo, z_H, g, z_d=z_d, cap_ratio=cap_ratio)
  __attribute__((noinline)) double liftoff_gain(double z, double zd) const {
    double num = 2.0 * g * z_H;   // (lift-off speed)^2
    const double K0 = num / (z_d * z_d);  // Eq. (11)
    const double d = z_lo - z;   // remaining distance to lift-off
    if (d <= 0.0) return K0;
    num -= zd * zd;  // 2 g z_H - zd^2
    if (num <= 0.0) return 0.0;
    const double K_max = cap_ratio * K0;
    if (num >= K_max * d * d) return K_max;
    return num / (d * d);
  }

  // The tick before the contact law: from the clock t (s), the floor's height and the COG's
  // height z (m) and vertical speed zd (m/s), the impedance's fields for this tick in zr
  // (ref z_G), zdr (ref z_G') and kp (K_Pz), which hold the impedance's current fields on
  // entry. Returns false, nothing changed, when a transition is due.
  __attribute__((noinline)) bool prepare(double t_now, double floor_z, double z, double zd, double& zr, double& zdr,
                                         double& kp) const {
    const double h = z - floor_z;
    switch (mode) {
      case Stoop: {
        const double t = t_now - t0;
        double s, sd;
        min_jerk(t / stoop_time, s, sd);
        // the smooth descent from h0 to the stoop's bottom z_lo - z_d
        zr = floor_z + h0 - (h0 - (z_lo - z_d)) * s;
        zdr = -(h0 - (z_lo - z_d)) * sd / stoop_time;
        const double bottom = z_lo - z_d;
        if (t >= stoop_time && std::abs(h - bottom) < bottom_tol && std::abs(zd) < rest_speed) return false;
        return true;
      }
      case Liftoff:
        if (h >= z_lo) return false;  // detachment is commanded at z_lo (Section 2.2, I)
        if (online_gain) kp = liftoff_gain(h, zd);  // Eq. (11) re-derived
        return true;
      case Landing:
        return !(zd >= 0.0);  // the compression stopped
      case Stand:
        return true;
    }
    return true;
  }
};

#pragma GCC pop_options

}  // namespace viip
