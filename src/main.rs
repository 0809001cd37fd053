//! The `prsm` command line: parse, call the library, print. Bad input exits with code 2.

mod cli;

use clap::Parser;

fn main() {
    die_quietly_on_a_closed_pipe();
    quiet_device_select_layer();
    let args = cli::Cli::parse();
    match cli::run(args) {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            eprintln!("error: {}", message(&e));
            std::process::exit(exit_code(&e));
        }
    }
}

/// Exit code of a storage failure (a full disk, an I/O error): `EX_IOERR` of sysexits.h.
const EXIT_IO: i32 = 74;

/// The exit code of a failed command (docs/reliability.md): 74 when the storage failed, 2 for
/// bad input, 1 for everything else (a numerical failure, a damaged run directory, the GPU).
/// The storage is looked at first: a full disk under a path the user named is not the user's
/// mistake, and a scheduler that reads 2 would not retry the job.
fn exit_code(e: &anyhow::Error) -> i32 {
    let prsm_errors = || {
        e.chain()
            .filter_map(|c| c.downcast_ref::<prsm::PrsmError>())
    };
    let io = prsm_errors().any(|p| p.is_io_failure())
        || e.chain()
            .filter_map(|c| c.downcast_ref::<std::io::Error>())
            .any(prsm::error::is_storage_failure);
    if io {
        EXIT_IO
    } else if prsm_errors().any(|p| p.is_user_error())
        || e.downcast_ref::<cli::UsageError>().is_some()
    {
        2
    } else {
        1
    }
}

/// Restores the default action of SIGPIPE, which Rust's runtime ignores: then `println!` into a
/// closed pipe (`prsm info --model | head`) panics with "failed printing to stdout". A command-line
/// tool whose reader went away should end silently, as `cat` does.
fn die_quietly_on_a_closed_pipe() {
    #[cfg(unix)]
    // SAFETY: called first in main, before any thread exists; SIG_DFL is a valid disposition.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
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

/// Turns off Mesa's Vulkan device-select layer (an implicit layer the Vulkan loader adds to every
/// instance) unless the user steers it. wgpu enables `VK_KHR_wayland_surface` wherever the
/// driver has it; the layer then calls libwayland-client's `wl_display_connect` to find the GPU
/// of the desktop, and without a Wayland session libwayland prints `error: XDG_RUNTIME_DIR is
/// invalid or not set in the environment.` once per instance, as if it were prsm's error. prsm
/// never opens a window, so there is no desktop GPU to prefer: the adapter is chosen by
/// `--adapter` / `WGPU_ADAPTER_NAME` as before. `NODEVICE_SELECT=1` is the layer's own
/// off switch (its manifest's `disable_environment`), read by the loader at instance creation.
/// A user who sets `NODEVICE_SELECT`, `MESA_VK_DEVICE_SELECT` or `DRI_PRIME` keeps the layer.
fn quiet_device_select_layer() {
    let steered = ["NODEVICE_SELECT", "MESA_VK_DEVICE_SELECT", "DRI_PRIME"]
        .iter()
        .any(|v| std::env::var_os(v).is_some());
    if !steered {
        // Before any thread exists (first line of main), so no other thread reads the environment.
        std::env::set_var("NODEVICE_SELECT", "1");
    }
}
