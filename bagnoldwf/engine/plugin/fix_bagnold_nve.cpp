/* fix bagnold/nve: see fix_bagnold_nve.h. */

#include "fix_bagnold_nve.h"

#include "atom.h"
#include "domain.h"
#include "error.h"
#include "force.h"
#include "comm.h"
#include "group.h"
#include "memory.h"
#include "modify.h"
#include "neighbor.h"
#include "output.h"
#include "pair_bagnold.h"
#include "pair.h"
#include "update.h"

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#ifdef __SSE2__
#include <emmintrin.h>
#endif

using namespace LAMMPS_NS;
using namespace FixConst;

namespace {

// x, v and f as n x 3 contiguous doubles; the z components are left alone. Each (x, y) pair is
// one 16-byte SSE2 operation: the multiplies and adds of fix nve, component by component, so the
// same bits. (The compiler's own vectorisation of these stride-3 loops shuffled and stalled on
// partial stores: 11 ns per atom against 3 on an AMD EPYC, /tmp microbenchmark of issue 14.)
#ifdef __SSE2__
// Both loops cloned: a CPU with AVX2 runs them VEX-encoded (three-operand forms, no register
// copies), the others as built (x86-64-v2); the same operations, so the same bits.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define BAGNOLD_NVE_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define BAGNOLD_NVE_CLONES
#endif

// AFFINE (1: the box changes by its tilt alone; 2: any 2D change): also, from x after the drift,
// the bounding box of the non-affine displacements na = (x - xh) - B (xh - c), B = aff[0..2] as
// (B00, B01, B11), c = aff[3..4]; out: -min na_x, -min na_y, max na_x, max na_y.
// TWICE: the previous step's final kick first (v += dtfm f with the same f; the two adds in
// their order, so the bits of two loops)
// REC: also each atom's packed record (x, y, vx, vy) for pair bagnold, into rec (64-byte aligned)
template <int AFFINE, int TWICE, int REC>
BAGNOLD_NVE_CLONES void kick_drift(int n, double dtv, double *__restrict x, double *__restrict v,
                                   const double *__restrict f, const double *__restrict dtfm,
                                   const double *__restrict xhold, const double *aff, double *out,
                                   double *__restrict rec)
{
  const __m128d tv = _mm_set1_pd(dtv);
  const double inf = std::numeric_limits<double>::infinity();
  __m128d mn = _mm_set1_pd(inf), mx = _mm_set1_pd(-inf);
  __m128d col0 = _mm_setzero_pd(), col1 = col0, c = col0;
  if (AFFINE) {
    col0 = _mm_set_pd(0.0, aff[0]);
    col1 = _mm_set_pd(aff[2], aff[1]);
    c = _mm_set_pd(aff[4], aff[3]);
  }
  for (int i = 0; i < n; i++) {
    const __m128d kf = _mm_mul_pd(_mm_load1_pd(dtfm + i), _mm_loadu_pd(f + 3 * i));
    __m128d vi = _mm_loadu_pd(v + 3 * i);
    if (TWICE) vi = _mm_add_pd(vi, kf);
    vi = _mm_add_pd(vi, kf);
    _mm_storeu_pd(v + 3 * i, vi);
    const __m128d xi = _mm_add_pd(_mm_loadu_pd(x + 3 * i), _mm_mul_pd(tv, vi));
    _mm_storeu_pd(x + 3 * i, xi);
    if (REC) {
      _mm_store_pd(rec + 4 * i, xi);
      _mm_store_pd(rec + 4 * i + 2, vi);
    }
    if (AFFINE) {
      const __m128d xh = _mm_loadu_pd(xhold + 2 * i);
      const __m128d p = _mm_sub_pd(xh, c);
      __m128d u = _mm_mul_pd(col1, _mm_unpackhi_pd(p, p));
      if (AFFINE == 2) u = _mm_add_pd(_mm_mul_pd(col0, _mm_unpacklo_pd(p, p)), u);
      const __m128d na = _mm_sub_pd(_mm_sub_pd(xi, xh), u);
      mn = _mm_min_pd(mn, na);
      mx = _mm_max_pd(mx, na);
    }
  }
  if (AFFINE) {
    double a[2], b[2];
    _mm_storeu_pd(a, mn);
    _mm_storeu_pd(b, mx);
    out[0] = -a[0];
    out[1] = -a[1];
    out[2] = b[0];
    out[3] = b[1];
  }
}

BAGNOLD_NVE_CLONES void kick(int n, double *__restrict v, const double *__restrict f,
                             const double *__restrict dtfm)
{
  for (int i = 0; i < n; i++) {
    _mm_storeu_pd(v + 3 * i, _mm_add_pd(_mm_loadu_pd(v + 3 * i), _mm_mul_pd(_mm_load1_pd(dtfm + i), _mm_loadu_pd(f + 3 * i))));
  }
}
#else
template <int AFFINE, int TWICE, int REC>
void kick_drift(int n, double dtv, double *__restrict x, double *__restrict v,
                const double *__restrict f, const double *__restrict dtfm,
                const double *__restrict xhold, const double *aff, double *out,
                double *__restrict rec)
{
  const double inf = std::numeric_limits<double>::infinity();
  double mnx = inf, mny = inf, mxx = -inf, mxy = -inf;
  for (int i = 0; i < n; i++) {
    if (TWICE) {
      v[3 * i] += dtfm[i] * f[3 * i];
      v[3 * i + 1] += dtfm[i] * f[3 * i + 1];
    }
    v[3 * i] += dtfm[i] * f[3 * i];
    v[3 * i + 1] += dtfm[i] * f[3 * i + 1];
    x[3 * i] += dtv * v[3 * i];
    x[3 * i + 1] += dtv * v[3 * i + 1];
    if (REC) {
      rec[4 * i] = x[3 * i];
      rec[4 * i + 1] = x[3 * i + 1];
      rec[4 * i + 2] = v[3 * i];
      rec[4 * i + 3] = v[3 * i + 1];
    }
    if (AFFINE) {
      const double px = xhold[2 * i] - aff[3], py = xhold[2 * i + 1] - aff[4];
      const double nx = (x[3 * i] - xhold[2 * i]) - (aff[0] * px + aff[1] * py);
      const double ny = (x[3 * i + 1] - xhold[2 * i + 1]) - aff[2] * py;
      mnx = nx < mnx ? nx : mnx;
      mny = ny < mny ? ny : mny;
      mxx = nx > mxx ? nx : mxx;
      mxy = ny > mxy ? ny : mxy;
    }
  }
  if (AFFINE) {
    out[0] = -mnx;
    out[1] = -mny;
    out[2] = mxx;
    out[3] = mxy;
  }
}

void kick(int n, double *__restrict v, const double *__restrict f,
          const double *__restrict dtfm)
{
  for (int i = 0; i < n; i++) {
    v[3 * i] += dtfm[i] * f[3 * i];
    v[3 * i + 1] += dtfm[i] * f[3 * i + 1];
  }
}
#endif

template <int AFFINE>
void kick_drift_n(int twice, int n, double dtv, double *x, double *v, const double *f,
                  const double *dtfm, const double *xhold, const double *aff, double *out,
                  double *rec)
{
  if (twice) {
    if (rec) kick_drift<AFFINE, 1, 1>(n, dtv, x, v, f, dtfm, xhold, aff, out, rec);
    else kick_drift<AFFINE, 1, 0>(n, dtv, x, v, f, dtfm, xhold, aff, out, rec);
  } else {
    if (rec) kick_drift<AFFINE, 0, 1>(n, dtv, x, v, f, dtfm, xhold, aff, out, rec);
    else kick_drift<AFFINE, 0, 0>(n, dtv, x, v, f, dtfm, xhold, aff, out, rec);
  }
}

}  // namespace

