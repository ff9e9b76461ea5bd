//! `piezoctl completions SHELL` and `piezoctl man`: shell completions and man pages made
//! from the command line's own definitions (clap_complete, clap_mangen), so they never
//! drift from `--help`.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, CommandFactory};
use clap_complete::Shell;
use piezo_io::atomic::write_atomic;

use crate::render::emit;

/// Arguments of `piezoctl completions`.
#[derive(Debug, Args)]
#[command(after_help = crate::examples::COMPLETIONS)]
pub struct CompletionsArgs {
    /// The shell to complete for.
    #[arg(value_enum)]
    pub shell: Shell,
    /// Print `{"shell", "script"}` as JSON instead of the script.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `piezoctl man`.
#[derive(Debug, Args)]
#[command(after_help = crate::examples::MAN)]
pub struct ManArgs {
    /// Write one page per command (piezoctl.1, piezoctl-tune.1, ...) into this existing
    /// directory instead of the page of piezoctl on stdout.
    #[arg(long, value_name = "DIR")]
    pub dir: Option<PathBuf>,
    /// Print the pages as JSON (name, size, where written; piezoctl's page's text when
    /// no --dir is given) instead of the page.
    #[arg(long)]
    pub json: bool,
}

/// Print the completion script of `a.shell` on stdout.
pub fn completions(a: &CompletionsArgs) -> Result<()> {
    let mut out = Vec::new();
    clap_complete::generate(a.shell, &mut crate::Cli::command(), "piezoctl", &mut out);
    let script = String::from_utf8_lossy(&out);
    if a.json {
        let v = serde_json::json!({ "shell": a.shell.to_string(), "script": script });
        return emit(&format!("{}\n", serde_json::to_string_pretty(&v)?));
    }
    emit(&script)
}

/// The man pages: piezoctl's, then one per subcommand (name, roff text).
fn pages() -> Result<Vec<(String, Vec<u8>)>> {
    let mut cmd = crate::Cli::command();
    cmd.build();
    let render = |c: clap::Command| -> Result<Vec<u8>> {
        let mut buf = Vec::new();
        clap_mangen::Man::new(c)
            .render(&mut buf)
            .context("cannot render the man page")?;
        Ok(buf)
    };
    let mut out = vec![("piezoctl.1".to_string(), render(cmd.clone())?)];
    for sub in cmd
        .get_subcommands()
        .filter(|s| !s.is_hide_set() && s.get_name() != "help")
    {
        // After build(), a subcommand's display name is "piezoctl-tune".
        let name = sub.get_display_name().unwrap_or(sub.get_name());
        out.push((format!("{name}.1"), render(sub.clone())?));
    }
    Ok(out)
}

/// Print piezoctl's man page, or write every page into `--dir`.
pub fn man(a: &ManArgs) -> Result<()> {
    let pages = pages()?;
    if let Some(dir) = &a.dir {
        if !dir.is_dir() {
            anyhow::bail!("--dir {}: not an existing directory", dir.display());
        }
        for (name, text) in &pages {
            write_atomic(&dir.join(name), &[], |w| Ok(w.write_all(text)?))?;
        }
        eprintln!("{} man pages written to {}", pages.len(), dir.display());
    }
    if a.json {
        let list: Vec<_> = pages
            .iter()
            .map(|(name, text)| {
                serde_json::json!({
                    "name": name,
                    "bytes": text.len(),
                    "path": a.dir.as_ref().map(|d| d.join(name).display().to_string()),
                })
            })
            .collect();
        let text = a
            .dir
            .is_none()
            .then(|| String::from_utf8_lossy(&pages[0].1).into_owned());
        let v = serde_json::json!({ "pages": list, "text": text });
        return emit(&format!("{}\n", serde_json::to_string_pretty(&v)?));
    }
    if a.dir.is_none() {
        return emit(&String::from_utf8_lossy(&pages[0].1));
    }
    Ok(())
}
