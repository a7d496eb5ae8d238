/* pair_style bagnold, the packed kernel's plain steps (newton on, no tallies) on a compact copy of
   the half neighbour list made at each list build. See pair_bagnold.h.

   Each non-empty row is one record (its atom's offsets into the packed records and into f, the
   number of its neighbour pairs), and each two neighbours of a row one 64-byte record (their
   offsets and the constants d_IJ^2, d_IJ, K_IJ of their type pairs, lane by lane). A row of odd
   length gets one more neighbour: the atom itself with the padding entry of param, never in
   contact (r^2 < -1), whose force is masked to +0 (f_i - (+-0) and fi + (+-0) leave the sums as
   they are). So a step loads no NEIGHMASK'ed index, no type and no table entry, multiplies no
   index, skips no empty row and runs no odd tail: the arithmetic of the packed kernel's pair
   loop in the same order (the same bits), on fewer instructions; measured 1.11x (the compact
   rows) and 1.04x (the constants in the record) the whole step at N = 4096, rate 1e-4. The copy
   is made again at each list build (about every 200 steps there; under 1 % of the time) and
   when the constants change (pair_bagnold.cpp). */

#include "pair_bagnold.h"

#include "atom.h"
#include "memory.h"
#include "neigh_list.h"
#include "neighbor.h"

#include <cstdint>
#include <cstring>

#ifdef __SSE2__
#include <emmintrin.h>
#endif

using namespace LAMMPS_NS;

void PairBagnold::build_rows()
{
  const int inum = list->inum;
  const int *const ilist = list->ilist;
  const int *const numneigh = list->numneigh;
  int *const *const firstneigh = list->firstneigh;
  const int *const type = atom->type;
  long need = 0;
  for (int ii = 0; ii < inum; ii++) need += numneigh[ilist[ii]] + 1;
  if (inum > maxrows) {
    maxrows = inum + inum / 8 + 64;
    memory->sfree(rows);
    rows = (Row *) memory->smalloc(sizeof(Row) * maxrows, "pair:rows");
  }
  if (need / 2 + 1 > maxnb) {
    maxnb = need / 2 + need / 16 + 64;
    memory->sfree(nb);
    nb = (Neighbour2 *) memory->smalloc(sizeof(Neighbour2) * maxnb + 64, "pair:nb");
  }
  Neighbour2 *const q = (Neighbour2 *) (((uintptr_t) nb + 63) & ~(uintptr_t) 63);  // a line each
  long m = 0;
  nrows = 0;
  for (int ii = 0; ii < inum; ii++) {
    const int i = ilist[ii];
    const int jnum = numneigh[i];
    if (jnum == 0) continue;
    const int *const jlist = firstneigh[i];
    const Param *const pi = param + type[i] * ntp1;
    for (int jj = 0; jj < jnum; jj += 2, m++) {
      const int ja = jlist[jj] & NEIGHMASK;
      const int jb = jj + 1 < jnum ? jlist[jj + 1] & NEIGHMASK : i;
      const Param &pa = pi[type[ja]], &pb = jj + 1 < jnum ? pi[type[jb]] : param[ntp1 * ntp1];
      q[m] = {{4 * ja, 4 * jb}, {3 * ja, 3 * jb}, {pa.dsq, pb.dsq}, {pa.d, pb.d}, {pa.k, pb.k}};
    }
    rows[nrows++] = {4 * i, 3 * i, (jnum + 1) / 2, 0};
  }
  rows_ncalls = neighbor->ncalls;
  rows_list = list;
  memcpy(rows_param, param, sizeof(Param) * ntp1 * ntp1);
}

