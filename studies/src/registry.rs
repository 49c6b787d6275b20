//! The registry of the `study` binary's commands: every study and tool is one [`Driver`] in
//! [`DRIVERS`], from which `study list`, the command line (each driver's subcommand) and the
//! report's choice of Markdown files are built.
//!
//! Adding a hand-written study is its module plus one [`Study`] line here; adding a spec study
//! is its `studies/specs/<name>.toml` plus one [`SpecStudy`] line.

use crate::{
    box_at_rest, cavity, channel_flows, cylinder, dam_break, dam_break_3d, free_surface, hard_cases, jacobi_lag,
    operators, report, scheme_cost, taylor_green,
};
use crate::{CommonArgs, ReportArgs, RunArgs, SceneArgs, SpecArgs, SweepArgs};
use anyhow::Result;
use clap::{ArgMatches, Args, Command, FromArgMatches};

/// A command of the `study` binary.
pub trait Driver: Sync {
    /// The subcommand's name, which is also the study's directory under the results.
    fn name(&self) -> &'static str;
    /// One line on what it does (`study list`, `--help`).
    fn description(&self) -> &'static str;
    /// The Markdown files of the study's directory that `study report` shows, in order; empty
    /// for a study whose `table.md` holds everything (every spec study) and for a tool.
    fn report_files(&self) -> &'static [&'static str];
    /// Its subcommand: the name, the description and the options.
    fn command(&self) -> Command;
    /// Runs it with the options parsed by [`Driver::command`]; an option that does not parse
    /// is an error naming it.
    fn run(&self, matches: &ArgMatches) -> Result<()>;
}

/// A hand-written study or a tool: options `A` and the function that runs it.
pub struct Study<A> {
    pub name: &'static str,
    pub description: &'static str,
    pub report_files: &'static [&'static str],
    pub run: fn(&A) -> Result<()>,
}

impl<A: Args + FromArgMatches> Driver for Study<A> {
    fn name(&self) -> &'static str {
        self.name
    }
    fn description(&self) -> &'static str {
        self.description
    }
    fn report_files(&self) -> &'static [&'static str] {
        self.report_files
    }
    fn command(&self) -> Command {
        // After the options: their struct's doc comment would replace the description.
        A::augment_args(Command::new(self.name)).about(self.description).long_about(None)
    }
    fn run(&self, matches: &ArgMatches) -> Result<()> {
        (self.run)(&A::from_arg_matches(matches)?)
    }
}

/// A study run from `studies/specs/<name>.toml`.
pub struct SpecStudy {
    pub name: &'static str,
    pub description: &'static str,
}

impl Driver for SpecStudy {
    fn name(&self) -> &'static str {
        self.name
    }
    fn description(&self) -> &'static str {
        self.description
    }
    fn report_files(&self) -> &'static [&'static str] {
        &[]
    }
    fn command(&self) -> Command {
        SpecArgs::augment_args(Command::new(self.name)).about(self.description).long_about(None)
    }
    fn run(&self, matches: &ArgMatches) -> Result<()> {
        crate::run_named_spec(self.name, &SpecArgs::from_arg_matches(matches)?)
    }
}

