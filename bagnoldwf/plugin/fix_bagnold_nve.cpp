/* fix bagnold/nve: see fix_bagnold_nve.h. */

#include "fix_bagnold_nve.h"

#include "atom.h"
#include "domain.h"
#include "error.h"
#include "force.h"
#include "group.h"
#include "memory.h"
#include "neighbor.h"
#include "update.h"

#include <cmath>
#include <cstring>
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
// CHECK: also the displacement of each atom since the last build against the trigger, as
// Neighbor::check_distance computes it (delx^2 + dely^2 + delz^2 with delz = 0 in 2D)
template <int CHECK>
int kick_drift(int n, double dtf, double dtv, double *__restrict x, double *__restrict v,
               const double *__restrict f, const double *__restrict rmass,
               const double *__restrict xhold, double deltasq)
{
  const __m128d tv = _mm_set1_pd(dtv);
  int flag = 0;
  for (int i = 0; i < n; i++) {
    const __m128d dtfm = _mm_set1_pd(dtf / rmass[i]);
    const __m128d vi = _mm_add_pd(_mm_loadu_pd(v + 3 * i), _mm_mul_pd(dtfm, _mm_loadu_pd(f + 3 * i)));
    _mm_storeu_pd(v + 3 * i, vi);
    const __m128d xi = _mm_add_pd(_mm_loadu_pd(x + 3 * i), _mm_mul_pd(tv, vi));
    _mm_storeu_pd(x + 3 * i, xi);
    if (CHECK) {
      const __m128d d = _mm_sub_pd(xi, _mm_loadu_pd(xhold + 2 * i));
      const __m128d sq = _mm_mul_pd(d, d);
      flag |= _mm_cvtsd_f64(_mm_add_sd(sq, _mm_unpackhi_pd(sq, sq))) + 0.0 > deltasq;
    }
  }
  return flag;
}

void kick(int n, double dtf, double *__restrict v, const double *__restrict f,
          const double *__restrict rmass)
{
  for (int i = 0; i < n; i++) {
    const __m128d dtfm = _mm_set1_pd(dtf / rmass[i]);
    _mm_storeu_pd(v + 3 * i, _mm_add_pd(_mm_loadu_pd(v + 3 * i), _mm_mul_pd(dtfm, _mm_loadu_pd(f + 3 * i))));
  }
}
#else
template <int CHECK>
int kick_drift(int n, double dtf, double dtv, double *__restrict x, double *__restrict v,
               const double *__restrict f, const double *__restrict rmass,
               const double *__restrict xhold, double deltasq)
{
  int flag = 0;
  for (int i = 0; i < n; i++) {
    const double dtfm = dtf / rmass[i];
    v[3 * i] += dtfm * f[3 * i];
    v[3 * i + 1] += dtfm * f[3 * i + 1];
    x[3 * i] += dtv * v[3 * i];
    x[3 * i + 1] += dtv * v[3 * i + 1];
    if (CHECK) {
      const double dx = x[3 * i] - xhold[2 * i], dy = x[3 * i + 1] - xhold[2 * i + 1];
      flag |= dx * dx + dy * dy + 0.0 > deltasq;
    }
  }
  return flag;
}

void kick(int n, double dtf, double *__restrict v, const double *__restrict f,
          const double *__restrict rmass)
{
  for (int i = 0; i < n; i++) {
    const double dtfm = dtf / rmass[i];
    v[3 * i] += dtfm * f[3 * i];
    v[3 * i + 1] += dtfm * f[3 * i + 1];
  }
}
#endif

}  // namespace

FixBagnoldNVE::FixBagnoldNVE(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg), dtv(0.0), dtf(0.0), check(0), boxcheck(0), triggersq(0.0),
    xhold(nullptr), maxhold(0), lastbuild(-1), saved_once(-1)
{
  if (narg != 3 && !(narg == 5 && strcmp(arg[3], "check") == 0))
    error->all(FLERR, "Illegal fix bagnold/nve command: expected fix ID all bagnold/nve [check yes|no]");
  if (narg == 5) {
    if (strcmp(arg[4], "yes") == 0) check = 1;
    else if (strcmp(arg[4], "no") != 0) error->all(FLERR, "fix bagnold/nve: check must be yes or no");
  }
  if (igroup != 0) error->all(FLERR, "fix bagnold/nve is for group all only");
  if (domain->dimension != 2) error->all(FLERR, "fix bagnold/nve is for 2D systems only");
  if (!atom->rmass_flag) error->all(FLERR, "fix bagnold/nve needs per-atom masses (atom_style sphere)");
  time_integrate = 1;
  if (check) {
    force_reneighbor = 1;
    next_reneighbor = -1;
  }
  for (auto &c : corners_hold) c[0] = c[1] = c[2] = 0.0;
  for (int k = 0; k < 3; k++) boxlo_hold[k] = boxhi_hold[k] = 0.0;
}

FixBagnoldNVE::~FixBagnoldNVE()
{
  memory->destroy(xhold);
}

