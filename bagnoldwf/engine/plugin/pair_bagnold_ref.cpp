/* pair_style bagnold: see pair_bagnold_ref.h for the model, the syntax and what is tallied. */

#include "pair_bagnold_ref.h"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "force.h"
#include "memory.h"
#include "neigh_list.h"
#include "utils.h"

#include <cmath>
#include <cstring>

using namespace LAMMPS_NS;

static constexpr int NDIS = 6;    // dissipative virial components in pvector[0..5]
static constexpr int NEXTRA = 7;  // ... and the number of contacts in pvector[6]

PairBagnoldRef::PairBagnoldRef(LAMMPS *lmp) :
    Pair(lmp), alpha(2.0), kd(0.0), cdt(0), own_vcomm(0), dcut(nullptr), kel(nullptr)
{
  comm_forward = 2;  // the ghost velocities (vx, vy) when this style sends them itself
  writedata = 0;
  restartinfo = 0;
  single_enable = 1;
  // the global virial must be the elastic part only: tally it pair by pair, never as F . r
  // of the total force (which would mix in the damping)
  no_virial_fdotr_compute = 1;
  nextra = NEXTRA;
  pvector = new double[NEXTRA];
  for (int k = 0; k < NEXTRA; k++) pvector[k] = 0.0;
}

PairBagnoldRef::~PairBagnoldRef()
{
  delete[] pvector;
  if (allocated) {
    memory->destroy(setflag);
    memory->destroy(cutsq);
    memory->destroy(dcut);
    memory->destroy(kel);
  }
}

void PairBagnoldRef::allocate()
{
  allocated = 1;
  const int n = atom->ntypes + 1;
  memory->create(setflag, n, n, "pair:setflag");
  for (int i = 1; i < n; i++)
    for (int j = i; j < n; j++) setflag[i][j] = 0;
  memory->create(cutsq, n, n, "pair:cutsq");
  memory->create(dcut, n, n, "pair:dcut");
  memory->create(kel, n, n, "pair:kel");
}

int PairBagnoldRef::parse_dissipation(int narg, char **arg)
{
  // `dissipation cdn|cdt` anywhere after alpha k_d: sets cdt and is removed from arg
  cdt = 0;
  int n = narg < 2 ? narg : 2;
  for (int k = 2; k < narg; k++) {
    if (strcmp(arg[k], "dissipation") == 0 && k + 1 < narg) {
      if (strcmp(arg[k + 1], "cdn") == 0) cdt = 0;
      else if (strcmp(arg[k + 1], "cdt") == 0) cdt = 1;
      else error->all(FLERR, "pair_style bagnold: dissipation must be cdn or cdt");
      k++;
    } else {
      arg[n++] = arg[k];
    }
  }
  return n;
}

void PairBagnoldRef::settings(int narg, char **arg)
{
  narg = parse_dissipation(narg, arg);
  if (narg != 2)
    error->all(FLERR, "Illegal pair_style bagnold command: expected alpha k_d [dissipation cdn|cdt]");
  alpha = utils::numeric(FLERR, arg[0], false, lmp);
  kd = utils::numeric(FLERR, arg[1], false, lmp);
  if (alpha != 2.0 && alpha != 2.5)
    error->all(FLERR, "pair_style bagnold: alpha must be 2 (harmonic) or 2.5 (Hertzian)");
  if (!(kd >= 0.0)) error->all(FLERR, "pair_style bagnold: k_d must be >= 0");
}

void PairBagnoldRef::coeff(int narg, char **arg)
{
  if (narg != 4) error->all(FLERR, "Incorrect args for pair_coeff bagnold: expected I J d_IJ K_IJ");
  if (!allocated) allocate();
  int ilo, ihi, jlo, jhi;
  utils::bounds(FLERR, arg[0], 1, atom->ntypes, ilo, ihi, error);
  utils::bounds(FLERR, arg[1], 1, atom->ntypes, jlo, jhi, error);
  const double d = utils::numeric(FLERR, arg[2], false, lmp);
  const double k = utils::numeric(FLERR, arg[3], false, lmp);
  if (!(d > 0.0)) error->all(FLERR, "pair_coeff bagnold: d_IJ must be > 0");
  if (!(k >= 0.0)) error->all(FLERR, "pair_coeff bagnold: K_IJ must be >= 0");
  int count = 0;
  for (int i = ilo; i <= ihi; i++)
    for (int j = (jlo > i ? jlo : i); j <= jhi; j++) {
      dcut[i][j] = d;
      kel[i][j] = k;
      setflag[i][j] = 1;
      count++;
    }
  if (count == 0) error->all(FLERR, "Incorrect args for pair_coeff bagnold: no type pair set");
}

