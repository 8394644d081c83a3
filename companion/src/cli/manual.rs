//! The hidden `propsonar completions <shell>` and `propsonar man --out DIR` subcommands: shell
//! completions and man pages generated from the clap definitions, for packages (scripts/build-deb.sh).

use std::io::Write as _;
use std::path::{Path, PathBuf};

use super::CliError;

/// Arguments of `propsonar completions`.
#[derive(Debug, clap::Args)]
pub struct CompletionsArgs {
    /// Shell to write the completion script for.
    #[arg(value_enum)]
    pub shell: clap_complete::Shell,
}

/// Arguments of `propsonar man`.
#[derive(Debug, clap::Args)]
pub struct ManArgs {
    /// Directory for propsonar.1 and propsonar-<subcommand>.1 (created if missing).
    #[arg(long)]
    pub out: PathBuf,
}

/// Writes the completion script of `command` for `args.shell` to stdout.
pub fn completions(args: CompletionsArgs, mut command: clap::Command) -> Result<(), CliError> {
    let name = command.get_name().to_string();
    let mut script = Vec::new();
    clap_complete::generate(args.shell, &mut command, name, &mut script);
    let mut stdout = std::io::stdout().lock();
    stdout
        .write_all(&script)
        .and_then(|()| stdout.flush())
        .map_err(|e| CliError::Runtime(anyhow::anyhow!("stdout: {e}")))
}

/// Writes one roff page per visible command (`propsonar.1`, `propsonar-run.1`, ...) into
/// `args.out` and prints their paths.
pub fn man_pages(args: ManArgs, command: clap::Command) -> Result<(), CliError> {
    std::fs::create_dir_all(&args.out)
        .map_err(|e| CliError::input(format!("--out {}: {e}", args.out.display())))?;
    let command = command.version(env!("CARGO_PKG_VERSION"));
    let mut pages = vec![(command.get_name().to_string(), command.clone())];
    for sub in command.get_subcommands().filter(|s| !s.is_hide_set() && s.get_name() != "help") {
        let name = format!("{}-{}", command.get_name(), sub.get_name());
        pages.push((name.clone(), sub.clone().name(name).version(env!("CARGO_PKG_VERSION"))));
    }
    for (name, page) in pages {
        let path = args.out.join(format!("{name}.1"));
        write_page(&path, page)?;
        println!("{}", path.display());
    }
    Ok(())
}

fn write_page(path: &Path, command: clap::Command) -> Result<(), CliError> {
    let mut roff = Vec::new();
    clap_mangen::Man::new(command)
        .render(&mut roff)
        .and_then(|()| std::fs::write(path, &roff))
        .map_err(|e| CliError::Runtime(anyhow::anyhow!("{}: {e}", path.display())))
}
