/* The C API from a C program (compiled as C99, linked against libpacktree_deploy.so only):
 * deploy_c_api_test BUNDLE EXPECTED SCRATCH_DIR
 * BUNDLE is the pct-s1 bundle and EXPECTED eval's decisions for some episodes
 * (tests/deploy/runtime/make_bundle.cc writes both). Checks every return code and message of
 * the API, and that the decisions equal eval's, item by item. Exit 0 when everything holds. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "deploy/packtree_deploy.h"

static int failures = 0;

#define CHECK(cond)                                                            \
  do {                                                                         \
    if (!(cond)) {                                                             \
      fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond); \
      ++failures;                                                              \
    }                                                                          \
  } while (0)

#define CHECK_CODE(expr, want)                                                           \
  do {                                                                                   \
    int got_ = (expr);                                                                   \
    if (got_ != (want)) {                                                                \
      fprintf(stderr, "%s:%d: %s returned %s, expected %s\n", __FILE__, __LINE__, #expr, \
              pt_code_name(got_), pt_code_name(want));                                   \
      ++failures;                                                                        \
    }                                                                                    \
  } while (0)

/* Writes a copy of `from` to `to` with byte `at` (from the start) flipped. */
static int CopyFlipped(const char* from, const char* to, long at) {
  FILE* in = fopen(from, "rb");
  FILE* out = fopen(to, "wb");
  long i = 0;
  int c;
  if (!in || !out) return 0;
  while ((c = fgetc(in)) != EOF) {
    fputc(i == at ? (c ^ 0x10) : c, out);
    ++i;
  }
  fclose(in);
  return fclose(out) == 0 && i > at;
}

static void OpenErrors(const char* bundle, const char* scratch) {
  char err[512];
  char small[8];
  char damaged[1024];
  pt_handle* h = (pt_handle*)1;
  CHECK_CODE(pt_open(NULL, &h, err, sizeof err), PT_ERR_ARGUMENT);
  CHECK(strstr(err, "NULL") != NULL);
  CHECK_CODE(pt_open(bundle, NULL, err, sizeof err), PT_ERR_ARGUMENT);
  CHECK_CODE(pt_open("/nonexistent/bundle.h5", &h, err, sizeof err), PT_ERR_BUNDLE);
  CHECK(h == NULL);
  CHECK(strstr(err, "/nonexistent/bundle.h5") != NULL && strstr(err, "no such file") != NULL);
  CHECK(strchr(err, '\n') == NULL);
  /* A small buffer gets the start of the message, NUL-terminated; NULL / 0 is allowed. */
  CHECK_CODE(pt_open("/nonexistent/bundle.h5", &h, small, sizeof small), PT_ERR_BUNDLE);
  CHECK(strlen(small) == sizeof small - 1 && strncmp(small, "bundle ", 7) == 0);
  CHECK_CODE(pt_open("/nonexistent/bundle.h5", &h, NULL, 0), PT_ERR_BUNDLE);
  /* One flipped byte anywhere: refused by the SHA-256. */
  sprintf(damaged, "%s/damaged.h5", scratch);
  CHECK(CopyFlipped(bundle, damaged, 3000));
  CHECK_CODE(pt_open(damaged, &h, err, sizeof err), PT_ERR_BUNDLE);
  CHECK(h == NULL && strstr(err, "SHA-256 mismatch") != NULL);
  remove(damaged);
}

static void Info(pt_handle* h) {
  pt_bundle_info info;
  CHECK_CODE(pt_info(h, &info), PT_OK);
  CHECK(strcmp(info.setting, "pct-s1") == 0);
  CHECK(strstr(info.definition, "bin 10x10x10") != NULL);
  CHECK(info.bin_l == 10 && info.bin_w == 10 && info.bin_h == 10);
  CHECK(info.orientation_count == 2);
  CHECK(info.schema_version == 1);
  CHECK(strlen(info.sha256) == 64);
  CHECK(info.has_proposer == 0 && info.proposals == 0);
  CHECK(info.golden_episodes == 2);
  CHECK_CODE(pt_info(h, NULL), PT_ERR_ARGUMENT);
  CHECK_CODE(pt_info(NULL, &info), PT_ERR_ARGUMENT);
}

