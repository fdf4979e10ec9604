//! The `volslice` binary: parses the command line (`cli`), prints any error as one line, and
//! fails a run that drew validation messages.

mod cli;

use std::process::ExitCode;

fn main() -> ExitCode {
    let (cli, renamed) = cli::parse();
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or(cli.log_filter()))
        .init();
    for warning in renamed {
        log::warn!("{warning}");
    }
    let result = cli.run();
    // With VOLSLICE_VALIDATION=1, a validation warning or error fails the run, even one that
    // left the result intact.
    let messages = volslice::vk::validation_message_count();
    match result {
        Err(e) => {
            // Whatever a file or a server put in the message, no control byte reaches the
            // terminal (line breaks aside).
            eprintln!(
                "error: {}",
                volslice::untrusted::escape_lines(&e.to_string())
            );
            match e {
                volslice::Error::Usage(_) => {
                    eprintln!("\nFor more information, try '--help'.");
                    ExitCode::from(2)
                }
                volslice::Error::Interrupted(_) => ExitCode::from(130),
                _ => ExitCode::FAILURE,
            }
        }
        Ok(()) if messages > 0 => {
            eprintln!(
                "error: {messages} Vulkan validation messages (printed above as `vulkan: …`)"
            );
            ExitCode::FAILURE
        }
        Ok(()) => ExitCode::SUCCESS,
    }
}
