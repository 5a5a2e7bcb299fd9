// The Potyondy & Cundall (2004) parallel bond for one pair of spheres, free of LIGGGHTS types.
//
// A bond is a cylinder of radius R_b = lambda * min(r_a, r_b) glued at the contact point between
// the spheres. Its elastic state (force and moment carried by the cylinder) is built up
// incrementally from the relative motion of the two spheres at that point:
//
//   dFn = kn * A * (V . n) dt         normal force (tension positive), A = pi R_b^2
//   dFs = kt * A * V_s dt             shear force, V_s = V - (V . n) n
//   dMt = kt * J * (W . n) dt         twisting moment, J = pi R_b^4 / 2
//   dMb = kn * I * W_s dt             bending moment,  I = pi R_b^4 / 4
//
// with V the velocity of b relative to a at the contact point and W = omega_b - omega_a.
// The shear force and the bending moment are vectors in the plane normal to the bond axis;
// they are carried along as that axis tilts (projected back into the plane, magnitude kept) and
// as the pair spins about it (rotated by the mean spin times dt).
//
// The bond breaks when sigma >= sigma_max or tau >= tau_max (reference eqs. 2 and 3):
//   sigma = |Fn|/A + |Mb| R_b / I      (or Fn/A + |Mb| R_b / I, tension-only, Potyondy & Cundall)
//   tau   = |Fs|/A + |Mt| R_b / J
//
// Every quantity is SI. The stored state is the force and moment acting on sphere a (the sphere
// with the lower atom tag); sphere b receives the opposite force and moment, plus the moment of
// the shear force about its own centre. Both MPI ranks that own one end of a bond call this
// function with bit-identical inputs and therefore take the same break decision.
#pragma once

#include <cmath>

