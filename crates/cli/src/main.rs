//! The `brickcast` command: parses arguments and calls the library crates.

mod args;
mod commands;

use clap::Parser;

fn main() {
    let cli = args::Cli::parse();
    if let Err(e) = commands::run(cli) {
        eprintln!("brickcast: error: {e}");
        let code = if e.downcast_ref::<commands::Interrupted>().is_some() {
            130
        } else {
            1
        };
        std::process::exit(code);
    }
}
