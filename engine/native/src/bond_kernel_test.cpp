// Unit checks of the parallel-bond kernel alone (no LIGGGHTS): run by ctest and by the test suite.
#include <cmath>
#include <cstdio>

#include <cstring>
#include <vector>

#include "bond_batch.h"
#include "bond_kernel.h"
#include "contact_batch.h"
#include "contact_kernel.h"

using namespace rubble;

static int failures = 0;

static void check(bool ok, const char* what, double got, double want) {
  if (!ok) {
    std::printf("FAIL %s: got %.12g want %.12g\n", what, got, want);
    ++failures;
  } else {
    std::printf("ok   %s\n", what);
  }
}

static bool close(double a, double b, double rel) { return std::fabs(a - b) <= rel * std::fabs(b) + 1e-300; }

// The batch's loads in either precision (BatchIn::out or out_f).
struct Loads {
  std::vector<double> d;
  std::vector<float> f;
  bool mixed;
  Loads(size_t n, bool mixed_) : d(mixed_ ? 0 : n), f(mixed_ ? n : 0), mixed(mixed_) {}
  void attach(BatchIn& in) {
    in.out = mixed ? nullptr : d.data();
    in.out_f = mixed ? f.data() : nullptr;
  }
  double at(size_t k) const { return mixed ? f[k] : d[k]; }
  bool same(size_t k, const Loads& o, size_t ko) const {  // bit for bit
    return mixed ? std::memcmp(&f[k], &o.f[ko], sizeof(float)) == 0
                 : std::memcmp(&d[k], &o.d[ko], sizeof(double)) == 0;
  }
};

