/* Cortex-M4F start-up for the replay under QEMU's mps2-an386: the vector table, the FPU on,
 * .bss zeroed, the stack painted (its high-water mark is measured after the replay), SysTick
 * counting (QEMU runs with -icount: the count measures instructions, not the cycles of a real
 * core), then the replay and a report on semihosting's stdout. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

extern uint32_t __bss_start__[], __bss_end__[], __stack_limit[], __stack_top[];
extern uint32_t __stack_paint_top[]; /* the linker script's: below start-up's own frame */
extern void initialise_monitor_handles(void);
extern int replay(void);
extern unsigned long replay_ticks_spent, replay_steps;

void reset_handler(void);
void systick_handler(void);
static void halt(void) { for (;;) {} }

#define PAINT 0xC0FFEE11u
#define SYST_CSR (*(volatile uint32_t*)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t*)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t*)0xE000E018u)
#define CPACR (*(volatile uint32_t*)0xE000ED88u)

static volatile unsigned long wraps = 0;

__attribute__((section(".vectors"), used)) static void (*const vectors[16])(void) = {
    (void (*)(void))(uintptr_t)__stack_top, reset_handler, halt, halt, halt, halt, halt, 0,
    0, 0, 0, halt, halt, 0, halt, systick_handler};

void systick_handler(void) { ++wraps; }

/* SysTick counts since start-up, 24 bits extended by the wraps. */
unsigned long replay_clock(void) {
  unsigned long high, low;
  do {
    high = wraps;
    low = 0xFFFFFFu - (SYST_CVR & 0xFFFFFFu);
  } while (high != wraps);
  return (high << 24) + low;
}

/* Counts of a loop of a known number of instructions: what one SysTick count is worth. */
static double counts_per_instruction(void) {
  unsigned long start = replay_clock(), n = 1000000;
  __asm__ volatile("1: subs %0, %0, #1\n bne 1b" : "+r"(n) : : "cc");
  return (double)(replay_clock() - start) / 2.0e6;
}

void reset_handler(void) {
  uint32_t *p, *used;
  int status;
  double per;
  CPACR |= 0xFu << 20; /* CP10, CP11: the FPU */
  __asm__ volatile("dsb\n isb");
  for (p = __bss_start__; p < __bss_end__; ++p) *p = 0;
  for (p = __stack_limit; p < __stack_paint_top; ++p) *p = PAINT;
  SYST_RVR = 0xFFFFFFu;
  SYST_CVR = 0;
  SYST_CSR = 7; /* the core's clock, its interrupt, on */
  initialise_monitor_handles();
  per = counts_per_instruction();
  status = replay();
  for (used = __stack_limit; used < __stack_top && *used == PAINT; ++used) {}
  printf("steps %lu\n", replay_steps);
  if (replay_steps > 0)
    printf("instructions_per_step %.0f\n", (double)replay_ticks_spent / per / (double)replay_steps);
  printf("stack_bytes %lu\n", (unsigned long)((uintptr_t)__stack_top - (uintptr_t)used));
  printf("status %d\n", status);
  exit(status);
}

void _init(void) {}
void _fini(void) {}