void PairBagnoldRef::init_style()
{
  if (domain->dimension != 2) error->all(FLERR, "pair_style bagnold is for 2D systems only");
  // comm_modify vel yes: LAMMPS sends x, v (and omega) of the ghosts in one message; vel no: x
  // alone, and this style sends vx, vy before each force evaluation (forward_velocities)
  own_vcomm = !comm->ghost_velocity;
  Pair::init_style();  // a standard half neighbour list
}

double PairBagnoldRef::init_one(int i, int j)
{
  // no mixing: a mixed cross term would not be k_e/d_IJ^alpha at d_IJ = (d_I + d_J)/2
  if (setflag[i][j] == 0)
    error->all(FLERR, "pair_coeff bagnold {} {} not set: every type pair must be given", i, j);
  dcut[j][i] = dcut[i][j];
  kel[j][i] = kel[i][j];
  return dcut[i][j];
}

void PairBagnoldRef::forward_velocities()
{
  if (own_vcomm) comm->forward_comm(this);
}

int PairBagnoldRef::pack_forward_comm(int n, int *list, double *buf, int pbc_flag, int *pbc)
{
  // AtomVec::pack_comm_vel's velocities, term by term: across a periodic boundary of a box that
  // fix deform changes with remap v, the image moves with the box (h_rate), so the same bits
  double **v = atom->v;
  const int *mask = atom->mask;
  int m = 0;
  if (pbc_flag == 0 || !domain->deform_vremap) {
    for (int i = 0; i < n; i++) {
      const int j = list[i];
      buf[m++] = v[j][0];
      buf[m++] = v[j][1];
    }
  } else {
    const double *h_rate = domain->h_rate;
    const double dvx = pbc[0] * h_rate[0] + pbc[5] * h_rate[5] + pbc[4] * h_rate[4];
    const double dvy = pbc[1] * h_rate[1] + pbc[3] * h_rate[3];
    const int groupbit = domain->deform_groupbit;
    for (int i = 0; i < n; i++) {
      const int j = list[i];
      if (mask[j] & groupbit) {
        buf[m++] = v[j][0] + dvx;
        buf[m++] = v[j][1] + dvy;
      } else {
        buf[m++] = v[j][0];
        buf[m++] = v[j][1];
      }
    }
  }
  return m;
}

void PairBagnoldRef::unpack_forward_comm(int n, int first, double *buf)
{
  double **v = atom->v;
  int m = 0;
  for (int i = first; i < first + n; i++) {
    v[i][0] = buf[m++];
    v[i][1] = buf[m++];
  }
}

void PairBagnoldRef::compute(int eflag, int vflag)
{
  forward_velocities();
  ev_init(eflag, vflag);
  const int dis = eflag_global || vflag_global;
  if (dis)
    for (int k = 0; k < NEXTRA; k++) pvector[k] = 0.0;
  const int hertz = (alpha == 2.5);
  if (cdt) {  // dissipation cdt: the same three variants with the CD_t damping
    if (dis) {
      if (hertz) eval<1, 1, 1, 1>();
      else eval<0, 1, 1, 1>();
    } else if (evflag) {
      if (hertz) eval<1, 1, 0, 1>();
      else eval<0, 1, 0, 1>();
    } else {
      if (hertz) eval<1, 0, 0, 1>();
      else eval<0, 0, 0, 1>();
    }
    return;
  }
  // three variants: plain steps, tallying steps without and with the global tallies
  if (dis) {
    if (hertz) eval<1, 1, 1>();
    else eval<0, 1, 1>();
  } else if (evflag) {  // per-atom tallies only
    if (hertz) eval<1, 1, 0>();
    else eval<0, 1, 0>();
  } else {
    if (hertz) eval<1, 0, 0>();
    else eval<0, 0, 0>();
  }
}

