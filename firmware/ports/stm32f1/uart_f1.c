/* stm32f1 port: the two UARTs (RM0008 section 27 "USART", 13 "DMA").
 *   LRF  = USART2 (PA2 TX, PA3 RX), APB1 36 MHz: 9600 .. 500000 baud (500000 = BRR 4.5 exactly).
 *   HOST = USART1 (PA9 TX, PA10 RX), APB2 72 MHz: 460800 baud by default (docs/protocol/hostlink.md).
 * Receive: DMA1 in circular mode into a power-of-two ring (USART2_RX = channel 6, USART1_RX =
 * channel 5); the half/full-transfer interrupts count laps, the IDLE-line interrupt wakes the main
 * loop at the end of a burst (a telegram) so it is drained without waiting for the next tick.
 * The write position is laps * N + (N - CNDTR), read consistently with the TC flag (a wrap whose
 * interrupt has not run yet counts). Bytes the reader fell more than a ring behind on are counted
 * in lloc_hal_uart_rx_dropped(), as are overrun errors.
 * Transmit: a software ring drained by the TXE interrupt. */
#include <string.h>

#include "f1_port.h"

#include "lineloc/hal.h"

#ifndef LLOC_F1_LRF_RX_RING
#define LLOC_F1_LRF_RX_RING 1024u /* 20 ms at 500 kbaud: a localizer cycle must not block longer */
#endif
#ifndef LLOC_F1_HOST_RX_RING
#define LLOC_F1_HOST_RX_RING 256u
#endif
#ifndef LLOC_F1_LRF_TX_RING
#define LLOC_F1_LRF_TX_RING 64u   /* requests are <= 16 bytes */
#endif
#ifndef LLOC_F1_HOST_TX_RING
#define LLOC_F1_HOST_TX_RING 512u /* the app keeps whole frames in its own ring */
#endif
_Static_assert((LLOC_F1_LRF_RX_RING & (LLOC_F1_LRF_RX_RING - 1u)) == 0u, "power of two (lap arithmetic)");
_Static_assert((LLOC_F1_HOST_RX_RING & (LLOC_F1_HOST_RX_RING - 1u)) == 0u, "power of two (lap arithmetic)");
_Static_assert((LLOC_F1_LRF_TX_RING & (LLOC_F1_LRF_TX_RING - 1u)) == 0u && (LLOC_F1_HOST_TX_RING & (LLOC_F1_HOST_TX_RING - 1u)) == 0u, "power of two (indices mod 2N)");
_Static_assert(LLOC_F1_LRF_TX_RING <= 0x4000u && LLOC_F1_HOST_TX_RING <= 0x4000u, "16-bit indices mod 2N");

/* USART1 and USART2 have the same layout; the field masks of USART1 serve both. */
_Static_assert(USART2_SR_IDLE_Msk == USART1_SR_IDLE_Msk && USART2_CR1_TXEIE_Msk == USART1_CR1_TXEIE_Msk,
               "same USART layout");
#define PRV_SR(u)  (u)->regs[0]
#define PRV_DR(u)  (u)->regs[1]
#define PRV_BRR(u) (u)->regs[2]
#define PRV_CR1(u) (u)->regs[3]
#define PRV_CR3(u) (u)->regs[5]
/* DMA channel n: CCRn, CNDTRn, CPARn, CMARn are consecutive words */
#define PRV_CCR(u)   (u)->dma[0]
#define PRV_CNDTR(u) (u)->dma[1]
#define PRV_CPAR(u)  (u)->dma[2]
#define PRV_CMAR(u)  (u)->dma[3]

typedef struct {
    volatile uint32_t *regs;
    volatile uint32_t *dma;
    uint32_t dma_shift;      /* 4 * (channel - 1): the channel's flags in DMA1_ISR/IFCR */
    uint8_t *rx;
    uint32_t rx_size;
    volatile uint32_t rx_laps;
    uint32_t rx_rd;          /* bytes taken so far (mod 2^32) */
    volatile uint32_t rx_dropped;
    uint8_t *tx;
    uint16_t tx_size;
    volatile uint16_t tx_head; /* written by the main loop */
    volatile uint16_t tx_tail; /* written by the ISR */
    bool apb1;
} prv_uart_t;