static int Covers(const pt_placement* b, int x, int y) {
  return x >= b->x && x < b->x + b->l && y >= b->y && y < b->y + b->w;
}

/* A 1x1x1 placement on the floor in a corner of the 10x10 bin that neither a nor b covers. */
static pt_placement FreeCorner(const pt_placement* a, const pt_placement* b) {
  static const int corners[4][2] = {{9, 9}, {0, 9}, {9, 0}, {0, 0}};
  pt_placement c;
  int k;
  memset(&c, 0, sizeof c);
  c.l = c.w = c.h = 1;
  c.orientation = -1;
  for (k = 0; k < 4; ++k) {
    c.x = corners[k][0];
    c.y = corners[k][1];
    if (!Covers(a, c.x, c.y) && !Covers(b, c.x, c.y)) break;
  }
  return c;
}

static void CallErrors(pt_handle* h) {
  pt_placement p, bad, first;
  CHECK_CODE(pt_decide(h, 2, 2, 2, 0.0, &p), PT_ERR_STATE); /* no episode yet */
  CHECK(strstr(pt_last_error(h), "reset") != NULL);
  CHECK_CODE(pt_reset(h, 42), PT_OK);
  CHECK(strcmp(pt_last_error(h), "") == 0);
  CHECK_CODE(pt_observe(h, &p), PT_ERR_STATE); /* nothing decided */
  CHECK(strstr(pt_last_error(h), "decide first") != NULL);
  CHECK_CODE(pt_decide(h, 0, 2, 2, 0.0, &p), PT_ERR_ARGUMENT);
  CHECK(strlen(pt_last_error(h)) > 0);
  CHECK_CODE(pt_decide(h, 11, 11, 2, 0.0, &p), PT_ERR_ARGUMENT); /* larger than the bin */
  CHECK_CODE(pt_decide(h, 2, 2, 2, nan(""), &p), PT_ERR_ARGUMENT);
  CHECK_CODE(pt_decide(h, 2, 2, 2, 0.0, NULL), PT_ERR_ARGUMENT);
  CHECK_CODE(pt_observe(h, NULL), PT_ERR_ARGUMENT);
  CHECK_CODE(pt_decide(NULL, 2, 2, 2, 0.0, &p), PT_ERR_ARGUMENT);
  CHECK_CODE(pt_reset(NULL, 1), PT_ERR_ARGUMENT);
  CHECK_CODE(pt_observe(NULL, &p), PT_ERR_ARGUMENT);

  CHECK_CODE(pt_decide(h, 3, 2, 1, 0.0, &p), PT_OK);
  CHECK(p.l * p.w * p.h == 6 && p.h == 1);
  CHECK(p.orientation == (p.l == 3 ? 0 : 1));
  CHECK(p.from_proposal == 0);
  CHECK(p.x >= 0 && p.y >= 0 && p.z == 0 && p.x + p.l <= 10 && p.y + p.w <= 10);
  CHECK_CODE(pt_decide(h, 1, 1, 1, 0.0, &bad), PT_ERR_STATE); /* p waits for pt_observe */
  CHECK(strstr(pt_last_error(h), "waits for observe") != NULL);
  bad = p;
  bad.z = 1; /* floating */
  CHECK_CODE(pt_observe(h, &bad), PT_ERR_INFEASIBLE);
  CHECK(strstr(pt_last_error(h), "feasibility") != NULL);
  bad = p;
  bad.x = 10 - p.l + 1; /* out of the bin */
  CHECK_CODE(pt_observe(h, &bad), PT_ERR_INFEASIBLE);
  bad = p;
  bad.orientation = 5; /* pct-s1 allows 2 */
  CHECK_CODE(pt_observe(h, &bad), PT_ERR_INFEASIBLE);
  CHECK(strstr(pt_last_error(h), "not allowed") != NULL);
  bad = p;
  bad.l = p.w;
  bad.w = p.l;
  bad.orientation = p.orientation; /* the sides of the other orientation */
  CHECK_CODE(pt_observe(h, &bad), PT_ERR_INFEASIBLE);
  CHECK_CODE(pt_observe(h, &p), PT_OK); /* the decided one, still waiting */
  CHECK(strcmp(pt_last_error(h), "") == 0);
  CHECK_CODE(pt_observe(h, &p), PT_ERR_STATE); /* observed already */

  /* Another feasible placement: the next 1x1x1 item put in a free corner of the floor, not
   * where decided. */
  first = p;
  CHECK_CODE(pt_decide(h, 1, 1, 1, 0.0, &p), PT_OK);
  bad = FreeCorner(&first, &p);
  CHECK_CODE(pt_observe(h, &bad), PT_OK);
  /* The container now holds it: z = 0 in that corner is inside it (not landed). */
  CHECK_CODE(pt_decide(h, 1, 1, 1, 0.0, &p), PT_OK);
  if (!(p.x == bad.x && p.y == bad.y)) {
    CHECK_CODE(pt_observe(h, &bad), PT_ERR_INFEASIBLE);
    CHECK(strstr(pt_last_error(h), "not at the landing height") != NULL);
  }
  CHECK_CODE(pt_observe(h, &p), PT_OK);
}

