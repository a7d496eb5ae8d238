/* pair_style bagnold: see pair_bagnold.h for the kernel and pair_bagnold_ref.h for the model. */

#include "pair_bagnold.h"

#include "atom.h"
#include "error.h"
#include "force.h"
#include "memory.h"
#include "neigh_list.h"
#include "neighbor.h"
#include "update.h"

#include <cmath>
#include <cstdint>
#include <cstring>
#ifdef __SSE2__
#include <emmintrin.h>
#endif

using namespace LAMMPS_NS;

namespace {

//! pairs per block: a few rows of the neighbour list, small enough for the L1 cache
constexpr int BLOCK = 256;
//! kernel auto without SSE2: below this many atoms (local + ghost) the reference kernel's single
//! pass is faster than the blocked one (its atoms stay in the caches; measured: 22 against 27 ns
//! per atom-step at N = 1024, equal at N = 4096, 25 against 31 at N = 16384); it gives the same
//! bits, so the switch shows in no result
constexpr int NBLOCKED = 4096;
//! the block's arrays (offsets in units of STRIDE): (delx, dely) interleaved, r^2, dv . del, d_IJ,
//! K_IJ, the pair force over r; and the ints: atom j, each row's atom i and end
//! arrays STRIDE apart: not a multiple of 4 KiB apart, so a store to one array never looks like a
//! store to the address a load from another one reads (4K aliasing stalls the compute loop)
constexpr int STRIDE = BLOCK + 16;
enum { DEL = 0, RSQ = 2, VDOT, D, K, FP, NDOUBLE };
enum { J = 0, ROWI, ROWEND, NINT };

// Eq. (2) + Eq. (3) for each kept pair: the expressions of PairBagnoldRef::eval, term by term.
// One vectorised loop; the clones let a newer CPU use its wider vectors (the build's baseline
// stays x86-64-v2). Without contraction (-ffp-contract=off) every clone gives the same bits.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define BAGNOLD_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#else
#define BAGNOLD_CLONES
#endif

template <int HERTZ>
BAGNOLD_CLONES void contact_forces(int n, double kdamp, const double *__restrict rsq,
                                   const double *__restrict vdot, const double *__restrict d,
                                   const double *__restrict k, double *__restrict fpair)
{
  for (int m = 0; m < n; m++) {
    const double r = std::sqrt(rsq[m]);
    const double delta = d[m] - r;
    const double fmag = HERTZ ? k[m] * delta * std::sqrt(delta) : k[m] * delta;
    const double fel = fmag / r;
    const double fdis = -kdamp * vdot[m] / rsq[m];
    fpair[m] = fel + fdis;
  }
}

#ifdef __SSE2__
// clones as for contact_forces: VEX-encoded moves on a CPU with AVX2, the same values
BAGNOLD_CLONES void pack_records(long n, const double *__restrict x, const double *__restrict v,
                                 double *__restrict P)
{
  for (long i = 0; i < n; i++) {
    _mm_store_pd(P + 4 * i, _mm_loadu_pd(x + 3 * i));
    _mm_store_pd(P + 4 * i + 2, _mm_loadu_pd(v + 3 * i));
  }
}
#endif

}  // namespace

PairBagnold::PairBagnold(LAMMPS *lmp) :
    PairBagnoldRef(lmp), param(nullptr), ntp1(0), kernel(AUTO), buf(nullptr), ibuf(nullptr), packed(nullptr),
    records_used(0), npacked(0), local_step(-1), rows(nullptr), nb(nullptr), nrows(0), maxrows(0), maxnb(0), rows_ncalls(-1), rows_list(nullptr), rows_param(nullptr)
{
  buf = (double *) memory->smalloc(sizeof(double) * NDOUBLE * STRIDE, "pair:buf");  // malloc: 16-byte aligned at least
  ibuf = (int *) memory->smalloc(sizeof(int) * NINT * STRIDE, "pair:ibuf");
}

PairBagnold::~PairBagnold()
{
  memory->sfree(param);
  memory->sfree(buf);
  memory->sfree(ibuf);
  memory->sfree(packed);
  memory->sfree(rows);
  memory->sfree(nb);
  memory->sfree(rows_param);
}

