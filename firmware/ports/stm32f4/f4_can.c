/* stm32f4 port: bxCAN1 at 500 kbit/s (docs/targets.md), RX PD0 / TX PD1 (AF9).
 *
 * Bit timing (RM0090 32.7.7): APB1 42 MHz / BRP 6 = 7 MHz, 14 time quanta per bit
 * (SYNC 1 + BS1 11 + BS2 2) = 500 kbit/s exactly; sample point 12/14 = 85.7 % (CiA 301 asks
 * 75..90 %, 87.5 % nominal); SJW 1 tq. BTR = SJW-1 << 24 | BS2-1 << 20 | BS1-1 << 16 | BRP-1.
 * (With the HSI fallback, 16 MHz / BRP 2 = 8 MHz, 16 tq: 1 + 13 + 2, 87.5 %.)
 *
 * Filters: banks 0 and 1 in 16-bit identifier-list mode, eight slots to FIFO 0, hold the standard
 * ids the app gives lloc_hal_can_set_filter (the frames it consumes; unused slots repeat the
 * first); everything else is dropped by the hardware, and everything until that call (FINIT stays
 * set: reception off, RM0090 32.4.1). RX FIFO 0 interrupt copies frames into
 * a queue (full: counted, dropped). TX: the three mailboxes are the send queue (TXFP = 1:
 * sent in request order); none free is LLOC_ERR_FULL. Bus-off: ABOM = 1 lets the controller
 * rejoin after 128 x 11 recessive bits; while ESR.BOFF is set lloc_hal_can_send returns
 * LLOC_ERR_IO and the SCE interrupt counts the events. No controller (init mode never
 * acknowledged: no clock, QEMU) means the bus is not open: send returns LLOC_ERR_IO. */
#include "bxcan_filter.h"
#include "f4_port.h"

#ifndef F4_CAN_RX_QUEUE
#define F4_CAN_RX_QUEUE 16u
#endif
_Static_assert((F4_CAN_RX_QUEUE & (F4_CAN_RX_QUEUE - 1u)) == 0u, "power of two");

#define PRV_BANKS 3u /* bits 0 and 1 of the filter registers (FA1R, FM1R, ...): banks 0 and 1 */
#define PRV_INIT_POLLS 200000u
#define PRV_IRQ_PRIO (6u << 4)

static lloc_hal_can_frame_t prv_rxq[F4_CAN_RX_QUEUE];
static volatile uint32_t prv_rx_head, prv_rx_tail;
static bool prv_ctrl; /* the controller acknowledged initialisation: its registers answer */
static bool prv_up;
static volatile uint32_t prv_rx_dropped, prv_busoff_events;

/* mailbox m's registers: the generated TI0R.. layout with the RM's 16-byte stride */
#define PRV_MB(reg0, m) (*(volatile uint32_t *)((uintptr_t)&(reg0) + 16u * (uint32_t)(m)))

static uint32_t prv_btr(uint32_t pclk1)
{
    if (pclk1 == 16000000u) {
        return (0u << CAN1_BTR_SJW_Pos) | (1u << CAN1_BTR_TS2_Pos) | (12u << CAN1_BTR_TS1_Pos) |
               (1u << CAN1_BTR_BRP_Pos);
    }
    return (0u << CAN1_BTR_SJW_Pos) | (1u << CAN1_BTR_TS2_Pos) | (10u << CAN1_BTR_TS1_Pos) |
           (5u << CAN1_BTR_BRP_Pos); /* 42 MHz */
}

