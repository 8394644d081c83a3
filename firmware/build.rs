//! Teensy 4.0 memory layout and linker script (imxrt-rt), only when cross-building the board
//! binary. Like teensy4-bsp's own `rt` layout but with the 512 KiB FlexRAM split 160 KiB ITCM
//! (code, ~100 KiB used) / 352 KiB DTCM: the app (~160 KiB, in main's frame) and a rebuilt
//! estimator (~115 KiB temporary) must fit the stack, which is in DTCM (zero wait states).

/// FlexRAM banks of 32 KiB (16 in all): code, data.
#[cfg(feature = "board")]
const ITCM_BANKS: u32 = 5;
#[cfg(feature = "board")]
const DTCM_BANKS: u32 = 11;
/// Stack: the app + an estimator temporary + call frames; the QEMU harness measures the peak
/// (scripts/checks/50-firmware.sh fails if it exceeds this).
#[cfg(feature = "board")]
pub const STACK_BYTES: usize = 296 * 1024;
/// Program region of the 2 MiB flash (the rest: EEPROM emulation area and PJRC's restore program).
#[cfg(feature = "board")]
const FLASH_PROGRAM_BYTES: usize = 1984 * 1024;

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    let target_os = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    if target_os != "none" || std::env::var_os("CARGO_FEATURE_BOARD").is_none() {
        return;
    }
    #[cfg(feature = "board")]
    {
        use imxrt_rt::{Family, FlexRamBanks, Memory, RuntimeBuilder};
        let built = RuntimeBuilder::from_flexspi(Family::Imxrt1060, FLASH_PROGRAM_BYTES)
            .flexram_banks(FlexRamBanks { ocram: 0, itcm: ITCM_BANKS, dtcm: DTCM_BANKS })
            .text(Memory::Itcm)
            .rodata(Memory::Ocram)
            .vectors(Memory::Dtcm)
            .data(Memory::Dtcm)
            .bss(Memory::Dtcm)
            .uninit(Memory::Ocram)
            .stack(Memory::Dtcm)
            .stack_size(STACK_BYTES)
            .heap(Memory::Ocram)
            .heap_size(0)
            .linker_script_name("t4link.x")
            .build();
        if let Err(e) = built {
            panic!("imxrt-rt runtime layout: {e}");
        }
        println!("cargo:rustc-link-arg-bins=-Tt4link.x");
    }
}
