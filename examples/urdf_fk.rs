//! handd's own forward kinematics at given joint deflections, for comparison
//! with a URDF library's forward kinematics of the exported model
//! (`scripts/urdf_check.py`).
//!
//! Usage: `urdf_fk [MODEL]` (a JSON or TOML hand model; the built-in one by
//! default). Reads from standard input a JSON array of configurations, each
//! an array with one entry per finger (in model order) of one rotation
//! vector `[θx, θy, θz]` per link (rad, in the joint's rest frame). Prints a
//! JSON array with, for each configuration, an object mapping every URDF
//! link name `{finger}_{link}` to its 4×4 homogeneous transform in the hand
//! frame (rows), from `estimation::kinematics::forward` with the hand at the
//! identity.

use std::io::Read;

use anyhow::{Context, bail};
use handd::estimation::kinematics::forward;
use handd::estimation::model::HandModel;
use handd::export::urdf::link_name;
use nalgebra::{Isometry3, Vector3};
use serde_json::{Map, Value};

fn main() -> anyhow::Result<()> {
    let model = match std::env::args().nth(1) {
        Some(path) => {
            let text = std::fs::read_to_string(&path).with_context(|| format!("reading {path}"))?;
            if path.ends_with(".toml") {
                HandModel::from_toml(&text)
            } else {
                HandModel::from_json(&text)
            }
            .with_context(|| path.clone())?
        }
        None => HandModel::default_sdm(),
    };
    let mut input = String::new();
    std::io::stdin()
        .read_to_string(&mut input)
        .context("reading standard input")?;
    let configs: Vec<Vec<Vec<[f64; 3]>>> = serde_json::from_str(&input)
        .context("standard input: an array of configurations [[[θx, θy, θz], ..], ..]")?;
    let mut out = Vec::with_capacity(configs.len());
    for (ci, config) in configs.iter().enumerate() {
        if config.len() != model.fingers.len() {
            bail!(
                "configuration {ci}: {} fingers, the model has {}",
                config.len(),
                model.fingers.len()
            );
        }
        let mut frames = Map::new();
        for (finger, thetas) in model.fingers.iter().zip(config) {
            let joints: Vec<Vector3<f64>> = thetas.iter().map(|t| Vector3::from(*t)).collect();
            let pose = forward(finger, &Isometry3::identity(), &joints)
                .with_context(|| format!("configuration {ci}, finger {}", finger.name))?;
            for (link, frame) in finger.links.iter().zip(&pose.links) {
                let m = frame.world_t_link.to_homogeneous();
                let rows: Vec<Value> = (0..4)
                    .map(|r| Value::from((0..4).map(|c| m[(r, c)]).collect::<Vec<f64>>()))
                    .collect();
                frames.insert(link_name(&finger.name, &link.name), Value::from(rows));
            }
        }
        out.push(Value::Object(frames));
    }
    println!("{}", serde_json::to_string(&out)?);
    Ok(())
}
