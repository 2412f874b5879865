//! `handd-sim`: the simulated SDM hand on its own — the paper's experiments,
//! scene checks, and raw sensor streams. All the work is in `handd::sim`;
//! this file parses arguments, reads files and prints.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use clap::{Parser, Subcommand, ValueEnum};

use handd::bus::KernelCan;
use handd::estimation::model::HandModel;
use handd::sim::experiments;
use handd::sim::firmware::Firmware;
use handd::sim::hand::{SimConfig, SimHand};
use handd::sim::node;
use handd::sim::scene::Scene;

#[derive(Debug, Parser)]
#[command(
    name = "handd-sim",
    version,
    about = "The simulated compliant hand: repeat the paper's experiments, check scenes, stream sensors."
)]
struct Cli {
    /// Seed of every random process (noise, jitter, excitation).
    #[arg(long, default_value_t = 1, global = true)]
    seed: u64,
    /// The hand model to simulate (JSON or TOML, as `handd --hand-model`);
    /// the built-in SDM-like model by default. The experiments use its
    /// finger 0, `serve` and `run` every finger; each must have two links
    /// with two hall sensors on each joint.
    #[arg(long = "hand-model", value_name = "FILE", global = true)]
    hand_model: Option<PathBuf>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Repeat one of the paper's experiments and print the result beside
    /// the paper's figures.
    Experiment {
        which: Which,
        /// Print the full result as JSON instead of a summary.
        #[arg(long)]
        json: bool,
        /// Contacts of `localize-live` (the pads in turn).
        #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u32).range(1..=1000))]
        cases: u32,
    },
    /// Validate a scene file (TOML) and print it normalised.
    Scene { file: PathBuf },
    /// Put the simulated hand on a CAN interface (e.g. `vcan0`), speaking
    /// the hand's protocol in real time, until interrupted (or `--seconds`).
    Serve {
        /// The kernel CAN interface.
        #[arg(long)]
        can: String,
        /// Scene file; the paper's 127 mm cylinder by default.
        #[arg(long)]
        scene: Option<PathBuf>,
        /// Stop after this many simulated seconds.
        #[arg(long)]
        seconds: Option<f64>,
    },
    /// Run the hand at rest in a scene and write its sensor counts as CSV
    /// (`t,finger,c0,c1,c2,c3`; empty counts for a lost sample).
    Run {
        /// Scene file; the paper's 127 mm cylinder by default.
        #[arg(long)]
        scene: Option<PathBuf>,
        /// Simulated seconds.
        #[arg(long, default_value_t = 1.0)]
        seconds: f64,
        /// Pace the steps to the wall clock instead of running flat out.
        #[arg(long)]
        realtime: bool,
    },
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum Which {
    Calibration,
    Trace,
    Localize,
    /// Live localisation of presses rocked ±5° on random knobs, both pads,
    /// beside the paper's 2- and 3-reading method.
    LocalizeLive,
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("handd-sim: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    let config = SimConfig {
        seed: cli.seed,
        ..SimConfig::default()
    };
    let model = match &cli.hand_model {
        Some(p) => handd::daemon::load_model_file(p)?,
        None => HandModel::default_sdm(),
    };
    // The experiments check their finger 0 themselves; the streams (four
    // counts a finger on the bus and in the CSV) need every finger so.
    if matches!(cli.command, Command::Serve { .. } | Command::Run { .. }) {
        if model.fingers.is_empty() {
            anyhow::bail!("the hand model has no finger");
        }
        for f in &model.fingers {
            experiments::check_two_link(f)?;
        }
    }
    match cli.command {
        Command::Experiment { which, json, cases } => {
            experiment(which, json, cases, &config, &model)
        }
        Command::Scene { file } => {
            let scene = load_scene(&file)?;
            println!("{}", toml::to_string(&scene)?);
            Ok(())
        }
        Command::Serve {
            can,
            scene,
            seconds,
        } => {
            let scene = match scene {
                Some(p) => load_scene(&p)?,
                None => Scene::default_scene(),
            };
            serve(&can, model, scene, config, seconds)
        }
        Command::Run {
            scene,
            seconds,
            realtime,
        } => {
            let scene = match scene {
                Some(p) => load_scene(&p)?,
                None => Scene::default_scene(),
            };
            stream(model, scene, config, seconds, realtime)
        }
    }
}

fn load_scene(path: &PathBuf) -> Result<Scene> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    Scene::from_toml(&text).with_context(|| path.display().to_string())
}

