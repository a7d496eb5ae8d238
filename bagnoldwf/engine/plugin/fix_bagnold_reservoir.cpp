/* fix bagnold/reservoir: see fix_bagnold_reservoir.h. */

#include "fix_bagnold_reservoir.h"

#include "atom.h"
#include "domain.h"
#include "error.h"
#include "utils.h"

using namespace LAMMPS_NS;
using namespace FixConst;

FixBagnoldReservoir::FixBagnoldReservoir(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg), kd(0.0), rate(0.0)
{
  if (narg != 5)
    error->all(FLERR, "Illegal fix bagnold/reservoir command: expected fix ID all bagnold/reservoir k_d rate");
  if (igroup != 0) error->all(FLERR, "fix bagnold/reservoir is for group all only");
  if (domain->dimension != 2) error->all(FLERR, "fix bagnold/reservoir is for 2D systems only");
  kd = utils::numeric(FLERR, arg[3], false, lmp);
  rate = utils::numeric(FLERR, arg[4], false, lmp);
  if (!(kd >= 0.0)) error->all(FLERR, "fix bagnold/reservoir: k_d must be >= 0");
}

int FixBagnoldReservoir::setmask()
{
  return POST_FORCE;
}

void FixBagnoldReservoir::setup(int vflag)
{
  post_force(vflag);
}

void FixBagnoldReservoir::post_force(int /*vflag*/)
{
  const int n = atom->nlocal;
  const double *const x = atom->x[0];  // n x 3 contiguous doubles
  const double *const v = atom->v[0];
  double *const f = atom->f[0];
  const double yc = 0.5 * (domain->boxlo[1] + domain->boxhi[1]);
  const double mkd = -kd;
  for (int i = 0; i < n; i++) {
    f[3 * i] += mkd * (v[3 * i] - rate * (x[3 * i + 1] - yc));
    f[3 * i + 1] += mkd * v[3 * i + 1];
  }
}
