//! The daemon's configuration: command-line options over environment
//! variables over a TOML file over the defaults.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use serde::Deserialize;

/// Where the hand is.
#[derive(Debug, Clone, PartialEq)]
pub enum Source {
    /// The simulated hand on the in-process bus.
    Sim,
    /// A SocketCAN interface (`can0`, `vcan0`).
    Can(String),
    /// A candump log, replayed.
    Replay { file: PathBuf, fast: bool },
}

impl Source {
    pub fn name(&self) -> &'static str {
        match self {
            Source::Sim => "sim",
            Source::Can(_) => "can",
            Source::Replay { .. } => "replay",
        }
    }
}

pub const DEFAULT_LISTEN: &str = "127.0.0.1:7400";
/// Largest request body of the compute and calibration-upload endpoints
/// (1e5 samples of recorded data), bytes.
pub const DEFAULT_MAX_BODY: usize = 16 * 1024 * 1024;
/// Largest body of every other endpoint, bytes.
pub const SMALL_BODY: usize = 1024 * 1024;

/// The settled configuration.
#[derive(Debug, Clone)]
pub struct Config {
    pub listen: SocketAddr,
    pub token: Option<String>,
    pub source: Source,
    pub scene: Option<PathBuf>,
    pub model: Option<PathBuf>,
    pub data_dir: PathBuf,
    pub seed: u64,
    pub max_body: usize,
    /// Lease of motion jobs when the request names none, s.
    pub default_lease_s: f64,
}

/// The TOML file: every key optional, named as the long options.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct FileConfig {
    pub listen: Option<SocketAddr>,
    pub token: Option<String>,
    pub can: Option<String>,
    pub replay: Option<PathBuf>,
    pub replay_fast: Option<bool>,
    pub scene: Option<PathBuf>,
    pub model: Option<PathBuf>,
    pub data_dir: Option<PathBuf>,
    pub seed: Option<u64>,
    pub max_body: Option<usize>,
    pub default_lease_s: Option<f64>,
}

/// What the command line (and the environment, through clap) gave.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    pub listen: Option<SocketAddr>,
    pub token: Option<String>,
    pub can: Option<String>,
    pub replay: Option<PathBuf>,
    pub replay_fast: bool,
    pub scene: Option<PathBuf>,
    pub model: Option<PathBuf>,
    pub data_dir: Option<PathBuf>,
    pub seed: Option<u64>,
}

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("reading {path}: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Parse { path: String, message: String },
    #[error("{0}")]
    Invalid(String),
}

impl FileConfig {
    pub fn load(path: &Path) -> Result<FileConfig, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.display().to_string(),
            source,
        })?;
        FileConfig::parse(&text, &path.display().to_string())
    }

    /// Parses the text of a file; `path` names it in the error.
    pub fn parse(text: &str, path: &str) -> Result<FileConfig, ConfigError> {
        toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: path.to_string(),
            message: e.to_string(),
        })
    }
}

/// The default data directory: `$XDG_DATA_HOME/handd`, else
/// `~/.local/share/handd`, else `./handd-data`.
pub fn default_data_dir() -> PathBuf {
    if let Some(x) = std::env::var_os("XDG_DATA_HOME").filter(|x| !x.is_empty()) {
        return PathBuf::from(x).join("handd");
    }
    if let Some(h) = std::env::var_os("HOME").filter(|x| !x.is_empty()) {
        return PathBuf::from(h).join(".local/share/handd");
    }
    PathBuf::from("handd-data")
}

