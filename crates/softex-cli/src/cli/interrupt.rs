//! The binary's Ctrl-C handler: on SIGINT, SIGTERM or SIGHUP (the `ctrlc` crate runs it on a
//! thread of its own rather than in signal context), remove every pending output
//! ([`atomic::abandon_pending`]: ffmpeg killed first, then the temporary files), say so, and
//! exit with status 130. The engine installs no handler; the commands install this one just
//! before their first output file exists.

use std::sync::{Mutex, Once};

use softex_cli::{atomic, CliError};

/// What the handler prints.
static MESSAGE: Mutex<Option<String>> = Mutex::new(None);

/// Exit status after an interrupt (128 + SIGINT, the shell convention).
pub const INTERRUPTED_EXIT: i32 = 130;

/// Install the handler; installing it more than once is harmless.
pub fn remove_on_interrupt() -> Result<(), CliError> {
    static INSTALL: Once = Once::new();
    let mut result = Ok(());
    INSTALL.call_once(|| {
        result = ctrlc::set_handler(|| {
            // Held until the process exits, so no commit can rename a file after this point.
            let _held = atomic::abandon_pending();
            let message = MESSAGE.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
            eprintln!("{}", message.as_deref().unwrap_or("interrupted: no output written"));
            std::process::exit(INTERRUPTED_EXIT);
        })
        .map_err(|e| CliError::general(format!("cannot install the interrupt handler: {e}")));
    });
    result
}

/// Replace the handler's message (default: `interrupted: no output written`), for outputs
/// that keep finished parts.
pub fn set_interrupt_message(message: String) {
    *MESSAGE.lock().unwrap_or_else(std::sync::PoisonError::into_inner) = Some(message);
}
