/* stm32f1 port: bxCAN at 500 kbit/s (RM0008 section 24). CAN_RX = PB8, CAN_TX = PB9 (AFIO
 * CAN_REMAP = 10: PA11/PA12 stay with the USB connector of the usual boards).
 * Bit timing from PCLK1 = 36 MHz: prescaler 4 -> tq = 111.1 ns, 18 tq per bit = SYNC 1 + BS1 15 +
 * BS2 2, sample point 16/18 = 88.9 %, SJW 1 tq (BTR = SJW 0, TS2 1, TS1 14, BRP 3). On the HSI
 * fallback PCLK1 is 32 MHz: prescaler 4, 16 tq = 1 + 13 + 2 (87.5 %).
 * Filters: banks 0 and 1 in 16-bit identifier-list mode, eight slots into FIFO 0, hold the ids
 * the app gives lloc_hal_can_set_filter (unused slots repeat the first); nothing else is
 * accepted, and nothing at all before that call (FINIT stays set: reception off, RM0008 24.4.1).
 * The F103's bxCAN shares its 512-byte packet SRAM with the USB peripheral: they cannot be used at
 * the same time (RM0008 24.1), so this port never enables USB.
 * Receive: FIFO 0 message-pending interrupt -> a software ring (the hardware FIFO is 3 deep, a
 * localizer cycle can take longer than 3 frames). Transmit: the three mailboxes, in request order
 * (TXFP), LLOC_ERR_FULL when none is empty. Automatic bus-off recovery (ABOM). */
#include <string.h>

#include "bxcan_filter.h"
#include "f1_port.h"

#include "lineloc/hal.h"

#ifndef LLOC_F1_CAN_RX_RING
#define LLOC_F1_CAN_RX_RING 8u
#endif
_Static_assert((LLOC_F1_CAN_RX_RING & (LLOC_F1_CAN_RX_RING - 1u)) == 0u, "power of two");

/* The mailbox data registers hold bytes 0..3 and 4..7 low byte first: a word copy on this
 * little-endian core. */
_Static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "the Cortex-M3 port is little-endian");

#define PRV_WAIT_LOOPS 100000u
#define PRV_BANKS 3u /* bit 0 and 1 of the filter registers (FA1R, FM1R, ...): banks 0 and 1 */

static lloc_hal_can_frame_t prv_rx[LLOC_F1_CAN_RX_RING];
static volatile uint32_t prv_rx_head; /* ISR writes */
static volatile uint32_t prv_rx_tail; /* main loop reads */
static volatile uint32_t prv_rx_lost;
static bool prv_inited;

static bool prv_wait_msr(uint32_t mask, uint32_t want)
{
    for (uint32_t i = 0u; i < PRV_WAIT_LOOPS; i++) {
        if ((CAN_CAN_MSR & mask) == want) {
            return true;
        }
    }
    return false;
}

void lloc_f1_can_init(void)
{
    RCC_APB2ENR |= RCC_APB2ENR_IOPBEN_Msk | RCC_APB2ENR_AFIOEN_Msk;
    RCC_APB1ENR |= RCC_APB1ENR_CANEN_Msk;
    AFIO_MAPR = (AFIO_MAPR & ~AFIO_MAPR_CAN_REMAP_Msk) | (2u << AFIO_MAPR_CAN_REMAP_Pos);
    /* PB8 input pull-up (CNF 10, MODE 00, ODR 1), PB9 AF push-pull 50 MHz (CNF 10, MODE 11) */
    GPIOB_CRH = (GPIOB_CRH & ~0xFFu) | 0x8u | (0xBu << 4);
    GPIOB_BSRR = 1u << 8;

    CAN_CAN_MCR = CAN_CAN_MCR_INRQ_Msk;  /* leave sleep, request initialisation */
    if (!prv_wait_msr(CAN_CAN_MSR_INAK_Msk | CAN_CAN_MSR_SLAK_Msk, CAN_CAN_MSR_INAK_Msk)) {
        return;  /* the controller did not answer: the bus stays closed (send says LLOC_ERR_IO) */
    }
    CAN_CAN_MCR = CAN_CAN_MCR_INRQ_Msk | CAN_CAN_MCR_ABOM_Msk | CAN_CAN_MCR_TXFP_Msk;
    const bool fast = lloc_f1_pclk1_hz() == 36000000u;
    CAN_CAN_BTR = (0u << CAN_CAN_BTR_SJW_Pos) | (1u << CAN_CAN_BTR_TS2_Pos) |
                  ((fast ? 14u : 12u) << CAN_CAN_BTR_TS1_Pos) | (3u << CAN_CAN_BTR_BRP_Pos);

    CAN_CAN_FMR |= CAN_CAN_FMR_FINIT_Msk;  /* no reception until lloc_hal_can_set_filter */

    CAN_CAN_IER = CAN_CAN_IER_FMPIE0_Msk;
    cortexm_nvic_set_prio(CAN1_RX0_IRQn, 0x60u);
    cortexm_nvic_enable(CAN1_RX0_IRQn);
    CAN_CAN_MCR &= ~CAN_CAN_MCR_INRQ_Msk;  /* normal mode after 11 recessive bits on the bus */
    (void)prv_wait_msr(CAN_CAN_MSR_INAK_Msk, 0u);  /* no bus yet: it opens later by itself */
    prv_inited = true;
}

