/* fix bagnold/nve: the velocity-Verlet update of fix nve for 2D disks with per-atom masses, in
   one loop per half step without the z components and without the group test.

     fix ID all bagnold/nve [rebuild lammps|affine]

   Each update is fix nve's expression (dtfm = dtf / rmass[i]; v += dtfm f; x += dtv v), so the
   trajectory is bit-for-bit that of fix nve (z stays as it is: in 2D f_z = v_z = 0); dtfm of
   each atom is computed at each list build (the atoms change order only there) and kept, the
   same bits as computing it every half step (per-atom masses that change between builds, as
   fix adapt would make them, are not for this fix). Group all only, atom styles with rmass
   (sphere) only, 2D only.

   `rebuild lammps` (the default) leaves the neighbour-list trigger to LAMMPS
   (Neighbor::check_distance: some atom moved more than half the skin since the last build, the
   skin first reduced by the two largest displacements of the box corners). Under shear that
   box term spends most of the skin: the top corners move by the whole tilt change.

   `rebuild affine` decides in the position update instead, from the motion relative to the
   affine deformation of the box since the last build. With h0, h the box matrices at the build
   and now, d_i the displacement of atom i and na_i = d_i - (h - h0) h0^-1 (x_i^0 - c) its
   non-affine part, the separation of any pair (an image across a periodic boundary included,
   as its image vector deforms with h) changes by

       dr = na_i - na_j + (I - h0 h^-1) (r_now - na_i + na_j),

   so a pair out of the list (farther than cut + skin at the build) is within cut now only if
   D + |I - h0 h^-1| (cut + D) > skin, with D the diagonal of the bounding box of all na_i and
   |.| the Frobenius norm. The fix builds when that bound reaches the skin, or when some atom
   moved more than half the narrowest subdomain (so exchange finds every atom a home). Under
   pure xy shear the bound is D + dgamma (cut + D): the affine motion costs cut/L of what the
   box term of LAMMPS costs. The builds come through next_reneighbor; LAMMPS' own check is off
   during a run (Neighbor::build_once; as it was in a minimisation, where no position update runs
   here, and when the fix is deleted). Needs `neigh_modify every 1 delay 0 check yes`, the
   deck's setting. The forces are those of a list built every step; the build steps (and so
   the order of the neighbours in the sums) differ from LAMMPS' check.

   The final kick of a step on which nothing reads v before the next step (not the run's last
   step, no output, no end_of_step fix due but fix deform's) is done by the next step's first
   loop, before its own kick: v += dtfm f twice with the same f, in the same order, so the bits
   of two loops with one pass over x, v and f. A run that stops early (timer timeout) does the
   kick left over in post_run(). fix deform is taken not to read v: with variable-style
   parameters whose variables read velocities (ke, temp, a pressure with its kinetic part) set
   BAGNOLDWF_NO_FOLD=1. BAGNOLDWF_NO_FOLD=1 in the environment turns this
   off (kick in final_integrate on every step), for benchmarks. f_ID is the number of builds the
   fix asked for, f_ID[1] the number of final kicks folded, f_ID[2] the force computations that
   took the local records written here (below), on this rank (MPI rank 0's count in thermo).

   Under pair bagnold (and no other fix that may move atoms between the position update and the
   forces: another time integrator, post_integrate, pre_force)
   the position update also writes each local atom's packed record (x, y, vx, vy) of the pair's
   packed kernel, which then copies only the ghosts' on that step unless the list is built
   (pair_bagnold.h: records_for); BAGNOLDWF_NO_RECORDS=1 turns this off, for benchmarks. */

#ifdef FIX_CLASS
// clang-format off
FixStyle(bagnold/nve,FixBagnoldNVE);
// clang-format on
#else

#ifndef BAGNOLDWF_FIX_BAGNOLD_NVE_H
#define BAGNOLDWF_FIX_BAGNOLD_NVE_H

#include "fix.h"

#include <vector>

namespace LAMMPS_NS {

class FixBagnoldNVE : public Fix {
 public:
  FixBagnoldNVE(class LAMMPS *, int, char **);
  ~FixBagnoldNVE() override;

  int setmask() override;
  void init() override;
  void initial_integrate(int) override;
  void final_integrate() override;
  void reset_dt() override;
  void setup_post_neighbor() override;
  void post_neighbor() override;
  double compute_scalar() override;
  double compute_vector(int) override;
  void post_run() override;

 private:
  void fill_dtfm();
  bool v_read_after(bigint step) const;

 protected:
  double dtv, dtf;
  int affine;          // 1: rebuild affine (the trigger is here)
  double *dtfm;        // dtf / m of each local atom
  double *xhold;       // (x, y) of each local atom at the last build
  int maxhold;
  double h0[3];        // xprd, yprd, xy at the last build
  double c0[2];        // the reference point c (the box origin at the last build)
  bigint lastbuild;    // the step of the last build
  bigint nbuilds;      // builds this fix asked for
  int saved_once;      // Neighbor::build_once before this fix changed it (-1: not yet)
  int deferred;        // 1: this step's final kick is left to the next step's first
  int fold;            // 0: never defer (BAGNOLDWF_NO_FOLD=1, for benchmarks)
  bigint nfolded;      // final kicks folded into the next step's first (f_ID[1])
  std::vector<Fix *> readers;  // the end_of_step fixes that may read v (all but fix deform)
  int records_ok;      // 0: never write pair bagnold's records (BAGNOLDWF_NO_RECORDS=1)
  class PairBagnold *records;  // pair bagnold, whose local records the position update writes
};

}  // namespace LAMMPS_NS

#endif
#endif
