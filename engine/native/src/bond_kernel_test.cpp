// Unit checks of the parallel-bond kernel alone (no LIGGGHTS): run by ctest and by the test suite.
#include <cmath>
#include <cstdio>

#include <cstring>
#include <vector>

#include "bond_batch.h"
#include "bond_kernel.h"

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
    check(close(s.fs[0], -10.0 * std::sin(ang), 1e-4), "shear turns with the axis (x)", s.fs[0], -10 * std::sin(ang));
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
    check(close(s.fn, q.sigma_max * sec.area, 1e-4), "break force = sigma_max A", s.fn, q.sigma_max * sec.area);
    check(out.force_a[0] == 0.0, "a broken bond carries no force", out.force_a[0], 0.0);
  }
  // The vectorized batch gives bond_step()'s bits for every bond it does not flag, and flags a
  // breaking bond (left for bond_step()); the baseline build and the one this CPU runs.
  for (int impl = 0; impl < 2; ++impl) {
    int (*batch)(const BatchIn&, bool, bool) = impl ? &bond_batch : &bond_batch_base;
    BondParams q = p;
    q.sigma_max = 9e4;
    q.tau_max = 9e4;
    q.damping = 0.05;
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
        w[3 * i + k] = 1e-2 * rnd();
      }
    v[3 * 7] = 3.0;  // atom 7 flies off: its bonds break
    std::vector<int> ia(nb), ib(nb);
    for (int b = 0; b < nb; ++b) {
      ia[b] = b;
      ib[b] = b + 1;
    }
    const BondConst c = bond_constants(r, r, m, m, q);
    std::vector<double> st(8 * nb, 0.0), ref(8 * nb, 0.0), out(9 * nb);
    std::vector<uint8_t> alive(nb, 1), flag(nb);
    BatchIn in;
    in.n = nb;
    in.ia = ia.data();
    in.ib = ib.data();
    in.x = x.data();
    in.v = v.data();
    in.w = w.data();
    in.alive = alive.data();
    in.st = st.data();
    in.out = out.data();
    in.flag = flag.data();
    in.stride = nb;
    batch_constants(c, dt, 1.5 * 2 * r, in.uc);
    in.dt = dt;
    in.sigma_max = q.sigma_max;
    in.tau_max = q.tau_max;
    long diff = 0, flagged = 0, broke = 0;
    for (int step = 0; step < 200; ++step) {
      batch(in, true, true);
      for (int b = 0; b < nb; ++b) {
        if (!alive[b]) continue;
        double s8[8];
        std::memcpy(s8, &ref[8 * b], sizeof s8);
        BondLoads o;
        const int a = ia[b], bb = ib[b];
        const int br = bond_step(s8, &x[3 * a], &x[3 * bb], &v[3 * a], &v[3 * bb], &w[3 * a], &w[3 * bb], c, q,
                                 dt, true, false, o);
        if (flag[b]) {
          ++flagged;
          if (br) {
            ++broke;
            alive[b] = 0;
            for (int k = 0; k < 8; ++k) s8[k] = 0.0;
          }
          for (int k = 0; k < 8; ++k) st[k * nb + b] = s8[k];
        } else {
          diff += br != 0;
          for (int k = 0; k < 8; ++k) diff += std::memcmp(&s8[k], &st[k * nb + b], 8) != 0;
          for (int k = 0; k < 3; ++k) {
            diff += std::memcmp(&o.force_a[k], &out[k * nb + b], 8) != 0;
            diff += std::memcmp(&o.torque_a[k], &out[(3 + k) * nb + b], 8) != 0;
            diff += std::memcmp(&o.torque_b[k], &out[(6 + k) * nb + b], 8) != 0;
          }
        }
        std::memcpy(&ref[8 * b], s8, sizeof s8);
      }
      for (int i = 0; i < 3 * na; ++i) x[i] += v[i] * dt;
    }
    std::printf("batch (%s): %ld flagged, %ld broke\n", impl ? bond_batch_isa() : "baseline", flagged, broke);
    check(diff == 0, "batch = bond_step bit for bit", static_cast<double>(diff), 0.0);
    check(broke == 2, "batch flags the two breaking bonds", static_cast<double>(broke), 2.0);
  }
  std::printf("%d failed\n", failures);
  return failures ? 1 : 0;
}