void PairBagnold::settings(int narg, char **arg)
{
  // pair_style bagnold alpha k_d [kernel auto|packed|blocked|scalar] [dissipation cdn|cdt]
  kernel = AUTO;
  int n = narg < 2 ? narg : 2;
  for (int k = 2; k < narg; k++) {
    if (strcmp(arg[k], "kernel") == 0 && k + 1 < narg) {
      if (strcmp(arg[k + 1], "auto") == 0) kernel = AUTO;
      else if (strcmp(arg[k + 1], "blocked") == 0) kernel = BLOCKED;
      else if (strcmp(arg[k + 1], "scalar") == 0) kernel = SCALAR;
      else if (strcmp(arg[k + 1], "packed") == 0) kernel = PACKED;
      else error->all(FLERR, "pair_style bagnold: kernel must be auto, blocked, scalar or packed");
      k++;
    } else {
      arg[n++] = arg[k];
    }
  }
  PairBagnoldRef::settings(n, arg);  // alpha k_d [dissipation cdn|cdt]
#ifndef __SSE2__
  if (kernel == PACKED) error->all(FLERR, "pair_style bagnold: kernel packed needs an SSE2 build");
#endif
  if (cdt && (kernel == BLOCKED || kernel == PACKED))
    error->all(FLERR, "pair_style bagnold: dissipation cdt runs the scalar kernel only");
}

void PairBagnold::init_style()
{
  PairBagnoldRef::init_style();
  if (atom->ntypes + 1 != ntp1) {
    ntp1 = atom->ntypes + 1;
    memory->sfree(param);
    param = (Param *) memory->smalloc(sizeof(Param) * (ntp1 * ntp1 + 1), "pair:param");
    memory->sfree(rows_param);
    rows_param = (Param *) memory->smalloc(sizeof(Param) * ntp1 * ntp1, "pair:rows_param");
  }
  rows_ncalls = -1;  // the compact list is made again at the next evaluation
}

void PairBagnold::compute(int eflag, int vflag)
{
  ev_init(eflag, vflag);
#ifdef __SSE2__
  const int packed_kernel = kernel == PACKED || kernel == AUTO;
#else
  const int packed_kernel = 0;
#endif
  // the packed kernel also tallies the global sums (energy, elastic virial, pvector: the
  // minimisation of a random start, the sampling steps) with newton on; per-atom tallies, newton
  // off, CD_t and the other kernels' tallying steps run the reference kernel
  const int global_tally =
      evflag && (eflag_global || vflag_global) && !eflag_atom && !vflag_atom && !cvflag_atom;
  if (cdt || (evflag && !(packed_kernel && global_tally && force->newton_pair))) {
    PairBagnoldRef::compute(eflag, vflag);
    return;
  }
  forward_velocities();
  // the flat table, from the tables init_one() filled (9 entries for 2 types: refilled each call)
  for (int i = 1; i < ntp1; i++)
    for (int j = 1; j < ntp1; j++) param[i * ntp1 + j] = {cutsq[i][j], dcut[i][j], kel[i][j], 0.0};
  param[ntp1 * ntp1] = {-1.0, 0.0, 0.0, 0.0};  // the compact list's padding: r^2 < -1 never holds
  const int hertz = (alpha == 2.5);
#ifdef __SSE2__
  if (packed_kernel) {
    if (evflag) {  // global tallies, newton on (checked above)
      if (hertz) eval_packed<1, 1, 1>();
      else eval_packed<0, 1, 1>();
    } else if (force->newton_pair) {  // the packed kernel's pair loop on the compact list
      // made again at each list build, and when the constants changed (fix adapt may change
      // the tables that extract() gives): the copy holds each pair's constants
      if (neighbor->ncalls != rows_ncalls || list != rows_list ||
          memcmp(param, rows_param, sizeof(Param) * ntp1 * ntp1) != 0)
        build_rows();
      if (hertz) eval_rows<1>();
      else eval_rows<0>();
    } else {
      if (hertz) eval_packed<1, 0, 0>();
      else eval_packed<0, 0, 0>();
    }
    return;
  }
#endif
  const int blocked = kernel == BLOCKED || (kernel == AUTO && atom->nlocal + atom->nghost >= NBLOCKED);
  if (!blocked) {  // small: the scalar kernel, same bits
    if (hertz) eval<1, 0, 0>();
    else eval<0, 0, 0>();
    return;
  }
  if (force->newton_pair) {
    if (hertz) eval_blocks<1, 1>();
    else eval_blocks<0, 1>();
  } else {
    if (hertz) eval_blocks<1, 0>();
    else eval_blocks<0, 0>();
  }
}

