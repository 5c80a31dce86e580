/* STM32H743-class memory map, at addresses QEMU mps2-an500 backs with RAM.

   region      size    STM32H743 address   here (mps2-an500)        holds
   FLASH       1 MiB   0x08000000 (bank 1) 0x00000000 (ZBT SSRAM1)  vectors, code, read-only data
   MODELFLASH  1 MiB   0x08100000 (bank 2) 0x00100000 (ZBT SSRAM1)  the agent blob, read in place
   DTCM      128 KiB   0x20000000          0x20000000 (SSRAM2/3)    the stack
   RAM       512 KiB   0x24000000 (AXI)    0x20020000 (SSRAM2/3)    .data, .bss: VO state, VO pyramids (frames go into them)
   SRAM12    256 KiB   0x30000000 (D2)     0x200A0000 (SSRAM2/3)    the int8 model's f32 constants

   The sizes are the part's, so the linker refuses an image that would not
   fit it. The image (FLASH) is held to the 1 MiB flash target, the other
   bank is the model partition. QEMU has no memory at 0x08000000,
   0x24000000 or 0x30000000, hence the moved origins; code is
   position-dependent, so a build for the real part only changes ORIGINs. */
MEMORY
{
  FLASH      : ORIGIN = 0x00000000, LENGTH = 1M
  MODELFLASH : ORIGIN = 0x00100000, LENGTH = 1M
  DTCM       : ORIGIN = 0x20000000, LENGTH = 128K
  RAM        : ORIGIN = 0x20020000, LENGTH = 512K
  SRAM12     : ORIGIN = 0x200A0000, LENGTH = 256K
}

/* the stack fills DTCM, growing down from its top (cortex-m-rt would put it
   at the end of RAM) */
_stack_start = ORIGIN(DTCM) + LENGTH(DTCM);
_stack_end = ORIGIN(DTCM);

INCLUDE regions.x
