/* Reset, semihosting and timing for the QEMU `mps2-an386` board (a Cortex-M4F): the
 * instruction-count harness of `python -m controllers.export.target`, never flight code. */
#include <stdint.h>

extern uint32_t _estack, _sidata, _sdata, _edata, _sbss, _ebss;
int main(void);

static int semihost(int op, const void *arg) {
    register int r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

void host_write(const char *text) { semihost(0x04, text); } /* SYS_WRITE0 */

void host_exit(int code) {
    /* SYS_EXIT: ADP_Stopped_ApplicationExit (QEMU exits 0), else RunTimeErrorUnknown (1) */
    semihost(0x18, (const void *)(code == 0 ? 0x20026u : 0x20023u));
    for (;;) {
    }
}

void reset_handler(void) {
    uint32_t *src = &_sidata, *dst = &_sdata;
    while (dst < &_edata) *dst++ = *src++;
    for (dst = &_sbss; dst < &_ebss; dst++) *dst = 0;
    *(volatile uint32_t *)0xE000ED88u |= 0xFu << 20; /* CPACR: CP10, CP11 full access (FPU) */
    __asm__ volatile("dsb\n isb");
    host_exit(main());
}

static void fault(void) {
    host_write("fault\n");
    host_exit(3);
}

__attribute__((section(".vectors"), used)) static const void *vectors[16] = {
    &_estack, (const void *)reset_handler, (const void *)fault, (const void *)fault,
    (const void *)fault, (const void *)fault, (const void *)fault,
};

/* newlib's libm may set errno through its reentrancy structure; nothing else is needed */
void *_sbrk(int incr) { (void)incr; return (void *)-1; }
