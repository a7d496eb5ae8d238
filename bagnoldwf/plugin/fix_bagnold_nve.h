/* fix bagnold/nve: the velocity-Verlet update of fix nve for 2D disks with per-atom masses, in
   one loop per half step without the z components and without the group test.

     fix ID all bagnold/nve

   Each update is fix nve's expression (dtfm = dtf / rmass[i]; v += dtfm f; x += dtv v), so the
   trajectory is bit-for-bit that of fix nve (z stays as it is: in 2D f_z = v_z = 0). Group all
   only, atom styles with rmass (sphere) only, 2D only.

     fix ID all bagnold/nve check yes

   `check yes` moves LAMMPS' neighbour-list distance check (Neighbor::check_distance, run every
   step with `neigh_modify every 1 check yes`) into the position update, where x is in registers
   anyway: the same criterion (some atom moved more than half the skin since the last build, the
   skin reduced by the two largest displacements of the box corners when the box changes), the
   same arithmetic, so the same build steps and the same trajectory. The fix forces each build
   through next_reneighbor and, during a run, turns LAMMPS' own check off (Neighbor::build_once,
   as `neigh_modify once yes`; restored at the end of the run, left alone in a minimisation,
   where no position update runs here). Needs `neigh_modify every 1 delay 0 check yes`, the
   deck's setting; dangerous builds are counted as LAMMPS counts them. */

#ifdef FIX_CLASS
// clang-format off
FixStyle(bagnold/nve,FixBagnoldNVE);
// clang-format on
#else

#ifndef BAGNOLDWF_FIX_BAGNOLD_NVE_H
#define BAGNOLDWF_FIX_BAGNOLD_NVE_H

#include "fix.h"

namespace LAMMPS_NS {

class FixBagnoldNVE : public Fix {
 public:
  FixBagnoldNVE(class LAMMPS *, int, char **);

  int setmask() override;
  void init() override;
  void initial_integrate(int) override;
  void final_integrate() override;
  void reset_dt() override;
  void setup_post_neighbor() override;
  void post_neighbor() override;
  void post_run() override;
  ~FixBagnoldNVE() override;

 protected:
  double dtv, dtf;
  int check;               // 1: the neighbour-list distance check runs here
  int boxcheck;            // ... and the box changes (as Neighbor::boxcheck)
  double triggersq;        // (skin / 2)^2
  double *xhold;           // (x, y) of each local atom at the last build
  int maxhold;
  bigint lastbuild;        // the step of the last build
  int saved_once;          // Neighbor::build_once before this fix changed it (-1: not yet)
  double corners_hold[8][3], boxlo_hold[3], boxhi_hold[3];

  double trigger_sq();     // Neighbor::check_distance's squared trigger distance
};

}  // namespace LAMMPS_NS

#endif
#endif