int main() {
  BondParams p;
  p.kn = 1e9;
  p.kt = 1e9;
  p.sigma_max = 1e30;
  p.tau_max = 1e30;
  const double r = 0.5, m = 471.0, dt = 1e-5;
  const Section sec = bond_section(r, r, 1.0);
  check(close(sec.area, kPi * 0.25, 1e-15), "area = pi R^2", sec.area, kPi * 0.25);
  check(close(sec.inertia, kPi * 0.0625 / 4, 1e-15), "I = pi R^4/4", sec.inertia, kPi * 0.0625 / 4);
  check(close(sec.polar, 2 * sec.inertia, 1e-15), "J = 2 I", sec.polar, 2 * sec.inertia);

  // Axial: b moves away at 1 mm/s for 100 steps -> Fn = kn A * 1e-3 m/s * 1e-3 s, force on a toward b.
  {
    BondState s;
    double xa[3] = {0, 0, 0}, xb[3] = {1, 0, 0}, va[3] = {0, 0, 0}, vb[3] = {1e-3, 0, 0}, w0[3] = {0, 0, 0};
    BondResult out;
    for (int k = 0; k < 100; ++k) {
      Body a{xa, va, w0, r, m}, b{xb, vb, w0, r, m};
      bond_update(s, a, b, p, dt, true, out);
      xb[0] += vb[0] * dt;
    }
    const double want = p.kn * sec.area * 1e-3 * 100 * dt;
    check(close(s.fn, want, 1e-12), "axial force from extension", s.fn, want);
    check(close(out.force_a[0], want, 1e-12), "force on a points to b", out.force_a[0], want);
    check(std::fabs(out.torque_a[1]) < 1e-20, "no torque in pure tension", out.torque_a[1], 0.0);
    const double e_want = want * want / (2 * p.kn * sec.area);
    const double e_got = bond_energy(s, sec, p);
    check(close(e_got, e_want, 1e-12), "axial energy F^2/(2k)", e_got, e_want);
  }
  // Re-evaluation without increment must not change the state.
  {
    BondState s;
    s.fn = 3.0;
    double xa[3] = {0, 0, 0}, xb[3] = {1, 0, 0}, va[3] = {0, 0, 0}, vb[3] = {1, 0, 0}, w0[3] = {0, 0, 0};
    Body a{xa, va, w0, r, m}, b{xb, vb, w0, r, m};
    BondResult out;
    bond_update(s, a, b, p, dt, false, out);
    check(s.fn == 3.0, "evaluate-only keeps the state", s.fn, 3.0);
  }
  // Rigid rotation of the pair about z: no increments at all, the shear vector turns with the axis.
  {
    BondState s;
    s.fs[1] = 10.0;  // shear along +y while the axis is +x
    const double W = 0.1;  // rad/s
    double xa[3] = {0, 0, 0}, xb[3] = {1, 0, 0}, va[3] = {0, 0, 0}, w[3] = {0, 0, W};
    BondResult out;
    const int nsteps = 10000;
    for (int k = 0; k < nsteps; ++k) {
      const double ang = W * k * dt;
      xb[0] = std::cos(ang);
      xb[1] = std::sin(ang);
      double vb[3] = {-W * std::sin(ang + 0.5 * W * dt), W * std::cos(ang + 0.5 * W * dt), 0};
      // positions and velocities at the same instant, so V.n = 0 exactly
      double xbm[3] = {std::cos(ang + 0.5 * W * dt), std::sin(ang + 0.5 * W * dt), 0};
      Body a{xa, va, w, r, m}, b{xbm, vb, w, r, m};
      bond_update(s, a, b, p, dt, true, out);
    }
    const double ang = W * nsteps * dt;
    const double mag = std::sqrt(s.fs[0] * s.fs[0] + s.fs[1] * s.fs[1] + s.fs[2] * s.fs[2]);
    check(close(mag, 10.0, 1e-6), "rigid rotation keeps |Fs|", mag, 10.0);
    check(close(s.fs[0], -10.0 * std::sin(ang), 1e-4), "shear turns with the axis (x)", s.fs[0],
          -10 * std::sin(ang));
    check(std::fabs(s.fn) < 1e-6, "rigid rotation adds no normal force", s.fn, 0.0);
  }
  // Breaking: tension at sigma_max * A.
  {
    BondParams q = p;
    q.sigma_max = 9e4;
    q.tau_max = 9e4;
    BondState s;
    double xa[3] = {0, 0, 0}, xb[3] = {1, 0, 0}, va[3] = {0, 0, 0}, vb[3] = {1e-3, 0, 0}, w0[3] = {0, 0, 0};
    BondResult out;
    int k = 0;
    for (; k < 1000000; ++k) {
      Body a{xa, va, w0, r, m}, b{xb, vb, w0, r, m};
      bond_update(s, a, b, q, dt, true, out);
      if (out.broke) break;
    }
    check(out.broke == kBrokeSigma, "tension breaks on sigma", out.broke, kBrokeSigma);
    check(close(s.fn, q.sigma_max * sec.area, 1e-4), "break force = sigma_max A", s.fn,
          q.sigma_max * sec.area);
    check(out.force_a[0] == 0.0, "a broken bond carries no force", out.force_a[0], 0.0);
  }
  // When a bond breaks under a steady pull with a coarse step (each step adds 1.1 % of sigma_max A):
  // the step test breaks on the first state past the strength (up to a whole increment late), the
  // midstep test on the state nearest to it (within half an increment either way).
  for (const double look : {0.0, 0.5}) {
    BondParams q = p;
    q.sigma_max = 9e4;
    q.tau_max = 9e4;
    q.lookahead = look;
    const double coarse = 1e-3, inc = q.kn * sec.area * 1e-3 * coarse, fmax = q.sigma_max * sec.area;
    for (const double start : {0.0, 0.25, 0.5, 0.75}) {  // where the strength falls within a step
      BondState s;
      s.fn = start * inc;
      double xa[3] = {0, 0, 0}, xb[3] = {1, 0, 0}, va[3] = {0, 0, 0}, vb[3] = {1e-3, 0, 0}, w0[3] = {0, 0, 0};
      BondResult out;
      for (int k = 0; k < 1000000 && !out.broke; ++k) {
        Body a{xa, va, w0, r, m}, b{xb, vb, w0, r, m};
        bond_update(s, a, b, q, coarse, true, out);
      }
      const double lo = look > 0 ? fmax - 0.5 * inc : fmax, hi = look > 0 ? fmax + 0.5 * inc : fmax + inc;
      check(out.broke == kBrokeSigma && s.fn >= lo * (1 - 1e-12) && s.fn < hi * (1 + 1e-12),
            look > 0 ? "midstep test: breaks within half an increment of the strength"
                     : "step test: breaks within one increment past the strength",
            s.fn / fmax, 1.0);
    }
  }
  // The vectorized batch agrees with bond_step() to round-off for every bond it does not flag
  // (same inputs each step, 1e-12 of the size of each force, moment and load in double, 2e-6 in
  // mixed precision, where a torque is the difference of a moment and the force's moment), never
  // leaves a bond unflagged that bond_step() would break, and flags the
  // breaking bonds (left for bond_step(), as the driver does). Its result for a bond does not
  // depend on where the bond sits in the list (lane, block, remainder), bit for bit: that is what
  // keeps MPI runs identical to serial ones. Every build this binary has and this CPU runs, in
  // both precisions.
  std::printf("bond_batch() runs the %s build here\n", bond_batch_isa());
  for (const double look : {0.0, 0.5})
  for (const bool mixed : {false, true})
  for (const char* isa : {"baseline", "avx2", "avx512"}) {
    const BatchFn batch = bond_batch_build(isa);
    const char* prec = mixed ? "mixed" : "double";
    if (!batch) {
      std::printf("batch (%s, %s): not in this binary or not on this CPU, skipped\n", isa, prec);
      continue;
    }
    // Per-step and after-200-steps limits: a few ulp of the arithmetic's precision, with room.
    const double tol_step = mixed ? 2e-6 : 1e-12, tol_drift = mixed ? 1e-5 : 1e-10;
    BondParams q = p;
    q.sigma_max = 9e4;
    q.tau_max = 9e4;
    q.damping = 0.05;
    q.lookahead = look;
    const int na = 300, nb = na - 1;  // two full blocks of the batch (128) and a partial one
    std::vector<double> x(3 * na), v(3 * na), w(3 * na);
    unsigned seed = 12345;
    auto rnd = [&]() {
      seed = seed * 1103515245u + 12345u;
      return ((seed >> 8) & 0xffff) / 65535.0 - 0.5;
    };
    for (int i = 0; i < na; ++i)
      for (int k = 0; k < 3; ++k) {
        x[3 * i + k] = (k == 0 ? i * 1.0 : 0.0) + 1e-3 * rnd();
        v[3 * i + k] = 1e-2 * rnd();
        w[3 * i + k] = (k == 0 ? 0.5 : 0.0) + 1e-2 * rnd();  // spin about the axes: vectors rotate
      }
    v[3 * 7] = 3.0;  // atom 7 flies off: its bonds break
    std::vector<int> ia(nb), ib(nb);
    for (int b = 0; b < nb; ++b) {
      ia[b] = b;
      ib[b] = b + 1;
    }
    const BondConst c = bond_constants(r, r, m, m, q);
    std::vector<double> st(8 * nb, 0.0), pre(8 * nb), hist(8 * nb, 0.0);
    Loads out(9 * nb, mixed);
    std::vector<uint8_t> alive(nb, 1), hist_alive(nb, 1);
    std::vector<int> flagged(nb);
    BatchIn in;
    in.n = nb;
    in.ia = ia.data();
    in.ib = ib.data();
    in.x = x.data();
    in.v = v.data();
    in.w = w.data();
    in.alive = alive.data();
    in.st = st.data();
    out.attach(in);
    in.mixed = mixed;
    in.flagged = flagged.data();
    in.stride = nb;
    batch_constants(c, dt, 1.5 * 2 * r, in.uc);
    in.dt = dt;
    in.sigma_max = q.sigma_max;
    in.tau_max = q.tau_max;
    in.lookahead = q.lookahead;
    long bad = 0, nflagged = 0, broke = 0, order = 0, loads_only = 0, other_load = 0, per_bond = 0;
    double worst = 0.0;
    // |a - b| relative to the size of the group it belongs to (a force, a moment or a load).
    auto rel = [](double a, double b, double scale) { return std::fabs(a - b) / (scale + 1e-300); };
    for (int step = 0; step < 200; ++step) {
      pre = st;
      const int nf = batch(in, true, true);
      // The other way of loading the atoms (gathers or plain loads, AVX-512 build): same bits.
      {
        std::vector<double> st4 = pre;
        Loads out4(9 * nb, mixed);
        std::vector<int> fl4(nb);
        BatchIn in4 = in;
        in4.st = st4.data();
        out4.attach(in4);
        in4.flagged = fl4.data();
        in4.hw_gather = !in.hw_gather;
        other_load += batch(in4, true, true) != nf;
        for (int k = 0; k < 8 * nb; ++k) other_load += std::memcmp(&st4[k], &st[k], 8) != 0;
        for (int k = 0; k < 9 * nb; ++k) other_load += !out4.same(k, out, k);
      }
      // The per-bond constants path (lists whose bonds differ, e.g. mixed radii) with every bond
      // given the uniform constants: the same bits as the uniform path.
      {
        std::vector<double> st5 = pre, cst(static_cast<size_t>(kNumBatchConst) * nb);
        for (int f = 0; f < kNumBatchConst; ++f)
          for (int b = 0; b < nb; ++b) cst[static_cast<size_t>(f) * nb + b] = in.uc[f];
        Loads out5(9 * nb, mixed);
        std::vector<int> fl5(nb);
        BatchIn in5 = in;
        in5.st = st5.data();
        in5.cst = cst.data();
        out5.attach(in5);
        in5.flagged = fl5.data();
        per_bond += batch(in5, false, true) != nf;
        for (int k = 0; k < 8 * nb; ++k) per_bond += std::memcmp(&st5[k], &st[k], 8) != 0;
        for (int k = 0; k < 9 * nb; ++k) per_bond += !out5.same(k, out, k);
      }
      std::vector<uint8_t> isf(nb, 0);
      for (int k = 0; k < nf; ++k) {
        isf[flagged[k]] = 1;
        order += k > 0 && flagged[k] <= flagged[k - 1];
      }
      for (int b = 0; b < nb; ++b) {
        if (!alive[b]) continue;
        double s8[8];
        for (int k = 0; k < 8; ++k) s8[k] = pre[k * nb + b];
        BondLoads o;
        const int a = ia[b], bb = ib[b];
        const int br = bond_step(s8, &x[3 * a], &x[3 * bb], &v[3 * a], &v[3 * bb], &w[3 * a], &w[3 * bb],
                                 c, q, dt, true, false, o);
        if (isf[b]) {
          ++nflagged;
          for (int k = 0; k < 8; ++k) bad += std::memcmp(&st[k * nb + b], &pre[k * nb + b], 8) != 0;
          if (br) {
            ++broke;
            alive[b] = 0;
            for (int k = 0; k < 8; ++k) s8[k] = 0.0;
          }
          for (int k = 0; k < 8; ++k) st[k * nb + b] = s8[k];
          continue;
        }
        bad += br != 0;  // bond_step() breaks a bond the batch did not flag
        const double sf = std::fabs(s8[0]) + std::fabs(s8[1]) + std::fabs(s8[2]) + std::fabs(s8[3]);
        const double sm = std::fabs(s8[4]) + std::fabs(s8[5]) + std::fabs(s8[6]) + std::fabs(s8[7]);
        double e = 0.0;
        for (int k = 0; k < 4; ++k) e = std::fmax(e, rel(st[k * nb + b], s8[k], sf));
        for (int k = 4; k < 8; ++k) e = std::fmax(e, rel(st[k * nb + b], s8[k], sm));
        double sF = 0.0, sA = 0.0, sB = 0.0;
        for (int k = 0; k < 3; ++k) {
          sF += std::fabs(o.force_a[k]);
          sA += std::fabs(o.torque_a[k]);
          sB += std::fabs(o.torque_b[k]);
        }
        for (int k = 0; k < 3; ++k) {
          e = std::fmax(e, rel(out.at(k * nb + b), o.force_a[k], sF));
          e = std::fmax(e, rel(out.at((3 + k) * nb + b), o.torque_a[k], sA));
          e = std::fmax(e, rel(out.at((6 + k) * nb + b), o.torque_b[k], sB));
        }
        worst = std::fmax(worst, e);
      }
      // The same step from the same inputs with the bonds listed in another order (reversed,
      // shifted by 3 so every bond lands in another lane and block): the same bits per bond.
      {
        const int off = 3, n2 = nb + off;
        std::vector<int> ia2(n2, 0), ib2(n2, 1);
        std::vector<double> st2(8 * n2, 0.0);
        Loads out2(9 * n2, mixed);
        std::vector<uint8_t> alive2(n2, 0);
        std::vector<int> fl2(n2);
        for (int b = 0; b < nb; ++b) {
          const int p2 = off + nb - 1 - b;
          ia2[p2] = ia[b];
          ib2[p2] = ib[b];
          alive2[p2] = isf[b] || alive[b] ? 1 : 0;
          for (int k = 0; k < 8; ++k) st2[k * n2 + p2] = pre[k * nb + b];
        }
        BatchIn in2 = in;
        in2.n = n2;
        in2.ia = ia2.data();
        in2.ib = ib2.data();
        in2.alive = alive2.data();
        in2.st = st2.data();
        out2.attach(in2);
        in2.flagged = fl2.data();
        in2.stride = n2;
        const int nf2 = batch(in2, true, true);
        order += nf2 != nf;
        for (int b = 0; b < nb; ++b) {
          if (isf[b] || !alive[b]) continue;
          const int p2 = off + nb - 1 - b;
          for (int k = 0; k < 8; ++k) order += std::memcmp(&st2[k * n2 + p2], &st[k * nb + b], 8) != 0;
          for (int k = 0; k < 9; ++k) order += !out2.same(k * n2 + p2, out, k * nb + b);
        }
      }
      // Loads only (increment off) from the state the step left: the step's loads, bit for bit
      // (the driver's set-up call after a restart must give the uninterrupted run's forces).
      {
        std::vector<double> st3 = st;
        Loads out3(9 * nb, mixed);
        std::vector<int> fl3(nb);
        BatchIn in3 = in;
        in3.st = st3.data();
        out3.attach(in3);
        in3.flagged = fl3.data();
        in3.increment = false;
        loads_only += batch(in3, true, true) != 0;
        for (int b = 0; b < nb; ++b) {
          if (isf[b] || !alive[b]) continue;
          for (int k = 0; k < 8; ++k) loads_only += std::memcmp(&st3[k * nb + b], &st[k * nb + b], 8) != 0;
          for (int k = 0; k < 9; ++k) loads_only += !out3.same(k * nb + b, out, k * nb + b);
        }
      }
      // bond_step() alone over the whole run (its own history), for the drift below.
      for (int b = 0; b < nb; ++b) {
        if (!hist_alive[b]) continue;
        double s8[8];
        for (int k = 0; k < 8; ++k) s8[k] = hist[k * nb + b];
        BondLoads o;
        const int a = ia[b], bb = ib[b];
        if (bond_step(s8, &x[3 * a], &x[3 * bb], &v[3 * a], &v[3 * bb], &w[3 * a], &w[3 * bb], c, q, dt, true,
                      false, o)) {
          hist_alive[b] = 0;
          for (int k = 0; k < 8; ++k) s8[k] = 0.0;
        }
        for (int k = 0; k < 8; ++k) hist[k * nb + b] = s8[k];
      }
      for (int i = 0; i < 3 * na; ++i) x[i] += v[i] * dt;
    }
    double drift = 0.0;
    long same_alive = 0;
    for (int b = 0; b < nb; ++b) {
      same_alive += alive[b] == hist_alive[b];
      const double sf = std::fabs(hist[b]) + std::fabs(hist[nb + b]) + std::fabs(hist[2 * nb + b]) +
                        std::fabs(hist[3 * nb + b]);
      const double sm = std::fabs(hist[4 * nb + b]) + std::fabs(hist[5 * nb + b]) +
                        std::fabs(hist[6 * nb + b]) + std::fabs(hist[7 * nb + b]);
      for (int k = 0; k < 8; ++k)
        drift = std::fmax(drift, rel(st[k * nb + b], hist[k * nb + b], k < 4 ? sf : sm));
    }
    std::printf(
        "batch (%s, %s): %ld flagged, %ld broke, largest difference to bond_step() %.2e per step, %.2e "
        "after 200 steps\n",
        isa, prec, nflagged, broke, worst, drift);
    check(bad == 0, "batch leaves flagged bonds alone and flags every bond that breaks",
          static_cast<double>(bad), 0.0);
    check(worst <= tol_step, "batch = bond_step to 1e-12 (mixed: 2e-6) (same inputs, every step)",
          worst, tol_step);
    check(drift <= tol_drift, "batch = bond_step to 1e-10 (mixed: 1e-5) after 200 steps", drift, tol_drift);
    check(same_alive == nb, "batch and bond_step break the same bonds", static_cast<double>(same_alive), nb);
    check(order == 0, "batch: same bits whatever the bond's place in the list",
          static_cast<double>(order), 0.0);
    check(loads_only == 0, "batch without increment: the step's loads bit for bit, state untouched",
          static_cast<double>(loads_only), 0.0);
    check(broke == 2, "batch flags the two breaking bonds", static_cast<double>(broke), 2.0);
    check(other_load == 0, "batch: gathers and plain loads give the same bits",
          static_cast<double>(other_load), 0.0);
    check(per_bond == 0, "batch: per-bond constants equal to the uniform ones give the same bits",
          static_cast<double>(per_bond), 0.0);
  }

  // Contacts (`contacts native`): the contact batch, and the bond batch's fused contacts (double,
  // uniform), give contact_step()'s bits for every pair (touching or not, sticking or sliding, with
  // and without a history update), in every build this binary has and this CPU runs, with uniform
  // and per-pair constants, gathers and plain loads; contact_step() itself obeys Coulomb's limit.
  {
    const double rc = 0.5, mc = 471.2;
    ContactConst cc;
    cc.k_n = 7.3260073e8;
    cc.k_t = 9.0497738e8;
    cc.gamma_n = 41542.784;
    cc.gamma_t = 37699.462;
    cc.mu = 0.3;
    const int na = 301, np = na - 1;  // two full blocks (128) and a partial one
    std::vector<double> x(3 * na), v(3 * na), w(3 * na), rad(na, rc), mass(na, mc);
    unsigned seed = 777;
    auto rnd = [&]() {
      seed = seed * 1103515245u + 12345u;
      return ((seed >> 8) & 0xffff) / 65535.0 - 0.5;
    };
    for (int i = 0; i < na; ++i)
      for (int k = 0; k < 3; ++k) {
        x[3 * i + k] = (k == 0 ? i * (2 * rc) : 0.0) + 4e-4 * rnd();  // about half the pairs touch
        v[3 * i + k] = (i % 5 == 0 ? 1.0 : 1e-2) * rnd();              // some slide
        w[3 * i + k] = 0.1 * rnd();
      }
    std::vector<int> ia(np), ib(np);
    for (int p = 0; p < np; ++p) {
      ia[p] = p;
      ib[p] = p + 1;
    }
    const long S = (np + 7) / 8 * 8;
    std::vector<double> h0(3 * S, 0.0);
    for (int p = 0; p < np; ++p)
      for (int k = 0; k < 3; ++k) h0[k * S + p] = (p % 3 == 0 ? 1e-4 : 1e-7) * rnd();
    // The reference: contact_step() pair by pair.
    auto reference = [&](bool update, std::vector<double>& h, std::vector<double>& o) {
      h = h0;
      o.assign(9 * S, 0.0);
      for (int p = 0; p < np; ++p) {
        double hh[3] = {h[p], h[S + p], h[2 * S + p]}, L[9];
        contact_step(&x[3 * ia[p]], &x[3 * ib[p]], &v[3 * ia[p]], &v[3 * ib[p]], &w[3 * ia[p]], &w[3 * ib[p]],
                     rc, rc, mc, mc, cc, dt, update, hh, L);
        for (int k = 0; k < 3; ++k) h[k * S + p] = hh[k];
        for (int k = 0; k < 9; ++k) o[k * S + p] = L[k];
      }
    };
    std::vector<double> href, oref, hupd, oupd;
    reference(true, hupd, oupd);
    reference(false, href, oref);
    long touching = 0, sliding = 0, coulomb = 0;
    for (int p = 0; p < np; ++p) {
      const double* xa = &x[3 * ia[p]];
      const double* xb = &x[3 * ib[p]];
      const double d2 = (xa[0] - xb[0]) * (xa[0] - xb[0]) + (xa[1] - xb[1]) * (xa[1] - xb[1]) +
                        (xa[2] - xb[2]) * (xa[2] - xb[2]);
      if (!(d2 < 4 * rc * rc)) continue;
      ++touching;
      // Coulomb: after the update the elastic tangential force kt |shear| is within mu |Fn|, and
      // a sliding contact's tangential force (no damping then) is mu |Fn|.
      const double hn = std::sqrt(hupd[p] * hupd[p] + hupd[S + p] * hupd[S + p] +
                                  hupd[2 * S + p] * hupd[2 * S + p]);
      const double r = std::sqrt(d2), en[3] = {(xa[0] - xb[0]) / r, (xa[1] - xb[1]) / r, (xa[2] - xb[2]) / r};
      const double fn = oupd[p] * en[0] + oupd[S + p] * en[1] + oupd[2 * S + p] * en[2];
      const double kt = std::sqrt(0.5 * rc * (2 * rc - r)) * cc.k_t;
      if (kt * hn > cc.mu * std::fabs(fn) * (1 + 1e-9)) ++coulomb;
      double ft[3];
      for (int k = 0; k < 3; ++k) ft[k] = oupd[k * S + p] - fn * en[k];
      const double ftm = std::sqrt(ft[0] * ft[0] + ft[1] * ft[1] + ft[2] * ft[2]);
      if (ftm > 0 && std::fabs(ftm - cc.mu * std::fabs(fn)) <= 1e-9 * ftm) ++sliding;
    }
    std::printf("contacts: %ld of %d pairs touch, %ld slide\n", touching, np, sliding);
    check(touching > np / 4 && touching < np, "contact test: some pairs touch, some do not", touching,
          np / 2.0);
    check(sliding > 0, "contact test: some contacts slide", static_cast<double>(sliding), 1.0);
    check(coulomb == 0, "contact_step: elastic tangential force within mu |Fn| after the update",
          static_cast<double>(coulomb), 0.0);
    for (const char* isa : {"baseline", "avx2", "avx512"}) {
      const ContactBatchFn cb = contact_batch_build(isa);
      const BatchFn bb = bond_batch_build(isa);
      if (!cb || !bb) {
        std::printf("contacts (%s): not in this binary or not on this CPU, skipped\n", isa);
        continue;
      }
      long diff = 0;
      for (const bool update : {true, false})
        for (const bool per_pair : {false, true})
          for (const bool hw : {true, false}) {
            std::vector<double> h = h0, o(9 * S, -1.0);
            std::vector<int> cidx(np, 0);
            ContactBatchIn in;
            in.n = np;
            in.ia = ia.data();
            in.ib = ib.data();
            in.x = x.data();
            in.v = v.data();
            in.w = w.data();
            in.radius = rad.data();
            in.mass = mass.data();
            in.hist = h.data();
            in.out = o.data();
            in.stride = S;
            in.cidx = per_pair ? cidx.data() : nullptr;
            in.cst = &cc;
            in.uniform = ContactUniform{rc, rc, mc, mc, cc};
            in.dt = dt;
            in.update = update;
            in.hw_gather = hw;
            cb(in);
            const std::vector<double>& hr = update ? hupd : href;
            const std::vector<double>& orf = update ? oupd : oref;
            for (int p = 0; p < np; ++p) {
              for (int k = 0; k < 3; ++k)
                diff += std::memcmp(&h[k * S + p], &hr[k * S + p], sizeof(double)) != 0;
              for (int k = 0; k < 9; ++k)
                diff += std::memcmp(&o[k * S + p], &orf[k * S + p], sizeof(double)) != 0;
            }
          }
      check(diff == 0, "contact batch = contact_step bit for bit", static_cast<double>(diff), 0.0);
      // Fused: the bond batch (double, uniform, unbreakable bonds along the same pairs) adds each
      // pair's contact to its bond loads: bond loads + contact_step's, the same addition.
      BondParams q = p;
      q.sigma_max = 1e30;
      q.tau_max = 1e30;
      const BondConst bc = bond_constants(rc, rc, mc, mc, q);
      std::vector<uint8_t> alive(np, 1);
      alive[5] = 0;  // a broken bond: its contact loads must also be written apart
      std::vector<int> flagged(np);
      auto bond_run = [&](const ContactBatchIn* cin, std::vector<double>& out) {
        std::vector<double> st(8 * S, 0.0);
        out.assign(9 * S, 0.0);
        BatchIn in;
        in.n = np;
        in.ia = ia.data();
        in.ib = ib.data();
        in.x = x.data();
        in.v = v.data();
        in.w = w.data();
        in.alive = alive.data();
        in.st = st.data();
        in.out = out.data();
        in.flagged = flagged.data();
        in.stride = S;
        batch_constants(bc, dt, 1.5 * 2 * rc, in.uc);
        in.dt = dt;
        in.sigma_max = q.sigma_max;
        in.tau_max = q.tau_max;
        in.contact = cin;
        return bb(in, true, false);
      };
      std::vector<double> plain, fused, h = h0, o(9 * S, 0.0);
      const int nf0 = bond_run(nullptr, plain);
      ContactBatchIn cin;
      cin.n = np;
      cin.hist = h.data();
      cin.out = o.data();
      cin.stride = S;
      cin.uniform = ContactUniform{rc, rc, mc, mc, cc};
      cin.dt = dt;
      cin.update = true;
      const int nf1 = bond_run(&cin, fused);
      long fdiff = 0;
      for (int p = 0; p < np; ++p) {
        for (int k = 0; k < 3; ++k)
          fdiff += std::memcmp(&h[k * S + p], &hupd[k * S + p], sizeof(double)) != 0;
        for (int k = 0; k < 9; ++k) {
          const double want = plain[k * S + p] + oupd[k * S + p];
          fdiff += std::memcmp(&fused[k * S + p], &want, sizeof(double)) != 0;
        }
      }
      for (int k = 0; k < 9; ++k) fdiff += std::memcmp(&o[k * S + 5], &oupd[k * S + 5], sizeof(double)) != 0;
      check(nf0 == nf1, "fused contacts flag no other bonds", nf1, nf0);
      check(fdiff == 0, "bond batch's fused contacts = bond loads + contact_step's, bit for bit",
            static_cast<double>(fdiff), 0.0);
      std::printf("contacts (%s): checked\n", isa);
    }
  }
  std::printf("%d failed\n", failures);
  return failures ? 1 : 0;
}
