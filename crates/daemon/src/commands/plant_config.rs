//! `--plant-config FILE` of `bbr sim` and `bbr run --virtual`: a simulated
//! robot that differs from the one the controller is designed on (for
//! testing a design's robustness and `bbr identify`).

use crate::config::Config;
use anyhow::Result;
use bbr_plant::ModelParams;
use bbr_plant::effects::PlantEffects;
use std::path::Path;

/// The simulated robot: its parameters (`None`: the design's) and its
/// `[plant]` section.
pub struct PlantChoice {
    /// The plant's parameters when they are not the design's.
    pub params: Option<ModelParams>,
    /// The plant's `[plant]` section (the design config's without a file).
    pub effects: PlantEffects,
}

/// Loads `file` (if any) against the design's `config`; names on standard
/// error, for `command`, the parameters in which the two differ.
pub fn load(command: &str, file: Option<&Path>, config: &Config) -> Result<PlantChoice> {
    let Some(path) = file else {
        return Ok(PlantChoice {
            params: None,
            effects: config.plant,
        });
    };
    let plant = Config::load(path)?;
    let design = config.robot_params()?;
    let theirs = plant.robot_params()?;
    print_differences(command, &design, &theirs, path);
    Ok(PlantChoice {
        params: Some(theirs.model),
        effects: plant.plant,
    })
}

/// Names, on standard error, the parameters in which the simulated robot
/// differs from the design's.
fn print_differences(
    command: &str,
    design: &bbr_plant::RobotParams,
    plant: &bbr_plant::RobotParams,
    file: &Path,
) {
    let theirs = plant.entries();
    let diffs: Vec<String> = design
        .entries()
        .iter()
        .zip(&theirs)
        .filter(|(a, b)| a.key == b.key && a.value != b.value)
        .map(|(a, b)| {
            format!(
                "{} {:.6} -> {:.6} ({:+.1}%)",
                a.key,
                a.value,
                b.value,
                100.0 * (b.value - a.value) / a.value.abs().max(f64::MIN_POSITIVE)
            )
        })
        .collect();
    eprintln!(
        "{command}: the simulated robot is {}'s, the controller is designed on --config's; they differ in {}",
        file.display(),
        if diffs.is_empty() {
            "nothing".to_string()
        } else {
            diffs.join(", ")
        }
    );
}
