/* QEMU mps2-an500 (Cortex-M7): ZBT SSRAM1 at 0x0 holds the image (our
   "flash"), ZBT SSRAM2/3 at 0x20000000 is the data RAM (static state,
   frame buffer, stack). Both are 4 MiB. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}
