//! Teensy 4.0 memory layout and linker script (imxrt-rt), only when cross-building the board
//! binary. Like teensy4-bsp's own `rt` layout but with the 512 KiB FlexRAM split as
//! src/memory_layout.rs says (160 KiB ITCM / 352 KiB DTCM): the app and a rebuilt estimator must
//! fit the stack, which is in DTCM (zero wait states).

#[cfg(feature = "board")]
mod memory_layout {
    include!("src/memory_layout.rs");
}

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=src/memory_layout.rs");
    let target_os = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    if target_os != "none" || std::env::var_os("CARGO_FEATURE_BOARD").is_none() {
        return;
    }
    #[cfg(feature = "board")]
    {
        use imxrt_rt::{Family, FlexRamBanks, Memory, RuntimeBuilder};
        use memory_layout::{DTCM_BANKS, FLASH_PROGRAM_BYTES, ITCM_BANKS, STACK_BYTES};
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