FixBagnoldNVE::FixBagnoldNVE(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg), dtv(0.0), dtf(0.0), affine(0), dtfm(nullptr), xhold(nullptr), maxhold(0), lastbuild(-1),
    nbuilds(0), saved_once(-1), deferred(0), fold(1), nfolded(0), records_ok(1), records(nullptr)
{
  if (narg != 3 && !(narg == 5 && strcmp(arg[3], "rebuild") == 0))
    error->all(FLERR, "Illegal fix bagnold/nve command: expected fix ID all bagnold/nve [rebuild lammps|affine]");
  if (narg == 5) {
    if (strcmp(arg[4], "affine") == 0) affine = 1;
    else if (strcmp(arg[4], "lammps") != 0)
      error->all(FLERR, "fix bagnold/nve: rebuild must be lammps or affine, not {}", arg[4]);
  }
  if (igroup != 0) error->all(FLERR, "fix bagnold/nve is for group all only");
  if (const char *e = getenv("BAGNOLDWF_NO_FOLD")) fold = !(e[0] && strcmp(e, "0") != 0);
  if (const char *e = getenv("BAGNOLDWF_NO_RECORDS")) records_ok = !(e[0] && strcmp(e, "0") != 0);
  if (domain->dimension != 2) error->all(FLERR, "fix bagnold/nve is for 2D systems only");
  if (!atom->rmass_flag) error->all(FLERR, "fix bagnold/nve needs per-atom masses (atom_style sphere)");
  time_integrate = 1;
  scalar_flag = 1;  // f_ID: the builds this fix asked for
  vector_flag = 1;  // f_ID[1]: the final kicks folded into the next step's first; f_ID[2]: the
  size_vector = 2;  // force computations that took the local records this fix wrote
  global_freq = 1;
  extscalar = 0;
  extvector = 0;
  if (affine) {
    force_reneighbor = 1;
    next_reneighbor = -1;
  }
  h0[0] = h0[1] = h0[2] = c0[0] = c0[1] = 0.0;
}

