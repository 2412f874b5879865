//! The daemon's configuration: command-line options over environment
//! variables over a TOML file over the defaults.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::Duration;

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

/// What one client connection may hold and how long it may wait: the
/// caps on open connections and stream sessions (for the whole daemon and
/// per client address) and the timeouts of every HTTP connection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NetLimits {
    /// Open HTTP connections (upgraded WebSockets included).
    pub max_connections: usize,
    /// Open HTTP connections from one client address.
    pub max_connections_per_address: usize,
    /// Open stream sessions: `/v1/stream`, `/foxglove` and
    /// `/v1/estimates/stream` together.
    pub max_sessions: usize,
    /// Open stream sessions from one client address.
    pub max_sessions_per_address: usize,
    /// Longest time from a connection's accept, or from the first byte of
    /// a later request, until the request's head is complete.
    pub header_timeout: Duration,
    /// Longest a kept-alive connection may wait idle between requests.
    pub idle_timeout: Duration,
    /// Longest wait for the next piece of a request body being read.
    pub body_timeout: Duration,
    /// Longest a WebSocket session may stay without a subscription.
    pub subscribe_timeout: Duration,
}

impl Default for NetLimits {
    fn default() -> NetLimits {
        NetLimits {
            max_connections: 512,
            max_connections_per_address: 256,
            max_sessions: 256,
            max_sessions_per_address: 128,
            header_timeout: Duration::from_secs(10),
            idle_timeout: Duration::from_secs(60),
            body_timeout: Duration::from_secs(10),
            subscribe_timeout: Duration::from_secs(30),
        }
    }
}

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
    pub net: NetLimits,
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
    pub max_connections: Option<usize>,
    pub max_connections_per_address: Option<usize>,
    pub max_sessions: Option<usize>,
    pub max_sessions_per_address: Option<usize>,
    pub header_timeout_s: Option<f64>,
    pub idle_timeout_s: Option<f64>,
    pub body_timeout_s: Option<f64>,
    pub subscribe_timeout_s: Option<f64>,
}

impl FileConfig {
    /// The file's connection caps and timeouts.
    pub fn net(&self) -> NetOverrides {
        NetOverrides {
            max_connections: self.max_connections,
            max_connections_per_address: self.max_connections_per_address,
            max_sessions: self.max_sessions,
            max_sessions_per_address: self.max_sessions_per_address,
            header_timeout_s: self.header_timeout_s,
            idle_timeout_s: self.idle_timeout_s,
            body_timeout_s: self.body_timeout_s,
            subscribe_timeout_s: self.subscribe_timeout_s,
        }
    }
}

/// The connection caps and timeouts as the file or the command line give
/// them (every one optional; timeouts in seconds).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct NetOverrides {
    pub max_connections: Option<usize>,
    pub max_connections_per_address: Option<usize>,
    pub max_sessions: Option<usize>,
    pub max_sessions_per_address: Option<usize>,
    pub header_timeout_s: Option<f64>,
    pub idle_timeout_s: Option<f64>,
    pub body_timeout_s: Option<f64>,
    pub subscribe_timeout_s: Option<f64>,
}

impl NetOverrides {
    /// `self` over `under`, key by key.
    fn or(self, under: NetOverrides) -> NetOverrides {
        NetOverrides {
            max_connections: self.max_connections.or(under.max_connections),
            max_connections_per_address: self
                .max_connections_per_address
                .or(under.max_connections_per_address),
            max_sessions: self.max_sessions.or(under.max_sessions),
            max_sessions_per_address: self
                .max_sessions_per_address
                .or(under.max_sessions_per_address),
            header_timeout_s: self.header_timeout_s.or(under.header_timeout_s),
            idle_timeout_s: self.idle_timeout_s.or(under.idle_timeout_s),
            body_timeout_s: self.body_timeout_s.or(under.body_timeout_s),
            subscribe_timeout_s: self.subscribe_timeout_s.or(under.subscribe_timeout_s),
        }
    }

