//! The engine of the `softex` command line, shared with the other front ends (the Python
//! package, a render farm's workers), so that each writes exactly what `softex` writes:
//!
//! - [`load`]: reading scene files (size limit, UTF-8, located errors);
//! - [`points`]: `softex eval`'s input lines;
//! - [`atomic`]: outputs that appear complete or not at all, and their clean-up on interrupt;
//! - [`renderer`]: render options over a scene's `[render]` table, in the command line's words;
//! - [`animate`]: the animation engine (`Job` → [`animate::run`]), and [`sink`], its output
//!   formats (one file each);
//! - [`memory`]: allocator settings for processes that render many frames;
//! - [`fluid`]: the generated fluid sequence of `examples/particles/` (for `softex gallery`);
//! - [`CliError`]: the one error type, `SUBJECT: error: MESSAGE`.
//!
//! No argument parsing, terminal or signal handler here: the `softex` binary (`src/main.rs`
//! and `src/cli/`) adds clap, the progress bars and the Ctrl-C handler. A front end that does
//! not want those builds this library with `default-features = false`.
#![warn(missing_docs)]

pub mod animate;
pub mod atomic;
pub mod error;
pub mod fluid;
pub mod load;
pub mod memory;
pub mod points;
pub mod renderer;
pub mod sink;

pub use error::CliError;
