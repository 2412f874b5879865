//! The daemon: configuration, start-up and the wiring of the library's parts
//! into the running `handd`.
//!
//! [`start`] opens the store, picks the hand model, starts the bus backend
//! (the simulated hand on the in-process bus, SocketCAN, or a replayed log)
//! and the [`link`] task that owns it, restores the active calibrations and
//! tares, starts the job runner and returns the shared [`State`] the HTTP
//! API serves. [`serve`] runs the API until a signal.
//!
//! Wiring only: the parts it starts live in their own modules
//! ([`crate::link`], [`crate::rig`], [`crate::jobs`], [`crate::streams`],
//! [`crate::recording`]) and meet in [`crate::state::State`].
//!
//! | module | what |
//! |---|---|
//! | [`config`] | command line, environment, TOML file (re-exported) |
//! | [`server`] | the HTTP server: accept loop, connection timeouts and caps |

pub use crate::config;
pub mod server;

use std::net::SocketAddr;
use std::sync::{Arc, RwLock};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use nalgebra::Isometry3;
use tokio::sync::{broadcast, watch};
use tokio_util::sync::CancellationToken;

use crate::bus::{InProcessBus, Replay, ReplaySpeed};
use crate::estimation::model::HandModel;
use crate::jobs::{Jobs, Services};
use crate::link::{self, Command, unix_now};
use crate::pipeline::PipelineConfig;
use crate::rig::{Rig, SimRig};
use crate::sim::firmware::Firmware;
use crate::sim::hand::{SimConfig, SimHand};
use crate::sim::node::{NodeTaps, SharedFirmware};
use crate::sim::scene::Scene;
use crate::state::State;
use crate::store::Store;
use config::{Config, Source};

/// The SQLite file in the data directory.
pub const DATABASE_FILE: &str = "handd.sqlite";

/// A hand model from a JSON or TOML file (by its extension), with the
/// file's name in the error.
pub fn load_model_file(path: &std::path::Path) -> Result<HandModel> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let m = match path.extension().and_then(|e| e.to_str()) {
        Some("toml") => HandModel::from_toml(&text),
        Some("json") => HandModel::from_json(&text),
        _ => bail!(
            "{}: a model file must end in .json or .toml",
            path.display()
        ),
    };
    m.with_context(|| path.display().to_string())
}

/// Whether a replayed file is a session (MCAP) rather than a candump log.
fn session_file(path: &std::path::Path) -> Result<bool> {
    use std::io::Read;
    let mut head = [0u8; 8];
    let mut f = std::fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
    let n = f
        .read(&mut head)
        .with_context(|| format!("reading {}", path.display()))?;
    Ok(crate::session::replay::is_mcap(&head[..n]))
}

