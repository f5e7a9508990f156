//! Links `sstg` as a position-dependent executable on Linux. A position-independent one carries a quarter of a
//! million relative relocations (its tables of trait objects, strings and Arrow kernels), which the dynamic
//! loader applies to every page of `.data.rel.ro` at each start: about 8 ms of every process, and `sstg stage`,
//! `sstg sql` and the pipeline's shard workers are short processes. Linked at a fixed address the linker
//! resolves them once. The code is still compiled position-independent, so only the link changes (no crate
//! is rebuilt); what is lost is address-space randomisation of the executable itself.

fn main() {
    let os = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    let env = std::env::var("CARGO_CFG_TARGET_ENV").unwrap_or_default();
    if os == "linux" && env == "gnu" {
        println!("cargo:rustc-link-arg-bins=-no-pie");
    }
    println!("cargo:rerun-if-changed=build.rs");
}
