// The Teensy 4.0 memory split, shared by build.rs (which lays out the image with imxrt-rt,
// `include!`s this file) and the QEMU check (the measured stack peak). Constants only.

/// FlexRAM banks of 32 KiB (16 in all) given to ITCM (code, ~100 KiB used) and DTCM (data).
pub const ITCM_BANKS: u32 = 5;
pub const DTCM_BANKS: u32 = 11;
/// Stack (in DTCM): main's frame holds the estimator (~115 KiB) and the app (~45 KiB), and a
/// parameter change rebuilds the estimator; the QEMU harness measures the peak of those code
/// paths (~186 KiB, docs/results/firmware-cpu.md) and the check fails without 16 KiB to spare.
pub const STACK_BYTES: usize = 256 * 1024;
/// Program region of the 2 MiB flash (above it: the EEPROM emulation area, which holds the
/// parameter record, and PJRC's restore program in the last 4 KiB).
pub const FLASH_PROGRAM_BYTES: usize = 1984 * 1024;
