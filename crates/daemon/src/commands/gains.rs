//! `bbr gains`: designs the LQR and writes the gains file.

use super::model::ModelArgs;
use anyhow::{Context, Result};
use bbr_robot::lqr_design::{Weighted, design};
use bbr_tools::design::gains_file::GainsFile;
use clap::{Args, ValueEnum};
use serde_json::json;
use std::path::PathBuf;

/// The weighted outputs on the command line.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum WeightedArg {
    /// All ten states (Sec. 4.3.2).
    All,
    /// Pitch and roll angles and rates only (Sec. 5.1).
    Attitude,
}

/// `bbr gains` arguments.
#[derive(Debug, Args)]
pub struct GainsArgs {
    #[command(flatten)]
    model: ModelArgs,
    /// ρ of the cost x'Qx + u'ρRu (default: the config's [lqr] rho).
    #[arg(long, value_parser = super::number::rho)]
    rho: Option<f64>,
    /// Which outputs are weighted (default: the config's [lqr] weighted).
    #[arg(long, value_enum)]
    weighted: Option<WeightedArg>,
    /// Write the gains file (TOML) here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

fn rows(m: &nalgebra::SMatrix<f64, 3, 10>) -> Vec<Vec<f64>> {
    (0..3).map(|i| m.row(i).iter().copied().collect()).collect()
}

/// Runs `bbr gains`.
pub fn run(args: &GainsArgs) -> Result<()> {
    let loaded = args.model.load()?;
    let mut config = loaded.config.lqr.clone();
    if let Some(rho) = args.rho {
        config.rho = rho;
    }
    if let Some(w) = args.weighted {
        config.weighted = match w {
            WeightedArg::All => Weighted::All,
            WeightedArg::Attitude => Weighted::Attitude,
        };
    }
    let g = design(&loaded.model, &config)?;
    let file = GainsFile::new(
        loaded.model.params(),
        loaded.model.kinematics(),
        &config,
        &g,
    );
    if let Some(out) = &args.out {
        std::fs::write(out, file.to_toml()?)
            .with_context(|| format!("cannot write the gains file {}", out.display()))?;
    }
    let pairs = |v: &[nalgebra::Complex<f64>]| v.iter().map(|c| [c.re, c.im]).collect::<Vec<_>>();
    if args.json {
        let out = json!({
            "kinematics": loaded.model.kinematics().name(),
            "params_hash": file.design.params_hash,
            "rho": config.rho,
            "weighted": config.weighted,
            "loop_rate_hz": config.loop_rate_hz,
            "k": rows(&g.k),
            "k_discrete": rows(&g.k_discrete),
            "k_decoupled": rows(&g.k_decoupled),
            "poles": pairs(&g.poles),
            "poles_discrete": pairs(&g.poles_discrete),
            "residual": g.residual,
            "residual_discrete": g.residual_discrete,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!(
        "LQR, {} kinematics, rho = {}, weighted = {:?}, discrete at {} Hz",
        loaded.model.kinematics().name(),
        config.rho,
        config.weighted,
        config.loop_rate_hz
    );
    let print = |name: &str, m: &nalgebra::SMatrix<f64, 3, 10>, labels: [&str; 3]| {
        println!("{name} (columns x_s y_s psi_x psi_y psi_z dx_s dy_s dpsi_x dpsi_y dpsi_z):");
        for (i, label) in labels.iter().enumerate() {
            let r: Vec<String> = m
                .row(i)
                .iter()
                .map(|v| format!("{:9.4}", super::model::clean(*v)))
                .collect();
            println!("  {label:<6}{}", r.join(" "));
        }
    };
    print(
        "K (continuous, tau = -K x)",
        &g.k,
        ["tau_1", "tau_2", "tau_3"],
    );
    print("K (discrete)", &g.k_discrete, ["tau_1", "tau_2", "tau_3"]);
    print(
        "M^-1 K (per-coordinate PD gains)",
        &g.k_decoupled,
        ["tau_x", "tau_y", "tau_z"],
    );
    let mut poles = g.poles.clone();
    poles.sort_by(|a, b| b.re.total_cmp(&a.re).then(a.im.total_cmp(&b.im)));
    println!("closed-loop poles (rad/s):");
    for p in &poles {
        if p.im.abs() < 1e-9 {
            println!("  {:.4}", p.re);
        } else {
            println!(
                "  {:.4} {} {:.4}i",
                p.re,
                if p.im < 0.0 { "-" } else { "+" },
                p.im.abs()
            );
        }
    }
    println!(
        "relative residuals: CARE {:.1e}, DARE {:.1e}",
        g.residual, g.residual_discrete
    );
    if let Some(out) = &args.out {
        println!("gains written to {}", out.display());
    }
    Ok(())
}