FixBagnoldNVE::~FixBagnoldNVE()
{
  // LAMMPS checks again without this fix (at LAMMPS' end the neighbor class goes first)
  if (neighbor && saved_once >= 0) neighbor->build_once = saved_once;
  memory->destroy(dtfm);
  memory->destroy(xhold);
}

int FixBagnoldNVE::setmask()
{
  return INITIAL_INTEGRATE | FINAL_INTEGRATE | POST_NEIGHBOR;
}

void FixBagnoldNVE::init()
{
  deferred = 0;  // post_run() did a deferred kick; an error that ended a run leaves none to do
  // the fixes whose end_of_step may read v (every one but fix deform, which changes the box
  // only: with remap v the velocities change in Domain::pbc, at a build, after the next kick)
  readers.clear();
  int movers = 0;  // fixes that may change x or v between the position update and the forces
  for (int i = 0; i < modify->nfix; i++) {
    if ((modify->fmask[i] & END_OF_STEP) && strcmp(modify->fix[i]->style, "deform") != 0)
      readers.push_back(modify->fix[i]);
    if ((modify->fmask[i] & (POST_INTEGRATE | PRE_FORCE)) ||
        ((modify->fmask[i] & INITIAL_INTEGRATE) && modify->fix[i] != this))
      movers++;
  }
  // pair bagnold's packed records of the local atoms, written here: where pair bagnold is the
  // pair style and no other fix may move atoms between this update and the forces (another
  // time integrator, post_integrate, pre_force; pre_exchange and pre_neighbor come with a build,
  // where the pair packs all)
  records = nullptr;
  if (records_ok && movers == 0 && force->pair && strcmp(force->pair_style, "bagnold") == 0)
    records = dynamic_cast<PairBagnold *>(force->pair);
  dtv = update->dt;
  dtf = 0.5 * update->dt * force->ftm2v;  // as fix nve
  if (!affine) return;
  // a run: LAMMPS' own distance check off (its builds come from next_reneighbor here), also in
  // a later `run N pre no` (no init); a minimisation (no position update here): LAMMPS checks
  // as it was told; the setting comes back when the fix goes
  if (saved_once < 0) saved_once = neighbor->build_once;  // init() may come more than once
  neighbor->build_once = update->whichflag == 1 ? 1 : saved_once;
  if (update->whichflag == 1 && (!neighbor->dist_check || neighbor->every != 1 || neighbor->delay != 0))
    error->all(FLERR, "fix bagnold/nve rebuild affine needs neigh_modify delay 0 every 1 check yes");
  if (update->whichflag == 1 && !force->pair)
    error->all(FLERR, "fix bagnold/nve rebuild affine needs a pair style (its cutoff)");
}