    /// Over the defaults, checked: counts at least 1, timeouts positive
    /// and at most an hour.
    fn settle(self) -> Result<NetLimits, ConfigError> {
        let d = NetLimits::default();
        let count = |v: Option<usize>, default: usize, key: &str| match v {
            None => Ok(default),
            Some(0) => Err(ConfigError::Invalid(format!("{key} must be at least 1"))),
            Some(n) => Ok(n),
        };
        let secs = |v: Option<f64>, default: Duration, key: &str| match v {
            None => Ok(default),
            Some(s) if s.is_finite() && s > 0.0 && s <= 3600.0 => Ok(Duration::from_secs_f64(s)),
            Some(s) => Err(ConfigError::Invalid(format!(
                "{key} must be a number of seconds above 0 and at most 3600 (got {s})"
            ))),
        };
        Ok(NetLimits {
            max_connections: count(self.max_connections, d.max_connections, "max-connections")?,
            max_connections_per_address: count(
                self.max_connections_per_address,
                d.max_connections_per_address,
                "max-connections-per-address",
            )?,
            max_sessions: count(self.max_sessions, d.max_sessions, "max-sessions")?,
            max_sessions_per_address: count(
                self.max_sessions_per_address,
                d.max_sessions_per_address,
                "max-sessions-per-address",
            )?,
            header_timeout: secs(self.header_timeout_s, d.header_timeout, "header-timeout-s")?,
            idle_timeout: secs(self.idle_timeout_s, d.idle_timeout, "idle-timeout-s")?,
            body_timeout: secs(self.body_timeout_s, d.body_timeout, "body-timeout-s")?,
            subscribe_timeout: secs(
                self.subscribe_timeout_s,
                d.subscribe_timeout,
                "subscribe-timeout-s",
            )?,
        })
    }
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
    pub net: NetOverrides,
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
        let net = cli.net.or(file.net()).settle()?;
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
            net,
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

    #[test]
    fn connection_limits_come_from_the_file_and_the_command_line() {
        let c = Config::settle(Overrides::default(), FileConfig::default()).unwrap();
        assert_eq!(c.net, NetLimits::default());
        let file = FileConfig::parse(
            "max-connections = 40\nmax-sessions-per-address = 3\nheader-timeout-s = 2.5\n\
             subscribe-timeout-s = 4",
            "handd.toml",
        )
        .unwrap();
        let cli = Overrides {
            net: NetOverrides {
                max_connections: Some(50),
                idle_timeout_s: Some(0.5),
                ..NetOverrides::default()
            },
            ..Overrides::default()
        };
        let n = Config::settle(cli, file).unwrap().net;
        assert_eq!(n.max_connections, 50);
        assert_eq!(n.max_sessions_per_address, 3);
        assert_eq!(n.header_timeout, Duration::from_millis(2500));
        assert_eq!(n.idle_timeout, Duration::from_millis(500));
        assert_eq!(n.subscribe_timeout, Duration::from_secs(4));
        assert_eq!(n.max_sessions, NetLimits::default().max_sessions);
        assert_eq!(n.body_timeout, NetLimits::default().body_timeout);
    }

    #[test]
    fn connection_limits_must_be_usable() {
        for (text, key) in [
            ("max-connections = 0", "max-connections"),
            ("max-sessions-per-address = 0", "max-sessions-per-address"),
            ("header-timeout-s = 0", "header-timeout-s"),
            ("idle-timeout-s = -1", "idle-timeout-s"),
            ("body-timeout-s = nan", "body-timeout-s"),
            ("subscribe-timeout-s = 7200", "subscribe-timeout-s"),
        ] {
            let file = FileConfig::parse(text, "handd.toml").unwrap();
            let e = Config::settle(Overrides::default(), file).unwrap_err();
            assert!(e.to_string().starts_with(key), "{text}: {e}");
        }
        assert!(FileConfig::parse("max-connections = -1", "handd.toml").is_err());
    }
}