/// Starts every part; the API is not yet listening.
pub async fn start(config: Config) -> Result<Arc<State>> {
    let shutdown = CancellationToken::new();
    std::fs::create_dir_all(&config.data_dir)
        .with_context(|| format!("creating the data directory {}", config.data_dir.display()))?;
    let db = config.data_dir.join(DATABASE_FILE);
    let store = Arc::new(Store::open(&db).with_context(|| format!("opening {}", db.display()))?);
    let started_at = unix_now();
    let failed = store.fail_interrupted_jobs(started_at)?;
    if failed > 0 {
        tracing::warn!(
            jobs = failed,
            "jobs interrupted by the last stop were marked failed"
        );
    }
    let mut session = false;
    let mut model = match &config.model {
        Some(p) => {
            let m = load_model_file(p)?;
            store.set_setting("model", &serde_json::to_value(&m)?)?;
            m
        }
        None => match store.setting("model")? {
            Some(v) => HandModel::from_json(&v.to_string())
                .context("the hand model stored in the database is invalid")?,
            None => HandModel::default_sdm(),
        },
    };
    let (pose_tx, _) = watch::channel((0.0, Isometry3::identity()));
    let pipeline = PipelineConfig::live();
    let sample_rate_hz = pipeline.rate_hz;
    let (link, rig, sim, truth) = match &config.source {
        Source::Sim => {
            let scene = match &config.scene {
                Some(p) => {
                    let text = std::fs::read_to_string(p)
                        .with_context(|| format!("reading {}", p.display()))?;
                    Scene::from_toml(&text).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?
                }
                None => Scene::default_scene(),
            };
            let sim_config = SimConfig {
                seed: config.seed,
                ..SimConfig::default()
            };
            let mut hand = SimHand::new(model.clone(), scene, sim_config);
            hand.set_lenient(true);
            pose_tx.send_replace((0.0, hand.hand_pose()));
            let fw: SharedFirmware =
                Arc::new(std::sync::Mutex::new(Firmware::new(hand, config.seed)));
            let bus = InProcessBus::new();
            let node_end = bus.endpoint();
            let host_end = bus.endpoint();
            let (tracker_tx, _) = broadcast::channel(1024);
            let (sim_pose_tx, sim_pose_rx) = watch::channel((0.0, Isometry3::identity()));
            let unix0 = unix_now();
            let (truth_tx, _) = broadcast::channel(256);
            let taps = NodeTaps {
                pose: sim_pose_tx,
                tracker: tracker_tx.clone(),
                truth: truth_tx.clone(),
            };
            // The arm's pose reaches the pipeline as a real arm's would.
            {
                let mut rx = sim_pose_rx.clone();
                let pose_tx = pose_tx.clone();
                let stop = shutdown.clone();
                tokio::spawn(async move {
                    loop {
                        tokio::select! {
                            () = stop.cancelled() => break,
                            r = rx.changed() => {
                                if r.is_err() { break; }
                                let p = *rx.borrow_and_update();
                                pose_tx.send_replace(p);
                            }
                        }
                    }
                });
            }
            let node_fw = fw.clone();
            let stop = shutdown.clone();
            // A simulation that fails leaves the hand silent, as a crashed
            // hand would be, until `recover` restarts it.
            let (restart_tx, restart_rx) = watch::channel(0u64);
            link::spawn_dedicated("handd-sim-hand", async move {
                let stopped = |e: &crate::sim::node::NodeError| {
                    tracing::error!(error = %e, "the simulated hand stopped; recover restarts it");
                };
                tokio::select! {
                    () = stop.cancelled() => {}
                    e = crate::sim::node::run_restartable(node_fw, node_end, taps, restart_rx, stopped) => {
                        tracing::error!(error = %e, "the simulated hand stopped for good");
                    }
                }
            });
            let (link, _) = link::spawn(
                host_end,
                model.clone(),
                pipeline,
                false,
                pose_tx,
                false,
                shutdown.clone(),
            )?;
            let rig = Rig::simulated(
                SimRig::new(fw.clone(), sim_pose_rx, tracker_tx, unix0).restarted_by(restart_tx),
            );
            (link, rig, Some(fw), Some(truth_tx))
        }
        Source::Can(iface) => {
            let bus = crate::bus::KernelCan::open(iface)
                .map_err(|e| anyhow::anyhow!("opening CAN interface {iface}: {e}"))?;
            let (link, _) = link::spawn(
                bus,
                model.clone(),
                pipeline,
                false,
                pose_tx,
                true,
                shutdown.clone(),
            )?;
            (link, Rig::external(), None, None)
        }
        Source::Replay { file, fast } if session_file(file)? => {
            let bytes =
                std::fs::read(file).with_context(|| format!("reading {}", file.display()))?;
            let mut events = crate::session::replay::events(&bytes)
                .with_context(|| format!("replaying {}", file.display()))?;
            let crate::session::Event::Start { core } = events.remove(0) else {
                anyhow::bail!(
                    "{}: the session does not begin with its state",
                    file.display()
                );
            };
            // The session's own model, calibrations and tares, not the
            // database's.
            model = core.pipeline().model().clone();
            session = true;
            let speed = if *fast {
                ReplaySpeed::AsFastAsPossible
            } else {
                ReplaySpeed::Recorded
            };
            let feed = link::SessionFeed::new(events, speed);
            let (link, _) = link::spawn_session(*core, feed, pose_tx, shutdown.clone())?;
            (link, Rig::external(), None, None)
        }
        Source::Replay { file, fast } => {
            let text = std::fs::read_to_string(file)
                .with_context(|| format!("reading {}", file.display()))?;
            let entries = crate::bus::candump::parse_log(&text)
                .map_err(|(line, e)| anyhow::anyhow!("{} line {line}: {e}", file.display()))?;
            let speed = if *fast {
                ReplaySpeed::AsFastAsPossible
            } else {
                ReplaySpeed::Recorded
            };
            let (link, _) = link::spawn(
                Replay::new(entries, speed),
                model.clone(),
                pipeline,
                true,
                pose_tx,
                true,
                shutdown.clone(),
            )?;
            (link, Rig::external(), None, None)
        }
    };
    // Restore the active calibrations and the newest tares (a replayed
    // session has its own).
    let stored = if session {
        Vec::new()
    } else {
        store.active_calibrations()?
    };
    let tares = if session {
        Vec::new()
    } else {
        store.latest_tares()?
    };
    crate::control::apply_calibrations(&link, &model, &stored).await?;
    for t in tares {
        link.send(Command::Rest {
            finger: t.finger,
            joint: t.joint,
            rest: Some(t.volts.clone()),
        })
        .await?;
    }
    let model = Arc::new(RwLock::new(model));
    let jobs = Jobs::start(
        Services {
            store: store.clone(),
            link: link.clone(),
            rig: rig.clone(),
            model: model.clone(),
            seed: config.seed,
            started_at,
        },
        config.default_lease_s,
        shutdown.clone(),
    );
    let recordings = crate::recording::Recordings::open(
        &config.data_dir,
        store.clone(),
        crate::recording::Sources::new(&link, &jobs, &config.source),
        shutdown.clone(),
    )?;
    let hub = crate::streams::Hub::spawn(
        link.estimates.subscribe(),
        jobs.events(),
        truth.as_ref().map(broadcast::Sender::subscribe),
        model.clone(),
        sample_rate_hz,
        shutdown.clone(),
    );
    let metrics = Arc::new(crate::state::metrics::Metrics::new(
        link.live.clone(),
        hub.clone(),
        sim.clone(),
    ));
    let limits = Arc::new(crate::state::limits::Limits::new(
        config.net,
        metrics.clone(),
    ));
    let state = Arc::new(State {
        metrics,
        limits,
        recordings,
        config,
        store,
        link,
        rig,
        jobs,
        model,
        started: Instant::now(),
        started_at,
        shutdown,
        sim,
        hub,
    });
    tokio::spawn(publish_status(Arc::downgrade(&state)));
    Ok(state)
}

