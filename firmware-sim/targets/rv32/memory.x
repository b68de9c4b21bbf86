/* QEMU virt, -bios none: the image is loaded into DRAM at 0x8000_0000. The first 8 MiB play the part of flash
   (code, read-only data, the .data load image), the next 8 MiB of RAM. */
MEMORY
{
  FLASH : ORIGIN = 0x80000000, LENGTH = 8M
  RAM : ORIGIN = 0x80800000, LENGTH = 8M
}
REGION_ALIAS("REGION_TEXT", FLASH);
REGION_ALIAS("REGION_RODATA", FLASH);
REGION_ALIAS("REGION_DATA", RAM);
REGION_ALIAS("REGION_BSS", RAM);
REGION_ALIAS("REGION_HEAP", RAM);
REGION_ALIAS("REGION_STACK", RAM);