void FixBagnoldNVE::reset_dt()
{
  init();
  fill_dtfm();
}

void FixBagnoldNVE::fill_dtfm()
{
  // dtf / m_i of each local atom, fix nve's expression: the same bits as computing it in each
  // half step; the atoms change order (sort, exchange) only at a build, so it is redone there
  const int n = atom->nlocal;
  if (atom->nmax > maxhold) {  // xhold: the positions of the last build (rebuild affine only)
    maxhold = atom->nmax;
    memory->destroy(dtfm);
    memory->destroy(xhold);
    memory->create(dtfm, maxhold, "bagnold/nve:dtfm");
    if (affine) memory->create(xhold, 2 * maxhold, "bagnold/nve:xhold");
  }
  const double *const rmass = atom->rmass;
  for (int i = 0; i < n; i++) dtfm[i] = dtf / rmass[i];
}

void FixBagnoldNVE::setup_post_neighbor()
{
  post_neighbor();
}

void FixBagnoldNVE::post_neighbor()
{
  fill_dtfm();
  if (!affine) return;
  // the positions and the box of this build
  const int n = atom->nlocal;
  const double *const x = atom->x[0];
  for (int i = 0; i < n; i++) {
    xhold[2 * i] = x[3 * i];
    xhold[2 * i + 1] = x[3 * i + 1];
  }
  h0[0] = domain->xprd;
  h0[1] = domain->yprd;
  h0[2] = domain->xy;
  c0[0] = 0.5 * (domain->boxlo[0] + domain->boxhi[0] + domain->xy);  // the box centre
  c0[1] = 0.5 * (domain->boxlo[1] + domain->boxhi[1]);
  lastbuild = update->ntimestep;
}

double FixBagnoldNVE::compute_scalar()
{
  return static_cast<double>(nbuilds);
}

double FixBagnoldNVE::compute_vector(int i)
{
  if (i == 0) return static_cast<double>(nfolded);
  // the pair of the last init(), if it is still the pair style (a pair_style command between
  // runs replaces it)
  const bool live = records && force->pair == static_cast<Pair *>(records);
  return live ? static_cast<double>(records->records_used) : 0.0;
}

void FixBagnoldNVE::post_run()
{
  // a run that stopped before its last step (timer timeout) after a step whose final kick was
  // left to the next: do it now, with that step's forces (Verlet::cleanup, before anything
  // changes f), so v is whole after every run
  if (!deferred) return;
  deferred = 0;
  if (atom->nlocal) kick(atom->nlocal, atom->v[0], atom->f[0], dtfm);
}

