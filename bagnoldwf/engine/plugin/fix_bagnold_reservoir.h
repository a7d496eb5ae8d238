/* fix bagnold/reservoir: the reservoir damping (RD) of Vagberg, Olsson, Teitel, PRL 112, 208303
   (2014), a one-body force relative to the affine shear flow, added after the pair forces:

     fix ID all bagnold/reservoir k_d rate

     f_i += -k_d (v_i - v_aff(y_i)),   v_aff(y) = (rate (y - y_c), 0),   y_c = (ylo + yhi)/2

   y_c the current box centre (the frame of bagnoldwf.reference.affine_centre_velocities and of
   the stock block reservoir.lmp, fix addforce with the same expressions). v - v_aff is unchanged by
   a Lees-Edwards wrap, so atoms outside the box between neighbour-list builds get the same force.
   post_force only: no force in a minimisation, no energy, no virial (the pressure stays elastic).
   Group all, 2D. */

#ifdef FIX_CLASS
// clang-format off
FixStyle(bagnold/reservoir,FixBagnoldReservoir);
// clang-format on
#else

#ifndef BAGNOLDWF_FIX_BAGNOLD_RESERVOIR_H
#define BAGNOLDWF_FIX_BAGNOLD_RESERVOIR_H

#include "fix.h"

namespace LAMMPS_NS {

class FixBagnoldReservoir : public Fix {
 public:
  FixBagnoldReservoir(class LAMMPS *, int, char **);

  int setmask() override;
  void setup(int) override;
  void post_force(int) override;

 protected:
  double kd, rate;
};

}  // namespace LAMMPS_NS

#endif
#endif
