/* Apollo3 Blue: 1 MB flash, 384 kB SRAM. The first 48 kB of flash hold
   Ambiq's secure bootloader; SparkFun's SVL loads the application at 0xC000. */
MEMORY
{
  FLASH : ORIGIN = 0x0000C000, LENGTH = 976K
  RAM   : ORIGIN = 0x10000000, LENGTH = 384K
}
