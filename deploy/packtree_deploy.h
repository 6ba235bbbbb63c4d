/* packtree_deploy.h: the on-robot decision runtime as a plain C API (C99; the header is also
 * valid C89 with <stdint.h>). One handle holds one verified export bundle (`packtree export`,
 * docs/deploy_runtime.md) and one container episode. The robot program's loop:
 *
 *   pt_open(bundle) -> pt_reset(seed) -> { pt_decide(item) -> move -> pt_observe(made) }* -> ...
 *
 * Every function returns PT_OK (0), PT_FULL (1, pt_decide only) or a negative PT_ERR_* code, and
 * never aborts or throws. pt_open writes its error message into the caller's buffer; every other
 * call leaves it in the handle, read with pt_last_error. Units are the bundle's grid units (the
 * setting's bin, e.g. 10 x 10 x 10 for pct-s1). A handle is not thread-safe: one thread at a
 * time per handle (separate handles are independent). */
#ifndef PACKTREE_DEPLOY_H_
#define PACKTREE_DEPLOY_H_

#include <stddef.h>
#include <stdint.h>

#if defined(__GNUC__) || defined(__clang__)
#define PT_EXPORT __attribute__((visibility("default")))
#else
#define PT_EXPORT
#endif

#ifdef __cplusplus
extern "C" {
#endif

/* Return codes. */
#define PT_OK 0
#define PT_FULL                                                                     \
  1 /* pt_decide: no feasible placement: the container is full, the episode is over \
       and the item is not packed (pt_reset starts a new container) */
#define PT_ERR_ARGUMENT -1   /* a null pointer, or an item that is invalid for the setting */
#define PT_ERR_STATE -2      /* a call out of order (see each function) */
#define PT_ERR_INFEASIBLE -3 /* pt_observe: the placement fails the scheme's feasibility test */
#define PT_ERR_BUNDLE -4     /* pt_open: the bundle is missing, damaged or refused */
#define PT_ERR_CAPACITY -5   /* the episode exceeded a fixed capacity of the setting; it is over */
#define PT_ERR_INTERNAL -6   /* out of memory or a bug */

typedef struct pt_handle pt_handle;

/* A placement of the current item: the front-left-bottom corner and the sides as placed, in grid
 * units. orientation is the orientation id (0..5, packtree's Orient order; the lowest id that
 * gives the placed sides); in pt_observe, -1 means "derive it from the sides". from_proposal is
 * 1 when the diffusion proposer's placement was chosen (output only, ignored by pt_observe). */
typedef struct pt_placement {
  int32_t x, y, z;
  int32_t l, w, h;
  int32_t orientation;
  int32_t from_proposal;
} pt_placement;

/* What a bundle is for (pt_info). Strings are NUL-terminated (cut to fit if longer). */
typedef struct pt_bundle_info {
  char setting[64];     /* the setting's name, e.g. "pct-s1" */
  char definition[256]; /* its definition (bin, orientations, stability, scheme, items) */
  char sha256[65];      /* the bundle's SHA-256 (hex), for logs */
  int32_t bin_l, bin_w, bin_h;
  int32_t orientation_count; /* 1, 2 or 6 */
  int32_t schema_version;    /* of the bundle file */
  int32_t has_proposer;      /* the network has a diffusion proposer */
  int32_t proposals;         /* its placements join the candidates */
  int32_t golden_episodes;   /* golden episodes reproduced when the bundle was opened */
} pt_bundle_info;

/* Opens and verifies `bundle_path` (its SHA-256, schema, fields, and the golden episodes, which
 * are replayed and must match decision for decision). On success *out is a new handle with no
 * episode (call pt_reset). On failure *out is NULL, the code is returned and err (err_len bytes,
 * may be NULL / 0) receives one line naming the file and the reason. */
PT_EXPORT int pt_open(const char* bundle_path, pt_handle** out, char* err, size_t err_len);

/* Starts a new, empty container: the episode's seed drives the candidates' interception and the
 * proposer's samples (the same seed gives the same decisions as `packtree eval` for the episode
 * run with that seed). Any decision waiting for pt_observe is dropped. */
PT_EXPORT int pt_reset(pt_handle* h, uint64_t seed);

/* Decides where the item of sides l x w x h (grid units, as it lies before any rotation) and
 * density goes (density <= 0: the setting's constant items.density). PT_OK with *out filled;
 * PT_FULL when the setting's scheme offers no placement (the episode ends); PT_ERR_ARGUMENT for
 * a side < 1, an item that fits the bin in no allowed orientation, or a NaN density;
 * PT_ERR_STATE when no episode is running (pt_reset first, or the container was full) or the
 * previous decision still waits for pt_observe. */
PT_EXPORT int pt_decide(pt_handle* h, int32_t l, int32_t w, int32_t height, double density,
                        pt_placement* out);

/* The placement the robot really made for the decided item: usually the decided one; a different
 * one is accepted when it passes the scheme's feasibility test (an allowed orientation of the
 * item, inside the bin, at the landing height under its footprint, stable under the setting's
 * rule) and then replaces the decision. PT_ERR_INFEASIBLE (the message says why) leaves the
 * episode unchanged and the decision waiting: observe again with the real placement.
 * PT_ERR_STATE when no decision waits. */
PT_EXPORT int pt_observe(pt_handle* h, const pt_placement* made);

/* The bundle's setting, bin, orientation count, schema version, ... */
PT_EXPORT int pt_info(const pt_handle* h, pt_bundle_info* out);

/* The message of the last failed call on h ("" after a successful one); valid until the next
 * call on h. Never NULL (for h == NULL: a fixed message). */
PT_EXPORT const char* pt_last_error(const pt_handle* h);

/* A fixed name for a return code ("PT_OK", "PT_ERR_STATE", ...). */
PT_EXPORT const char* pt_code_name(int code);

/* Frees the handle (NULL is allowed). */
PT_EXPORT void pt_close(pt_handle* h);

#ifdef __cplusplus
} /* extern "C" */
#endif

#endif /* PACKTREE_DEPLOY_H_ */