template <int HERTZ, int NEWTON> void PairBagnold::eval_blocks()
{
  const double *const x = atom->x[0];  // n x 3 contiguous doubles
  const double *const v = atom->v[0];
  double *const f = atom->f[0];
  const int *const type = atom->type;
  const int nlocal = atom->nlocal;
  const int inum = list->inum;
  const int *const ilist = list->ilist;
  const int *const numneigh = list->numneigh;
  int *const *const firstneigh = list->firstneigh;
  const double kdamp = kd;
  const Param *const table = param;
  const int nt = ntp1;
  // the block: pairs in contact of a few rows of the list, one base pointer and fixed offsets
  double *const __restrict B = buf;
  int *const __restrict I = ibuf;
  long n = 0, nrow = 0;  // 64-bit indices: no sign extension in the loops

  // compute, then scatter: each row's forces in the reference kernel's order (f[j] per pair in
  // list order, f[i] at the end of its row)
  auto flush = [&]() {
    contact_forces<HERTZ>((int) n, kdamp, B + RSQ * STRIDE, B + VDOT * STRIDE, B + D * STRIDE,
                          B + K * STRIDE, B + FP * STRIDE);
    long m = 0;
    for (long r = 0; r < nrow; r++) {
      const long i = I[ROWI * STRIDE + r], end = I[ROWEND * STRIDE + r];
#ifdef __SSE2__
      __m128d fi = _mm_setzero_pd();  // (fxi, fyi): the same adds as two scalars
      for (; m < end; m++) {
        const long j = I[J * STRIDE + m];
        const __m128d df = _mm_mul_pd(_mm_load_pd(B + DEL * STRIDE + 2 * m), _mm_set1_pd(B[FP * STRIDE + m]));
        fi = _mm_add_pd(fi, df);
        if (NEWTON || j < nlocal) _mm_storeu_pd(f + 3 * j, _mm_sub_pd(_mm_loadu_pd(f + 3 * j), df));
      }
      _mm_storeu_pd(f + 3 * i, _mm_add_pd(_mm_loadu_pd(f + 3 * i), fi));
#else
      double fxi = 0.0, fyi = 0.0;
      for (; m < end; m++) {
        const long j = I[J * STRIDE + m];
        const double fp = B[FP * STRIDE + m];
        const double dfx = B[DEL * STRIDE + 2 * m] * fp, dfy = B[DEL * STRIDE + 2 * m + 1] * fp;
        fxi += dfx;
        fyi += dfy;
        if (NEWTON || j < nlocal) {
          f[3 * j] -= dfx;
          f[3 * j + 1] -= dfy;
        }
      }
      f[3 * i] += fxi;
      f[3 * i + 1] += fyi;
#endif
    }
    n = nrow = 0;
  };

  for (int ii = 0; ii < inum; ii++) {
    const int i = ilist[ii];
    const int jnum = numneigh[i];
    if (jnum > BLOCK)
      error->one(FLERR, "pair bagnold: {} neighbours of one atom (at most {})", jnum, BLOCK);
    if (n + jnum > BLOCK || nrow == BLOCK) flush();
    const Param *const pi = table + type[i] * nt;
    const int *const jlist = firstneigh[i];
    // gather: every neighbour is written, only pairs in contact advance n (no branch)
#ifdef __SSE2__
    const __m128d xi = _mm_loadu_pd(x + 3 * i), vi = _mm_loadu_pd(v + 3 * i);
    for (int jj = 0; jj < jnum; jj++) {
      const long j = jlist[jj] & NEIGHMASK;
      const __m128d del = _mm_sub_pd(xi, _mm_loadu_pd(x + 3 * j));      // (delx, dely)
      const __m128d sq = _mm_mul_pd(del, del);                           // delx^2, dely^2
      const __m128d dv = _mm_mul_pd(_mm_sub_pd(vi, _mm_loadu_pd(v + 3 * j)), del);
      const __m128d sums = _mm_add_pd(_mm_unpacklo_pd(sq, dv), _mm_unpackhi_pd(sq, dv));
      const double rsq = _mm_cvtsd_f64(sums);                            // (rsq, vdot)
      const Param &p = pi[type[j]];
      _mm_store_pd(B + DEL * STRIDE + 2 * n, del);
      _mm_storel_pd(B + RSQ * STRIDE + n, sums);
      _mm_storeh_pd(B + VDOT * STRIDE + n, sums);
      B[D * STRIDE + n] = p.d;
      B[K * STRIDE + n] = p.k;
      I[J * STRIDE + n] = (int) j;
      n += (rsq < p.dsq);
    }
#else
    const double xi = x[3 * i], yi = x[3 * i + 1];
    const double vxi = v[3 * i], vyi = v[3 * i + 1];
    for (int jj = 0; jj < jnum; jj++) {
      const long j = jlist[jj] & NEIGHMASK;
      const double delx = xi - x[3 * j];
      const double dely = yi - x[3 * j + 1];
      const double rsq = delx * delx + dely * dely;
      const Param &p = pi[type[j]];
      B[DEL * STRIDE + 2 * n] = delx;
      B[DEL * STRIDE + 2 * n + 1] = dely;
      B[RSQ * STRIDE + n] = rsq;
      B[VDOT * STRIDE + n] = (vxi - v[3 * j]) * delx + (vyi - v[3 * j + 1]) * dely;
      B[D * STRIDE + n] = p.d;
      B[K * STRIDE + n] = p.k;
      I[J * STRIDE + n] = (int) j;
      n += (rsq < p.dsq);
    }
#endif
    I[ROWI * STRIDE + nrow] = i;
    I[ROWEND * STRIDE + nrow] = (int) n;
    nrow++;
  }
  flush();
}

