/* Hover stub with catchme_step's API: the baseline image the step's flash
 * and RAM are measured against (codegen/step_bench.py). */
#include "catchme_step.h"

void catchme_reset(void) {}

catchme_cmd_t catchme_step(const float frames[4][8][8], float yaw, float t)
{
    catchme_cmd_t c = {0.0f, 0.0f, 0.0f, 0u};
    (void)frames; (void)yaw; (void)t;
    return c;
}