/// Every command but `list`, in the order `study list` shows them.
pub static DRIVERS: &[&dyn Driver] = &[
    &Study::<CommonArgs> {
        name: "operators",
        description: "Manufactured solutions for every SPH operator: errors and observed orders.",
        report_files: &["table.md", "orders.md"],
        run: operators::run,
    },
    &Study::<RunArgs> {
        name: "run",
        description: "Run one scene file and write its output under `results/run/<scene name>/`.",
        report_files: &[],
        run: crate::run_scene_file,
    },
    &Study::<SceneArgs> {
        name: "taylor-green",
        description: "Taylor–Green vortex, Re = 100: decay and L2 error against the exact solution.",
        report_files: &[],
        run: taylor_green::run,
    },
    &Study::<cavity::CavityArgs> {
        name: "cavity",
        description: "Lid-driven cavity at Re = 100 and 1000 against Ghia et al. (1982).",
        report_files: &[],
        run: cavity::run,
    },
    &Study::<SceneArgs> {
        name: "channel-flows",
        description: "Start-up Poiseuille and Couette flow against their series solutions.",
        report_files: &[],
        run: channel_flows::run,
    },
    &Study::<SceneArgs> {
        name: "box-at-rest",
        description: "A closed box full of water at rest under gravity for 20 s: it must stay at rest.",
        report_files: &[],
        run: box_at_rest::run,
    },
    &Study::<SceneArgs> {
        name: "scheme-cost",
        description: "Explicit ISPH against semi-implicit ISPH and δ-SPH on the cavity: cost against N and accuracy.",
        report_files: &["cost.md", "accuracy.md"],
        run: scheme_cost::run,
    },
    &Study::<SceneArgs> {
        name: "jacobi-lag",
        description: "The explicit scheme's pressure against the exact PPE solution, by CFL, Δx and sweeps.",
        report_files: &["summary.md", "table.md"],
        run: jacobi_lag::run,
    },
    &Study::<dam_break::DamBreakArgs> {
        name: "dam-break",
        description: "2D dam break against a wall: wall pressure against Buchner (2002), surge front against Martin \
                      & Moyce.",
        report_files: &["table.md", "surge_front.md", "tank_at_rest.md"],
        run: dam_break::run,
    },
    &Study::<dam_break_3d::DamBreak3dArgs> {
        name: "dam-break-3d",
        description: "3D dam break against a box (Kleefsman et al. 2005): pressures on the box and water heights \
                      against the experiment.",
        report_files: &[],
        run: dam_break_3d::run,
    },
    &Study::<CommonArgs> {
        name: "free-surface",
        description: "The three free-surface detectors against particle sets whose surface is known.",
        report_files: &["table.md", "best.md", "notes.md"],
        run: free_surface::run,
    },
    &Study::<hard_cases::HardCasesArgs> {
        name: "hard-cases",
        description: "The stability suite: hard cases at full size against their criteria, with wall times.",
        report_files: &["cases.md", "table.md"],
        run: hard_cases::run,
    },
    &Study::<cylinder::CylinderArgs> {
        name: "cylinder",
        description: "Flow past a circular cylinder, Re = 10–100: drag curve, Cp(θ), wake length.",
        report_files: &["table.md", "wake_lengths.md"],
        run: cylinder::run,
    },
    &Study::<SweepArgs> {
        name: "sweep",
        description: "Any study spec file: its sweeps, table and plots under `results/<spec name>/`.",
        report_files: &[],
        run: crate::run_sweep,
    },
    &SpecStudy {
        name: "cfl-sweep",
        description: "CFL from 0.05 up to where the run fails, on the cavity and the 2D dam break.",
    },
    &SpecStudy { name: "xsph-sweep", description: "XSPH ε from 0 to 1: error, particle disorder and stability." },
    &SpecStudy {
        name: "kernel-sweep",
        description: "The four kernels at equal h/Δx and at equal neighbour count: error and cost.",
    },
    &SpecStudy {
        name: "convergence",
        description: "Resolution sweeps on Taylor–Green, Poiseuille and the cavity: orders, Richardson, GCI.",
    },
    &SpecStudy {
        name: "background-pressure",
        description: "The background pressure of eq 12 on the cavity and Taylor–Green: offset, minimum, disorder, \
                      error.",
    },
    &SpecStudy {
        name: "cost-accuracy",
        description: "Error against wall time by scheme, resolution and CFL on the cavity and the dam break: Pareto \
                      fronts.",
    },
    &SpecStudy {
        name: "free-surface-sweep",
        description: "The free-surface detectors and the intrinsic treatment on the dam break and the tank at rest: \
                      noise, error, cost.",
    },
    &Study::<ReportArgs> {
        name: "report",
        description: "Collect every study's table and plots into `results/REPORT.md` and `REPORT.html`.",
        report_files: &[],
        run: report::run,
    },
];

/// The driver named `name`, if there is one.
pub fn driver(name: &str) -> Option<&'static dyn Driver> {
    DRIVERS.iter().copied().find(|d| d.name() == name)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeSet;

    #[test]
    fn every_subcommand_is_one_registry_entry_and_every_spec_has_one() {
        let command = crate::command();
        let subcommands: Vec<&str> = command.get_subcommands().map(|c| c.get_name()).collect();
        let registered: Vec<&str> = DRIVERS.iter().map(|d| d.name()).collect();
        assert_eq!(subcommands[0], "list");
        assert_eq!(subcommands[1..], registered[..], "the subcommands after `list` are the registry, in order");
        let unique: BTreeSet<&str> = registered.iter().copied().collect();
        assert_eq!(unique.len(), registered.len(), "no name is registered twice");
        for d in DRIVERS {
            let about = command.find_subcommand(d.name()).and_then(|c| c.get_about()).map(|a| a.to_string());
            assert_eq!(about.as_deref(), Some(d.description()), "{}: its `--help` says its description", d.name());
            assert!(!d.description().is_empty() && !d.description().contains('\n'), "{}: one line", d.name());
            assert!(d.report_files().iter().all(|f| f.ends_with(".md")), "{}: Markdown files", d.name());
            assert!(driver(d.name()).is_some_and(|found| std::ptr::addr_eq(found, *d)));
        }
        assert!(driver("no-such-study").is_none());
        // A spec study is its spec file plus its registry line: each of one has the other.
        let specs: BTreeSet<String> = std::fs::read_dir(crate::common::repository_root().join("studies/specs"))
            .unwrap()
            .map(|e| e.unwrap().path().file_stem().unwrap().to_string_lossy().into_owned())
            .collect();
        let spec_entries: BTreeSet<String> = DRIVERS
            .iter()
            .filter(|d| crate::common::repository_root().join(format!("studies/specs/{}.toml", d.name())).is_file())
            .map(|d| d.name().to_string())
            .collect();
        assert_eq!(specs, spec_entries, "every spec in studies/specs/ is registered");
        assert!(specs.len() >= 7, "{specs:?}");
    }
}
