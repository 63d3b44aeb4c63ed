/* Consumer of the installed package through pkg-config (C only). */
#include <teleskill/teleskill.h>

#include <stdio.h>

int main(void) {
  tsk_model* m = NULL;
  size_t nq = 0;
  if (tsk_model_new_panda(&m) != TSK_OK || tsk_model_nq(m, &nq) != TSK_OK || nq != 7) return 1;
  tsk_model_free(m);
  printf("pkg-config consumer ok: teleskill %s, nq = %zu\n", tsk_version(), nq);
  return 0;
}