void f4_can_init(void)
{
    RCC_AHB1ENR |= RCC_AHB1ENR_GPIODEN_Msk;
    RCC_APB1ENR |= RCC_APB1ENR_CAN1EN_Msk;
    __asm__ volatile("dsb" ::: "memory");
    f4_gpio_af(GPIOD_BASE, 0u, 9u, true);
    f4_gpio_af(GPIOD_BASE, 1u, 9u, false);

    CAN1_MCR = (CAN1_MCR & ~CAN1_MCR_SLEEP_Msk) | CAN1_MCR_INRQ_Msk;
    if (!f4_wait(&CAN1_MSR, CAN1_MSR_INAK_Msk | CAN1_MSR_SLAK_Msk, CAN1_MSR_INAK_Msk,
                 PRV_INIT_POLLS)) {
        f4_boot_flag_set(F4_BOOT_CAN_DOWN);
        return;
    }
    CAN1_MCR = CAN1_MCR_INRQ_Msk | CAN1_MCR_ABOM_Msk | CAN1_MCR_TXFP_Msk;
    CAN1_BTR = prv_btr(f4_clocks()->pclk1_hz);

    CAN1_FMR |= CAN1_FMR_FINIT_Msk; /* no reception until lloc_hal_can_set_filter */
    prv_ctrl = true;

    CAN1_IER = CAN1_IER_FMPIE0_Msk | CAN1_IER_FOVIE0_Msk | CAN1_IER_BOFIE_Msk | CAN1_IER_ERRIE_Msk;
    CAN1_MCR &= ~CAN1_MCR_INRQ_Msk;
    if (!f4_wait(&CAN1_MSR, CAN1_MSR_INAK_Msk, 0u, PRV_INIT_POLLS)) {
        /* no 11 recessive bits seen: no transceiver or a stuck bus; stays in init */
        f4_boot_flag_set(F4_BOOT_CAN_DOWN);
        return;
    }
    cortexm_nvic_set_prio(CAN1_RX0_IRQn, PRV_IRQ_PRIO);
    cortexm_nvic_set_prio(CAN1_SCE_IRQn, PRV_IRQ_PRIO);
    cortexm_nvic_enable(CAN1_RX0_IRQn);
    cortexm_nvic_enable(CAN1_SCE_IRQn);
    prv_up = true;
}

lloc_status_t lloc_hal_can_set_filter(const uint16_t *ids, size_t n)
{
    if (!lloc_hal_can_filter_ok(ids, n)) {
        return LLOC_ERR_ARG;
    }
    if (!prv_ctrl) {
        return LLOC_ERR_IO;
    }
    CAN1_FMR |= CAN1_FMR_FINIT_Msk;  /* CAN2SB kept: banks 0..13 are CAN1's */
    CAN1_FA1R &= ~PRV_BANKS;         /* off while they change */
    CAN1_FS1R &= ~PRV_BANKS;         /* two 16-bit slots per register */
    CAN1_FM1R |= PRV_BANKS;          /* identifier list */
    CAN1_FFA1R &= ~PRV_BANKS;        /* FIFO 0 */
    if (n > 0u) {
        uint32_t words[4];
        lloc_bxcan_filter_words(ids, n, words);
        volatile uint32_t *fr = &CAN1_F0R1;  /* F0R1, F0R2, F1R1, F1R2: consecutive words */
        for (uint32_t k = 0u; k < 4u; k++) {
            fr[k] = words[k];
        }
        CAN1_FA1R |= PRV_BANKS;
    }
    CAN1_FMR &= ~CAN1_FMR_FINIT_Msk;
    return LLOC_OK;
}