void FixBagnoldNVE::initial_integrate(int /*vflag*/)
{
  const int n = atom->nlocal;
  const int twice = deferred;
  deferred = 0;
  double *const rec = records ? records->records_for(n) : nullptr;
  if (rec) records->records_written(update->ntimestep);
  if (!affine) {
    if (n) kick_drift_n<0>(twice, n, dtv, atom->x[0], atom->v[0], atom->f[0], dtfm, nullptr, nullptr, nullptr, rec);
    return;
  }
  // B = (h - h0) h0^-1, the affine displacement per unit position since the build (2D, upper
  // triangular): columns (B00, 0) and (B01, B11)
  const double lx = domain->xprd, ly = domain->yprd, xy = domain->xy;
  double aff[5];
  aff[0] = (lx - h0[0]) / h0[0];
  aff[1] = ((xy - h0[2]) - (lx - h0[0]) * h0[2] / h0[0]) / h0[1];
  aff[2] = (ly - h0[1]) / h0[1];
  aff[3] = c0[0];
  aff[4] = c0[1];
  const double inf = std::numeric_limits<double>::infinity();
  double loc[4] = {-inf, -inf, -inf, -inf}, all[4];
  if (n) {
    double *x = atom->x[0], *v = atom->v[0];
    const double *f = atom->f[0];
    if (aff[0] == 0.0 && aff[2] == 0.0) kick_drift_n<1>(twice, n, dtv, x, v, f, dtfm, xhold, aff, loc, rec);
    else kick_drift_n<2>(twice, n, dtv, x, v, f, dtfm, xhold, aff, loc, rec);
  }
  MPI_Allreduce(loc, all, 4, MPI_DOUBLE, MPI_MAX, world);
  // D: the diagonal of the bounding box of the non-affine displacements
  const double wx = all[2] + all[0], wy = all[3] + all[1];
  const double D = sqrt(wx * wx + wy * wy);
  // |I - h0 h^-1| (Frobenius): entries 1 - lx0/lx, (lx0 xy / lx - xy0) / ly, 1 - ly0/ly
  const double a00 = 1.0 - h0[0] / lx, a01 = (h0[0] * xy / lx - h0[2]) / ly, a11 = 1.0 - h0[1] / ly;
  const double a = sqrt(a00 * a00 + a01 * a01 + a11 * a11);
  const double cut = force->pair->cutforce, skin = neighbor->skin;
  // no atom may have moved more than half the narrowest subdomain (its perpendicular widths, as
  // Comm::setup measures them): |d| <= |na| + |B| |xh - c|, |xh - c| at most the half diagonal
  // of the box at the build (the atoms were in it)
  const double *hi = domain->h_inv;
  const double wxs = 1.0 / (sqrt(hi[0] * hi[0] + hi[5] * hi[5] + hi[4] * hi[4]) * comm->procgrid[0]);
  const double wys = 1.0 / (sqrt(hi[1] * hi[1] + hi[3] * hi[3]) * comm->procgrid[1]);
  const double half = 0.5 * (wxs < wys ? wxs : wys);
  const double nax = all[0] > all[2] ? all[0] : all[2], nay = all[1] > all[3] ? all[1] : all[3];
  const double px = 0.5 * (h0[0] + fabs(h0[2])), py = 0.5 * h0[1];
  const double b = sqrt(aff[0] * aff[0] + aff[1] * aff[1] + aff[2] * aff[2]);
  const double dmax = sqrt(nax * nax + nay * nay) + b * sqrt(px * px + py * py);
  if (D + a * (cut + D) >= skin || dmax >= half) {
    next_reneighbor = update->ntimestep;  // Neighbor::decide() builds on this step
    nbuilds++;
    if (update->ntimestep - lastbuild == 1) neighbor->ndanger++;  // as LAMMPS counts them
  }
}

bool FixBagnoldNVE::v_read_after(bigint step) const
{
  // v is read before the next step's first kick: on the run's last step, an output step (thermo,
  // dump, restart: Output::next), or where an end_of_step fix other than fix deform runs
  // (Modify::end_of_step calls fix i when step % nevery == 0)
  if (step >= update->laststep || step == output->next) return true;
  for (const Fix *fx : readers)
    if (step % fx->nevery == 0) return true;
  return false;
}

void FixBagnoldNVE::final_integrate()
{
  const int n = atom->nlocal;
  if (records) records->records_stale();  // v changes now, or the next step's first kick changes it
  if (fold && !v_read_after(update->ntimestep)) {
    deferred = 1;  // the next step's first kick does this one with it (kick_drift TWICE)
    nfolded++;
    return;
  }
  if (n == 0) return;
  kick(n, atom->v[0], atom->f[0], dtfm);
}