template <int HERTZ, int EVFLAG, int DISFLAG, int CDT> void PairBagnoldRef::eval()
{
  double *const *const x = atom->x;
  double *const *const v = atom->v;
  double *const *const f = atom->f;
  const int *const type = atom->type;
  const int nlocal = atom->nlocal;
  const int newton_pair = force->newton_pair;
  const int inum = list->inum;
  const int *const ilist = list->ilist;
  const int *const numneigh = list->numneigh;
  int *const *const firstneigh = list->firstneigh;
  const double kdamp = kd;
  const double inv_alpha = 1.0 / alpha;
  double vd0 = 0.0, vd1 = 0.0, vd3 = 0.0;  // dissipative virial xx, yy, xy (2D)
  double ncontact = 0.0;

  for (int ii = 0; ii < inum; ii++) {
    const int i = ilist[ii];
    const double xi = x[i][0], yi = x[i][1];
    const double vxi = v[i][0], vyi = v[i][1];
    const int itype = type[i];
    const double *const cutsqi = cutsq[itype];
    const double *const di = dcut[itype];
    const double *const ki = kel[itype];
    const int *const jlist = firstneigh[i];
    const int jnum = numneigh[i];
    double fxi = 0.0, fyi = 0.0;

    for (int jj = 0; jj < jnum; jj++) {
      const int j = jlist[jj] & NEIGHMASK;
      const double delx = xi - x[j][0];
      const double dely = yi - x[j][1];
      const double rsq = delx * delx + dely * dely;
      const int jtype = type[j];
      if (rsq >= cutsqi[jtype]) continue;

      // Plain steps run branch-free (contact or not is a coin flip for the branch predictor):
      // a pair out of contact has delta <= 0 and gets a zero force through the mask.
      const double r = std::sqrt(rsq);
      const double delta = di[jtype] - r;
      // Eq. (2): |f_el| = K delta^(alpha-1); fel = |f_el|/r multiplies (delx, dely)
      const double fmag = HERTZ ? ki[jtype] * delta * std::sqrt(delta) : ki[jtype] * delta;
      const double fel = fmag / r;
      if (CDT) {
        // CD_t: -k_d (v_i - v_j), normal and tangential; the elastic part as in Eq. (2)
        const double fdx = -kdamp * (vxi - v[j][0]);
        const double fdy = -kdamp * (vyi - v[j][1]);
        const double fx = delx * fel + fdx;
        const double fy = dely * fel + fdy;
        fxi += fx;
        fyi += fy;
        if (newton_pair || j < nlocal) {
          f[j][0] -= fx;
          f[j][1] -= fy;
        }
        if (EVFLAG) {
          const double evdwl = eflag_either ? inv_alpha * fmag * delta : 0.0;  // Eq. (1)
          ev_tally(i, j, nlocal, newton_pair, evdwl, 0.0, fel, delx, dely, 0.0);  // elastic only
        }
        if (DISFLAG) {
          const double half = (newton_pair || j < nlocal) ? 1.0 : 0.5;
          ncontact += half;
          vd0 += half * fdx * delx;
          vd1 += half * fdy * dely;
          vd3 += half * fdx * dely;  // sum f_x r_y: the shear stress that does work on the flow
        }
        continue;
      }
      // Eq. (3): -k_d [(v_i - v_j) . r_hat] r_hat = -k_d (dv . del) / r^2 * del
      const double vdot = (vxi - v[j][0]) * delx + (vyi - v[j][1]) * dely;
      const double fdis = -kdamp * vdot / rsq;
      const double fpair = fel + fdis;

      fxi += delx * fpair;
      fyi += dely * fpair;
      if (newton_pair || j < nlocal) {
        f[j][0] -= delx * fpair;
        f[j][1] -= dely * fpair;
      }
      if (EVFLAG) {
        const double evdwl = eflag_either ? inv_alpha * fmag * delta : 0.0;  // Eq. (1)
        ev_tally(i, j, nlocal, newton_pair, evdwl, 0.0, fel, delx, dely, 0.0);  // elastic only
      }
      if (DISFLAG) {
        const double half = (newton_pair || j < nlocal) ? 1.0 : 0.5;  // pair seen by 2 procs
        const double w = half * fdis;
        ncontact += half;
        vd0 += w * delx * delx;
        vd1 += w * dely * dely;
        vd3 += w * delx * dely;
      }
    }
    f[i][0] += fxi;
    f[i][1] += fyi;
  }
  if (DISFLAG) {
    pvector[0] += vd0;
    pvector[1] += vd1;
    pvector[3] += vd3;
    pvector[6] += ncontact;
  }
}

double PairBagnoldRef::single(int /*i*/, int /*j*/, int itype, int jtype, double rsq,
                           double /*factor_coul*/, double /*factor_lj*/, double &fforce)
{
  // elastic part only (single() has no velocities): fforce = |f_el|/r, returns V, Eq. (1)
  if (rsq >= cutsq[itype][jtype]) {
    fforce = 0.0;
    return 0.0;
  }
  const double r = std::sqrt(rsq);
  const double delta = dcut[itype][jtype] - r;
  const double fmag = (alpha == 2.5) ? kel[itype][jtype] * delta * std::sqrt(delta)
                                     : kel[itype][jtype] * delta;
  fforce = fmag / r;
  return fmag * delta / alpha;
}

void *PairBagnoldRef::extract(const char *str, int &dim)
{
  dim = 2;
  if (strcmp(str, "d") == 0) return (void *) dcut;
  if (strcmp(str, "k") == 0) return (void *) kel;
  dim = 0;
  if (strcmp(str, "alpha") == 0) return (void *) &alpha;
  if (strcmp(str, "k_d") == 0) return (void *) &kd;
  return nullptr;
}