static uint8_t prv_lrf_rx[LLOC_F1_LRF_RX_RING];
static uint8_t prv_host_rx[LLOC_F1_HOST_RX_RING];
static uint8_t prv_lrf_tx[LLOC_F1_LRF_TX_RING];
static uint8_t prv_host_tx[LLOC_F1_HOST_TX_RING];

static prv_uart_t prv_u[LLOC_HAL_UART_COUNT] = {
    [LLOC_HAL_UART_LRF] = {.regs = &USART2_SR, .dma = &DMA1_CCR6, .dma_shift = 20u, .rx = prv_lrf_rx,
                           .rx_size = LLOC_F1_LRF_RX_RING, .tx = prv_lrf_tx, .tx_size = LLOC_F1_LRF_TX_RING,
                           .apb1 = true},
    [LLOC_HAL_UART_HOST] = {.regs = &USART1_SR, .dma = &DMA1_CCR5, .dma_shift = 16u, .rx = prv_host_rx,
                            .rx_size = LLOC_F1_HOST_RX_RING, .tx = prv_host_tx,
                            .tx_size = LLOC_F1_HOST_TX_RING, .apb1 = false},
};

static uint32_t prv_brr(const prv_uart_t *u, uint32_t baud)
{
    if (baud == 0u) {
        return 0u;
    }
    const uint32_t pclk = u->apb1 ? lloc_f1_pclk1_hz() : lloc_f1_pclk2_hz();
    const uint32_t brr = (pclk + baud / 2u) / baud;  /* USARTDIV in 1/16 units (16x oversampling) */
    if (brr < 16u || brr > 0xFFFFu) {
        return 0u;
    }
    const uint32_t actual = pclk / brr;
    const uint32_t err = actual > baud ? actual - baud : baud - actual;
    /* within 2 %: err * 1000 <= baud * 20, divided by 20; brr >= 16 bounds baud and actual by
     * pclk / 15.5 < 4.7e6, so err * 50 < 2.4e8 fits 32 bits */
    return err * 50u <= baud ? brr : 0u;
}

static void prv_start(prv_uart_t *u, uint32_t baud, uint32_t irq_uart, uint32_t irq_dma)
{
    PRV_CCR(u) = 0u;
    PRV_CPAR(u) = (uint32_t)(uintptr_t)&PRV_DR(u);
    PRV_CMAR(u) = (uint32_t)(uintptr_t)u->rx;
    PRV_CNDTR(u) = u->rx_size;
    DMA1_IFCR = 0xFu << u->dma_shift;
    PRV_CCR(u) = DMA1_CCR1_MINC_Msk | DMA1_CCR1_CIRC_Msk | DMA1_CCR1_HTIE_Msk | DMA1_CCR1_TCIE_Msk |
                 (2u << DMA1_CCR1_PL_Pos) | DMA1_CCR1_EN_Msk; /* periph -> memory, bytes, high priority */
    PRV_BRR(u) = prv_brr(u, baud);
    PRV_CR3(u) = USART1_CR3_DMAR_Msk;
    PRV_CR1(u) = USART1_CR1_UE_Msk | USART1_CR1_TE_Msk | USART1_CR1_RE_Msk | USART1_CR1_IDLEIE_Msk;
    cortexm_nvic_set_prio(irq_uart, 0x50u);
    cortexm_nvic_set_prio(irq_dma, 0x50u);
    cortexm_nvic_enable(irq_uart);
    cortexm_nvic_enable(irq_dma);
}

