/* stm32f1 port: bring the board up and run the app (docs/targets.md, "STM32F103C8 (Cortex-M3)").
 * The app's state is the one big static object; the loop sleeps in WFI between passes: every
 * interrupt (SysTick at 1 kHz, UART IDLE / DMA, CAN) wakes it, so a cycle starts at most 1 ms late. */
#include "f1_port.h"

#include "lineloc/app.h"
#include "lineloc/hal.h"

static lloc_app_t prv_app;

int main(void)
{
    (void)lloc_f1_clock_init();
    lloc_f1_boot_record();
    lloc_f1_led_init();
    lloc_f1_systick_init();
    lloc_f1_enc_init();
    lloc_f1_uart_init();
    lloc_f1_can_init();
    lloc_f1_watchdog_init();
    cortexm_irq_enable();

    /* init only fails for NULL; start only for a configuration the localizer refuses, and the
     * one it starts with has passed lloc_config_validate (a stored bank that fails it loads the
     * defaults). Should start fail anyway, the LED stays on and the loop idles: lloc_app_poll
     * does nothing, hostlink and CAN included, until the app has started. */
    const bool ok = lloc_app_init(&prv_app) == LLOC_OK && lloc_app_start(&prv_app) == LLOC_OK;
    lloc_hal_led_set(!ok);
    for (;;) {
        lloc_app_poll(&prv_app);
        lloc_hal_watchdog_kick();
        cortexm_wfi();
    }
}
