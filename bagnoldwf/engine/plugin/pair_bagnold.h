/* pair_style bagnold: the contact forces of Vagberg, Olsson, Teitel, PRE 93, 052902 (2016),
   Eqs. (2) and (3), for 2D disks, in one pass over the half neighbour list; the tuned kernel.

     pair_style bagnold alpha k_d [kernel auto|packed|blocked|scalar] [dissipation cdn|cdt]
     pair_coeff I J d_IJ K_IJ        (every type pair explicitly: no mixing)

   The model, the syntax and the tallies are those of pair_style bagnold/ref (pair_bagnold_ref.h,
   the first scalar kernel, from which this style derives): the pair virial and energy hold the
   elastic parts only (Eqs. 8, 1), pvector[0..5] the dissipative virial, pvector[6] the number of
   contacts, all filled on the steps that tally the energy or the virial.

   On the other steps (99 of 100 at the default sampling) one of three kernels runs:
     packed  (the default on x86-64) one pass over the list on a packed copy of x and v (each
             atom's x, y, vx, vy in one 32-byte record), neighbours two at a time without
             branches: both square roots and divisions in one SSE2 instruction each, the force
             masked to zero out of contact; with newton on it runs on a compact copy of the
             list made at each build (pair_bagnold_rows.cpp: each two neighbours' offsets and
             constants in one cache line), VEX-encoded on a CPU with AVX2 (a clone);
     blocked gather the pairs in contact of a block of rows (branch-free), compute them in one
             loop the compiler vectorises, scatter the forces;
     scalar  the reference kernel's own loop.
   Each force is the same expression as in bagnold/ref, evaluated in the same order, and each
   atom's force is summed in the same order, so the forces are bit-for-bit those of bagnold/ref
   (built without floating-point contraction). The steps that tally only global sums (the
   energy, the elastic virial, pvector: every force evaluation of a random start's FIRE
   relaxation, the sampling steps) run the packed kernel's tallying variant with newton on: the
   sums of ev_tally and of the reference kernel's dissipative virial, term by term in list order
   (a 4096-disk relaxation 1.58x faster); per-atom tallies, newton off and the other kernels'
   tallying steps run the reference kernel itself.
   `kernel auto` takes packed where the build has SSE2, else blocked from 4096 atoms (local +
   ghost) on and scalar below (pair_bagnold.cpp: NBLOCKED); `kernel packed|blocked|scalar`
   forces one. Measured on an AMD EPYC (AVX2; benchmarks/kernels.py, with fix bagnold/nve, against
   the scalar kernel with fix nve): packed 1.3-1.5x at N = 1024 ... 16384, blocked 0.9-1.1x.
   `dissipation cdt` (pair_bagnold_ref.h) always runs the reference kernel (no blocked variant). */

#ifdef PAIR_CLASS
// clang-format off
PairStyle(bagnold,PairBagnold);
// clang-format on
#else

#ifndef BAGNOLDWF_PAIR_BAGNOLD_H
#define BAGNOLDWF_PAIR_BAGNOLD_H

#include "pair_bagnold_ref.h"

namespace LAMMPS_NS {

class PairBagnold : public PairBagnoldRef {
 public:
  PairBagnold(class LAMMPS *);
  ~PairBagnold() override;

  void compute(int, int) override;
  void settings(int, char **) override;
  void init_style() override;

  //! constants of one type pair, in one flat table indexed itype * (ntypes + 1) + jtype
  struct Param {
    double dsq, d, k, pad;
  };
  //! the compact list (pair_bagnold_rows.cpp): a non-empty row (offsets of its atom i into the
  //! packed records and into f, its neighbours in pairs) and one neighbour (its offsets, the
  //! entry of its type pair in param)
  struct Row {
    int i4, i3, n2, pad;
  };
  struct Neighbour2 {  // two neighbours (a, b) of a row, their constants in lanes: one cache line
    int j4[2], j3[2];
    double dsq[2], d[2], k[2];
  };

  //! fix bagnold/nve's hand-off of the packed records: the buffer for the first n (local) atoms'
  //! (x, y, vx, vy), or nullptr where the packed kernel has none that large (its size is set at
  //! each pack, and the local atoms change only at a build)
  double *records_for(int n);
  //! the local atoms' records were written in this step's position update (fix bagnold/nve);
  //! the force computation of the same step, without a list build, packs the ghosts only
  void records_written(bigint step) { local_step = step; }
  //! x or v changed after that (the final kick): pack every atom
  void records_stale() { local_step = -1; }
  bigint records_used;  //!< the force computations that took them

 protected:
  Param *param;
  int ntp1;     // ntypes + 1
  enum { AUTO, BLOCKED, SCALAR, PACKED } kernel;
  double *buf;  // the block of pairs in contact: 7 arrays of BLOCK doubles
  int *ibuf;    // ... their atoms j, the rows' atoms i and ends
  double *packed;  // the packed kernel's (x, y, vx, vy) records, local + ghost
  int npacked;     // ... how many fit
  bigint local_step;  // the step whose position update wrote the local atoms' records (-1: none)
  Row *rows;       // the compact copy of the list at its last build
  Neighbour2 *nb;
  long nrows, maxrows, maxnb;
  bigint rows_ncalls;           // Neighbor::ncalls at that build
  class NeighList *rows_list;   // ... of this list
  Param *rows_param;            // ... and the constants it holds

  const double *pack();
  void build_rows();
  template <int HERTZ> void eval_rows();

  template <int HERTZ, int NEWTON> void eval_blocks();
  template <int HERTZ, int NEWTON, int TALLY> void eval_packed();
};

}  // namespace LAMMPS_NS

#endif
#endif
