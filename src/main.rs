//! The `handd` command: parses the command line, reads files, and calls the
//! library. All the work is in `handd::*`; this file only does I/O.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand, ValueEnum};

use handd::compute;
use handd::estimation::model::HandModel;

#[derive(Debug, Parser)]
#[command(
    name = "handd",
    version,
    about = "The daemon of a compliant robot hand: calibrated joint angles, surface tracing, \
             contact localisation and contact forces from hall-effect joint sensors.",
    long_about = None
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    daemon: DaemonArgs,
}

/// Without a command, `handd` runs the daemon: the HTTP API (and later the
/// dashboard) on 127.0.0.1:7400 with the simulated hand on the in-process
/// bus and the default scene.
#[derive(Debug, clap::Args)]
struct DaemonArgs {
    /// Address to listen on. Anything but loopback needs --token.
    #[arg(long, env = "HANDD_LISTEN", value_name = "ADDR:PORT")]
    listen: Option<std::net::SocketAddr>,
    /// Bearer token every request but GET /v1/health must carry (at least
    /// 16 characters).
    #[arg(long, env = "HANDD_TOKEN", hide_env_values = true)]
    token: Option<String>,
    /// Use the hand on this SocketCAN interface (can0, vcan0) instead of the
    /// simulated hand.
    #[arg(
        long,
        env = "HANDD_CAN",
        value_name = "IFACE",
        conflicts_with = "replay"
    )]
    can: Option<String>,
    /// Replay a candump log (`candump -l`) as the bus, or serve a session
    /// recording (MCAP) with its own model, calibrations and tares; read-only.
    #[arg(long, env = "HANDD_REPLAY", value_name = "FILE")]
    replay: Option<PathBuf>,
    /// Replay as fast as possible instead of at the recorded speed.
    #[arg(long, requires = "replay")]
    replay_fast: bool,
    /// Scene of the simulated hand (TOML; objects, mount, friction, seed).
    #[arg(long, env = "HANDD_SCENE", value_name = "FILE")]
    scene: Option<PathBuf>,
    /// Hand model (JSON or TOML); stored and used from then on. Without it,
    /// the model stored by the last PUT /v1/model or --model, else the
    /// built-in one.
    #[arg(long = "hand-model", env = "HANDD_HAND_MODEL", value_name = "FILE")]
    hand_model: Option<PathBuf>,
    /// Directory of the database (calibrations, jobs) [default:
    /// $XDG_DATA_HOME/handd or ~/.local/share/handd].
    #[arg(long, env = "HANDD_DATA_DIR", value_name = "DIR")]
    data_dir: Option<PathBuf>,
    /// Configuration file (TOML) with the same keys as these options.
    #[arg(long, env = "HANDD_CONFIG", value_name = "FILE")]
    config: Option<PathBuf>,
    /// Seed of the simulated hand.
    #[arg(long, env = "HANDD_SEED")]
    seed: Option<u64>,
    /// Log as JSON lines instead of text (the level comes from RUST_LOG,
    /// default info).
    #[arg(long)]
    log_json: bool,
    #[command(flatten)]
    net: NetArgs,
}