lloc_status_t lloc_hal_can_set_filter(const uint16_t *ids, size_t n)
{
    if (!lloc_hal_can_filter_ok(ids, n)) {
        return LLOC_ERR_ARG;
    }
    if (!prv_inited) {
        return LLOC_ERR_IO;
    }
    CAN_CAN_FMR |= CAN_CAN_FMR_FINIT_Msk;
    CAN_CAN_FA1R &= ~PRV_BANKS;  /* off while they change */
    CAN_CAN_FM1R |= PRV_BANKS;   /* identifier list */
    CAN_CAN_FS1R &= ~PRV_BANKS;  /* two 16-bit slots per register */
    CAN_CAN_FFA1R &= ~PRV_BANKS; /* FIFO 0 */
    if (n > 0u) {
        uint32_t words[4];
        lloc_bxcan_filter_words(ids, n, words);
        volatile uint32_t *fr = &CAN_F0R1;  /* F0R1, F0R2, F1R1, F1R2: consecutive words */
        for (uint32_t k = 0u; k < 4u; k++) {
            fr[k] = words[k];
        }
        CAN_CAN_FA1R |= PRV_BANKS;
    }
    CAN_CAN_FMR &= ~CAN_CAN_FMR_FINIT_Msk;
    return LLOC_OK;
}

static bool prv_open(void)
{
    return prv_inited && (CAN_CAN_MSR & CAN_CAN_MSR_INAK_Msk) == 0u && (CAN_CAN_ESR & CAN_CAN_ESR_BOFF_Msk) == 0u;
}

void CAN1_RX0_IRQHandler(void);
void CAN1_RX0_IRQHandler(void)
{
    for (uint32_t k = 0u; k < 3u && (CAN_CAN_RF0R & CAN_CAN_RF0R_FMP0_Msk) != 0u; k++) {
        const uint32_t ri = CAN_CAN_RI0R;
        const uint32_t head = prv_rx_head;
        if (head - prv_rx_tail < LLOC_F1_CAN_RX_RING) {
            lloc_hal_can_frame_t *f = &prv_rx[head & (LLOC_F1_CAN_RX_RING - 1u)];
            f->id = (ri & CAN_CAN_RI0R_IDE_Msk) != 0u ? ((ri >> 3) & 0x1FFFFFFFu) | LLOC_HAL_CAN_EFF
                                                     : (ri >> CAN_CAN_RI0R_STID_Pos) & 0x7FFu;
            const uint32_t dlc = CAN_CAN_RDT0R & CAN_CAN_RDT0R_DLC_Msk;
            f->dlc = (uint8_t)(dlc > 8u ? 8u : dlc);
            uint32_t lohi[2];
            lohi[0] = CAN_CAN_RDL0R;
            lohi[1] = CAN_CAN_RDH0R;
            (void)memcpy(f->data, lohi, sizeof lohi);  /* data byte 0 = the low byte of RDL (little-endian) */
            prv_rx_head = head + 1u;
        } else {
            prv_rx_lost++;
        }
        CAN_CAN_RF0R = CAN_CAN_RF0R_RFOM0_Msk;  /* release the FIFO slot */
    }
    if ((CAN_CAN_RF0R & CAN_CAN_RF0R_FOVR0_Msk) != 0u) {
        prv_rx_lost++;
        CAN_CAN_RF0R = CAN_CAN_RF0R_FOVR0_Msk;
    }
}

bool lloc_hal_can_recv(lloc_hal_can_frame_t *f)
{
    if (f == NULL) {
        return false;
    }
    const uint32_t tail = prv_rx_tail;
    if (tail == prv_rx_head) {
        return false;
    }
    *f = prv_rx[tail & (LLOC_F1_CAN_RX_RING - 1u)];
    prv_rx_tail = tail + 1u;
    return true;
}

lloc_status_t lloc_hal_can_send(const lloc_hal_can_frame_t *f)
{
    if (!lloc_hal_can_frame_ok(f)) {
        return LLOC_ERR_ARG;
    }
    const bool ext = (f->id & LLOC_HAL_CAN_EFF) != 0u;
    const uint32_t id = f->id & ~LLOC_HAL_CAN_EFF;
    if (!prv_open()) {
        return LLOC_ERR_IO;
    }
    const uint32_t tsr = CAN_CAN_TSR;
    if ((tsr & (CAN_CAN_TSR_TME0_Msk | CAN_CAN_TSR_TME1_Msk | CAN_CAN_TSR_TME2_Msk)) == 0u) {
        return LLOC_ERR_FULL;
    }
    const uint32_t mb = (tsr & CAN_CAN_TSR_CODE_Msk) >> CAN_CAN_TSR_CODE_Pos;  /* next empty mailbox */
    volatile uint32_t *m = &CAN_CAN_TI0R + 4u * mb;  /* TIxR, TDTxR, TDLxR, TDHxR; stride 0x10 */
    uint32_t lohi[2];
    (void)memcpy(lohi, f->data, sizeof lohi);  /* data byte 0 = the low byte of TDL (little-endian) */
    m[1] = f->dlc;
    m[2] = lohi[0];
    m[3] = lohi[1];
    m[0] = (ext ? (id << 3) | CAN_CAN_TI0R_IDE_Msk : id << CAN_CAN_TI0R_STID_Pos) | CAN_CAN_TI0R_TXRQ_Msk;
    return LLOC_OK;
}