namespace rubble {

constexpr double kPi = 3.14159265358979323846;

struct BondParams {
  double kn = 0.0;          // normal stiffness per unit area, N/m^3
  double kt = 0.0;          // tangential stiffness per unit area, N/m^3
  double lambda = 1.0;      // bond radius multiplier: R_b = lambda * min(r_a, r_b)
  double sigma_max = 0.0;   // normal strength, Pa
  double tau_max = 0.0;     // shear strength, Pa
  bool tension_only = false;  // sigma from signed Fn (P&C) instead of |Fn| (reference)
  double damping = 0.0;     // fraction of critical damping of the relative motion; 0 = off
};

// Elastic state of one bond, as acting on sphere a.
struct BondState {
  double fn = 0.0;          // normal force, N, tension positive
  double fs[3] = {0, 0, 0};  // shear force vector, N
  double mt = 0.0;          // twisting moment about the axis, N m
  double mb[3] = {0, 0, 0};  // bending moment vector, N m
};

struct Body {
  const double* x;  // centre, m
  const double* v;  // velocity, m/s
  const double* w;  // angular velocity, rad/s
  double r;         // radius, m
  double m;         // mass, kg
};

enum BreakCode { kIntact = 0, kBrokeSigma = 1, kBrokeTau = 2, kBrokeBoth = 3 };

struct BondResult {
  double force_a[3] = {0, 0, 0};   // force on a, N (b gets the opposite)
  double torque_a[3] = {0, 0, 0};  // torque on a, N m
  double torque_b[3] = {0, 0, 0};  // torque on b, N m
  double contact[3] = {0, 0, 0};   // contact point, m
  double sigma = 0.0;              // normal stress, Pa
  double tau = 0.0;                // shear stress, Pa
  double ratio = 0.0;              // max(sigma/sigma_max, tau/tau_max)
  double energy = 0.0;             // elastic energy stored in the bond, J
  double length = 0.0;             // centre distance, m
  int broke = kIntact;
};

namespace detail {
inline double dot(const double* a, const double* b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
inline void cross(const double* a, const double* b, double* c) {
  c[0] = a[1] * b[2] - a[2] * b[1];
  c[1] = a[2] * b[0] - a[0] * b[2];
  c[2] = a[0] * b[1] - a[1] * b[0];
}
// Keep a vector in the plane normal to n: drop its n component, keep its length, then rotate it
// about n by the angle phi.
inline void carry(double* u, const double* n, double phi) {
  const double mag = std::sqrt(dot(u, u));
  if (mag == 0.0) return;
  const double un = dot(u, n);
  double p[3] = {u[0] - un * n[0], u[1] - un * n[1], u[2] - un * n[2]};
  const double pm = std::sqrt(dot(p, p));
  if (pm == 0.0) {
    u[0] = u[1] = u[2] = 0.0;
    return;
  }
  const double s = mag / pm;
  p[0] *= s;
  p[1] *= s;
  p[2] *= s;
  double q[3];
  cross(n, p, q);
  const double c = std::cos(phi), sn = std::sin(phi);
  u[0] = c * p[0] + sn * q[0];
  u[1] = c * p[1] + sn * q[1];
  u[2] = c * p[2] + sn * q[2];
}
}  // namespace detail

struct Section {
  double radius, area, inertia, polar;
};

inline Section bond_section(double ra, double rb, double lambda) {
  const double rmin = ra < rb ? ra : rb;
  const double R = lambda * rmin;
  const double R2 = R * R;
  return Section{R, kPi * R2, kPi * R2 * R2 / 4.0, kPi * R2 * R2 / 2.0};
}

// Advance (when `increment`) and evaluate one bond. With increment = false the stored state is
// only evaluated: that is how a set-up call that repeats the last step gets the same forces.
inline void bond_update(BondState& s, const Body& a, const Body& b, const BondParams& p, double dt,
                        bool increment, BondResult& out) {
  using detail::cross;
  using detail::dot;
  const Section sec = bond_section(a.r, b.r, p.lambda);
  double d[3] = {b.x[0] - a.x[0], b.x[1] - a.x[1], b.x[2] - a.x[2]};
  const double L = std::sqrt(dot(d, d));
  out.length = L;
  const double n[3] = {d[0] / L, d[1] / L, d[2] / L};
  const double la = L * a.r / (a.r + b.r);  // distance from a's centre to the contact point
  const double arm_a[3] = {la * n[0], la * n[1], la * n[2]};
  const double arm_b[3] = {arm_a[0] - d[0], arm_a[1] - d[1], arm_a[2] - d[2]};
  for (int k = 0; k < 3; ++k) out.contact[k] = a.x[k] + arm_a[k];

  // Relative velocity of b's material point at the contact with respect to a's, and relative spin.
  double wa_x_arm[3], wb_x_arm[3];
  cross(a.w, arm_a, wa_x_arm);
  cross(b.w, arm_b, wb_x_arm);
  double V[3], W[3];
  for (int k = 0; k < 3; ++k) {
    V[k] = (b.v[k] + wb_x_arm[k]) - (a.v[k] + wa_x_arm[k]);
    W[k] = b.w[k] - a.w[k];
  }
  const double vn = dot(V, n);
  const double wn = dot(W, n);
  const double Vs[3] = {V[0] - vn * n[0], V[1] - vn * n[1], V[2] - vn * n[2]};
  const double Ws[3] = {W[0] - wn * n[0], W[1] - wn * n[1], W[2] - wn * n[2]};

  if (increment) {
    const double spin = 0.5 * (dot(a.w, n) + dot(b.w, n)) * dt;
    detail::carry(s.fs, n, spin);
    detail::carry(s.mb, n, spin);
    const double ktA = p.kt * sec.area * dt, knA = p.kn * sec.area * dt;
    s.fn += knA * vn;
    s.mt += p.kt * sec.polar * wn * dt;
    for (int k = 0; k < 3; ++k) {
      s.fs[k] += ktA * Vs[k];
      s.mb[k] += p.kn * sec.inertia * Ws[k] * dt;
    }
  }

  const double fs_mag = std::sqrt(dot(s.fs, s.fs));
  const double mb_mag = std::sqrt(dot(s.mb, s.mb));
  const double fn_term = p.tension_only ? s.fn : std::fabs(s.fn);
  out.sigma = fn_term / sec.area + mb_mag * sec.radius / sec.inertia;
  out.tau = fs_mag / sec.area + std::fabs(s.mt) * sec.radius / sec.polar;
  const double rs = p.sigma_max > 0 ? out.sigma / p.sigma_max : 0.0;
  const double rt = p.tau_max > 0 ? out.tau / p.tau_max : 0.0;
  out.ratio = rs > rt ? rs : rt;
  out.energy = s.fn * s.fn / (2.0 * p.kn * sec.area) + fs_mag * fs_mag / (2.0 * p.kt * sec.area) +
               s.mt * s.mt / (2.0 * p.kt * sec.polar) + mb_mag * mb_mag / (2.0 * p.kn * sec.inertia);

  if (increment) {
    const bool bs = out.sigma >= p.sigma_max, bt = out.tau >= p.tau_max;
    if (bs || bt) {
      out.broke = bs && bt ? kBrokeBoth : (bs ? kBrokeSigma : kBrokeTau);
      for (int k = 0; k < 3; ++k) out.force_a[k] = out.torque_a[k] = out.torque_b[k] = 0.0;
      return;
    }
  }

  double F[3], M[3];
  for (int k = 0; k < 3; ++k) {
    F[k] = s.fn * n[k] + s.fs[k];
    M[k] = s.mt * n[k] + s.mb[k];
  }
  if (p.damping > 0.0) {
    // Viscous damping of the relative motion at the bond, a fraction of critical for each of the
    // four modes; not stored in the state and not part of sigma/tau.
    const double meff = a.m * b.m / (a.m + b.m);
    const double ia = 0.4 * a.m * a.r * a.r, ib = 0.4 * b.m * b.r * b.r;
    const double ieff = ia * ib / (ia + ib);
    const double cn = 2.0 * p.damping * std::sqrt(meff * p.kn * sec.area);
    const double cs = 2.0 * p.damping * std::sqrt(meff * p.kt * sec.area);
    const double ct = 2.0 * p.damping * std::sqrt(ieff * p.kt * sec.polar);
    const double cb = 2.0 * p.damping * std::sqrt(ieff * p.kn * sec.inertia);
    for (int k = 0; k < 3; ++k) {
      F[k] += cn * vn * n[k] + cs * Vs[k];
      M[k] += ct * wn * n[k] + cb * Ws[k];
    }
  }
  double ta[3], tb[3];
  const double Fb[3] = {-F[0], -F[1], -F[2]};
  cross(arm_a, F, ta);
  cross(arm_b, Fb, tb);
  for (int k = 0; k < 3; ++k) {
    out.force_a[k] = F[k];
    out.torque_a[k] = ta[k] + M[k];
    out.torque_b[k] = tb[k] - M[k];
  }
}

}  // namespace rubble
