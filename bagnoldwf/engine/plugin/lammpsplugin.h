/* Registration interface of the LAMMPS PLUGIN package (the struct and the entry point the
   `plugin load` command looks up), written from the LAMMPS manual's "Writing plugins" page
   because the lammps wheel ships the class headers but not this one. Layout and C linkage must
   match the loader in the LAMMPS library exactly. */

#ifndef BAGNOLDWF_LAMMPSPLUGIN_H
#define BAGNOLDWF_LAMMPSPLUGIN_H

#ifdef __cplusplus
extern "C" {
#endif

typedef void *(lammpsplugin_factory1)(void *);
typedef void *(lammpsplugin_factory2)(void *, int, char **);

typedef struct {
  const char *version;  // LAMMPS_VERSION string of the LAMMPS the plugin was built for
  const char *style;    // "pair", "fix", "compute", ...
  const char *name;     // the style name used in the input
  const char *info;
  const char *author;
  union {
    lammpsplugin_factory1 *v1;  // pair, bond, ... styles: creator(LAMMPS *)
    lammpsplugin_factory2 *v2;  // fix, compute, command styles: creator(LAMMPS *, narg, arg)
  } creator;
  void *handle;  // the dlopen() handle passed to lammpsplugin_init
} lammpsplugin_t;

typedef void (*lammpsplugin_regfunc)(lammpsplugin_t *, void *);

void lammpsplugin_init(void *lmp, void *handle, void *regfunc);

#ifdef __cplusplus
}
#endif

#endif
