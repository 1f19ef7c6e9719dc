//! `dynabs compile MISSION_DIR -o OUT`: the mission and its abstraction as one GR(1) spec.

use crate::exit::CliError;
use clap::{Args, ValueEnum};
use pipeline::output::{check_output, write_atomic};
use pipeline::plan::mission_inputs;
use pipeline::Mission;
use std::path::PathBuf;
use std::process::ExitCode;

/// Layouts of the compiled spec.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum SpecFormat {
    /// slugs' `.slugsin` (Polish notation), readable by the reference tool.
    Slugsin,
    /// slugs' `.structuredslugs` (infix).
    Structured,
}

/// Arguments of `dynabs compile`.
#[derive(Args, Debug)]
pub struct CompileArgs {
    /// A mission folder (mission.toml, map, spec).
    pub mission: PathBuf,
    /// The output file.
    #[arg(short, long, value_name = "OUT")]
    pub out: PathBuf,
    /// Layout of the output.
    #[arg(long, value_enum, default_value = "slugsin")]
    pub format: SpecFormat,
}

/// Runs `dynabs compile`.
pub fn run(args: &CompileArgs) -> Result<ExitCode, CliError> {
    let mission = Mission::load(&args.mission)?;
    let inputs = mission_inputs(&mission);
    check_output(
        &args.out,
        &inputs.iter().map(|p| p.as_path()).collect::<Vec<_>>(),
    )?;
    let spec = mission.encode(&mission.abstraction)?;
    let text = match args.format {
        SpecFormat::Slugsin => gr1::write::slugsin(&spec),
        SpecFormat::Structured => gr1::write::structured(&spec),
    };
    write_atomic(&args.out, text.as_bytes())?;
    let clauses: usize = gr1::spec::Section::ALL
        .iter()
        .map(|&s| spec.section(s).len())
        .sum();
    eprintln!(
        "mission {}: {} inputs, {} outputs, {clauses} clauses written to {}",
        mission.name,
        spec.inputs().len(),
        spec.outputs().len(),
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
