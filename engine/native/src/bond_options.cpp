#include "bond_options.h"

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <string>

#include "error.h"
#include "force.h"
#include "group.h"
#include "lammps.h"

namespace rubble {

namespace {

double parse_double(LAMMPS_NS::LAMMPS* lmp, const char* key, const char* s) {
  char* end = nullptr;
  const double v = std::strtod(s, &end);
  if (end == s || *end != '\0' || !std::isfinite(v)) {
    std::string msg = std::string("rubble_bonds: ") + key + " needs a number, got '" + s + "'";
    lmp->error->all(FLERR, msg.c_str());
  }
  return v;
}

}  // namespace

BondOptions parse_bond_options(LAMMPS_NS::LAMMPS* lmp, int narg, char** arg) {
  using LAMMPS_NS::bigint;
  LAMMPS_NS::Error* error = lmp->error;
  if (narg % 2 != 0) error->all(FLERR, "rubble_bonds: expected key value pairs");
  BondOptions o;
  BondParams& p = o.params;
  std::string criterion = "abs", precision = "double", group = "all", skip_group, contacts = "liggghts";
  bool have_kn = false, have_kt = false, have_smax = false, have_tmax = false;
  for (int i = 0; i < narg; i += 2) {
    const std::string key = arg[i];
    const char* val = arg[i + 1];
    if (key == "kn") {
      p.kn = parse_double(lmp, "kn", val);
      have_kn = true;
    } else if (key == "kt") {
      p.kt = parse_double(lmp, "kt", val);
      have_kt = true;
    } else if (key == "lambda") {
      p.lambda = parse_double(lmp, "lambda", val);
    } else if (key == "sigma_max") {
      p.sigma_max = parse_double(lmp, "sigma_max", val);
      have_smax = true;
    } else if (key == "tau_max") {
      p.tau_max = parse_double(lmp, "tau_max", val);
      have_tmax = true;
    } else if (key == "criterion") {
      criterion = val;
    } else if (key == "precision") {
      precision = val;
    } else if (key == "contacts") {
      contacts = val;
    } else if (key == "damping") {
      p.damping = parse_double(lmp, "damping", val);
    } else if (key == "break_test") {
      // step: the test on the step's state (the reference's); midstep: on the state half a step on
      if (std::string(val) == "step") p.lookahead = 0.0;
      else if (std::string(val) == "midstep") p.lookahead = 0.5;
      else error->all(FLERR, "rubble_bonds: break_test must be step or midstep");
    } else if (key == "cutoff") {
      o.cutoff = parse_double(lmp, "cutoff", val);
    } else if (key == "form_step") {
      o.form_step = static_cast<bigint>(parse_double(lmp, "form_step", val));
    } else if (key == "max_bonds") {
      o.maxb = static_cast<int>(parse_double(lmp, "max_bonds", val));
    } else if (key == "ratio_every") {
      o.ratio_every = static_cast<bigint>(parse_double(lmp, "ratio_every", val));
      if (o.ratio_every < 0) error->all(FLERR, "rubble_bonds: ratio_every must be >= 0");
    } else if (key == "max_stretch") {
      o.max_stretch = parse_double(lmp, "max_stretch", val);
    } else if (key == "group") {
      group = val;
    } else if (key == "skip_group") {
      skip_group = val;
    } else if (key == "stats") {
      o.stats_path = val;
    } else if (key == "breaks") {
      o.breaks_path = val;
    } else if (key == "append") {
      o.append = std::string(val) == "yes";
    } else {
      error->all(FLERR, ("rubble_bonds: unknown keyword " + key).c_str());
    }
  }
  if (!have_kn || !have_kt || !have_smax || !have_tmax)
    error->all(FLERR, "rubble_bonds: kn, kt, sigma_max and tau_max are required");
  if (p.kn <= 0 || p.kt <= 0) error->all(FLERR, "rubble_bonds: kn and kt must be > 0");
  if (p.lambda <= 0) error->all(FLERR, "rubble_bonds: lambda must be > 0");
  if (p.sigma_max <= 0 || p.tau_max <= 0)
    error->all(FLERR, "rubble_bonds: sigma_max and tau_max must be > 0");
  if (p.damping < 0) error->all(FLERR, "rubble_bonds: damping must be >= 0");
  if (o.cutoff < 1.0) error->all(FLERR, "rubble_bonds: cutoff must be >= 1");
  if (o.maxb < 1 || o.maxb > 64) error->all(FLERR, "rubble_bonds: max_bonds must be in 1..64");
  if (criterion == "abs") {
    p.tension_only = false;
  } else if (criterion == "tension") {
    p.tension_only = true;
  } else {
    error->all(FLERR, "rubble_bonds: criterion must be abs or tension");
  }
  if (precision == "double" || precision == "mixed")
    o.mixed = precision == "mixed";
  else
    error->all(FLERR, "rubble_bonds: precision must be double or mixed");
  if (contacts == "native" || contacts == "liggghts")
    o.contacts = contacts == "native";
  else
    error->all(FLERR, "rubble_bonds: contacts must be native or liggghts");
  if (o.contacts) {
    if (!lmp->force->pair || std::strncmp(lmp->force->pair_style, "gran", 4) != 0)
      error->all(FLERR, "rubble_bonds: contacts native needs pair_style gran (model hertz/stiffness "
                        "tangential history) defined first");
    if (lmp->force->newton_pair) error->all(FLERR, "rubble_bonds: contacts native needs newton off");
  }
  const int igroup = lmp->group->find(group.c_str());
  if (igroup < 0) error->all(FLERR, ("rubble_bonds: no group " + group).c_str());
  o.groupbit = lmp->group->bitmask[igroup];
  if (!skip_group.empty()) {
    const int iskip = lmp->group->find(skip_group.c_str());
    if (iskip < 0) error->all(FLERR, ("rubble_bonds: no group " + skip_group).c_str());
    o.skip_bit = lmp->group->bitmask[iskip];
  }
  return o;
}

}  // namespace rubble