double *PairBagnold::records_for(int n)
{
  // (a build without SSE2 has no packed kernel: packed stays null, so never any records)
  if (!packed || n > npacked) return nullptr;
  return (double *) (((uintptr_t) packed + 63) & ~(uintptr_t) 63);
}

#ifdef __SSE2__

const double *PairBagnold::pack()
{
  // each atom's (x, y, vx, vy) in one 32-byte record, so a neighbour's position and velocity are
  // two aligned 16-byte loads from one cache line (atom->x and atom->v are n x 3 rows, 24 bytes
  // apart). The local atoms' records are fix bagnold/nve's where its position update of this
  // step wrote them and nothing moved the atoms since: no list build on this step (exchange,
  // sort and the periodic remap of x and v come with one), not a setup (a run's first force
  // computation, after whatever changed x or v between runs)
  const int nlocal = atom->nlocal, nall = nlocal + atom->nghost;
  int first = 0;
  if (local_step == update->ntimestep && !update->setupflag && neighbor->ago != 0 && nall <= npacked) {
    first = nlocal;
    records_used++;
  }
  local_step = -1;
  if (nall > npacked) {
    npacked = nall + nall / 8 + 64;
    memory->sfree(packed);
    packed = (double *) memory->smalloc(sizeof(double) * 4 * npacked + 64, "pair:packed");
  }
  double *const P = (double *) (((uintptr_t) packed + 63) & ~(uintptr_t) 63);  // 64-byte aligned
  pack_records(nall - first, atom->x[0] + 3 * first, atom->v[0] + 3 * first, P + 4 * first);
  return P;
}

