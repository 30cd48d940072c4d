/* STM32G474 (RE/VE/QE: same memory): 512 KiB flash in two 256 KiB banks
 * (DBANK = 1, 2 KiB pages), SRAM1 80 KiB + SRAM2 16 KiB contiguous at
 * 0x20000000, CCM SRAM 32 KiB at 0x10000000 (also at 0x20018000).
 *
 * The last 8 KiB of bank 2 hold the two-slot parameter store (FlashNvm,
 * 4 x 2 KiB pages from 0x0807E000); the image may not grow into them. The
 * core and its data fit in SRAM1+2; CCM SRAM is left free (zero-wait data
 * for a later DMA-free hot path). */
MEMORY
{
  FLASH  (rx)  : ORIGIN = 0x08000000, LENGTH = 512K - 8K
  PARAMS (r)   : ORIGIN = 0x0807E000, LENGTH = 8K
  RAM    (rwx) : ORIGIN = 0x20000000, LENGTH = 96K
  CCMRAM (rwx) : ORIGIN = 0x10000000, LENGTH = 32K
}
INCLUDE sections.ld
