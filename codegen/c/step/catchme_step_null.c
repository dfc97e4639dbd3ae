/* Hover stub with catchme_step's API: the baseline image the step's flash
 * and RAM are measured against (codegen/step_bench.py). */
#include "catchme_step.h"

void catchme_reset(void) {}
void catchme_set_flown(const catchme_flown_t *flown) { (void)flown; }
void catchme_belief(float out[3]) { out[0] = out[1] = out[2] = 0.0f; }

catchme_cmd_t catchme_step(const float frames[4][8][8], float yaw, float t)
{
    catchme_cmd_t c = {0.0f, 0.0f, 0.0f, 0u};
    (void)frames; (void)yaw; (void)t;
    return c;
}
