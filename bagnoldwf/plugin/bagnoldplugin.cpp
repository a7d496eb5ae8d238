/* Registers pair_style bagnold with LAMMPS' `plugin load`. BAGNOLDWF_LAMMPS_VERSION is the
   LAMMPS_VERSION string of the library the plugin is built against (passed by the build). */

#include "lammpsplugin.h"

#include "pair_bagnold.h"

using namespace LAMMPS_NS;

#ifndef BAGNOLDWF_LAMMPS_VERSION
#error "build with -DBAGNOLDWF_LAMMPS_VERSION=\"<LAMMPS_VERSION string>\""
#endif

static Pair *bagnold_creator(LAMMPS *lmp)
{
  return new PairBagnold(lmp);
}

extern "C" void lammpsplugin_init(void *lmp, void *handle, void *regfunc)
{
  lammpsplugin_t plugin;
  auto register_plugin = (lammpsplugin_regfunc) regfunc;
  plugin.version = BAGNOLDWF_LAMMPS_VERSION;
  plugin.style = "pair";
  plugin.name = "bagnold";
  plugin.info = "bagnoldwf soft disks: Eqs. (2)+(3) of PRE 93, 052902, elastic virial only";
  plugin.author = "bagnoldwf";
  plugin.creator.v1 = (lammpsplugin_factory1 *) &bagnold_creator;
  plugin.handle = handle;
  (*register_plugin)(&plugin, lmp);
}