void lloc_f1_uart_init(void)
{
    RCC_AHBENR |= RCC_AHBENR_DMA1EN_Msk;
    RCC_APB2ENR |= RCC_APB2ENR_IOPAEN_Msk | RCC_APB2ENR_AFIOEN_Msk | RCC_APB2ENR_USART1EN_Msk;
    RCC_APB1ENR |= RCC_APB1ENR_USART2EN_Msk;
    /* PA2, PA9: alternate function push-pull 50 MHz (MODE 11, CNF 10); PA3, PA10: input pull-up
     * (MODE 00, CNF 10, ODR 1) */
    GPIOA_CRL = (GPIOA_CRL & ~(0xFFu << 8)) | (0xBu << 8) | (0x8u << 12);
    GPIOA_CRH = (GPIOA_CRH & ~(0xFF0u)) | (0xBu << 4) | (0x8u << 8);
    GPIOA_BSRR = (1u << 3) | (1u << 10);
    prv_start(&prv_u[LLOC_HAL_UART_LRF], 9600u, USART2_IRQn, DMA1_CHANNEL6_IRQn);
    prv_start(&prv_u[LLOC_HAL_UART_HOST], 460800u, USART1_IRQn, DMA1_CHANNEL5_IRQn);
}

lloc_status_t lloc_hal_uart_set_baud(lloc_hal_uart_t uart, uint32_t baud)
{
    if ((unsigned)uart >= (unsigned)LLOC_HAL_UART_COUNT) {
        return LLOC_ERR_ARG;
    }
    prv_uart_t *u = &prv_u[uart];
    const uint32_t brr = prv_brr(u, baud);
    if (brr == 0u) {
        return LLOC_ERR_ARG;
    }
    const uint32_t pm = cortexm_irq_save();
    const uint32_t cr1 = PRV_CR1(u);
    PRV_CR1(u) = cr1 & ~USART1_CR1_UE_Msk;
    PRV_BRR(u) = brr;
    PRV_CR1(u) = cr1 | USART1_CR1_UE_Msk;
    cortexm_irq_restore(pm);
    return LLOC_OK;
}

static uint32_t prv_rx_written(const prv_uart_t *u)
{
    const uint32_t pm = cortexm_irq_save();
    const uint32_t c1 = PRV_CNDTR(u);
    const bool tc = (DMA1_ISR & (DMA1_ISR_TCIF1_Msk << u->dma_shift)) != 0u;
    const uint32_t c2 = PRV_CNDTR(u);
    const uint32_t laps = u->rx_laps;
    cortexm_irq_restore(pm);
    return tc ? (laps + 1u) * u->rx_size + (u->rx_size - c2) : laps * u->rx_size + (u->rx_size - c1);
}

size_t lloc_hal_uart_read(lloc_hal_uart_t uart, uint8_t *dst, size_t cap)
{
    if ((unsigned)uart >= (unsigned)LLOC_HAL_UART_COUNT || dst == NULL) {
        return 0u;
    }
    prv_uart_t *u = &prv_u[uart];
    const uint32_t wr = prv_rx_written(u);
    uint32_t avail = wr - u->rx_rd;
    if (avail > u->rx_size) {  /* the DMA lapped the reader: skip to half a ring behind */
        const uint32_t keep = u->rx_size / 2u;
        u->rx_dropped += avail - keep;
        u->rx_rd = wr - keep;
        avail = keep;
    }
    const uint32_t start = u->rx_rd;
    size_t n = avail < cap ? avail : cap;
    for (size_t i = 0u; i < n; i++) {
        dst[i] = u->rx[(start + (uint32_t)i) & (u->rx_size - 1u)];
    }
    u->rx_rd = start + (uint32_t)n;
    if (prv_rx_written(u) - start > u->rx_size) {
        u->rx_dropped += (uint32_t)n;  /* overwritten while copying: the parser sees a bad CRC */
    }
    return n;
}

