//! What the cell's command-line tools share (`gfs` and `spraycell`): logging to stderr at the
//! level the `-v` count asks for, and the exit with the whole error chain on one line.

use std::process::ExitCode;

/// Logs to stderr: warnings by default, `-v` info, `-vv` debug, `-vvv` trace; `RUST_LOG`
/// overrides it. Call once, at the start of `main`.
pub fn init_logging(verbose: u8) {
    let default = match verbose {
        0 => "warn",
        1 => "info",
        2 => "debug",
        _ => "trace",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
    // Colours only on a terminal: a log redirected to a file or a CI log stays plain text.
    let ansi = std::io::IsTerminal::is_terminal(&std::io::stderr());
    tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).with_ansi(ansi).init();
}

/// The process's exit code for a command's `result`: success, or failure with
/// `error: <the error and its causes>` on stderr.
pub fn exit(result: anyhow::Result<()>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {}", crate::io::chain_message(err.as_ref()));
            ExitCode::FAILURE
        }
    }
}
