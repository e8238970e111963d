//! `nav config show|check`: print or check the resolved configuration.

use anyhow::Result;
use clap::Subcommand;

use crate::config::Config;

/// `nav config` subcommands.
#[derive(Debug, Subcommand)]
pub enum ConfigCommand {
    /// Print the resolved configuration (default + --config + --set) as TOML.
    Show,
    /// Check the configuration and report whether it is valid (errors exit with code 2).
    Check,
}

/// Runs a `nav config` subcommand.
pub fn run(cmd: ConfigCommand, cfg: &Config) -> Result<()> {
    match cmd {
        ConfigCommand::Show => print!("{}", cfg.to_toml()?),
        ConfigCommand::Check => println!("config ok (version {})", cfg.version),
    }
    Ok(())
}