void CAN1_RX0_IRQHandler(void);
void CAN1_RX0_IRQHandler(void)
{
    for (uint32_t i = 0u; i < 3u && (CAN1_RF0R & CAN1_RF0R_FMP0_Msk) != 0u; i++) {
        const uint32_t ri = CAN1_RI0R;
        lloc_hal_can_frame_t f;
        if ((ri & CAN1_RI0R_IDE_Msk) != 0u) {
            f.id = ((ri >> CAN1_RI0R_EXID_Pos) & 0x1FFFFFFFu) | LLOC_HAL_CAN_EFF;
        } else {
            f.id = (ri >> CAN1_RI0R_STID_Pos) & 0x7FFu;
        }
        const uint32_t dlc = (CAN1_RDT0R & CAN1_RDT0R_DLC_Msk) >> CAN1_RDT0R_DLC_Pos;
        f.dlc = (uint8_t)(dlc > 8u ? 8u : dlc);
        const uint32_t lo = CAN1_RDL0R;
        const uint32_t hi = CAN1_RDH0R;
        for (unsigned b = 0u; b < 4u; b++) {
            f.data[b] = (uint8_t)(lo >> (8u * b));
            f.data[4u + b] = (uint8_t)(hi >> (8u * b));
        }
        CAN1_RF0R |= CAN1_RF0R_RFOM0_Msk;
        if ((ri & CAN1_RI0R_RTR_Msk) != 0u) {
            continue; /* the HAL frame has no RTR bit: remote frames are not delivered */
        }
        const uint32_t head = prv_rx_head;
        if (head - prv_rx_tail >= F4_CAN_RX_QUEUE) {
            prv_rx_dropped++;
            continue;
        }
        prv_rxq[head & (F4_CAN_RX_QUEUE - 1u)] = f;
        __asm__ volatile("dmb" ::: "memory");
        prv_rx_head = head + 1u;
    }
    if ((CAN1_RF0R & CAN1_RF0R_FOVR0_Msk) != 0u) {
        prv_rx_dropped++;
        CAN1_RF0R = CAN1_RF0R_FOVR0_Msk; /* rc_w1 */
    }
}

void CAN1_SCE_IRQHandler(void);
void CAN1_SCE_IRQHandler(void)
{
    if ((CAN1_ESR & CAN1_ESR_BOFF_Msk) != 0u) {
        prv_busoff_events++;
    }
    CAN1_MSR = CAN1_MSR_ERRI_Msk; /* rc_w1 */
}

bool lloc_hal_can_recv(lloc_hal_can_frame_t *f)
{
    if (f == NULL) {
        return false;
    }
    const uint32_t tail = prv_rx_tail;
    if (prv_rx_head == tail) {
        return false;
    }
    *f = prv_rxq[tail & (F4_CAN_RX_QUEUE - 1u)];
    __asm__ volatile("dmb" ::: "memory");
    prv_rx_tail = tail + 1u;
    return true;
}

lloc_status_t lloc_hal_can_send(const lloc_hal_can_frame_t *f)
{
    if (!lloc_hal_can_frame_ok(f)) {
        return LLOC_ERR_ARG;
    }
    const bool eff = (f->id & LLOC_HAL_CAN_EFF) != 0u;
    const uint32_t id = f->id & ~LLOC_HAL_CAN_EFF;
    if (!prv_up || (CAN1_ESR & CAN1_ESR_BOFF_Msk) != 0u) {
        return LLOC_ERR_IO;
    }
    const uint32_t tsr = CAN1_TSR;
    if ((tsr & (CAN1_TSR_TME0_Msk | CAN1_TSR_TME1_Msk | CAN1_TSR_TME2_Msk)) == 0u) {
        return LLOC_ERR_FULL;
    }
    const uint32_t m = (tsr & CAN1_TSR_CODE_Msk) >> CAN1_TSR_CODE_Pos; /* next empty mailbox */
    if (m > 2u) {
        return LLOC_ERR_FULL;
    }
    uint32_t lo = 0u;
    uint32_t hi = 0u;
    for (unsigned b = 0u; b < 4u; b++) {
        lo |= (uint32_t)f->data[b] << (8u * b);
        hi |= (uint32_t)f->data[4u + b] << (8u * b);
    }
    PRV_MB(CAN1_TDT0R, m) = (uint32_t)f->dlc << CAN1_TDT0R_DLC_Pos;
    PRV_MB(CAN1_TDL0R, m) = lo;
    PRV_MB(CAN1_TDH0R, m) = hi;
    PRV_MB(CAN1_TI0R, m) = (eff ? ((id << CAN1_TI0R_EXID_Pos) | CAN1_TI0R_IDE_Msk)
                                : (id << CAN1_TI0R_STID_Pos)) |
                           CAN1_TI0R_TXRQ_Msk;
    return LLOC_OK;
}
