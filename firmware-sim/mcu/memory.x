/* A Cortex-M4F part with 256 KiB flash and 64 KiB RAM (STM32F401CC memory map). */
MEMORY
{
  FLASH : ORIGIN = 0x08000000, LENGTH = 256K
  RAM   : ORIGIN = 0x20000000, LENGTH = 64K
}
