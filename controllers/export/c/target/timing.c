/* Times every decision of the flights in flights.h under QEMU -icount: the SysTick counts
 * the virtual clock, which advances 2^shift ns per instruction; a loop of known length
 * calibrates ticks per instruction. Prints one line per decision: ticks and the actions'
 * bits, for the host to compare. */
#include <stdint.h>
#include <string.h>

#include "CONTROLLER.h"
#include "flights.h"

void host_write(const char *text);

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)

static void put_uint(char **at, uint32_t v) {
    char digits[12];
    int n = 0;
    do { digits[n++] = (char)('0' + v % 10); v /= 10; } while (v);
    while (n) *(*at)++ = digits[--n];
}

static void put_hex(char **at, uint32_t v) {
    for (int i = 7; i >= 0; i--) *(*at)++ = "0123456789abcdef"[(v >> (4 * i)) & 0xF];
}

static uint32_t ticks_since(uint32_t start) { return (start - SYST_CVR) & 0xFFFFFFu; }

static CONTROLLER_state state;

int main(void) {
    char line[96];
    SYST_RVR = 0xFFFFFFu;
    SYST_CVR = 0;
    SYST_CSR = 5u; /* enabled, processor clock, no interrupt */
    /* calibration: 2 instructions per iteration (subs, bne) */
    uint32_t t0 = SYST_CVR;
    __asm__ volatile("mov r0, #50000\n1: subs r0, r0, #1\n bne 1b" ::: "r0", "cc");
    uint32_t loop = ticks_since(t0);
    t0 = SYST_CVR;
    uint32_t empty = ticks_since(t0);
    char *at = line;
    memcpy(at, "calibration ", 12); at += 12;
    put_uint(&at, loop); *at++ = ' '; put_uint(&at, empty); *at++ = ' ';
    put_uint(&at, (uint32_t)sizeof state); *at++ = '\n'; *at = 0;
    host_write(line);
    for (uint32_t k = 0; k < N_DECISIONS; k++) {
        CONTROLLER_real action[4];
        if (STARTS[k]) CONTROLLER_reset(&state);
        t0 = SYST_CVR;
        CONTROLLER_decide(OBSERVATIONS[k], &state, action);
        uint32_t ticks = ticks_since(t0);
        at = line;
        put_uint(&at, ticks);
        for (int j = 0; j < 4; j++) {
            uint32_t bits;
            memcpy(&bits, &action[j], 4);
            *at++ = ' ';
            put_hex(&at, bits);
        }
        *at++ = '\n'; *at = 0;
        host_write(line);
    }
    return 0;
}
