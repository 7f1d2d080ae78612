//! The `crto` binary: parse arguments, run, turn errors into exit codes.

use std::process::ExitCode;

fn main() -> ExitCode {
    let mut stdout = std::io::stdout().lock();
    match crto::cli::run(std::env::args(), &mut stdout) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            let code = error.exit_code();
            if code == 0 {
                println!("{}", error.render());
            } else {
                eprintln!("{}", error.render());
            }
            ExitCode::from(code as u8)
        }
    }
}
