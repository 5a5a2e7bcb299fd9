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
// evaluated on the state `lookahead` of this step's stiffness increment ahead (BondParams). With 0
// (the reference's test) a bond is removed in the first state past its strength, on average half a
// step's increment past it (at half the critical step on T61's sheet 4 % of the strength on average,
// 17 % at most); its last load, applied as Verlet applies loads over the half steps either side of
// the step before, ends its impulse on average where its stress reached the strength. With 0.5 it
// is removed in the state nearest to its strength, and its impulse ends on average half a step
// early. Both errors are O(dt); docs/timestep.md has what each changes in a rubbling run.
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
  double lookahead = 0.0;   // break test on state + lookahead x this step's increment (0: step, 0.5: midstep)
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
// cos and sin of the small per-step spin angle: a few series terms are exact in double precision
// for |phi| < 1e-2 (error below phi^8/40320) and far cheaper than the library calls.
inline void cos_sin(double phi, double& c, double& s) {
  if (std::fabs(phi) < 1e-2) {
    const double p2 = phi * phi;
    c = 1.0 - p2 * (0.5 - p2 * (1.0 / 24.0 - p2 / 720.0));
    s = phi * (1.0 - p2 * (1.0 / 6.0 - p2 * (1.0 / 120.0 - p2 / 5040.0)));
  } else {
    c = std::cos(phi);
    s = std::sin(phi);
  }
}
// Keep a vector in the plane normal to n: drop its n component, keep its length, then rotate it
// about n by the angle whose cosine and sine are c and s.
inline void carry(double* u, const double* n, double c, double s) {
  const double mag2 = dot(u, u);
  if (mag2 == 0.0) return;
  const double un = dot(u, n);
  double p[3] = {u[0] - un * n[0], u[1] - un * n[1], u[2] - un * n[2]};
  if (un != 0.0) {
    // Restore the length: k = 1/sqrt(1 - t), t = un^2/|u|^2. The axis turns by about omega dt per
    // step, so t is ~1e-10 and three series terms are exact in double precision.
    const double t = un * un / mag2;
    double k;
    if (t < 1e-4) {
      k = 1.0 + t * (0.5 + t * (0.375 + t * 0.3125));
    } else if (t < 1.0) {
      k = 1.0 / std::sqrt(1.0 - t);
    } else {
      u[0] = u[1] = u[2] = 0.0;
      return;
    }
    p[0] *= k;
    p[1] *= k;
    p[2] *= k;
  }
  double q[3];
  cross(n, p, q);
  u[0] = c * p[0] + s * q[0];
  u[1] = c * p[1] + s * q[1];
  u[2] = c * p[2] + s * q[2];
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

// Elastic energy stored in a bond, J.
inline double bond_energy(const BondState& s, const Section& sec, const BondParams& p) {
  const double fs2 = detail::dot(s.fs, s.fs), mb2 = detail::dot(s.mb, s.mb);
  return s.fn * s.fn / (2.0 * p.kn * sec.area) + fs2 / (2.0 * p.kt * sec.area) +
         s.mt * s.mt / (2.0 * p.kt * sec.polar) + mb2 / (2.0 * p.kn * sec.inertia);
}

// Constants of a bond between spheres of radii ra, rb and masses ma, mb: everything that does not
// change from step to step, so the per-step kernel is multiplications and a few square roots.
struct BondConst {
  double la_frac;                    // r_a / (r_a + r_b): where the contact point lies on the axis
  double radius, area, inertia, polar;
  double knA, ktA, knI, ktJ;         // stiffness x section: N/m, N/m, N m/rad, N m/rad
  double inv_area, r_over_i, r_over_j;
  double cn, cs, ct, cb;             // damping coefficients (0 when damping is off)
};

inline BondConst bond_constants(double ra, double rb, double ma, double mb, const BondParams& p) {
  const Section sec = bond_section(ra, rb, p.lambda);
  BondConst c{};
  c.la_frac = ra / (ra + rb);
  c.radius = sec.radius;
  c.area = sec.area;
  c.inertia = sec.inertia;
  c.polar = sec.polar;
  c.knA = p.kn * sec.area;
  c.ktA = p.kt * sec.area;
  c.knI = p.kn * sec.inertia;
  c.ktJ = p.kt * sec.polar;
  c.inv_area = 1.0 / sec.area;
  c.r_over_i = sec.radius / sec.inertia;
  c.r_over_j = sec.radius / sec.polar;
  if (p.damping > 0.0) {
    const double meff = ma * mb / (ma + mb);
    const double ia = 0.4 * ma * ra * ra, ib = 0.4 * mb * rb * rb;
    const double ieff = ia * ib / (ia + ib);
    c.cn = 2.0 * p.damping * std::sqrt(meff * c.knA);
    c.cs = 2.0 * p.damping * std::sqrt(meff * c.ktA);
    c.ct = 2.0 * p.damping * std::sqrt(ieff * c.ktJ);
    c.cb = 2.0 * p.damping * std::sqrt(ieff * c.knI);
  }
  return c;
}

// Loads and stresses of one bond for one step.
struct BondLoads {
  double force_a[3];   // force on a, N (b gets the opposite)
  double torque_a[3];  // torque on a, N m
  double torque_b[3];  // torque on b, N m
  double sigma, tau;   // Pa (-1 when not computed)
  double ratio;        // max(sigma/sigma_max, tau/tau_max) (-1 when not computed)
  double length;       // centre distance, m
  double n[3];         // unit axis from a to b
};

// The kernel, in place: st = {Fn, Fs[3], Mt, Mb[3]} as acting on a. Advances the state when
// `increment`, evaluates it, and returns the break code (kIntact, or how it broke: then the loads
// are not filled and the caller clears the state). sigma, tau and ratio are filled when
// `want_stress` or when the bond is near breaking, else set to -1.
inline int bond_step(double* st, const double* xa, const double* xb, const double* va, const double* vb,
                     const double* wa, const double* wb, const BondConst& c, const BondParams& p, double dt,
                     bool increment, bool want_stress, BondLoads& o) {
  using detail::cross;
  using detail::dot;
  const double d[3] = {xb[0] - xa[0], xb[1] - xa[1], xb[2] - xa[2]};
  const double L = std::sqrt(dot(d, d));
  o.length = L;
  const double invL = 1.0 / L;
  double* n = o.n;
  n[0] = d[0] * invL;
  n[1] = d[1] * invL;
  n[2] = d[2] * invL;
  const double la = L * c.la_frac;
  const double arm_a[3] = {la * n[0], la * n[1], la * n[2]};
  const double arm_b[3] = {arm_a[0] - d[0], arm_a[1] - d[1], arm_a[2] - d[2]};

  // Relative velocity of b's material point at the contact with respect to a's, and relative spin.
  double wa_x_arm[3], wb_x_arm[3];
  cross(wa, arm_a, wa_x_arm);
  cross(wb, arm_b, wb_x_arm);
  double V[3], W[3];
  for (int k = 0; k < 3; ++k) {
    V[k] = (vb[k] + wb_x_arm[k]) - (va[k] + wa_x_arm[k]);
    W[k] = wb[k] - wa[k];
  }
  const double vn = dot(V, n);
  const double wn = dot(W, n);
  const double Vs[3] = {V[0] - vn * n[0], V[1] - vn * n[1], V[2] - vn * n[2]};
  const double Ws[3] = {W[0] - wn * n[0], W[1] - wn * n[1], W[2] - wn * n[2]};
  double* fs = st + 1;
  double* mb = st + 5;

  if (increment) {
    double cs, sn;
    detail::cos_sin(0.5 * (dot(wa, n) + dot(wb, n)) * dt, cs, sn);
    detail::carry(fs, n, cs, sn);
    detail::carry(mb, n, cs, sn);
    const double ktA = c.ktA * dt, knI = c.knI * dt;
    st[0] += c.knA * dt * vn;
    st[4] += c.ktJ * dt * wn;
    for (int k = 0; k < 3; ++k) {
      fs[k] += ktA * Vs[k];
      mb[k] += knI * Ws[k];
    }
  }

  // The break test (reference eqs. 2, 3) on the state `lookahead` of this step's stiffness increment
  // ahead (the state itself with 0). The exact stresses need two square roots; on most steps a bound
  // from the 1-norms (never below the 2-norms) already shows the bond is far from breaking.
  if (increment) {
    const double h = p.lookahead * dt;
    const double tfn = st[0] + h * c.knA * vn, tmt = st[4] + h * c.ktJ * wn;
    const double tfs[3] = {fs[0] + h * c.ktA * Vs[0], fs[1] + h * c.ktA * Vs[1], fs[2] + h * c.ktA * Vs[2]};
    const double tmb[3] = {mb[0] + h * c.knI * Ws[0], mb[1] + h * c.knI * Ws[1], mb[2] + h * c.knI * Ws[2]};
    const double tn_term = (p.tension_only ? tfn : std::fabs(tfn)) * c.inv_area;
    const double tt_term = std::fabs(tmt) * c.r_over_j;
    const double fs1 = std::fabs(tfs[0]) + std::fabs(tfs[1]) + std::fabs(tfs[2]);
    const double mb1 = std::fabs(tmb[0]) + std::fabs(tmb[1]) + std::fabs(tmb[2]);
    if (tn_term + mb1 * c.r_over_i >= p.sigma_max || fs1 * c.inv_area + tt_term >= p.tau_max) {
      const double ts = tn_term + std::sqrt(dot(tmb, tmb)) * c.r_over_i;
      const double tt = std::sqrt(dot(tfs, tfs)) * c.inv_area + tt_term;
      const bool bs = ts >= p.sigma_max, bt = tt >= p.tau_max;
      if (bs || bt) {  // reported: the stresses of the state the bond is removed in
        o.sigma = (p.tension_only ? st[0] : std::fabs(st[0])) * c.inv_area +
                  std::sqrt(dot(mb, mb)) * c.r_over_i;
        o.tau = std::sqrt(dot(fs, fs)) * c.inv_area + std::fabs(st[4]) * c.r_over_j;
        o.ratio = o.sigma / p.sigma_max > o.tau / p.tau_max ? o.sigma / p.sigma_max : o.tau / p.tau_max;
        return bs && bt ? kBrokeBoth : (bs ? kBrokeSigma : kBrokeTau);
      }
    }
  }

  // The stresses of the state, when asked for (outputs) or when the bond is near breaking.
  const double fn_term = p.tension_only ? st[0] : std::fabs(st[0]);
  const double mt_term = std::fabs(st[4]) * c.r_over_j;
  bool exact = want_stress;
  if (!exact) {
    const double fs1 = std::fabs(fs[0]) + std::fabs(fs[1]) + std::fabs(fs[2]);
    const double mb1 = std::fabs(mb[0]) + std::fabs(mb[1]) + std::fabs(mb[2]);
    exact = fn_term * c.inv_area + mb1 * c.r_over_i >= p.sigma_max ||
            fs1 * c.inv_area + mt_term >= p.tau_max;
  }
  if (exact) {
    o.sigma = fn_term * c.inv_area + std::sqrt(dot(mb, mb)) * c.r_over_i;
    o.tau = std::sqrt(dot(fs, fs)) * c.inv_area + mt_term;
    const double rs = o.sigma / p.sigma_max;
    const double rt = o.tau / p.tau_max;
    o.ratio = rs > rt ? rs : rt;
  } else {
    o.sigma = o.tau = o.ratio = -1.0;  // not computed this step
  }

  double F[3], M[3];
  for (int k = 0; k < 3; ++k) {
    F[k] = st[0] * n[k] + fs[k];
    M[k] = st[4] * n[k] + mb[k];
  }
  if (p.damping > 0.0) {
    // Viscous damping of the relative motion at the bond, a fraction of critical for each of the
    // four modes; not stored in the state and not part of sigma/tau.
    for (int k = 0; k < 3; ++k) {
      F[k] += c.cn * vn * n[k] + c.cs * Vs[k];
      M[k] += c.ct * wn * n[k] + c.cb * Ws[k];
    }
  }
  double ta[3], tb[3];
  cross(arm_a, F, ta);
  cross(F, arm_b, tb);  // arm_b x (-F)
  for (int k = 0; k < 3; ++k) {
    o.force_a[k] = F[k];
    o.torque_a[k] = ta[k] + M[k];
    o.torque_b[k] = tb[k] - M[k];
  }
  return kIntact;
}

// The same kernel on a BondState and two Bodies (used by the unit test and for clarity).
inline void bond_update(BondState& s, const Body& a, const Body& b, const BondParams& p, double dt,
                        bool increment, BondResult& out) {
  double st[8] = {s.fn, s.fs[0], s.fs[1], s.fs[2], s.mt, s.mb[0], s.mb[1], s.mb[2]};
  const BondConst c = bond_constants(a.r, b.r, a.m, b.m, p);
  BondLoads o;
  out.broke = bond_step(st, a.x, b.x, a.v, b.v, a.w, b.w, c, p, dt, increment, true, o);
  s.fn = st[0];
  s.fs[0] = st[1]; s.fs[1] = st[2]; s.fs[2] = st[3];
  s.mt = st[4];
  s.mb[0] = st[5]; s.mb[1] = st[6]; s.mb[2] = st[7];
  out.sigma = o.sigma;
  out.tau = o.tau;
  out.ratio = o.ratio;
  out.length = o.length;
  const double la = o.length * c.la_frac;
  for (int k = 0; k < 3; ++k) out.contact[k] = a.x[k] + la * o.n[k];
  for (int k = 0; k < 3; ++k) {
    out.force_a[k] = out.broke ? 0.0 : o.force_a[k];
    out.torque_a[k] = out.broke ? 0.0 : o.torque_a[k];
    out.torque_b[k] = out.broke ? 0.0 : o.torque_b[k];
  }
}

}  // namespace rubble
