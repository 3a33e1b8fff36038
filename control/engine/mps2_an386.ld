/* QEMU's mps2-an386 (Cortex-M4F): code in ZBT SSRAM1, data, heap and stack in SSRAM2/3. */
MEMORY
{
  CODE (rx) : ORIGIN = 0x00000000, LENGTH = 4M
  RAM (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}
ENTRY(reset_handler)
SECTIONS
{
  .text : { KEEP(*(.vectors)) *(.text*) *(.rodata*) . = ALIGN(8); } > CODE
  .ARM.exidx : { *(.ARM.exidx*) } > CODE
  .data : { *(.data*) . = ALIGN(8); } > RAM
  .bss (NOLOAD) : { __bss_start__ = .; *(.bss*) *(COMMON) . = ALIGN(8); __bss_end__ = .; } > RAM
  end = .;
  _end = .;
  __stack_limit = ORIGIN(RAM) + LENGTH(RAM) - 256K;
  __stack_top = ORIGIN(RAM) + LENGTH(RAM);
  __stack_paint_top = __stack_top - 1K;
}
