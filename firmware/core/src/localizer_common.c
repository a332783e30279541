/* The localizer cycle's shared bookkeeping that is out of line (localizer_priv.h): used by both
 * numeric builds, localizer.c (float/double) and localizer_fx.c (fixed point). */
#include "localizer_priv.h"

void lloc_loc_event(uint32_t *flags, uint32_t flag, uint32_t *counter)
{
    *flags |= flag;
    (*counter)++;
}