#ifdef __SSE2__
namespace {

// The loop, cloned: a CPU with AVX2 runs it VEX-encoded (the same 128-bit operations in their
// three-operand forms: none of the register copies that the two-operand SSE forms need, about a
// sixth of the loop's instructions), the others as built (x86-64-v2). The same bits either way
// (-ffp-contract=off, and no FMA in the clone's target).
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define BAGNOLD_ROWS_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define BAGNOLD_ROWS_CLONES
#endif

template <int HERTZ>
BAGNOLD_ROWS_CLONES void rows_kernel(long nr, const PairBagnold::Row *__restrict rw,
                                     const PairBagnold::Neighbour2 *__restrict q,
                                     const double *__restrict P, double *f, double kd)
{
  const __m128d mkd = _mm_set1_pd(-kd);
  for (long r = 0; r < nr; r++) {
    const PairBagnold::Row w = rw[r];
    const __m128d xi = _mm_load_pd(P + w.i4), vi = _mm_load_pd(P + w.i4 + 2);
    __m128d fi = _mm_setzero_pd();  // (fxi, fyi): the same adds as two scalars
    // two neighbours at a time (a, b): the packed kernel's pair loop (pair_bagnold.cpp)
    for (const PairBagnold::Neighbour2 *const end = q + w.n2; q < end; q++) {
      const long ja4 = q->j4[0], jb4 = q->j4[1], ja3 = q->j3[0], jb3 = q->j3[1];
      const __m128d da = _mm_sub_pd(xi, _mm_load_pd(P + ja4));  // (delx, dely) of a
      const __m128d db = _mm_sub_pd(xi, _mm_load_pd(P + jb4));
      const __m128d wa = _mm_mul_pd(_mm_sub_pd(vi, _mm_load_pd(P + ja4 + 2)), da);
      const __m128d wb = _mm_mul_pd(_mm_sub_pd(vi, _mm_load_pd(P + jb4 + 2)), db);
      const __m128d sa = _mm_mul_pd(da, da), sb = _mm_mul_pd(db, db);
      const __m128d rsq = _mm_add_pd(_mm_unpacklo_pd(sa, sb), _mm_unpackhi_pd(sa, sb));   // (a, b)
      const __m128d vdot = _mm_add_pd(_mm_unpacklo_pd(wa, wb), _mm_unpackhi_pd(wa, wb));  // (a, b)
      const __m128d in = _mm_cmplt_pd(rsq, _mm_load_pd(q->dsq));
      const __m128d rr = _mm_sqrt_pd(rsq);
      const __m128d delta = _mm_sub_pd(_mm_load_pd(q->d), rr);
      __m128d fmag = _mm_mul_pd(_mm_load_pd(q->k), delta);
      if (HERTZ) fmag = _mm_mul_pd(fmag, _mm_sqrt_pd(_mm_max_pd(delta, _mm_setzero_pd())));
      const __m128d fel = _mm_div_pd(fmag, rr);
      const __m128d fdis = _mm_div_pd(_mm_mul_pd(mkd, vdot), rsq);
      const __m128d fp = _mm_and_pd(in, _mm_add_pd(fel, fdis));
      const __m128d dfa = _mm_mul_pd(da, _mm_unpacklo_pd(fp, fp));
      const __m128d dfb = _mm_mul_pd(db, _mm_unpackhi_pd(fp, fp));
      fi = _mm_add_pd(_mm_add_pd(fi, dfa), dfb);
      _mm_storeu_pd(f + ja3, _mm_sub_pd(_mm_loadu_pd(f + ja3), dfa));
      _mm_storeu_pd(f + jb3, _mm_sub_pd(_mm_loadu_pd(f + jb3), dfb));
    }
    _mm_storeu_pd(f + w.i3, _mm_add_pd(_mm_loadu_pd(f + w.i3), fi));
  }
}

}  // namespace

template <int HERTZ> void PairBagnold::eval_rows()
{
  const double *const P = pack();
  const Neighbour2 *const q = (const Neighbour2 *) (((uintptr_t) nb + 63) & ~(uintptr_t) 63);
  rows_kernel<HERTZ>(nrows, rows, q, P, atom->f[0], kd);
}

template void PairBagnold::eval_rows<0>();
template void PairBagnold::eval_rows<1>();
#endif
