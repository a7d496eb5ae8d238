/* fix bagnold/nve: the velocity-Verlet update of fix nve for 2D disks with per-atom masses, in
   one loop per half step without the z components and without the group test.

     fix ID all bagnold/nve

   Each update is fix nve's expression (dtfm = dtf / rmass[i]; v += dtfm f; x += dtv v), so the
   trajectory is bit-for-bit that of fix nve (z stays as it is: in 2D f_z = v_z = 0). Group all
   only, atom styles with rmass (sphere) only, 2D only. */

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

 protected:
  double dtv, dtf;
};

}  // namespace LAMMPS_NS

#endif
#endif
