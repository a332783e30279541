/* Helpers the application's parts share (app_priv.h, "lowest layer"): the cycle grid and the UART
 * drain. Here, not in app.c, so that the parts never call back into the file that calls them
 * (docs/app.md, "Sources and layers"). */
#include "app_core.h"
#include "app_priv.h"
#include "lineloc/fixed.h"
#include "lineloc/hal.h"

void lloc_app_grid_restart(lloc_app_t *app, uint64_t now)
{
    const uint32_t cycle_us = lloc_app_core_cfg(app)->app.cycle_us;
    /* exact 64/32 division from the M3's 32-bit divide, not libgcc's __udivmoddi4 (702 B) */
    app->next_cycle_us = (lloc_fx_udiv64_u32(now, cycle_us) + 1u) * cycle_us;
}

bool lloc_app_uart_drain(lloc_app_t *app, lloc_hal_uart_t uart, lloc_app_feed_fn feed)
{
    size_t total = 0u;
    while (total < LLOC_APP_MAX_UART_BYTES_PER_POLL) {
        size_t cap = LLOC_APP_MAX_UART_BYTES_PER_POLL - total;
        if (cap > sizeof app->rx_chunk) {
            cap = sizeof app->rx_chunk;
        }
        const size_t n = lloc_hal_uart_read(uart, app->rx_chunk, cap);
        if (n == 0u) {
            break;
        }
        total += n;
        feed(app, app->rx_chunk, n);
    }
    return total >= LLOC_APP_MAX_UART_BYTES_PER_POLL;
}