/// Caps on connections and stream sessions, and the timeouts of every
/// HTTP connection (defaults in brackets).
#[derive(Debug, clap::Args)]
struct NetArgs {
    /// Open HTTP connections, upgraded WebSockets included; beyond it a
    /// client gets 503 with Retry-After [512].
    #[arg(long, env = "HANDD_MAX_CONNECTIONS", value_name = "N")]
    max_connections: Option<usize>,
    /// Open HTTP connections from one client address (IPv6: one /64) [256].
    #[arg(long, env = "HANDD_MAX_CONNECTIONS_PER_ADDRESS", value_name = "N")]
    max_connections_per_address: Option<usize>,
    /// Open stream sessions (/v1/stream, /foxglove, /v1/estimates/stream
    /// together) [256].
    #[arg(long, env = "HANDD_MAX_SESSIONS", value_name = "N")]
    max_sessions: Option<usize>,
    /// Open stream sessions from one client address [128].
    #[arg(long, env = "HANDD_MAX_SESSIONS_PER_ADDRESS", value_name = "N")]
    max_sessions_per_address: Option<usize>,
    /// Seconds a client has to send a request's head, from its connection
    /// or the request's first byte [10].
    #[arg(long, env = "HANDD_HEADER_TIMEOUT_S", value_name = "S")]
    header_timeout_s: Option<f64>,
    /// Seconds a kept-alive connection may stay idle between requests [60].
    #[arg(long, env = "HANDD_IDLE_TIMEOUT_S", value_name = "S")]
    idle_timeout_s: Option<f64>,
    /// Seconds a request body may pause while it is read; then 408 [10].
    #[arg(long, env = "HANDD_BODY_TIMEOUT_S", value_name = "S")]
    body_timeout_s: Option<f64>,
    /// Seconds a WebSocket session may stay without a subscription [30].
    #[arg(long, env = "HANDD_SUBSCRIBE_TIMEOUT_S", value_name = "S")]
    subscribe_timeout_s: Option<f64>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Print, convert or check a hand model.
    Model {
        #[command(subcommand)]
        action: ModelAction,
    },
    /// Answer one stateless compute request (the JSON body of
    /// `POST /v1/compute/<kind>`) read from FILE or standard input, and print
    /// the JSON answer.
    Compute {
        kind: ComputeKind,
        /// The request body; `-` or omitted reads standard input.
        file: Option<PathBuf>,
        /// The hand model used when the request carries none (JSON or TOML);
        /// the built-in SDM-like model by default.
        #[arg(long, env = "HANDD_MODEL")]
        model: Option<PathBuf>,
    },
    /// Write a session recording in another tool's format.
    Export {
        #[command(subcommand)]
        format: ExportFormat,
    },
    /// Recompute every estimate of a session recording (an MCAP file from
    /// `POST /v1/recordings {"kind":"mcap"}`) offline, as fast as the
    /// machine allows, and say whether they equal the recorded ones.
    Replay {
        file: PathBuf,
        /// Write the recomputed estimates here, one JSON estimate payload a
        /// line (the stream's `data`); `-` for standard output.
        #[arg(long, value_name = "OUT.jsonl")]
        out: Option<PathBuf>,
        /// Fail (exit status 1) unless every recomputed estimate equals the
        /// recorded one byte for byte.
        #[arg(long)]
        check: bool,
        /// Print the summary as JSON on standard error.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Debug, Subcommand)]
enum ExportFormat {
    /// A rosbag2 directory (metadata.yaml and an MCAP file of CDR
    /// messages): sensor_msgs/JointState, geometry_msgs/WrenchStamped and
    /// PointStamped per finger, tf2_msgs/TFMessage on /tf.
    Rosbag2 {
        /// The session (an MCAP recording of the daemon).
        session: PathBuf,
        /// The bag's directory; created, and must not hold anything yet.
        outdir: PathBuf,
    },
}

#[derive(Debug, Subcommand)]
enum ModelAction {
    /// Print the built-in default model (four SDM-like two-link fingers).
    Default {
        #[arg(long, value_enum, default_value_t = Format::Json)]
        format: Format,
    },
    /// Validate a model file (JSON or TOML, by extension) and print it
    /// normalised; fails with the offending field named.
    Check {
        file: PathBuf,
        #[arg(long, value_enum, default_value_t = Format::Json)]
        format: Format,
    },
    /// Write the model as URDF (links, boxes, each compliant joint as
    /// three revolute joints x, y, z, the stiffness) to FILE, or to
    /// standard output when FILE is omitted or `-`.
    Urdf {
        file: Option<PathBuf>,
        /// The hand model (JSON or TOML); the built-in SDM-like model by
        /// default.
        #[arg(long, env = "HANDD_MODEL")]
        model: Option<PathBuf>,
        /// The robot's name in the URDF.
        #[arg(long, default_value = handd::export::urdf::DEFAULT_ROBOT_NAME)]
        name: String,
    },
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum Format {
    Json,
    Toml,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum ComputeKind {
    Calibration,
    Force,
    Localize,
    Trace,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("handd: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run_daemon(args: DaemonArgs) -> Result<()> {
    use handd::config::{Config, FileConfig, NetOverrides, Overrides};
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info,tower_http=warn"));
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr);
    if args.log_json {
        builder.json().init();
    } else {
        builder.init();
    }
    let file = match &args.config {
        Some(p) => FileConfig::load(p)?,
        None => FileConfig::default(),
    };
    let config = Config::settle(
        Overrides {
            listen: args.listen,
            token: args.token,
            can: args.can,
            replay: args.replay,
            replay_fast: args.replay_fast,
            scene: args.scene,
            model: args.hand_model,
            data_dir: args.data_dir,
            seed: args.seed,
            net: NetOverrides {
                max_connections: args.net.max_connections,
                max_connections_per_address: args.net.max_connections_per_address,
                max_sessions: args.net.max_sessions,
                max_sessions_per_address: args.net.max_sessions_per_address,
                header_timeout_s: args.net.header_timeout_s,
                idle_timeout_s: args.net.idle_timeout_s,
                body_timeout_s: args.net.body_timeout_s,
                subscribe_timeout_s: args.net.subscribe_timeout_s,
            },
        },
        file,
    )?;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("starting the runtime")?;
    rt.block_on(async {
        let state = handd::daemon::start(config).await?;
        handd::daemon::serve(state).await
    })
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        None => run_daemon(cli.daemon),
        Some(Command::Model { action }) => match action {
            ModelAction::Default { format } => print_model(&HandModel::default_sdm(), format),
            ModelAction::Check { file, format } => {
                print_model(&handd::daemon::load_model_file(&file)?, format)
            }
            ModelAction::Urdf { file, model, name } => {
                let model = match model {
                    Some(p) => handd::daemon::load_model_file(&p)?,
                    None => HandModel::default_sdm(),
                };
                let text = handd::export::urdf(&model, &name)?;
                match file {
                    Some(p) if p != Path::new("-") => {
                        std::fs::write(&p, text).with_context(|| format!("writing {}", p.display()))
                    }
                    _ => {
                        use std::io::Write as _;
                        std::io::stdout()
                            .lock()
                            .write_all(text.as_bytes())
                            .context("writing standard output")
                    }
                }
            }
        },
        Some(Command::Export {
            format: ExportFormat::Rosbag2 { session, outdir },
        }) => {
            let bytes = std::fs::read(&session)
                .with_context(|| format!("reading {}", session.display()))?;
            let name = outdir
                .file_name()
                .and_then(|n| n.to_str())
                .filter(|n| !n.is_empty())
                .unwrap_or("handd");
            let e = handd::export::rosbag2::export(&bytes, &outdir, name)
                .with_context(|| format!("exporting {}", session.display()))?;
            eprintln!(
                "{}: {} messages, {:.2} s: {}",
                outdir.display(),
                e.messages,
                e.end_ns.saturating_sub(e.start_ns) as f64 * 1e-9,
                e.topics
                    .iter()
                    .map(|(t, n)| format!("{t} {n}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
            Ok(())
        }
        Some(Command::Replay {
            file,
            out,
            check,
            json,
        }) => replay(&file, out.as_deref(), check, json),
        Some(Command::Compute { kind, file, model }) => {
            let model = match model {
                Some(p) => handd::daemon::load_model_file(&p)?,
                None => HandModel::default_sdm(),
            };
            let body = read_input(file.as_deref())?;
            let answer = answer(kind, &body, &model)?;
            println!("{}", serde_json::to_string_pretty(&answer)?);
            Ok(())
        }
    }
}

/// `handd replay`: the session's estimates recomputed into `out`, a
/// progress bar on a terminal, a summary at the end.
fn replay(file: &Path, out: Option<&Path>, check: bool, json: bool) -> Result<()> {
    use std::io::{IsTerminal, Write};
    let bytes = std::fs::read(file).with_context(|| format!("reading {}", file.display()))?;
    let mut sink: Box<dyn Write> = match out {
        None => Box::new(std::io::sink()),
        Some(p) if p == Path::new("-") => {
            Box::new(std::io::BufWriter::new(std::io::stdout().lock()))
        }
        Some(p) => Box::new(std::io::BufWriter::with_capacity(
            1 << 16,
            std::fs::File::create(p).with_context(|| format!("creating {}", p.display()))?,
        )),
    };
    let bar = std::io::stderr().is_terminal();
    let started = std::time::Instant::now();
    let summary = handd::session::replay::replay(
        &bytes,
        |_, line| {
            sink.write_all(line)?;
            sink.write_all(b"\n")
        },
        |done, total| {
            if bar && total > 0 {
                let f = done as f64 / total as f64;
                let n = (f * 40.0).round() as usize;
                eprint!(
                    "\r[{}{}] {:5.1} %",
                    "#".repeat(n),
                    " ".repeat(40 - n.min(40)),
                    f * 100.0
                );
            }
        },
    )
    .with_context(|| format!("replaying {}", file.display()))?;
    sink.flush().context("writing the estimates")?;
    drop(sink);
    if bar {
        eprintln!();
    }
    let elapsed = started.elapsed().as_secs_f64();
    if json {
        let mut v = serde_json::to_value(&summary)?;
        v["elapsed_s"] = elapsed.into();
        eprintln!("{v}");
    } else {
        eprintln!(
            "{} events, {} estimates recomputed in {elapsed:.2} s ({:.0}x the session's {:.1} s); \
             recorded {}: {} identical, {} differ, {} without a recorded twin",
            summary.events,
            summary.estimates,
            summary.span_s / elapsed.max(1e-9),
            summary.span_s,
            summary.recorded,
            summary.identical,
            summary.differing,
            summary.unmatched,
        );
        if let Some(d) = &summary.first_difference {
            eprintln!(
                "first difference: finger {} seq {}\n  recorded: {}\n  replayed: {}",
                d.finger, d.seq, d.recorded, d.replayed
            );
        }
    }
    if check && !summary.exact() {
        bail!("the recomputed estimates differ from the recorded ones");
    }
    Ok(())
}

fn answer(kind: ComputeKind, body: &str, model: &HandModel) -> Result<serde_json::Value> {
    fn parse<T: serde::de::DeserializeOwned>(body: &str) -> Result<T> {
        let de = &mut serde_json::Deserializer::from_str(body);
        serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            anyhow::anyhow!("invalid request at {path}: {}", e.into_inner())
        })
    }
    let value = match kind {
        ComputeKind::Calibration => {
            let req = compute::calibration_request(serde_json::from_str(body)?)?;
            serde_json::to_value(compute::calibration(&req)?)?
        }
        ComputeKind::Force => serde_json::to_value(compute::force(&parse(body)?, model)?)?,
        ComputeKind::Localize => serde_json::to_value(compute::localize(&parse(body)?, model)?)?,
        ComputeKind::Trace => serde_json::to_value(compute::trace(&parse(body)?, model)?)?,
    };
    Ok(value)
}

fn print_model(model: &HandModel, format: Format) -> Result<()> {
    let text = match format {
        Format::Json => serde_json::to_string_pretty(model)?,
        Format::Toml => toml::to_string(model)?,
    };
    println!("{text}");
    Ok(())
}

fn read_input(file: Option<&Path>) -> Result<String> {
    match file {
        Some(p) if p != Path::new("-") => {
            std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))
        }
        _ => {
            let mut s = String::new();
            std::io::stdin()
                .read_to_string(&mut s)
                .context("reading standard input")?;
            Ok(s)
        }
    }
}
