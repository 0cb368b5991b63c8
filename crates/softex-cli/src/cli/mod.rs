//! The command layer of the `softex` binary: one file per subcommand (its clap arguments,
//! what it prints), the arguments and value parsers they share ([`args`]), `--summary json`
//! ([`summary`]) and the Ctrl-C handler ([`interrupt`]). What a command does with files and
//! frames is the engine's (the `softex_cli` library); all the maths is the `softex` library's.

pub mod animate;
pub mod args;
pub mod check;
pub mod eval;
pub mod gallery;
pub mod interrupt;
pub mod mesh;
pub mod progress;
pub mod render;
pub mod summary;
