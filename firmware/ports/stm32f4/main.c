/* stm32f4 port: main() wiring (docs/targets.md).
 *
 * Clock, SysTick, peripherals, interrupts on; the reset cause and a fault record of the
 * previous run are reported on the hostlink as Log messages (before the app's own traffic:
 * their seq numbers are 0x7F00.., so the host sees the app's first frame as a sender restart,
 * not as lost frames); then the watchdog starts and the app runs: init, start, and the loop
 * poll / pump the hostlink / kick the watchdog / WFI (SysTick wakes the core every 1 ms, the
 * UART, DMA and CAN interrupts sooner). */
#include "f4_port.h"

#include "cortexm_fault.h"
#include "lineloc/app.h"

static lloc_app_t prv_app;
static uint16_t prv_boot_seq = 0x7F00u; /* the app then starts at 0: a "restart" for the host */

static size_t prv_put(char *buf, size_t cap, size_t n, const char *s)
{
    while (*s != '\0' && n + 1u < cap) {
        buf[n++] = *s++;
    }
    buf[n] = '\0';
    return n;
}

/* One hostlink Log frame (framed by the app: lloc_app_log_frame), written straight to the HAL:
 * the app is not running yet. */
static void prv_log(uint8_t level, const char *text)
{
    uint8_t frame[LLOC_APP_LOG_FRAME_MAX];
    size_t flen = 0u;
    if (lloc_app_log_frame(level, prv_boot_seq, (uint32_t)lloc_hal_time_us(), text, frame, sizeof(frame), &flen) !=
        LLOC_OK) {
        return;
    }
    prv_boot_seq++;
    size_t done = 0u;
    for (uint32_t tries = 0u; done < flen && tries < 100000u; tries++) { /* bounded */
        done += lloc_hal_uart_write(LLOC_HAL_UART_HOST, frame + done, flen - done);
        f4_uart_pump();
    }
}

static void prv_report_boot(bool fault, const cortexm_fault_t *rec)
{
    char text[LLOC_APP_LOG_MAX_TEXT + 1u];
    const uint32_t fl = f4_boot_flags();
    size_t n = prv_put(text, sizeof(text), 0u, "stm32f4: boot, clock ");
    n = prv_put(text, sizeof(text), n,
                (fl & F4_BOOT_CLK_PLL) != 0u ? "HSE+PLL 168 MHz"
                : (fl & F4_BOOT_CLK_NO_RCC) != 0u ? "no RCC (emulator), 168 MHz assumed"
                                                   : "HSI 16 MHz (HSE/PLL not ready)");
    if ((fl & F4_BOOT_IWDG_RESET) != 0u) {
        n = prv_put(text, sizeof(text), n, ", reset by the watchdog");
    }
    if ((fl & F4_BOOT_CAN_DOWN) != 0u) {
        n = prv_put(text, sizeof(text), n, ", CAN down");
    }
    (void)n;
    prv_log((fl & (F4_BOOT_CLK_HSI | F4_BOOT_IWDG_RESET)) != 0u ? LLOC_APP_LOG_WARN : LLOC_APP_LOG_INFO,
            text);
    if (fault) {
        (void)cortexm_fault_format(rec, text, sizeof(text));
        prv_log(LLOC_APP_LOG_ERROR, text);
    }
}

int main(void)
{
    f4_clock_init();
    if ((RCC_CSR & RCC_CSR_WDGRSTF_Msk) != 0u) {
        f4_boot_flag_set(F4_BOOT_IWDG_RESET);
    }
    RCC_CSR |= RCC_CSR_RMVF_Msk;
    cortexm_fault_t rec;
    const bool fault = cortexm_fault_take(&rec);
    if (fault) {
        f4_boot_flag_set(F4_BOOT_FAULT);
    }
    f4_systick_init();
    f4_led_init();
    f4_uart_init();
    f4_encoders_init();
    cortexm_irq_enable();
    f4_can_init();
    prv_report_boot(fault, &rec);
#ifdef F4_FAULT_SELFTEST
    /* test build only (tests/target/test_f4_qemu_hostlink.py): the first boot executes an
     * undefined instruction; the UsageFault is recorded, the core resets, and this boot's
     * report above carries the record. */
    if (!fault) {
        __asm__ volatile("udf #0");
    }
#endif
    f4_iwdg_start();

    if (lloc_app_init(&prv_app) != LLOC_OK) {
        prv_log(LLOC_APP_LOG_ERROR, "stm32f4: lloc_app_init failed");
    }
    if (lloc_app_start(&prv_app) != LLOC_OK) {
        prv_log(LLOC_APP_LOG_ERROR, "stm32f4: lloc_app_start failed");
    }
    for (;;) {
        lloc_app_poll(&prv_app);
        f4_uart_pump();
        lloc_hal_watchdog_kick();
        cortexm_wfi();
    }
}
