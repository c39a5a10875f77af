//! `fesknee fis`: a model's fuzzy part as a MATLAB `.fis` file, and `.fis` files evaluated and
//! shown with our engine.

use crate::args::{FisCommand, Part};
use anyhow::{Context, Result};
use fesknee::fuzzy::cases::parse_cases;
use fesknee::fuzzy::table::describe;
use fesknee::fuzzy::{Defuzz, Fis, fis_file};
use fesknee::model::ModelFile;
use std::path::Path;

fn read_fis(path: &Path) -> Result<Fis> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    Ok(fis_file::from_fis(&text, &path.display().to_string())?)
}

pub fn cmd_fis(command: FisCommand) -> Result<()> {
    match command {
        FisCommand::Export { model, part, out } => {
            let file = ModelFile::load(&model)?;
            let fis = match part {
                Part::Passive => {
                    let passive = file
                        .passive
                        .with_context(|| format!("{} has no passive model", model.display()))?;
                    if file.passive_correction.is_some() {
                        eprintln!(
                            "note: {} adds stage 2's correction table to the fuzzy passive \
                             moment, which a .fis cannot hold: the file has the fuzzy part \
                             only; the table is the model file's passive_correction",
                            model.display()
                        );
                    }
                    passive.physical_fis()?
                }
                Part::Active => file
                    .active
                    .as_ref()
                    .with_context(|| format!("{} has no active model", model.display()))?
                    .physical_fis(file.activation.is_some())?,
            };
            std::fs::write(&out, fis_file::to_fis(&fis))
                .with_context(|| format!("writing {}", out.display()))?;
            eprintln!("wrote {}", out.display());
        }
        FisCommand::Eval {
            fis,
            inputs,
            exact,
            out,
        } => {
            let mut system = read_fis(&fis)?;
            if exact {
                system = system.with_defuzz(Defuzz::Exact)?;
            }
            let text = std::fs::read_to_string(&inputs)
                .with_context(|| format!("reading {}", inputs.display()))?;
            let cases = parse_cases(&text, &inputs.display().to_string(), &system)?;
            let mut csv = format!("{}\n", system.output().name);
            for x in &cases {
                csv.push_str(&format!("{}\n", system.eval(x)));
            }
            match out {
                Some(p) => {
                    std::fs::write(&p, csv).with_context(|| format!("writing {}", p.display()))?
                }
                None => print!("{csv}"),
            }
        }
        FisCommand::Show { fis } => print!("{}", describe(&read_fis(&fis)?)),
    }
    Ok(())
}
