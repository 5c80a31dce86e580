/* Output sections of the two regions cortex-m-rt does not know, included by
   memory-*.x. Both are NOLOAD: nothing is copied at start-up.
   .model_flash: the model partition (the blob, programmed over semihosting
   the way a flasher writes the second bank; read in place).
   .sram12: statics the firmware zeroes itself before first use
   (__ssram12..__esram12), as start-up code does for RAM other than .bss. */
SECTIONS
{
  .model_flash (NOLOAD) : ALIGN(4)
  {
    *(.model_flash .model_flash.*);
  } > MODELFLASH

  .sram12 (NOLOAD) : ALIGN(4)
  {
    __ssram12 = .;
    *(.sram12 .sram12.*);
    . = ALIGN(4);
    __esram12 = .;
  } > SRAM12
} INSERT AFTER .uninit;
