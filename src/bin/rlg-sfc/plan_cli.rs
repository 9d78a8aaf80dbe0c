//! `rlg-sfc plan`: the predicted σ of each term against the run's duration,
//! and the shortest duration that meets the targets ([`rlg_sfc::plan`]).

use clap::Args;
use rlg_sfc::ingest::ColumnMapping;
use rlg_sfc::pipeline::analyze_run_owned;
use rlg_sfc::plan::{
    basis_of_run, figure_durations_h, plan, PlanBasis, PlanInputs, Target, PLAN_DURATIONS_H,
};
use rlg_sfc::plot::{plan_svg, Theme};
use rlg_sfc::report::plan_text;
use rlg_sfc::settings::Settings;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args)]
pub struct PlanArgs {
    /// A previous run (CSV) whose maximum-likelihood noise, α and ΔSFC2
    /// (with their 95% intervals) are the basis; without it, the values
    /// below (defaults: a paper-like gyro).
    #[arg(long, value_name = "RUN.csv", conflicts_with_all = ["white_angle_arcsec", "arw_deg_per_sqrt_h", "alpha_per_s", "dsfc2_ppm", "rate_deg_s"])]
    from: Option<PathBuf>,
    /// K_n (pulse/arcsec) of the --from run, if its file has no "# kn" line.
    #[arg(long, value_name = "PULSE_PER_ARCSEC", requires = "from")]
    kn: Option<f64>,
    /// White angle noise per revolution σ_φ (arcsec), the counter's
    /// quantisation (1/K_n)/√12 included.
    #[arg(long, value_name = "ARCSEC")]
    white_angle_arcsec: Option<f64>,
    /// Angle random walk (deg/√h).
    #[arg(long, value_name = "DEG_PER_SQRT_H")]
    arw_deg_per_sqrt_h: Option<f64>,
    /// α (1/s): 1/α is the thermal delay time.
    #[arg(long, value_name = "PER_S")]
    alpha_per_s: Option<f64>,
    /// ΔSFC2 (ppm), the exponential's amplitude.
    #[arg(long, value_name = "PPM", allow_hyphen_values = true)]
    dsfc2_ppm: Option<f64>,
    /// Turntable rate (deg/s); the revolution period is 360°/rate.
    #[arg(long, value_name = "DEG_PER_S")]
    rate_deg_s: Option<f64>,
    /// Installation angle θ (deg), for dθ.
    #[arg(long, value_name = "DEG", allow_hyphen_values = true)]
    theta_deg: Option<f64>,
    /// A target: KEY=SD, the largest acceptable standard deviation of a
    /// term in its unit (dsfc1_ppm_per_h=0.001); repeatable.
    #[arg(long, value_name = "KEY=SD", value_parser = Target::parse)]
    target: Vec<Target>,
    /// Print the plan as JSON ({"format": "rlg-sfc-plan/1", …}).
    #[arg(long)]
    json: bool,
    /// Write the plan's figure (predicted σ against duration) as SVG.
    #[arg(long, value_name = "OUT.svg")]
    svg: Option<PathBuf>,
}

fn inputs_of(args: &PlanArgs) -> Result<PlanInputs, String> {
    let mut inputs = match &args.from {
        Some(path) => {
            let name = path.display().to_string();
            let run = rlg_sfc::input::read_run_path(&name, path, &ColumnMapping::default())
                .map_err(|e| e.to_string())?;
            let settings = Settings {
                kn_pulse_per_arcsec: args.kn,
                theta_deg: args.theta_deg.unwrap_or(1.0),
                ..Settings::default()
            };
            let a = analyze_run_owned(run, &settings).map_err(|e| e.to_string())?;
            basis_of_run(&a).map_err(|why| format!("{name}: not a basis for a plan: {why}"))?
        }
        None => PlanInputs::paper_like(),
    };
    let set = |slot: &mut f64, value: Option<f64>| {
        if let Some(v) = value {
            *slot = v;
        }
    };
    set(
        &mut inputs.white_angle_noise_arcsec,
        args.white_angle_arcsec,
    );
    set(&mut inputs.arw_deg_per_sqrt_h, args.arw_deg_per_sqrt_h);
    set(&mut inputs.alpha_per_s, args.alpha_per_s);
    set(&mut inputs.dsfc2_ppm, args.dsfc2_ppm);
    set(&mut inputs.rate_deg_s, args.rate_deg_s);
    set(&mut inputs.theta_deg, args.theta_deg);
    Ok(inputs)
}

fn say(text: &str) {
    let _ = std::io::Write::write_all(&mut std::io::stderr(), format!("{text}\n").as_bytes());
}

pub fn plan_command(args: &PlanArgs, emit: impl Fn(&str)) -> ExitCode {
    // Outputs (the figure, standard output) never over the basis run.
    let mut paths = rlg_sfc::output::Paths::new(args.from.iter().map(|p| ("--from", p.as_path())));
    if let Err(problem) = paths
        .outputs([("--svg", args.svg.as_ref())])
        .and_then(|()| paths.standard_output())
    {
        say(&format!("error: {problem}"));
        return ExitCode::FAILURE;
    }
    let basis = match inputs_of(args).and_then(|i| PlanBasis::new(i).map_err(|e| e.to_string())) {
        Ok(b) => b,
        Err(e) => {
            say(&format!("error: {}", rlg_sfc::format::shown(&e)));
            return ExitCode::FAILURE;
        }
    };
    if let Some(path) = &args.svg {
        let figure = plan(basis.clone(), &figure_durations_h(), &args.target);
        let written = plan_svg(&figure, 960, 420, &Theme::light(1.0))
            .map_err(|e| e.to_string())
            .and_then(|svg| rlg_sfc::output::write(path, svg).map_err(|e| e.to_string()));
        if let Err(e) = written {
            say(&format!(
                "error: cannot write {}: {e}",
                rlg_sfc::format::shown(&path.display().to_string())
            ));
            return ExitCode::FAILURE;
        }
    }
    let p = plan(basis, &PLAN_DURATIONS_H, &args.target);
    if args.json {
        emit(&format!("{}\n", p.to_json()));
    } else {
        emit(&plan_text(&p));
    }
    ExitCode::SUCCESS
}