size_t lloc_hal_uart_write(lloc_hal_uart_t uart, const uint8_t *src, size_t n)
{
    if ((unsigned)uart >= (unsigned)LLOC_HAL_UART_COUNT || src == NULL) {
        return 0u;
    }
    prv_uart_t *u = &prv_u[uart];
    uint16_t head = u->tx_head;
    const uint16_t tail = u->tx_tail;
    const uint16_t used = (uint16_t)((uint16_t)(head - tail) & (uint16_t)(2u * u->tx_size - 1u));
    const size_t space = (size_t)u->tx_size - used;
    const size_t k = n < space ? n : space;
    for (size_t i = 0u; i < k; i++) {
        u->tx[head & (u->tx_size - 1u)] = src[i];
        head = (uint16_t)((uint16_t)(head + 1u) & (uint16_t)(2u * u->tx_size - 1u));
    }
    u->tx_head = head;  /* indices run mod 2N so full and empty differ */
    if (k > 0u) {
        const uint32_t pm = cortexm_irq_save();
        PRV_CR1(u) |= USART1_CR1_TXEIE_Msk;
        cortexm_irq_restore(pm);
    }
    return k;
}

uint32_t lloc_hal_uart_rx_dropped(lloc_hal_uart_t uart)
{
    return (unsigned)uart < (unsigned)LLOC_HAL_UART_COUNT ? prv_u[uart].rx_dropped : 0u;
}

/* An on-chip UART is never down. Framing and noise errors are not counted on the F103 (the
 * image has no RAM left for the counters, docs/reliability.md): a corrupted byte fails its SICK
 * or hostlink CRC, which is counted, and the parser resynchronises. */
lloc_status_t lloc_hal_uart_state(lloc_hal_uart_t uart)
{
    return (unsigned)uart < (unsigned)LLOC_HAL_UART_COUNT ? LLOC_OK : LLOC_ERR_ARG;
}

uint32_t lloc_hal_uart_errors(lloc_hal_uart_t uart)
{
    (void)uart;
    return 0u;
}

static void prv_usart_isr(prv_uart_t *u)
{
    const uint32_t sr = PRV_SR(u);
    if ((sr & (USART1_SR_IDLE_Msk | USART1_SR_ORE_Msk)) != 0u) {
        (void)PRV_DR(u);  /* SR then DR clears IDLE/ORE (RM0008 27.6.1); the DMA took the data */
        if ((sr & USART1_SR_ORE_Msk) != 0u) {
            u->rx_dropped++;
        }
    }
    if ((sr & USART1_SR_TXE_Msk) != 0u && (PRV_CR1(u) & USART1_CR1_TXEIE_Msk) != 0u) {
        const uint16_t tail = u->tx_tail;
        if (tail == u->tx_head) {
            PRV_CR1(u) &= ~USART1_CR1_TXEIE_Msk;
        } else {
            PRV_DR(u) = u->tx[tail & (u->tx_size - 1u)];
            u->tx_tail = (uint16_t)((uint16_t)(tail + 1u) & (uint16_t)(2u * u->tx_size - 1u));
        }
    }
}

static void prv_dma_isr(prv_uart_t *u)
{
    const uint32_t isr = DMA1_ISR >> u->dma_shift;
    if ((isr & DMA1_ISR_TCIF1_Msk) != 0u) {
        u->rx_laps++;
    }
    DMA1_IFCR = (isr & 0xFu) << u->dma_shift;  /* clear what was seen (GIF, TC, HT, TE) */
}

void USART1_IRQHandler(void);
void USART2_IRQHandler(void);
void DMA1_CHANNEL5_IRQHandler(void);
void DMA1_CHANNEL6_IRQHandler(void);
void USART1_IRQHandler(void) { prv_usart_isr(&prv_u[LLOC_HAL_UART_HOST]); }
void USART2_IRQHandler(void) { prv_usart_isr(&prv_u[LLOC_HAL_UART_LRF]); }
void DMA1_CHANNEL5_IRQHandler(void) { prv_dma_isr(&prv_u[LLOC_HAL_UART_HOST]); }
void DMA1_CHANNEL6_IRQHandler(void) { prv_dma_isr(&prv_u[LLOC_HAL_UART_LRF]); }
