/* The whole of QEMU mps2-an500's RAM, for the folded-f32 image (cargo
   feature `f32`), whose f32 model (about 1 MB decoded and folded) does not
   fit an STM32H743-class part: 2 MiB "flash" + 2 MiB model partition in
   ZBT SSRAM1, stack, RAM and the frame-buffer region in SSRAM2/3. Same
   regions as memory-h743.x, larger. */
MEMORY
{
  FLASH      : ORIGIN = 0x00000000, LENGTH = 2M
  MODELFLASH : ORIGIN = 0x00200000, LENGTH = 2M
  DTCM       : ORIGIN = 0x20000000, LENGTH = 128K
  RAM        : ORIGIN = 0x20020000, LENGTH = 3M
  SRAM12     : ORIGIN = 0x20320000, LENGTH = 896K
}

_stack_start = ORIGIN(DTCM) + LENGTH(DTCM);
_stack_end = ORIGIN(DTCM);

INCLUDE regions.x
