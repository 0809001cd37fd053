//! The `prsm` command line: parse, call the library, print. Bad input exits with code 2.

mod cli;

use clap::Parser;

fn main() {
    let args = cli::Cli::parse();
    match cli::run(args) {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            eprintln!("error: {e:#}");
            let user = e.chain().any(|c| {
                c.downcast_ref::<prsm::PrsmError>()
                    .is_some_and(|p| p.is_user_error())
            }) || e.downcast_ref::<cli::UsageError>().is_some();
            std::process::exit(if user { 2 } else { 1 });
        }
    }
}