/// How often the `status` topic is published.
const STATUS_PERIOD: Duration = Duration::from_millis(100);

/// Publishes the hand's state on the `status` topic while someone watches.
async fn publish_status(state: std::sync::Weak<State>) {
    let mut tick = tokio::time::interval(STATUS_PERIOD);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    loop {
        tick.tick().await;
        let Some(s) = state.upgrade() else { return };
        if s.shutdown.is_cancelled() {
            return;
        }
        if !s.hub.wanted(crate::streams::Topic::Status) {
            continue;
        }
        match crate::status::hand_status(&s).await {
            Ok(status) => match serde_json::to_value(status) {
                Ok(v) => s.hub.publish_status(unix_now(), &v),
                Err(e) => tracing::warn!(error = %e, "status not published"),
            },
            Err(e) => tracing::warn!(error = %e, "status not published"),
        }
    }
}

/// Connections the kernel may hold completed but not yet accepted. Tokio's
/// default (1024) overflows when many clients connect at once, and a client
/// whose handshake is dropped waits a whole SYN retransmit (1 s) before it is
/// heard; the kernel caps this at `net.core.somaxconn`.
const LISTEN_BACKLOG: u32 = 4096;

/// A listening socket on `addr` with [`LISTEN_BACKLOG`].
fn listen(addr: SocketAddr) -> std::io::Result<tokio::net::TcpListener> {
    let socket = match addr {
        SocketAddr::V4(_) => tokio::net::TcpSocket::new_v4()?,
        SocketAddr::V6(_) => tokio::net::TcpSocket::new_v6()?,
    };
    // As `TcpListener::bind` does: a restarted daemon can bind at once
    // while the old connections are in TIME_WAIT.
    socket.set_reuseaddr(true)?;
    socket.bind(addr)?;
    socket.listen(LISTEN_BACKLOG)
}

/// Binds, serves until SIGINT/SIGTERM, then stops the parts in order.
pub async fn serve(state: Arc<State>) -> Result<()> {
    let addr: SocketAddr = state.config.listen;
    let listener = listen(addr).with_context(|| format!("listening on {addr}"))?;
    let local = listener.local_addr()?;
    tracing::info!(%local, source = state.config.source.name(), "handd listening");
    // The line tests and scripts wait for.
    println!("handd listening on http://{local}");
    let stop = state.shutdown.clone();
    let signals = async move {
        shutdown_signal().await;
        tracing::info!("stopping");
        stop.cancel();
    };
    let stop2 = state.shutdown.clone();
    serve_api(listener, state.clone(), async move {
        tokio::select! {
            () = signals => {}
            () = stop2.cancelled() => {}
        }
    })
    .await?;
    state.recordings.close().await;
    // Let the link send its last disable.
    tokio::time::sleep(std::time::Duration::from_millis(50)).await;
    Ok(())
}

/// Serves the API of `state` on `listener` until `until` resolves, as the
/// daemon does (the tests serve in-process daemons through it too), under
/// the configured connection timeouts and caps ([`server`]).
pub async fn serve_api(
    listener: tokio::net::TcpListener,
    state: Arc<State>,
    until: impl std::future::Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    let app = crate::api::router(state.clone());
    server::run(listener, app, state.limits.clone(), until).await
}

async fn shutdown_signal() {
    let ctrl_c = tokio::signal::ctrl_c();
    #[cfg(unix)]
    {
        let mut term =
            match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
                Ok(s) => s,
                Err(_) => {
                    let _ = ctrl_c.await;
                    return;
                }
            };
        tokio::select! {
            _ = ctrl_c => {}
            _ = term.recv() => {}
        }
    }
    #[cfg(not(unix))]
    {
        let _ = ctrl_c.await;
    }
}
