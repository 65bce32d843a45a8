//! The `speed-advisor` command: a thin adapter from the command line to the library.

mod cli;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args = match cli::Cli::try_parse() {
        Ok(args) => args,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(
                e.kind(),
                ErrorKind::DisplayHelp
                    | ErrorKind::DisplayVersion
                    | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            ) {
                let _ = e.print();
                return ExitCode::SUCCESS;
            }
            // clap's first paragraph: the reason and every argument it concerns (a list of
            // missing arguments included), without the usage block that follows.
            let text = e.render().to_string();
            let reason: Vec<&str> = text.lines().take_while(|l| !l.trim().is_empty()).collect();
            if reason.is_empty() {
                eprintln!("error: invalid arguments");
            } else {
                eprintln!("{}", reason.join("\n"));
            }
            return ExitCode::from(2);
        }
    };
    match cli::run(args) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}
