/* Registers pair_style bagnold, pair_style bagnold/ref, fix bagnold/nve and fix
   bagnold/reservoir with LAMMPS' `plugin load`. BAGNOLDWF_LAMMPS_VERSION is the LAMMPS_VERSION string of the library the plugin
   is built against (passed by the build). */

#include "lammpsplugin.h"

#include "fix_bagnold_nve.h"
#include "fix_bagnold_reservoir.h"
#include "pair_bagnold.h"

using namespace LAMMPS_NS;

#ifndef BAGNOLDWF_LAMMPS_VERSION
#error "build with -DBAGNOLDWF_LAMMPS_VERSION=\"<LAMMPS_VERSION string>\""
#endif

static Pair *bagnold_creator(LAMMPS *lmp)
{
  return new PairBagnold(lmp);
}

static Pair *bagnold_ref_creator(LAMMPS *lmp)
{
  return new PairBagnoldRef(lmp);
}

static Fix *bagnold_nve_creator(LAMMPS *lmp, int argc, char **argv)
{
  return new FixBagnoldNVE(lmp, argc, argv);
}

static Fix *bagnold_reservoir_creator(LAMMPS *lmp, int argc, char **argv)
{
  return new FixBagnoldReservoir(lmp, argc, argv);
}

extern "C" void lammpsplugin_init(void *lmp, void *handle, void *regfunc)
{
  lammpsplugin_t plugin;
  auto register_plugin = (lammpsplugin_regfunc) regfunc;
  plugin.version = BAGNOLDWF_LAMMPS_VERSION;
  plugin.author = "bagnoldwf";
  plugin.handle = handle;

  plugin.style = "pair";
  plugin.name = "bagnold";
  plugin.info = "bagnoldwf soft disks: Eqs. (2)+(3) of PRE 93, 052902, elastic virial only";
  plugin.creator.v1 = (lammpsplugin_factory1 *) &bagnold_creator;
  (*register_plugin)(&plugin, lmp);

  plugin.name = "bagnold/ref";
  plugin.info = "bagnoldwf soft disks, the first (reference) scalar kernel of pair bagnold";
  plugin.creator.v1 = (lammpsplugin_factory1 *) &bagnold_ref_creator;
  (*register_plugin)(&plugin, lmp);

  plugin.style = "fix";
  plugin.name = "bagnold/nve";
  plugin.info = "bagnoldwf: fix nve for 2D disks with per-atom masses, one loop per half step";
  plugin.creator.v2 = (lammpsplugin_factory2 *) &bagnold_nve_creator;
  (*register_plugin)(&plugin, lmp);

  plugin.name = "bagnold/reservoir";
  plugin.info = "bagnoldwf: reservoir damping -k_d (v - v_aff(y)) about the box centre (RD)";
  plugin.creator.v2 = (lammpsplugin_factory2 *) &bagnold_reservoir_creator;
  (*register_plugin)(&plugin, lmp);
}
