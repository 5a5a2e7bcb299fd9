// The contact arithmetic of contact_step() (contact_kernel.h) over one block of pairs whose atom
// data are already in contiguous per-block arrays, the bond batch's layout: d = x_b - x_a,
// dv = v_b - v_a, w_a, w_b (rows 0-2, 3-5, 6-8, 9-11 of g). Shared by the contact batch
// (contact_batch.cpp, which gathers them itself) and the bond batch's double path (bond_batch.cpp,
// which has them for its bonds anyway, so a bonded pair's contact costs no gathers of its own).
// Plain IEEE operations in contact_step()'s order, no fused multiply-adds (built with
// -ffp-contract=off): every lane and every build gives contact_step()'s bits (delta = -d exactly).
#pragma once

#include "contact_batch.h"
#include "contact_kernel.h"

namespace rubble {

// Pairs p0 .. p0 + m - 1; their data in lanes 0 .. m - 1 of g (and *gr unless kUniform).
// kAdd: the loads are added to B[k * BS + p] (the bond batch's loads of the same pairs), and
// written to O only in lanes j where live[j] == 0 or flag[j] != 0 (the bond broke, or is re-run
// and gets its loads again: the driver adds O then). Memory traffic, not arithmetic, limits this.
template <bool kUniform, bool kAdd>
__attribute__((always_inline)) inline void contact_block(const double (&g)[12][kContactBlock],
                                                         const ContactLanes* gr, const ContactUniform& u,
                                                         int p0, int m, double* __restrict H,
                                                         double* __restrict O, long S, double dt, bool update,
                                                         double* __restrict B = nullptr, long BS = 0,
                                                         const long* live = nullptr,
                                                         const long* flag = nullptr) {
  double* __restrict H0 = H;
  double* __restrict H1 = H + S;
  double* __restrict H2 = H + 2 * S;
  const double reff_u = u.ra * u.rb / (u.ra + u.rb);
  const double meff_u = u.ma * u.mb / (u.ma + u.mb);
#pragma omp simd
  for (int j = 0; j < m; ++j) {
    const int p = p0 + j;
    const double ra = kUniform ? u.ra : (*gr)[0][j], rb = kUniform ? u.rb : (*gr)[1][j];
    const double ma = kUniform ? u.ma : (*gr)[2][j], mb = kUniform ? u.mb : (*gr)[3][j];
    const double k_n = kUniform ? u.c.k_n : (*gr)[4][j], k_t = kUniform ? u.c.k_t : (*gr)[5][j];
    const double g_n = kUniform ? u.c.gamma_n : (*gr)[6][j], g_t = kUniform ? u.c.gamma_t : (*gr)[7][j];
    const double mu = kUniform ? u.c.mu : (*gr)[8][j];
    const double dx = -g[0][j], dy = -g[1][j], dz = -g[2][j];
    const double rsq = dx * dx + dy * dy + dz * dz;
    const double radsum = ra + rb;
    const bool touch = rsq < radsum * radsum;
    // A pair that does not touch is evaluated at contact (deltan = 0, finite everywhere), masked.
    const double r = __builtin_sqrt(touch ? rsq : radsum * radsum);
    const double rinv = 1.0 / r;
    const double enx = dx * rinv, eny = dy * rinv, enz = dz * rinv;
    const double meff = kUniform ? meff_u : ma * mb / (ma + mb);

    const double vr1 = -g[3][j], vr2 = -g[4][j], vr3 = -g[5][j];
    const double vn = vr1 * enx + vr2 * eny + vr3 * enz;
    const double vt1 = vr1 - vn * enx, vt2 = vr2 - vn * eny, vt3 = vr3 - vn * enz;
    const double deltan = radsum - r;
    const double cri = ra - 0.5 * deltan, crj = rb - 0.5 * deltan;
    const double wr1 = (cri * g[6][j] + crj * g[9][j]) * rinv;
    const double wr2 = (cri * g[7][j] + crj * g[10][j]) * rinv;
    const double wr3 = (cri * g[8][j] + crj * g[11][j]) * rinv;
    const double vtr1 = vt1 - (dz * wr2 - dy * wr3);
    const double vtr2 = vt2 - (dx * wr3 - dz * wr1);
    const double vtr3 = vt3 - (dy * wr1 - dx * wr2);

    const double reff = kUniform ? reff_u : ra * rb / (ra + rb);
    const double polyhertz = __builtin_sqrt(reff * (deltan > 0.0 ? deltan : 0.0));
    const double kn = polyhertz * k_n;
    const double kt = polyhertz * k_t;
    const double gamman = polyhertz * meff * g_n;
    const double gammat = polyhertz * meff * g_t;
    const double Fn = -gamman * vn + kn * deltan;

    const double h0 = H0[p], h1 = H1[p], h2 = H2[p];
    const double u0 = h0 + vtr1 * dt, u1 = h1 + vtr2 * dt, u2 = h2 + vtr3 * dt;
    const double rsht = u0 * enx + u1 * eny + u2 * enz;
    const bool adv = touch && update;
    const double s0 = adv ? u0 - rsht * enx : h0;
    const double s1 = adv ? u1 - rsht * eny : h1;
    const double s2 = adv ? u2 - rsht * enz : h2;
    const double shrmag = __builtin_sqrt(s0 * s0 + s1 * s1 + s2 * s2);
    const double e1 = -(kt * s0), e2 = -(kt * s1), e3 = -(kt * s2);
    const double Ft_shear = kt * shrmag;
    const double Ft_friction = mu * __builtin_fabs(Fn);
    // Sliding implies Ft_shear > 0, so shrmag != 0 and kt != 0 there.
    const bool slide = Ft_shear > Ft_friction;
    const double ratio = Ft_friction / (slide ? Ft_shear : 1.0);
    const double Ft1 = slide ? e1 * ratio : e1 - gammat * vtr1;
    const double Ft2 = slide ? e2 * ratio : e2 - gammat * vtr2;
    const double Ft3 = slide ? e3 * ratio : e3 - gammat * vtr3;
    // The history of a sliding pair goes back to the friction limit: shear * ratio (LIGGGHTS
    // writes -Ft / kt, the same to round-off, with three divisions).
    const bool rescale = slide && adv;
    H0[p] = rescale ? s0 * ratio : s0;
    H1[p] = rescale ? s1 * ratio : s1;
    H2[p] = rescale ? s2 * ratio : s2;

    const double tor1 = eny * Ft3 - enz * Ft2;
    const double tor2 = enz * Ft1 - enx * Ft3;
    const double tor3 = enx * Ft2 - eny * Ft1;
    const double L[9] = {
        touch ? Fn * enx + Ft1 : 0.0, touch ? Fn * eny + Ft2 : 0.0, touch ? Fn * enz + Ft3 : 0.0,
        touch ? -cri * tor1 : 0.0,     touch ? -cri * tor2 : 0.0,     touch ? -cri * tor3 : 0.0,
        touch ? -crj * tor1 : 0.0,     touch ? -crj * tor2 : 0.0,     touch ? -crj * tor3 : 0.0};
    if (kAdd) {
      const bool keep = live[j] == 0 || flag[j] != 0;
      for (int k = 0; k < 9; ++k) {
        B[k * BS + p] += L[k];
        if (keep) O[k * S + p] = L[k];
      }
    } else {
      for (int k = 0; k < 9; ++k) O[k * S + p] = L[k];
    }
  }
}

}  // namespace rubble
