/* Stack painting: before anything else runs (.init1, ahead of avr-libc's
 * stack-pointer set-up in .init2), fill the SRAM from the end of the static
 * data (_end, after .data, .bss and .noinit) up to RAMEND with 0xC5. The
 * stack grows down from RAMEND, so the highest address still painted marks
 * the deepest the stack has reached: the harness reads it from the simulated
 * SRAM (`hil bench`'s stack high-water mark), a debugger does the same on a
 * real board. Plain assembly: at this point r1 is not yet zero and no C
 * code may run. */
#include <avr/io.h>

void stack_paint(void) __attribute__((naked, used, section(".init1")));

void stack_paint(void)
{
    __asm volatile(
        "    ldi r30, lo8(_end)\n"
        "    ldi r31, hi8(_end)\n"
        "    ldi r24, 0xc5\n"
        "    ldi r25, hi8(%[top])\n"
        "    rjmp 2f\n"
        "1:  st Z+, r24\n"
        "2:  cpi r30, lo8(%[top])\n"
        "    cpc r31, r25\n"
        "    brlo 1b\n"
        "    breq 1b\n"
        :
        : [top] "i"(RAMEND)
        : "r24", "r25", "r30", "r31", "memory");
}
