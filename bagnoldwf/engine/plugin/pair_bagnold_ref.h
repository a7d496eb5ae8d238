/* pair_style bagnold/ref: the reference (first, plain scalar) kernel of pair_style bagnold, kept
   for comparison and as the tally path of the tuned style (pair_bagnold.h). The contact forces of Vagberg, Olsson, Teitel, PRE 93, 052902 (2016),
   Eqs. (2) and (3), for 2D disks, in one pass over the half neighbour list.

     pair_style bagnold/ref alpha k_d [dissipation cdn|cdt]
     pair_coeff I J d_IJ K_IJ        (every type pair explicitly: no mixing)

   With delta = d_IJ - r > 0 (contact):
     elastic     f_el  = K_IJ delta^(alpha-1) r_hat,  K_IJ = k_e / d_IJ^alpha        Eq. (2)
     energy      V     = (K_IJ / alpha) delta^alpha                                  Eq. (1)
     dissipative f_dis = -k_d [(v_i - v_j) . r_hat] r_hat                            Eq. (3)
   alpha is 2 (harmonic) or 2.5 (Hertzian). `dissipation cdt` (default cdn, Eq. 3) damps the full
   relative velocity at contact instead, normal and tangential, no friction, no rotations:
     dissipative f_dis = -k_d (v_i - v_j)                                             (CD_t)
   its dissipative virial in pvector is sum f_dis,a r_b with pvector[3] = sum f_x r_y (the shear
   stress that does work on the flow, reference.Forces.p_dis[0, 1]; the force is not central, so
   sum r_x f_y differs and is not tallied). No contact damping (RD): k_d = 0.

   Tallies: the pair virial (so `compute pressure NULL virial`) and the pair energy hold the
   ELASTIC parts only (Eq. 8 and Eq. 1). The dissipative virial sum_{i<j} f_dis (x) r_ij is
   pvector[0..5] (xx, yy, zz, xy, xz, yz; energy units, divide by the area for a pressure), read
   through `compute ID all pair bagnold` as c_ID[1..6]; pvector[6] (c_ID[7]) is the number of
   contacts (pairs with r < d_IJ), which spares the sampling a compute contact/atom and its own
   neighbour-list build. pvector is filled on steps where the energy or the virial is tallied. The damping needs the
   ghosts' velocities: with `comm_modify vel yes` LAMMPS sends them with the positions (and the
   omega of atom style sphere, which frictionless disks never use); with `comm_modify vel no`
   (the plugin decks) this style sends vx, vy itself before each force evaluation, as LAMMPS
   would (the Lees-Edwards shift of fix deform remap v included, the same bits). */

#ifdef PAIR_CLASS
// clang-format off
PairStyle(bagnold/ref,PairBagnoldRef);
// clang-format on
#else

#ifndef BAGNOLDWF_PAIR_BAGNOLD_REF_H
#define BAGNOLDWF_PAIR_BAGNOLD_REF_H

#include "pair.h"

namespace LAMMPS_NS {

class PairBagnoldRef : public Pair {
 public:
  PairBagnoldRef(class LAMMPS *);
  ~PairBagnoldRef() override;

  void compute(int, int) override;
  void settings(int, char **) override;
  void coeff(int, char **) override;
  void init_style() override;
  double init_one(int, int) override;
  double single(int, int, int, int, double, double, double, double &) override;
  void *extract(const char *, int &) override;
  int pack_forward_comm(int, int *, double *, int, int *) override;
  void unpack_forward_comm(int, int, double *) override;

 protected:
  double alpha, kd;
  int cdt;        // 1: dissipation cdt (full relative velocity), 0: cdn (Eq. 3)
  int own_vcomm;  // 1: comm_modify vel no, this style sends the ghost velocities
  double **dcut;  // contact distance d_IJ
  double **kel;   // elastic stiffness K_IJ = k_e / d_IJ^alpha

  void allocate();
  void forward_velocities();  // the ghosts' vx, vy from their owners (own_vcomm only)
  int parse_dissipation(int narg, char **arg);  // strips `dissipation cdn|cdt`, returns narg
  template <int HERTZ, int EVFLAG, int DISFLAG, int CDT = 0> void eval();
};

}  // namespace LAMMPS_NS

#endif
#endif
