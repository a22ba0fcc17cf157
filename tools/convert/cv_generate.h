/* Synthetic test volumes, deterministic closed forms on the world box
 * [-1,1]^3 (spacing 2/(n-1) per axis, origin -1), values in [0,1]:
 *   marschner-lobb  the Marschner-Lobb test signal, fM = 6, alpha = 0.25
 *   hipip           a molecular electron density: an Fe4S4 cluster, its
 *                   cysteine ligands and a coiled backbone, Gaussian atoms
 *                   joined by bonds (normalised to a peak of 1)
 *   shockwave       a thin bright spherical shock front with a decaying,
 *                   rippled wake inside
 *   skull           a CT-like head phantom: air 0, soft tissue: 0.3, brain
 *                   ~0.33-0.43 with folds and ventricles, bone 1.0 (cranium,
 *                   face with sinuses, eye sockets, jaw, cervical spine)
 *   shock-series    a time series of steps (docs/design.md: Time series):
 *                   the shockwave's front expanding from radius 0.2 to 0.85
 *                   while its peak falls from 1 to 0.5 */
#ifndef CV_GENERATE_H
#define CV_GENERATE_H

#include "cv_volume.h"

/* Fills vol (initialised here) with generator `name` at dims. */
int cv_generate(const char *name, const int dims[3], cv_volume *vol, ivr_err *err);

/* Step `step` of `steps` of a generator (those that do not vary in time
 * give the same volume at every step). */
int cv_generate_step(const char *name, const int dims[3], int step, int steps, cv_volume *vol,
                     ivr_err *err);

/* Non-zero for a generator whose volume changes from step to step. */
int cv_generator_varies(const char *name);

/* NULL-terminated list of generator names. */
const char *const *cv_generator_names(void);

/* The Marschner-Lobb signal at (x,y,z) in [-1,1]^3; in [0,1]. */
double cv_marschner_lobb(double x, double y, double z);

#endif