impl Config {
    /// Merges the command line over the file over the defaults and checks
    /// the result (one source; a token when listening beyond loopback).
    pub fn settle(cli: Overrides, file: FileConfig) -> Result<Config, ConfigError> {
        let listen = match cli.listen.or(file.listen) {
            Some(a) => a,
            None => DEFAULT_LISTEN
                .parse()
                .map_err(|_| ConfigError::Invalid("bad built-in listen address".into()))?,
        };
        let token = cli.token.or(file.token).filter(|t| !t.is_empty());
        if let Some(t) = &token {
            if t.len() < 16 || t.chars().any(|c| c.is_whitespace() || c.is_control()) {
                return Err(ConfigError::Invalid(
                    "the token must be at least 16 characters without spaces".into(),
                ));
            }
        }
        if !listen.ip().is_loopback() && token.is_none() {
            return Err(ConfigError::Invalid(format!(
                "refusing to listen on {listen} without a token: anyone on the network could move \
                 the hand. Set --token (or HANDD_TOKEN), or listen on 127.0.0.1"
            )));
        }
        let can = cli.can.or(file.can);
        let replay = cli.replay.or(file.replay);
        let source = match (can, replay) {
            (Some(_), Some(_)) => {
                return Err(ConfigError::Invalid(
                    "--can and --replay exclude each other".into(),
                ));
            }
            (Some(iface), None) => Source::Can(iface),
            (None, Some(file_)) => Source::Replay {
                file: file_,
                fast: cli.replay_fast || file.replay_fast.unwrap_or(false),
            },
            (None, None) => Source::Sim,
        };
        let scene = cli.scene.or(file.scene);
        if scene.is_some() && source != Source::Sim {
            return Err(ConfigError::Invalid(
                "--scene applies to the simulated hand only (no --can or --replay)".into(),
            ));
        }
        let default_lease_s = file.default_lease_s.unwrap_or(30.0);
        if !(default_lease_s.is_finite() && default_lease_s > 0.0) {
            return Err(ConfigError::Invalid(
                "default-lease-s must be a positive number of seconds".into(),
            ));
        }
        Ok(Config {
            listen,
            token,
            source,
            scene,
            model: cli.model.or(file.model),
            data_dir: cli
                .data_dir
                .or(file.data_dir)
                .unwrap_or_else(default_data_dir),
            seed: cli.seed.or(file.seed).unwrap_or(1),
            max_body: file.max_body.unwrap_or(DEFAULT_MAX_BODY),
            default_lease_s,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_simulated_hand_on_loopback() {
        let c = Config::settle(Overrides::default(), FileConfig::default()).unwrap();
        assert_eq!(c.source, Source::Sim);
        assert_eq!(c.listen.to_string(), "127.0.0.1:7400");
        assert!(c.token.is_none());
    }

    #[test]
    fn command_line_wins_over_the_file() {
        let file: FileConfig =
            toml::from_str("listen = \"127.0.0.1:9000\"\nseed = 5\ncan = \"can0\"").unwrap();
        let cli = Overrides {
            listen: Some("127.0.0.1:9001".parse().unwrap()),
            ..Overrides::default()
        };
        let c = Config::settle(cli, file).unwrap();
        assert_eq!(c.listen.port(), 9001);
        assert_eq!(c.seed, 5);
        assert_eq!(c.source, Source::Can("can0".into()));
    }

    #[test]
    fn non_loopback_needs_a_token() {
        let cli = Overrides {
            listen: Some("0.0.0.0:7400".parse().unwrap()),
            ..Overrides::default()
        };
        let e = Config::settle(cli.clone(), FileConfig::default()).unwrap_err();
        assert!(e.to_string().contains("without a token"), "{e}");
        let ok = Config::settle(
            Overrides {
                token: Some("0123456789abcdef".into()),
                ..cli
            },
            FileConfig::default(),
        );
        assert!(ok.is_ok());
    }

    #[test]
    fn bad_files_and_conflicts_are_clear() {
        assert!(toml::from_str::<FileConfig>("lisen = 1").is_err());
        let cli = Overrides {
            can: Some("can0".into()),
            replay: Some("x.log".into()),
            ..Overrides::default()
        };
        let e = Config::settle(cli, FileConfig::default()).unwrap_err();
        assert!(e.to_string().contains("exclude"), "{e}");
        let short = Overrides {
            token: Some("short".into()),
            ..Overrides::default()
        };
        assert!(Config::settle(short, FileConfig::default()).is_err());
    }
}
