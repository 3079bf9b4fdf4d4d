//! The `brickcast` command: parses arguments and calls the library crates.
//!
//! Exit status: 0 on success (and when standard output is a pipe nobody reads any more: the
//! command stops quietly, see [`commands::BrokenPipe`]); 1 for an error; 2 for a bad command
//! line; 128 + N when signal N interrupted it (130 for Ctrl-C's SIGINT, 143 for SIGTERM, 129
//! for SIGHUP: temporary outputs removed, nothing written); 101 for a bug (a panic). Every
//! error is one line on standard error — a panic too: the hook below keeps its message
//! instead of printing Rust's report, so that a panic the library catches at a dependency's
//! boundary (and reports as its own one-line error) prints nothing else, and one nobody
//! catches is printed once by `main` as `brickcast: internal error: …`. `RUST_BACKTRACE` set
//! restores Rust's own report.

mod args;
mod commands;
#[cfg(test)]
mod request_tests;

use clap::error::{ContextKind, ContextValue, ErrorKind};
use clap::Parser;

/// A clap error as one line: `--size `0x9`: `0` is not a positive integer` for a value its
/// parser refused (the parsers in `args.rs` say what is wrong), else clap's own message without
/// the usage and help hints.
fn one_line(e: &clap::Error) -> String {
    let string = |k| match e.get(k) {
        Some(ContextValue::String(s)) => Some(s.clone()),
        _ => None,
    };
    // "--size <WxH>" → "--size".
    let arg = string(ContextKind::InvalidArg)
        .map(|a| a.split_whitespace().next().unwrap_or_default().to_string());
    let value = string(ContextKind::InvalidValue).filter(|v| !v.is_empty());
    match (e.kind(), arg, value) {
        (ErrorKind::ValueValidation, Some(arg), Some(value)) => {
            let why = std::error::Error::source(e)
                .map_or_else(|| "invalid value".to_string(), |s| s.to_string());
            format!("{arg} `{}`: {why}", args::clip(&value))
        }
        (ErrorKind::InvalidValue, Some(arg), Some(value)) => {
            let valid = match e.get(ContextKind::ValidValue) {
                Some(ContextValue::Strings(v)) => v.join(", "),
                _ => String::new(),
            };
            format!("{arg} `{}`: expected one of {valid}", args::clip(&value))
        }
        _ => {
            let text = e.render().to_string();
            let mut parts = Vec::new();
            for line in text.lines().map(str::trim) {
                if line.starts_with("Usage:") || line.starts_with("For more information") {
                    break;
                }
                if !line.is_empty() {
                    parts.push(line.strip_prefix("error: ").unwrap_or(line));
                }
            }
            match parts.split_first() {
                Some((first, [])) => first.to_string(),
                Some((first, rest)) if first.ends_with(':') => {
                    format!("{first} {}", rest.join(", "))
                }
                Some((first, rest)) => format!("{first} ({})", rest.join("; ")),
                None => "invalid command line".to_string(),
            }
        }
    }
}

/// The last panic's message and place, kept by the hook `main` installs.
static LAST_PANIC: std::sync::Mutex<Option<String>> = std::sync::Mutex::new(None);

fn keep_panics_quiet() {
    if std::env::var_os("RUST_BACKTRACE").is_some() {
        return;
    }
    std::panic::set_hook(Box::new(|info| {
        let what = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "a panic".into());
        let at = info
            .location()
            .map(|l| format!(" at {}:{}", l.file(), l.line()))
            .unwrap_or_default();
        let line: String = format!("{what}{at}").replace('\n', " ");
        *LAST_PANIC.lock().unwrap_or_else(|p| p.into_inner()) = Some(line);
    }));
}

fn main() {
    keep_panics_quiet();
    match std::panic::catch_unwind(real_main) {
        Ok(()) => {}
        Err(_) => {
            let what = LAST_PANIC
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .take()
                .unwrap_or_else(|| "a panic".into());
            commands::print_err(format_args!(
                "brickcast: internal error (a bug; please report it): {what}\n"
            ));
            std::process::exit(101);
        }
    }
}

fn real_main() {
    let cli = match args::Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if !e.use_stderr() => {
            // --help, --version: clap prints them to standard output (errors ignored: a
            // closed pipe there is nobody's problem).
            let _ = e.print();
            std::process::exit(e.exit_code());
        }
        Err(e) if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
            let _ = e.print();
            std::process::exit(e.exit_code());
        }
        Err(e) => {
            // Under mpirun every rank parses the same command line: rank 0 alone says why.
            #[cfg(feature = "mpi")]
            if brickcast_mpi::launched_rank().is_some_and(|r| r != 0) {
                std::process::exit(e.exit_code());
            }
            commands::print_err(format_args!("brickcast: error: {}\n", one_line(&e)));
            std::process::exit(e.exit_code());
        }
    };
    if let Err(e) = commands::run(cli) {
        if e.downcast_ref::<commands::BrokenPipe>().is_some() {
            std::process::exit(0);
        }
        commands::print_err(format_args!("brickcast: error: {e}\n"));
        let code = e
            .downcast_ref::<commands::Interrupted>()
            .map_or(1, commands::Interrupted::exit_code);
        std::process::exit(code);
    }
}
