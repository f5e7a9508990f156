//! One module per subcommand.

pub mod bench;
pub mod bench_memory;
pub mod bench_processes;
pub mod bench_scale;
pub mod bench_serve;
pub mod capture;
pub mod figures;
pub mod map;
pub mod nav;
pub mod run;
pub mod schema;
pub mod serve;
pub mod sql;
pub mod stage;
pub mod tables;
pub mod world;