fn serve(
    iface: &str,
    model: HandModel,
    scene: Scene,
    config: SimConfig,
    seconds: Option<f64>,
) -> Result<()> {
    if let Some(s) = seconds
        && !(s.is_finite() && s >= 0.0)
    {
        anyhow::bail!("--seconds must be a non-negative number");
    }
    let ticks = seconds.map(|s| (s * config.rate_hz).round() as u64);
    let seed = config.seed;
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async {
        let bus = KernelCan::open(iface)?;
        let firmware = Firmware::new(SimHand::new(model, scene, config), seed);
        eprintln!("handd-sim: the simulated hand is on {iface}");
        tokio::select! {
            r = node::run(firmware, bus, ticks) => { r?; }
            _ = tokio::signal::ctrl_c() => eprintln!("handd-sim: interrupted"),
        }
        Ok(())
    })
}

fn stream(
    model: HandModel,
    scene: Scene,
    config: SimConfig,
    seconds: f64,
    realtime: bool,
) -> Result<()> {
    if !(seconds.is_finite() && seconds >= 0.0) {
        anyhow::bail!("--seconds must be a non-negative number");
    }
    let period = Duration::from_secs_f64(1.0 / config.rate_hz);
    let steps = (seconds * config.rate_hz).round() as u64;
    let mut sim = SimHand::new(model, scene, config);
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    writeln!(out, "t,finger,c0,c1,c2,c3")?;
    let start = Instant::now();
    for k in 0..steps {
        let s = sim.step()?;
        for (f, counts) in s.counts.iter().enumerate() {
            let cells: Vec<String> = match counts {
                Some(c) => c.iter().map(u16::to_string).collect(),
                None => vec![String::new(); 4],
            };
            writeln!(out, "{:.3},{f},{}", s.t, cells.join(","))?;
        }
        if realtime {
            let due = period * (k as u32 + 1);
            if let Some(wait) = due.checked_sub(start.elapsed()) {
                std::thread::sleep(wait);
            }
        }
    }
    out.flush()?;
    Ok(())
}

