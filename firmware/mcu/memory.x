/* mps2-an386 (QEMU): code in SSRAM1 at 0x00000000, data in SSRAM2/3 at 0x20000000 (4 MiB
   each). The regions are cut to an STM32F405's 1 MiB of flash and 128 KiB of SRAM, so that
   the link fails if the firmware would not fit that part. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 1024K
  RAM   : ORIGIN = 0x20000000, LENGTH = 128K
}
