/* deploy/packtree_deploy.h compiles as C89 (-std=c89 -pedantic-errors): nothing here runs. */
#include "deploy/packtree_deploy.h"

int packtree_deploy_c89_header_check(void) {
  pt_placement p;
  p.x = 0;
  return p.x + PT_OK;
}
