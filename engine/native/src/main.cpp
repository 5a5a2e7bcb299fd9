// rubble-liggghts: runs a LIGGGHTS deck on the stock libliggghts, with rubble's own directives.
//
//   mpirun -np N rubble-liggghts -in deck.lig [any other LIGGGHTS command-line switch]
//
// Ordinary deck lines go to LIGGGHTS one by one. Lines whose first word starts with `rubble_`
// are handled here:
//
//   rubble_bonds key value ...       parallel bonds (see parallel_bond.h); keys: kn kt sigma_max
//                                    tau_max [lambda 1] [criterion abs|tension] [damping 0]
//                                    [break_test step|midstep] (step: on the step's state;
//                                    midstep: half a step on, bond_kernel.h)
//                                    [precision double|mixed]
//                                    [contacts liggghts|native] (native: the bonded pairs'
//                                    contacts by the driver, docs/native.md)
//                                    [cutoff 1.1] [form_step 0] [max_bonds 12] [max_stretch 0.5]
//                                    [group all] [skip_group G] [stats FILE] [breaks FILE]
//                                    [append no]
//   rubble_run steps N | upto STEP   run in chunks, with after each chunk: bond statistics and
//              [every M]             break events to their files, a progress line on stdout
//              [checkpoint FILE]     ("RUBBLE_PROGRESS step=... target=... time=... wall=..."),
//              [checkpoint_wall S]   a restart file at most every S seconds of wall time (and at
//              [stopfile PATH]       the end), a clean stop with a checkpoint when PATH exists
//              [bonds_every K bonds_prefix P]   per-bond files P.<step>.txt every K steps
//   rubble_drag level Z viscosity MU [group G]   Stokes drag on submerged particles (water_drag.h)
//   rubble_dump_bonds FILE           every bond now, one line each
//   rubble_checkpoint FILE           a restart file now, written atomically
//
// The driver also adds the fix styles `rubble/guard` (run_guard.h: numerical-instability guards),
// `rubble/farfield` (far_field.h: far-field freezing) and `rubble/sync` (sync_fix.h: the bond model's
// hooks, created by rubble_bonds), all listed in style_rubble.h.
//
// A deck that has no rubble_ lines runs exactly as it would with `liggghts -in deck`.
#include <mpi.h>

#include <sys/stat.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "comm.h"
#include "error.h"
#include "input.h"
#include "lammps.h"
#include "update.h"
#include "bond_batch.h"
#include "bond_outputs.h"
#include "fix_styles.h"
#include "parallel_bond.h"
#include "water_drag.h"

namespace {

constexpr const char* kVersion = "rubble-liggghts 0.1.0";

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out;
  std::istringstream is(line);
  std::string w;
  while (is >> w) {
    if (w[0] == '#') break;
    out.push_back(w);
  }
  return out;
}

bool file_exists(const std::string& p) {
  struct stat sb;
  return ::stat(p.c_str(), &sb) == 0;
}

class Driver {
 public:
  explicit Driver(LAMMPS_NS::LAMMPS* lmp) : lmp_(lmp), bonds_(lmp), drag_(lmp) {
    rubble::register_fix_styles(lmp);  // rubble/guard, rubble/farfield, rubble/sync (style_rubble.h)
  }

  void run_file(const char* path) {
    const int me = lmp_->comm->me;
    std::vector<std::string> lines;
    int ok = 1;
    if (me == 0) {
      std::ifstream in(path);
      if (!in) {
        ok = 0;
      } else {
        // Join '&'-continued lines, as LIGGGHTS does.
        std::string line, acc;
        while (std::getline(in, line)) {
          size_t end = line.find_last_not_of(" \t\r");
          if (end != std::string::npos && line[end] == '&') {
            acc += line.substr(0, end) + " ";
            continue;
          }
          lines.push_back(acc + line);
          acc.clear();
        }
        if (!acc.empty()) lines.push_back(acc);
      }
    }
    MPI_Bcast(&ok, 1, MPI_INT, 0, lmp_->world);
    if (!ok) lmp_->error->all(FLERR, (std::string("cannot open input file ") + path).c_str());
    long n = static_cast<long>(lines.size());
    MPI_Bcast(&n, 1, MPI_LONG, 0, lmp_->world);
    for (long k = 0; k < n; ++k) {
      std::string line;
      if (me == 0) line = lines[k];
      int len = static_cast<int>(line.size());
      MPI_Bcast(&len, 1, MPI_INT, 0, lmp_->world);
      line.resize(len);
      MPI_Bcast(&line[0], len, MPI_CHAR, 0, lmp_->world);
      if (!execute(line)) break;
    }
  }

