/* fix bagnold/nve: see fix_bagnold_nve.h. */

#include "fix_bagnold_nve.h"

#include "atom.h"
#include "domain.h"
#include "error.h"
#include "force.h"
#include "group.h"
#include "update.h"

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
void kick_drift(int n, double dtf, double dtv, double *__restrict x, double *__restrict v,
                const double *__restrict f, const double *__restrict rmass)
{
  const __m128d tv = _mm_set1_pd(dtv);
  for (int i = 0; i < n; i++) {
    const __m128d dtfm = _mm_set1_pd(dtf / rmass[i]);
    const __m128d vi = _mm_add_pd(_mm_loadu_pd(v + 3 * i), _mm_mul_pd(dtfm, _mm_loadu_pd(f + 3 * i)));
    _mm_storeu_pd(v + 3 * i, vi);
    _mm_storeu_pd(x + 3 * i, _mm_add_pd(_mm_loadu_pd(x + 3 * i), _mm_mul_pd(tv, vi)));
  }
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
void kick_drift(int n, double dtf, double dtv, double *__restrict x, double *__restrict v,
                const double *__restrict f, const double *__restrict rmass)
{
  for (int i = 0; i < n; i++) {
    const double dtfm = dtf / rmass[i];
    v[3 * i] += dtfm * f[3 * i];
    v[3 * i + 1] += dtfm * f[3 * i + 1];
    x[3 * i] += dtv * v[3 * i];
    x[3 * i + 1] += dtv * v[3 * i + 1];
  }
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
    Fix(lmp, narg, arg), dtv(0.0), dtf(0.0)
{
  if (narg != 3) error->all(FLERR, "Illegal fix bagnold/nve command: expected fix ID all bagnold/nve");
  if (igroup != 0) error->all(FLERR, "fix bagnold/nve is for group all only");
  if (domain->dimension != 2) error->all(FLERR, "fix bagnold/nve is for 2D systems only");
  if (!atom->rmass_flag) error->all(FLERR, "fix bagnold/nve needs per-atom masses (atom_style sphere)");
  time_integrate = 1;
}

int FixBagnoldNVE::setmask()
{
  return INITIAL_INTEGRATE | FINAL_INTEGRATE;
}

void FixBagnoldNVE::init()
{
  dtv = update->dt;
  dtf = 0.5 * update->dt * force->ftm2v;  // as fix nve
}

void FixBagnoldNVE::reset_dt()
{
  init();
}

void FixBagnoldNVE::initial_integrate(int /*vflag*/)
{
  const int n = atom->nlocal;
  if (n == 0) return;
  kick_drift(n, dtf, dtv, atom->x[0], atom->v[0], atom->f[0], atom->rmass);
}

void FixBagnoldNVE::final_integrate()
{
  const int n = atom->nlocal;
  if (n == 0) return;
  kick(n, dtf, atom->v[0], atom->f[0], atom->rmass);
}
