//! The `prsm` command line: parse, call the library, print. Bad input exits with code 2.

mod cli;

use clap::Parser;

fn main() {
    let args = cli::Cli::parse();
    match cli::run(args) {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            eprintln!("error: {}", message(&e));
            let user = e.chain().any(|c| {
                c.downcast_ref::<prsm::PrsmError>()
                    .is_some_and(|p| p.is_user_error())
            }) || e.downcast_ref::<cli::UsageError>().is_some();
            std::process::exit(if user { 2 } else { 1 });
        }
    }
}

/// The error and its causes, `: `-separated, leaving out a cause whose text the message already
/// holds (a library error that prints its source, e.g. `file: No such file or directory`).
fn message(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if out.contains(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
    }
    out
}