 private:
  // Returns false when the run was stopped on request and the deck must end here.
  bool execute(const std::string& line) {
    std::vector<std::string> words = split(line);
    if (words.empty() || words[0].rfind("rubble_", 0) != 0) {
      lmp_->input->one(line.c_str());
      sync_bonds();
      // A plain run also ends with the bond statistics and break events written out.
      if (!words.empty() && words[0] == "run" && bonds_.configured()) bonds_.flush(lmp_->update->ntimestep);
      return true;
    }
    const std::string& cmd = words[0];
    std::vector<char*> args;
    for (size_t i = 1; i < words.size(); ++i) args.push_back(&words[i][0]);
    if (cmd == "rubble_drag") {
      drag_.configure(static_cast<int>(args.size()), args.data());
    } else if (cmd == "rubble_bonds") {
      bonds_.configure(static_cast<int>(args.size()), args.data());
    } else if (cmd == "rubble_run") {
      return rubble_run(words);
    } else if (cmd == "rubble_dump_bonds") {
      if (words.size() != 2) lmp_->error->all(FLERR, "rubble_dump_bonds FILE");
      bonds_.dump_bonds(words[1].c_str());
    } else if (cmd == "rubble_checkpoint") {
      if (words.size() != 2) lmp_->error->all(FLERR, "rubble_checkpoint FILE");
      checkpoint(words[1]);
    } else {
      lmp_->error->all(FLERR, ("unknown rubble directive " + cmd).c_str());
    }
    return true;
  }

  // The bond list keeps the bond state during a run; after every command the per-atom arrays
  // (restart files, dumps, statistics) must hold it again.
  void sync_bonds() {
    if (bonds_.configured()) bonds_.sync();
  }

  // set_up: first a zero-step run with set-up. LIGGGHTS copies the contacts' tangential history into
  // its per-atom (restartable) arrays only when it rebuilds neighbour lists; the set-up does that,
  // so the restart holds the current history, not the one of the last rebuild. rubble_run passes
  // false: it has just made that set-up itself.
  void checkpoint(const std::string& path, bool set_up = true) {
    const std::string tmp = path + ".tmp";
    if (set_up && lmp_->update->first_update) lmp_->input->one("run 0 pre yes post no");
    sync_bonds();
    lmp_->input->one(("write_restart " + tmp).c_str());
    if (lmp_->comm->me == 0 && std::rename(tmp.c_str(), path.c_str()) != 0)
      lmp_->error->one(FLERR, ("cannot rename checkpoint to " + path).c_str());
    MPI_Barrier(lmp_->world);
  }