fn experiment(
    which: Which,
    json: bool,
    cases: u32,
    config: &SimConfig,
    model: &HandModel,
) -> Result<()> {
    match which {
        Which::Calibration => {
            let r = experiments::calibration::run(config, model, 0, 10.0)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&r)?);
                return Ok(());
            }
            println!("calibration of the base joint, eq. 1–2 (paper features), 10 s capture");
            println!(
                "noise: hall {:.2} mV RMS, tracker {:.2}° RMS; clock offset true {:.4} s, found {:.4} s",
                r.hall_noise_v_rms * 1e3,
                r.tracker_noise_rad_rms.to_degrees(),
                r.true_time_offset_s,
                r.found_time_offset_s
            );
            println!(
                "axis        range°  (paper)  mean°  (paper)  max°  (paper)   vs truth: mean°  max°"
            );
            for (i, name) in ["x twist", "y flexion", "z abduct."].iter().enumerate() {
                let (a, t) = (&r.vs_tracker[i], &r.vs_truth[i]);
                println!(
                    "{name:<10} {:>6.1}  ({:>4.0})  {:>6.2}  ({:>4.2})  {:>5.2}  ({:>4.2})   {:>14.2}  {:>4.2}",
                    a.range_deg,
                    r.paper_range_deg[i],
                    a.mean_abs_error_deg,
                    r.paper_mean_deg[i],
                    a.max_abs_error_deg,
                    r.paper_max_deg[i],
                    t.mean_abs_error_deg,
                    t.max_abs_error_deg
                );
            }
        }
        Which::Trace => {
            let r =
                experiments::trace::run(config, model, &experiments::trace::TracePlan::default())?;
            if json {
                println!("{}", serde_json::to_string_pretty(&r)?);
                return Ok(());
            }
            println!("tracing: three jagged passes of finger 0 across the 127 mm cylinder");
            println!(
                "points {} of {} samples; detected contacts truly touching {:.1} %, touching detected {:.1} %",
                r.n_points,
                r.n_samples,
                100.0 * r.detected_truly_touching,
                100.0 * r.touching_detected
            );
            println!(
                "fitted diameter: circle about the axis {:.2} mm, free cylinder {:.2} mm (axis off by {:.2}°); true 127.00 mm",
                r.circle.diameter * 1e3,
                r.cylinder.diameter * 1e3,
                r.cylinder_axis_error_rad.to_degrees()
            );
            println!(
                "traced points from the true surface: RMS {:.2} mm, max {:.2} mm",
                r.rms_surface_distance_m * 1e3,
                r.max_surface_distance_m * 1e3
            );
        }
        Which::Localize => {
            let r = experiments::localize::run(config, model)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&r)?);
                return Ok(());
            }
            println!(
                "localisation: approach along the distal pad normal, two ±4° perturbations, 3 readings"
            );
            let mm =
                |v: Option<f64>| v.map_or("none".to_string(), |v| format!("{:.2} mm", v * 1e3));
            println!(
                "error of the best candidate ({}): {}",
                r.best_faces.join(", "),
                mm(r.error_m)
            );
            println!(
                "with the true deflections instead of the sensors: {}",
                mm(r.error_true_joints_m)
            );
            println!(
                "true contact moved {:.2} mm on the object between readings",
                r.contact_drift_m * 1e3
            );
        }
        Which::LocalizeLive => {
            let r = experiments::localize_live::run(config, model, cases as usize, config.seed)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&r)?);
                return Ok(());
            }
            println!(
                "live localisation: presses on random knobs (3-8 mm), the hand at random orientations, rocked ±5° for 2 s"
            );
            println!(
                "figures over the second half of the rocking; the paper's method on 2 and 3 held readings of the same contacts"
            );
            let mm = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{:.2}", v * 1e3));
            println!(
                "pad       cases  live share  median mm  p90 mm  within 2σ   paper-2 mm (answered)  paper-3 mm (answered)"
            );
            for s in &r.summary {
                println!(
                    "{:<9} {:>5}  {:>9.1} %  {:>9}  {:>6}  {:>8}   {:>10} ({:>5.1} %)   {:>10} ({:>5.1} %)",
                    s.pad,
                    s.cases,
                    100.0 * s.live_share,
                    mm(s.median_m),
                    mm(s.p90_m),
                    s.within_2_sigma
                        .map_or("-".to_string(), |w| format!("{:.1} %", 100.0 * w)),
                    mm(s.paper_2_median_m),
                    100.0 * s.paper_2_answered,
                    mm(s.paper_3_median_m),
                    100.0 * s.paper_3_answered
                );
            }
            for f in &r.failed {
                println!(
                    "case {} ({} pad) left out: the simulator could not settle it ({})",
                    f.case, f.pad, f.error
                );
            }
            for c in r.cases.iter().filter(|c| c.set_aside) {
                println!(
                    "case {} ({} pad) set aside: a link reached {:.2} mm into the knob, a second contact the simulator does not resolve (live point median {} mm, consistent {:.0} % of samples)",
                    c.case,
                    c.pad,
                    c.penetration_m * 1e3,
                    mm(c.live_median_error_m),
                    100.0 * c.consistent_share
                );
            }
        }
    }
    Ok(())
}