template <int HERTZ, int NEWTON, int TALLY> void PairBagnold::eval_packed()
{
  // one pass over the list, as the reference kernel, on the packed copy of x and v
  const double *const P = pack();
  double *const f = atom->f[0];
  const int *const type = atom->type;
  const int nlocal = atom->nlocal;
  const int inum = list->inum;
  const int *const ilist = list->ilist;
  const int *const numneigh = list->numneigh;
  int *const *const firstneigh = list->firstneigh;
  const __m128d mkd = _mm_set1_pd(-kd);
  const Param *const table = param;
  const int nt = ntp1;
  // TALLY: the sums of the reference kernel's ev_tally (newton on: whole pairs) and of its
  // dissipative virial, term by term, in list order; lanes out of contact add +0
  const int etally = TALLY && eflag_global, vtally = TALLY && vflag_global;
  const __m128d inva = _mm_set1_pd(1.0 / alpha);
  double eng = 0.0, vir0 = 0.0, vir1 = 0.0, vir3 = 0.0;
  double vd0 = 0.0, vd1 = 0.0, vd3 = 0.0, ncontact = 0.0;
  auto add2 = [](double &acc, __m128d lanes) {  // lane a, then lane b
    acc += _mm_cvtsd_f64(lanes);
    acc += _mm_cvtsd_f64(_mm_unpackhi_pd(lanes, lanes));
  };

  for (int ii = 0; ii < inum; ii++) {
    const long i = ilist[ii];
    const __m128d xi = _mm_load_pd(P + 4 * i), vi = _mm_load_pd(P + 4 * i + 2);
    const Param *const pi = table + type[i] * nt;
    const int *const jlist = firstneigh[i];
    const int jnum = numneigh[i];
    __m128d fi = _mm_setzero_pd();  // (fxi, fyi): the same adds as two scalars
    int jj = 0;
    // two neighbours at a time (a, b), branch-free: both lanes' square roots and divisions in one
    // instruction each, the force masked to +0 out of contact (f - (+-0) and fi + (+-0) leave the
    // sums as they are), the adds into fi and f[j] in list order as in the reference kernel
    for (; jj + 1 < jnum; jj += 2) {
      const long ja = jlist[jj] & NEIGHMASK, jb = jlist[jj + 1] & NEIGHMASK;
      const __m128d da = _mm_sub_pd(xi, _mm_load_pd(P + 4 * ja));  // (delx, dely) of a
      const __m128d db = _mm_sub_pd(xi, _mm_load_pd(P + 4 * jb));
      const __m128d wa = _mm_mul_pd(_mm_sub_pd(vi, _mm_load_pd(P + 4 * ja + 2)), da);
      const __m128d wb = _mm_mul_pd(_mm_sub_pd(vi, _mm_load_pd(P + 4 * jb + 2)), db);
      const __m128d sa = _mm_mul_pd(da, da), sb = _mm_mul_pd(db, db);
      const __m128d rsq = _mm_add_pd(_mm_unpacklo_pd(sa, sb), _mm_unpackhi_pd(sa, sb));   // (a, b)
      const __m128d vdot = _mm_add_pd(_mm_unpacklo_pd(wa, wb), _mm_unpackhi_pd(wa, wb));  // (a, b)
      const Param &qa = pi[type[ja]], &qb = pi[type[jb]];
      const __m128d in = _mm_cmplt_pd(rsq, _mm_set_pd(qb.dsq, qa.dsq));
      const __m128d r = _mm_sqrt_pd(rsq);
      const __m128d delta = _mm_sub_pd(_mm_set_pd(qb.d, qa.d), r);
      __m128d fmag = _mm_mul_pd(_mm_set_pd(qb.k, qa.k), delta);
      if (HERTZ) fmag = _mm_mul_pd(fmag, _mm_sqrt_pd(_mm_max_pd(delta, _mm_setzero_pd())));
      const __m128d fel = _mm_div_pd(fmag, r);
      const __m128d fdis = _mm_div_pd(_mm_mul_pd(mkd, vdot), rsq);
      const __m128d fp = _mm_and_pd(in, _mm_add_pd(fel, fdis));
      if (TALLY) {
        const __m128d dx = _mm_unpacklo_pd(da, db), dy = _mm_unpackhi_pd(da, db);  // (a, b)
        if (etally) add2(eng, _mm_and_pd(in, _mm_mul_pd(_mm_mul_pd(inva, fmag), delta)));
        if (vtally) {
          add2(vir0, _mm_and_pd(in, _mm_mul_pd(_mm_mul_pd(dx, dx), fel)));
          add2(vir1, _mm_and_pd(in, _mm_mul_pd(_mm_mul_pd(dy, dy), fel)));
          add2(vir3, _mm_and_pd(in, _mm_mul_pd(_mm_mul_pd(dx, dy), fel)));
        }
        const __m128d w = _mm_and_pd(in, fdis);  // half = 1 (newton on)
        add2(vd0, _mm_mul_pd(_mm_mul_pd(w, dx), dx));
        add2(vd1, _mm_mul_pd(_mm_mul_pd(w, dy), dy));
        add2(vd3, _mm_mul_pd(_mm_mul_pd(w, dx), dy));
        add2(ncontact, _mm_and_pd(in, _mm_set1_pd(1.0)));
      }
      const __m128d dfa = _mm_mul_pd(da, _mm_unpacklo_pd(fp, fp));
      const __m128d dfb = _mm_mul_pd(db, _mm_unpackhi_pd(fp, fp));
      fi = _mm_add_pd(_mm_add_pd(fi, dfa), dfb);
      if (NEWTON || ja < nlocal) _mm_storeu_pd(f + 3 * ja, _mm_sub_pd(_mm_loadu_pd(f + 3 * ja), dfa));
      if (NEWTON || jb < nlocal) _mm_storeu_pd(f + 3 * jb, _mm_sub_pd(_mm_loadu_pd(f + 3 * jb), dfb));
    }
    // the last one of an odd row, scalar and with a branch: as lane a of the pair loop with a
    // masked lane b it measured 1.26 against 1.36x the previous path (benchmarks/kernels.py)
    if (jj < jnum) {
      const long j = jlist[jj] & NEIGHMASK;
      const __m128d del = _mm_sub_pd(xi, _mm_load_pd(P + 4 * j));
      const __m128d sq = _mm_mul_pd(del, del);
      const double rsq = _mm_cvtsd_f64(_mm_add_sd(sq, _mm_unpackhi_pd(sq, sq)));
      const Param &p = pi[type[j]];
      if (rsq < p.dsq) {
        const __m128d dv = _mm_mul_pd(_mm_sub_pd(vi, _mm_load_pd(P + 4 * j + 2)), del);
        const __m128d vdot = _mm_add_sd(dv, _mm_unpackhi_pd(dv, dv));
        const double r = std::sqrt(rsq);
        const double delta = p.d - r;
        const double fmag = HERTZ ? p.k * delta * std::sqrt(delta) : p.k * delta;
        const double fel = fmag / r;
        const double fdis = _mm_cvtsd_f64(_mm_div_sd(_mm_mul_sd(mkd, vdot), _mm_set_sd(rsq)));
        const __m128d df = _mm_mul_pd(del, _mm_set1_pd(fel + fdis));
        fi = _mm_add_pd(fi, df);
        if (NEWTON || j < nlocal) _mm_storeu_pd(f + 3 * j, _mm_sub_pd(_mm_loadu_pd(f + 3 * j), df));
        if (TALLY) {
          const double delx = _mm_cvtsd_f64(del), dely = _mm_cvtsd_f64(_mm_unpackhi_pd(del, del));
          if (etally) eng += 1.0 / alpha * fmag * delta;
          if (vtally) {
            vir0 += delx * delx * fel;
            vir1 += dely * dely * fel;
            vir3 += delx * dely * fel;
          }
          vd0 += fdis * delx * delx;
          vd1 += fdis * dely * dely;
          vd3 += fdis * delx * dely;
          ncontact += 1.0;
        }
      }
    }
    _mm_storeu_pd(f + 3 * i, _mm_add_pd(_mm_loadu_pd(f + 3 * i), fi));
  }
  if (TALLY) {  // as ev_tally and PairBagnoldRef::eval leave them
    eng_vdwl += eng;
    virial[0] += vir0;
    virial[1] += vir1;
    virial[3] += vir3;
    for (int k = 0; k < nextra; k++) pvector[k] = 0.0;
    pvector[0] += vd0;
    pvector[1] += vd1;
    pvector[3] += vd3;
    pvector[6] += ncontact;
  }
}
#endif
