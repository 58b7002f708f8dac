//! `hpgr-mbd`: serves an MBD model over stdin/stdout (see `hpgr_mbd::process`).
//!
//! ```text
//! hpgr-mbd --model NAME
//! ```
//!
//! Reads requests of the `hpgr_mbd::process::protocol` on stdin and answers on stdout until stdin
//! ends. Logs go to stderr only. Exit status: 0 when stdin ends cleanly, 1 on a protocol or I/O
//! error, 2 on a usage error.

use std::process::ExitCode;
use std::str::FromStr;

use hpgr_mbd::process::{protocol::PROTOCOL_VERSION, serve};
use hpgr_mbd::ModelKind;

const NAME: &str = "hpgr-mbd";

fn usage() -> String {
    let models: Vec<String> = ModelKind::ALL
        .iter()
        .map(|k| format!("  {}", k.name()))
        .collect();
    format!(
        "{NAME} {version}: serves an MBD model over stdin/stdout (the hpgr-mbd process protocol, \
         version {PROTOCOL_VERSION})\n\
         \n\
         Usage: {NAME} --model NAME\n\
         \n\
         Options:\n  \
         --model NAME   the model to serve (also --model=NAME)\n  \
         -h, --help     print this help\n  \
         -V, --version  print the version\n\
         \n\
         Models:\n{models}\n\
         \n\
         Requests are read from stdin and answered on stdout until stdin ends; logs go to \
         stderr. Exit status: 0 at the end of stdin, 1 on a protocol error, 2 on a usage error.",
        version = env!("CARGO_PKG_VERSION"),
        models = models.join("\n"),
    )
}

enum Parsed {
    Serve(ModelKind),
    Help,
    Version,
}

fn parse(args: impl IntoIterator<Item = String>) -> Result<Parsed, String> {
    let mut model: Option<String> = None;
    let mut args = args.into_iter();
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "-h" | "--help" => return Ok(Parsed::Help),
            "-V" | "--version" => return Ok(Parsed::Version),
            "--model" => {
                let value = args
                    .next()
                    .ok_or_else(|| "`--model` needs a value: --model NAME".to_string())?;
                if model.replace(value).is_some() {
                    return Err("`--model` given twice".into());
                }
            }
            _ => {
                if let Some(value) = arg.strip_prefix("--model=") {
                    if model.replace(value.to_string()).is_some() {
                        return Err("`--model` given twice".into());
                    }
                } else {
                    return Err(format!("unexpected argument `{arg}`"));
                }
            }
        }
    }
    let model = model.ok_or_else(|| "missing `--model NAME`".to_string())?;
    ModelKind::from_str(&model).map(Parsed::Serve)
}

fn main() -> ExitCode {
    let kind = match parse(std::env::args().skip(1)) {
        Ok(Parsed::Serve(kind)) => kind,
        Ok(Parsed::Help) => {
            // Help goes to stdout only when asked for; it is not served to a client.
            println!("{}", usage());
            return ExitCode::SUCCESS;
        }
        Ok(Parsed::Version) => {
            println!("{NAME} {}", env!("CARGO_PKG_VERSION"));
            return ExitCode::SUCCESS;
        }
        Err(message) => {
            eprintln!(
                "{NAME}: error: {message}\n(run `{NAME} --help` for the usage and the models)"
            );
            return ExitCode::from(2);
        }
    };
    let stdin = std::io::stdin().lock();
    let stdout = std::io::stdout().lock();
    match serve(kind.instantiate(), stdin, stdout) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{NAME} (model `{kind}`): error: {e}");
            ExitCode::from(1)
        }
    }
}
