// Hertz-Mindlin contact of two spheres as LIGGGHTS 3.8 computes it for
// `pair_style gran model hertz/stiffness tangential history` (surface model default, tangential
// damping on, no force limit, no cohesion, no rolling friction), free of LIGGGHTS types.
//
// rubble computes this itself for every pair that is or was bonded (see docs/native.md, "Contacts
// of bonded neighbours"): those pairs are removed from LIGGGHTS' pair list, and the contact is
// evaluated next to the bond, on data the bond kernel has just brought into cache. The arithmetic
// follows surface_model_default.h, normal_model_hertz_stiffness.h and tangential_model_history.h
// step by step, with sphere a (the lower tag) in the role of LIGGGHTS' i:
//
//   delta = x_a - x_b, r = |delta|, en = delta / r, deltan = r_a + r_b - r        (touching: deltan > 0)
//   vr = v_a - v_b, vn = vr . en, vt = vr - vn en
//   c_a = r_a - deltan/2, c_b = r_b - deltan/2, wr = (c_a w_a + c_b w_b) / r
//   vtr = vt - delta x wr
//   h = sqrt(r_eff deltan), r_eff = r_a r_b / (r_a + r_b), m_eff = m_a m_b / (m_a + m_b)
//   Fn = -(h m_eff gamma_n) vn + (h k_n) deltan
//   shear += vtr dt, then its en component removed            (history update, not in set-up calls)
//   Ft = -(h k_t) shear; if |Ft| > mu |Fn|: Ft and shear scaled by mu |Fn| / |Ft| (LIGGGHTS
//   sets shear = -Ft / (h k_t): the same to round-off);
//   else Ft -= (h m_eff gamma_t) vtr
//   force on a: Fn en + Ft (b: the opposite); torque on a: -c_a en x Ft, on b: -c_b en x Ft
//
// A pair that does not touch gets no load and keeps its shear history, as in LIGGGHTS (whose
// hertz/stiffness model registers no contact distance factor above 1, so it never clears the
// history of a pair that separates); the caller drops the history where LIGGGHTS would drop the
// pair from its neighbour list (farther than r_a + r_b + skin at a re-neighbouring).
#pragma once

#include <cmath>

namespace rubble {

// LIGGGHTS' per-type-pair constants (fix property/global kn, kt, gamman, gammat, coefficientFriction).
struct ContactConst {
  double k_n = 0.0;      // Pa: normal stiffness is k_n sqrt(r_eff deltan), N/m
  double k_t = 0.0;      // Pa
  double gamma_n = 0.0;  // 1/(s m^0.5): normal damping is gamma_n m_eff sqrt(r_eff deltan), N s/m
  double gamma_t = 0.0;
  double mu = 0.0;       // Coulomb friction coefficient
};

// Loads of one pair, the layout of the bond loads: force on a (b gets the opposite), torque on a,
// torque on b. Returns false (loads zero, shear untouched) when the spheres do not touch.
// shear: the pair's tangential displacement history, m, as seen from a; advanced when update.
inline bool contact_step(const double* xa, const double* xb, const double* va, const double* vb,
                         const double* wa, const double* wb, double ra, double rb, double ma, double mb,
                         const ContactConst& c, double dt, bool update, double* shear, double* load) {
  const double dx = xa[0] - xb[0], dy = xa[1] - xb[1], dz = xa[2] - xb[2];
  const double rsq = dx * dx + dy * dy + dz * dz;
  const double radsum = ra + rb;
  if (!(rsq < radsum * radsum)) {
    for (int k = 0; k < 9; ++k) load[k] = 0.0;
    return false;
  }
  const double r = std::sqrt(rsq);
  const double rinv = 1.0 / r;
  const double enx = dx * rinv, eny = dy * rinv, enz = dz * rinv;
  const double meff = ma * mb / (ma + mb);

  const double vr1 = va[0] - vb[0], vr2 = va[1] - vb[1], vr3 = va[2] - vb[2];
  const double vn = vr1 * enx + vr2 * eny + vr3 * enz;
  const double vt1 = vr1 - vn * enx, vt2 = vr2 - vn * eny, vt3 = vr3 - vn * enz;
  const double deltan = radsum - r;
  const double cri = ra - 0.5 * deltan, crj = rb - 0.5 * deltan;
  const double wr1 = (cri * wa[0] + crj * wb[0]) * rinv;
  const double wr2 = (cri * wa[1] + crj * wb[1]) * rinv;
  const double wr3 = (cri * wa[2] + crj * wb[2]) * rinv;
  const double vtr1 = vt1 - (dz * wr2 - dy * wr3);
  const double vtr2 = vt2 - (dx * wr3 - dz * wr1);
  const double vtr3 = vt3 - (dy * wr1 - dx * wr2);

  const double reff = ra * rb / (ra + rb);
  const double polyhertz = std::sqrt(reff * deltan);
  const double kn = polyhertz * c.k_n;
  const double kt = polyhertz * c.k_t;
  const double gamman = polyhertz * meff * c.gamma_n;
  const double gammat = polyhertz * meff * c.gamma_t;
  const double Fn = -gamman * vn + kn * deltan;

  if (update) {
    shear[0] += vtr1 * dt;
    shear[1] += vtr2 * dt;
    shear[2] += vtr3 * dt;
    const double rsht = shear[0] * enx + shear[1] * eny + shear[2] * enz;
    shear[0] -= rsht * enx;
    shear[1] -= rsht * eny;
    shear[2] -= rsht * enz;
  }
  const double shrmag = std::sqrt(shear[0] * shear[0] + shear[1] * shear[1] + shear[2] * shear[2]);
  double Ft1 = -(kt * shear[0]), Ft2 = -(kt * shear[1]), Ft3 = -(kt * shear[2]);
  const double Ft_shear = kt * shrmag;
  const double Ft_friction = c.mu * std::fabs(Fn);
  if (Ft_shear > Ft_friction) {
    if (shrmag != 0.0) {
      const double ratio = Ft_friction / Ft_shear;
      Ft1 *= ratio;
      Ft2 *= ratio;
      Ft3 *= ratio;
      if (update) {  // = -Ft / kt (LIGGGHTS' expression) to round-off, without its divisions
        shear[0] *= ratio;
        shear[1] *= ratio;
        shear[2] *= ratio;
      }
    } else {
      Ft1 = Ft2 = Ft3 = 0.0;
    }
  } else {
    Ft1 -= gammat * vtr1;
    Ft2 -= gammat * vtr2;
    Ft3 -= gammat * vtr3;
  }
  const double tor1 = eny * Ft3 - enz * Ft2;
  const double tor2 = enz * Ft1 - enx * Ft3;
  const double tor3 = enx * Ft2 - eny * Ft1;
  // LIGGGHTS adds the normal force first, then the tangential one.
  load[0] = Fn * enx + Ft1;
  load[1] = Fn * eny + Ft2;
  load[2] = Fn * enz + Ft3;
  load[3] = -cri * tor1;
  load[4] = -cri * tor2;
  load[5] = -cri * tor3;
  load[6] = -crj * tor1;
  load[7] = -crj * tor2;
  load[8] = -crj * tor3;
  return true;
}

}  // namespace rubble
