//! The `crto` binary: parse arguments, run, turn errors into exit codes.

use std::io::Write;
use std::process::ExitCode;

fn main() -> ExitCode {
    let mut stdout = std::io::stdout().lock();
    match crto::cli::run(std::env::args_os(), &mut stdout) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            let code = error.exit_code();
            // Help and version go to stdout; a closed pipe (`crto --help |
            // head`) is not an error worth a panic.
            let _ = if code == 0 {
                writeln!(stdout, "{}", error.render())
            } else {
                writeln!(std::io::stderr(), "{}", error.render())
            };
            ExitCode::from(code as u8)
        }
    }
}
