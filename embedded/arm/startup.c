/*
 * Minimal Cortex-M startup for the QEMU mps2 boards (and a model for real parts):
 * vector table with the initial stack pointer and the reset handler, which turns
 * the FPU on and hands over to newlib's _start (zeroes .bss, sets up semihosting
 * stdio, runs constructors, calls main, exit). .data is not copied: QEMU's -kernel
 * loads every section at its link address (see mps2.ld). A flash-based part needs
 * a .data copy loop here.
 */
#include <stdint.h>

extern void _start(void);
extern uint32_t __stack_top;

void Reset_Handler(void);
void Default_Handler(void);

#define CPACR (*(volatile uint32_t *)0xE000ED88u)

void Reset_Handler(void)
{
    /* Full access to CP10 and CP11 (the FPU) before any floating-point instruction. */
    CPACR |= 0xFu << 20;
    __asm__ volatile("dsb\n\tisb" ::: "memory");
    _start();
    for (;;) {
    }
}

void Default_Handler(void)
{
    for (;;) {
    }
}

typedef void (*vector)(void);

/* Initial SP, reset, then NMI, HardFault, MemManage, BusFault, UsageFault,
 * 4 reserved, SVCall, DebugMonitor, reserved, PendSV, SysTick. */
__attribute__((section(".vectors"), used)) const vector nhtrack_vectors[16] = {
    (vector)(uintptr_t)&__stack_top,
    Reset_Handler,
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    0, 0, 0, 0,
    Default_Handler, Default_Handler, 0, Default_Handler, Default_Handler,
};
