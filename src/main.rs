//! `daf` binary: parse arguments, initialise tracing, dispatch, map the outcome to an exit
//! code (the only place that does; codes are listed in `cli`).

use clap::Parser;
use daf::cli::{dispatch, Cli, EXIT_OK};
use tracing_subscriber::EnvFilter;

fn main() {
    // Like every Unix filter: a closed stdout (`daf fit DIR | head`) ends the process quietly
    // instead of panicking inside `println!`.
    #[cfg(unix)]
    // SAFETY: called first thing, before any thread exists; restores the default disposition.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    let filter = EnvFilter::try_from_default_env()
        .or_else(|_| EnvFilter::try_new(&cli.log))
        .unwrap_or_else(|_| EnvFilter::new("warn"));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
    let code = match dispatch(cli) {
        Ok(()) => EXIT_OK,
        Err(f) => {
            eprintln!("daf: error: {:#}", f.error);
            f.code
        }
    };
    std::process::exit(code);
}