int FixBagnoldNVE::setmask()
{
  return INITIAL_INTEGRATE | FINAL_INTEGRATE | (check ? POST_NEIGHBOR : 0);
}

void FixBagnoldNVE::init()
{
  dtv = update->dt;
  dtf = 0.5 * update->dt * force->ftm2v;  // as fix nve
  if (!check) return;
  // a run: LAMMPS' own distance check off (its builds come from this fix's next_reneighbor);
  // a minimisation (no position update here): LAMMPS checks as it was told
  if (saved_once < 0) saved_once = neighbor->build_once;  // init() may come more than once
  neighbor->build_once = update->whichflag == 1 ? 1 : saved_once;
  if (update->whichflag == 1 && (!neighbor->dist_check || neighbor->every != 1 || neighbor->delay != 0))
    error->all(FLERR, "fix bagnold/nve check yes needs neigh_modify delay 0 every 1 check yes");
  triggersq = 0.25 * neighbor->skin * neighbor->skin;  // as Neighbor::init
  boxcheck = domain->box_change && (domain->xperiodic || domain->yperiodic);
}

void FixBagnoldNVE::post_run()
{
  if (saved_once >= 0) neighbor->build_once = saved_once;  // LAMMPS checks again after the run
  saved_once = -1;
}

void FixBagnoldNVE::reset_dt()
{
  init();
}

void FixBagnoldNVE::setup_post_neighbor()
{
  post_neighbor();
}

void FixBagnoldNVE::post_neighbor()
{
  // what Neighbor::build stores for check_distance: positions, box corners (or bounds)
  const int n = atom->nlocal;
  if (n > maxhold) {
    maxhold = atom->nmax;
    memory->destroy(xhold);
    memory->create(xhold, 2 * maxhold, "bagnold/nve:xhold");
  }
  const double *const x = atom->x[0];
  for (int i = 0; i < n; i++) {
    xhold[2 * i] = x[3 * i];
    xhold[2 * i + 1] = x[3 * i + 1];
  }
  if (boxcheck) {
    if (!domain->triclinic) {
      for (int k = 0; k < 3; k++) {
        boxlo_hold[k] = domain->boxlo[k];
        boxhi_hold[k] = domain->boxhi[k];
      }
    } else {
      domain->box_corners();
      for (int c = 0; c < 8; c++)
        for (int k = 0; k < 3; k++) corners_hold[c][k] = domain->corners[c][k];
    }
  }
  lastbuild = update->ntimestep;
}

double FixBagnoldNVE::trigger_sq()
{
  // Neighbor::check_distance, term by term
  if (!boxcheck) return triggersq;
  double delta, delta1, delta2, delx, dely, delz;
  const double skin = neighbor->skin;
  if (!domain->triclinic) {
    delx = domain->boxlo[0] - boxlo_hold[0];
    dely = domain->boxlo[1] - boxlo_hold[1];
    delz = domain->boxlo[2] - boxlo_hold[2];
    delta1 = sqrt(delx * delx + dely * dely + delz * delz);
    delx = domain->boxhi[0] - boxhi_hold[0];
    dely = domain->boxhi[1] - boxhi_hold[1];
    delz = domain->boxhi[2] - boxhi_hold[2];
    delta2 = sqrt(delx * delx + dely * dely + delz * delz);
  } else {
    domain->box_corners();
    delta1 = delta2 = 0.0;
    for (int c = 0; c < 8; c++) {
      delx = domain->corners[c][0] - corners_hold[c][0];
      dely = domain->corners[c][1] - corners_hold[c][1];
      delz = domain->corners[c][2] - corners_hold[c][2];
      delta = sqrt(delx * delx + dely * dely + delz * delz);
      if (delta > delta1) delta1 = delta;
      else if (delta > delta2) delta2 = delta;
    }
  }
  delta = 0.5 * (skin - (delta1 + delta2));
  if (delta < 0.0) delta = 0.0;
  return delta * delta;
}

void FixBagnoldNVE::initial_integrate(int /*vflag*/)
{
  const int n = atom->nlocal;
  if (!check) {
    if (n) kick_drift<0>(n, dtf, dtv, atom->x[0], atom->v[0], atom->f[0], atom->rmass, nullptr, 0.0);
    return;
  }
  const double deltasq = trigger_sq();
  const int flag =
      n ? kick_drift<1>(n, dtf, dtv, atom->x[0], atom->v[0], atom->f[0], atom->rmass, xhold, deltasq) : 0;
  int flagall;
  MPI_Allreduce(&flag, &flagall, 1, MPI_INT, MPI_MAX, world);
  if (flagall) {
    next_reneighbor = update->ntimestep;  // Neighbor::decide() builds on this step
    if (update->ntimestep - lastbuild == 1) neighbor->ndanger++;  // ago == MAX(every, delay)
  }
}

void FixBagnoldNVE::final_integrate()
{
  const int n = atom->nlocal;
  if (n == 0) return;
  kick(n, dtf, atom->v[0], atom->f[0], atom->rmass);
}