/* Plays every episode of EXPECTED through the API and compares the decisions. */
static void BitIdentityWithEval(pt_handle* h, const char* expected_path) {
  FILE* f = fopen(expected_path, "r");
  int episode, l, w, ht, placed, x, y, z, pl, pw, ph, current = -1, lines = 0, full = 0;
  unsigned long long seed;
  double density;
  CHECK(f != NULL);
  if (!f) return;
  while (fscanf(f, "%d %llu %d %d %d %lf %d %d %d %d %d %d %d", &episode, &seed, &l, &w, &ht,
                &density, &placed, &x, &y, &z, &pl, &pw, &ph) == 13) {
    pt_placement p;
    int code;
    if (episode != current) {
      CHECK_CODE(pt_reset(h, (uint64_t)seed), PT_OK);
      current = episode;
    }
    code = pt_decide(h, l, w, ht, density, &p);
    ++lines;
    if (!placed) {
      CHECK_CODE(code, PT_FULL);
      CHECK_CODE(pt_decide(h, 1, 1, 1, 0.0, &p), PT_ERR_STATE); /* the episode is over */
      ++full;
      continue;
    }
    CHECK_CODE(code, PT_OK);
    if (code != PT_OK) break;
    if (p.x != x || p.y != y || p.z != z || p.l != pl || p.w != pw || p.h != ph) {
      fprintf(stderr,
              "episode %d line %d: eval placed (%d,%d,%d %dx%dx%d), the API (%d,%d,%d %dx%dx%d)\n",
              episode, lines, x, y, z, pl, pw, ph, p.x, p.y, p.z, p.l, p.w, p.h);
      ++failures;
    }
    CHECK_CODE(pt_observe(h, &p), PT_OK);
  }
  fclose(f);
  CHECK(lines > 0 && current >= 0);
  printf("compared %d decisions of %d episodes with eval's (%d ended full)\n", lines, current + 1,
         full);
}

int main(int argc, char** argv) {
  char err[512];
  pt_handle* h = NULL;
  if (argc != 4) {
    fprintf(stderr, "usage: deploy_c_api_test BUNDLE EXPECTED SCRATCH_DIR\n");
    return 2;
  }
  OpenErrors(argv[1], argv[3]);
  CHECK_CODE(pt_open(argv[1], &h, err, sizeof err), PT_OK);
  if (h == NULL) {
    fprintf(stderr, "pt_open: %s\n", err);
    return 1;
  }
  CHECK(strcmp(err, "") == 0);
  Info(h);
  CallErrors(h);
  BitIdentityWithEval(h, argv[2]);
  CHECK(strcmp(pt_code_name(PT_ERR_INFEASIBLE), "PT_ERR_INFEASIBLE") == 0);
  CHECK(strcmp(pt_code_name(12345), "PT_UNKNOWN_CODE") == 0);
  CHECK(strlen(pt_last_error(NULL)) > 0);
  pt_close(h);
  pt_close(NULL);
  if (failures) fprintf(stderr, "%d checks failed\n", failures);
  return failures ? 1 : 0;
}