  bool rubble_run(const std::vector<std::string>& w) {
    using LAMMPS_NS::bigint;
    bigint target = -1, every = 1000, bonds_every = 0;
    double ckpt_wall = 0.0;
    std::string ckpt, stopfile, bonds_prefix;
    auto need = [&](size_t i) {
      if (i + 1 >= w.size()) lmp_->error->all(FLERR, ("rubble_run: " + w[i] + " needs a value").c_str());
      return w[i + 1];
    };
    for (size_t i = 1; i < w.size(); i += 2) {
      const std::string& k = w[i];
      const std::string val = need(i);
      if (k == "steps") target = lmp_->update->ntimestep + std::atoll(val.c_str());
      else if (k == "upto") target = std::atoll(val.c_str());
      else if (k == "every") every = std::atoll(val.c_str());
      else if (k == "checkpoint") ckpt = val;
      else if (k == "checkpoint_wall") ckpt_wall = std::atof(val.c_str());
      else if (k == "stopfile") stopfile = val;
      else if (k == "bonds_every") bonds_every = std::atoll(val.c_str());
      else if (k == "bonds_prefix") bonds_prefix = val;
      else lmp_->error->all(FLERR, ("rubble_run: unknown keyword " + k).c_str());
    }
    if (target < 0) lmp_->error->all(FLERR, "rubble_run: give steps N or upto STEP");
    if (every < 1) lmp_->error->all(FLERR, "rubble_run: every must be >= 1");
    if (bonds_every > 0 && bonds_prefix.empty())
      lmp_->error->all(FLERR, "rubble_run: bonds_every needs bonds_prefix");
    const int me = lmp_->comm->me;
    const double t0 = MPI_Wtime();
    double last_ckpt = t0;
    const bigint start = lmp_->update->ntimestep;
    bool first = true, stopped = false;
    while (lmp_->update->ntimestep < target) {
      const bigint now = lmp_->update->ntimestep;
      // Chunks end on multiples of `every`, so outputs land on the same steps after a resume.
      bigint n = every - (now % every);
      if (now + n > target) n = target - now;
      char buf[128];
      std::snprintf(buf, sizeof buf, "run " BIGINT_FORMAT " %s", n, first ? "post no" : "pre no post no");
      lmp_->input->one(buf);
      // With checkpoints, every chunk ends with the set-up a checkpoint needs (it re-neighbours, and
      // so changes the contact forces' last bits), whether or not one is written now: the run's
      // result then does not depend on when, in wall time, its checkpoints fall.
      if (!ckpt.empty()) lmp_->input->one("run 0 pre yes post no");
      sync_bonds();
      first = false;
      const bigint step = lmp_->update->ntimestep;
      if (bonds_.configured()) bonds_.flush(step);
      if (bonds_every > 0 && step % bonds_every == 0 && bonds_.configured())
        bonds_.dump_bonds((bonds_prefix + "." + std::to_string(step) + ".txt").c_str());
      const double wall = MPI_Wtime() - t0;
      int stop = 0;
      if (me == 0) {
        std::printf("RUBBLE_PROGRESS step=" BIGINT_FORMAT " start=" BIGINT_FORMAT " target=" BIGINT_FORMAT
                    " time=%.9g wall=%.3f\n",
                    step, start, target, rubble::simulated_time(lmp_), wall);
        std::fflush(stdout);
        if (!stopfile.empty() && file_exists(stopfile)) stop = 1;
      }
      MPI_Bcast(&stop, 1, MPI_INT, 0, lmp_->world);
      if (!ckpt.empty() && (stop || (ckpt_wall > 0 && MPI_Wtime() - last_ckpt >= ckpt_wall))) {
        checkpoint(ckpt, false);
        last_ckpt = MPI_Wtime();
      }
      if (stop) {
        stopped = true;
        break;
      }
    }
    if (!ckpt.empty() && !stopped) checkpoint(ckpt, first);  // first: no chunk ran, so no set-up yet
    if (me == 0) {
      std::printf("RUBBLE_DONE step=" BIGINT_FORMAT " stopped=%d wall=%.3f\n", lmp_->update->ntimestep,
                  stopped ? 1 : 0, MPI_Wtime() - t0);
      std::fflush(stdout);
    }
    return !stopped;
  }

  LAMMPS_NS::LAMMPS* lmp_;
  rubble::ParallelBonds bonds_;
  rubble::WaterDrag drag_;
};

}  // namespace

int main(int argc, char** argv) {
  MPI_Init(&argc, &argv);
  int me = 0;
  MPI_Comm_rank(MPI_COMM_WORLD, &me);
  const char* infile = nullptr;
  std::vector<char*> args;
  args.push_back(argv[0]);
  for (int i = 1; i < argc; ++i) {
    if ((!std::strcmp(argv[i], "-in") || !std::strcmp(argv[i], "-i")) && i + 1 < argc) {
      infile = argv[++i];
    } else if (!std::strcmp(argv[i], "--version")) {
      // The second line says which build of the bond batch this CPU runs (bench provenance).
      if (me == 0) std::printf("%s\nbond batch: %s\n", kVersion, rubble::bond_batch_isa());
      MPI_Finalize();
      return 0;
    } else {
      args.push_back(argv[i]);
    }
  }
  if (!infile) {
    if (me == 0) std::fprintf(stderr, "usage: %s -in DECK [LIGGGHTS switches]\n", argv[0]);
    MPI_Finalize();
    return 2;
  }
  int nargs = static_cast<int>(args.size());
  auto* lmp = new LAMMPS_NS::LAMMPS(nargs, args.data(), MPI_COMM_WORLD);
  {
    Driver driver(lmp);
    driver.run_file(infile);
  }
  delete lmp;
  MPI_Finalize();
  return 0;
}
