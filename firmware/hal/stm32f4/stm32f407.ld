/*
 * stm32f407.ld - STM32F407xG (1 MiB flash, 128 KiB SRAM + 64 KiB CCM).
 * Also the memory map of qemu's netduinoplus2 (STM32F405RG), which runs the
 * golden-vector image.
 *
 * Flash: sector 0 (16 KiB) holds the vector table; sectors 1 and 2 (16 KiB
 * each) are the parameter store (flash_nvm.c), kept free of code so an erase
 * never hits it; code and constants start at sector 3.
 */
ENTRY(Reset_Handler)

MEMORY
{
  FLASH_VEC (rx) : ORIGIN = 0x08000000, LENGTH = 16K
  NVM (r)        : ORIGIN = 0x08004000, LENGTH = 32K
  FLASH (rx)     : ORIGIN = 0x0800C000, LENGTH = 976K
  RAM (rwx)      : ORIGIN = 0x20000000, LENGTH = 128K
  CCM (rw)       : ORIGIN = 0x10000000, LENGTH = 64K
}

/* Main stack, reserved in RAM so the size report counts it. */
_stack_size = DEFINED(_stack_size) ? _stack_size : 4K;

_nvm_bank0 = ORIGIN(NVM);
_nvm_bank1 = ORIGIN(NVM) + 16K;

SECTIONS
{
  .isr_vector :
  {
    . = ALIGN(4);
    KEEP(*(.isr_vector))
    . = ALIGN(4);
  } > FLASH_VEC

  .text :
  {
    . = ALIGN(4);
    *(.text .text.*)
    *(.rodata .rodata.*)
    *(.glue_7) *(.glue_7t)
    KEEP(*(.init)) KEEP(*(.fini))
    . = ALIGN(4);
  } > FLASH

  .ARM.exidx : { *(.ARM.exidx* .gnu.linkonce.armexidx.*) } > FLASH

  .preinit_array : { PROVIDE_HIDDEN(__preinit_array_start = .); KEEP(*(.preinit_array*)) PROVIDE_HIDDEN(__preinit_array_end = .); } > FLASH
  .init_array : { PROVIDE_HIDDEN(__init_array_start = .); KEEP(*(SORT(.init_array.*))) KEEP(*(.init_array*)) PROVIDE_HIDDEN(__init_array_end = .); } > FLASH
  .fini_array : { PROVIDE_HIDDEN(__fini_array_start = .); KEEP(*(SORT(.fini_array.*))) KEEP(*(.fini_array*)) PROVIDE_HIDDEN(__fini_array_end = .); } > FLASH

  _sidata = LOADADDR(.data);
  .data :
  {
    . = ALIGN(4);
    _sdata = .;
    *(.data .data.*)
    . = ALIGN(4);
    _edata = .;
  } > RAM AT > FLASH

  .bss (NOLOAD) :
  {
    . = ALIGN(4);
    _sbss = .;
    *(.bss .bss.*)
    *(COMMON)
    . = ALIGN(4);
    _ebss = .;
  } > RAM

  .stack (NOLOAD) :
  {
    . = ALIGN(8);
    _sstack = .;
    . = . + _stack_size;
    . = ALIGN(8);
    _estack = .;
  } > RAM

  /* Core-coupled RAM: CPU only (no DMA), not cleared at reset. */
  .ccmbss (NOLOAD) :
  {
    . = ALIGN(4);
    *(.ccmbss .ccmbss.*)
    . = ALIGN(4);
  } > CCM

  /* newlib's sbrk: the firmware allocates nothing after init, the heap is
   * empty on purpose. */
  end = _estack;
  _end = _estack;

  /DISCARD/ : { *(.ARM.attributes) }
}
