/* QEMU mps2-an386: the vector table must sit at 0x0 (VTOR resets to 0).
 * Region sizes follow the QEMU model (4 MiB each); the stack reservation is
 * the one the STM32G474 image uses, so a test that overflows it on QEMU would
 * overflow it on the part too (the bench measures the high-water mark). */
MEMORY
{
  FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}
INCLUDE sections.ld
