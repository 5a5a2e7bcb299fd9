// Unit checks of the parallel-bond kernel alone (no LIGGGHTS): run by ctest and by the test suite.
#include <cmath>
#include <cstdio>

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
  std::printf("%d failed\n", failures);
  return failures ? 1 : 0;
}
