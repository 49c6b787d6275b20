//! The registry of the `study` binary's commands: every study and tool is one [`Driver`] in
//! [`DRIVERS`], from which `study list`, the command line (each driver's subcommand) and
//! `study report`'s view of each study are built: which Markdown files it shows
//! ([`Driver::report_files`]), the rules of a hand-written study's reading
//! ([`Driver::reading_rules`], [`crate::reading::Rule`]) and the study's headline figure and
//! target ([`Driver::headline`], [`crate::reading::Headline`]).
//!
//! Adding a hand-written study is its module plus one [`Study`] entry here; adding a spec
//! study is its `studies/specs/<name>.toml` plus one [`SpecStudy`] entry.

use crate::reading::{Goal, Headline, Rule};
use crate::{
    box_at_rest, cavity, channel_flows, cylinder, dam_break, dam_break_3d, examples, free_surface, hard_cases,
    jacobi_lag, operators, report, scheme_cost, taylor_green,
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
    /// The rules by which `study report` reads a hand-written study's CSV tables, in order;
    /// empty for a spec study (read through its spec's plots, [`crate::reading::spec_reading`])
    /// and for a tool.
    fn reading_rules(&self) -> &'static [Rule];
    /// The study's headline figure in `study report`'s headline table and the target it is
    /// judged against; `None` for a study without one and for a tool.
    fn headline(&self) -> Option<Headline>;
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
    pub rules: &'static [Rule],
    pub headline: Option<Headline>,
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
    fn reading_rules(&self) -> &'static [Rule] {
        self.rules
    }
    fn headline(&self) -> Option<Headline> {
        self.headline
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
    pub headline: Option<Headline>,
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
    fn reading_rules(&self) -> &'static [Rule] {
        &[]
    }
    fn headline(&self) -> Option<Headline> {
        self.headline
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
        rules: &[Rule::Extreme {
            file: "orders.csv",
            column: "order_L2",
            goal: Goal::Lowest,
            by: &["dim"],
            label: &["operator", "field", "lattice", "h_scaling"],
        }],
        headline: Some(Headline::Extreme {
            what: "lowest observed L2 order",
            file: "orders.csv",
            column: "order_L2",
            goal: Goal::Lowest,
            by: &["dim"],
            label: &["operator", "field", "lattice", "h_scaling"],
            target: None,
        }),
        run: operators::run,
    },
    &Study::<RunArgs> {
        name: "run",
        description: "Run one scene file and write its output under `results/run/<scene name>/`.",
        report_files: &[],
        rules: &[],
        headline: None,
        run: crate::run_scene_file,
    },
    &Study::<CommonArgs> {
        name: "examples",
        description: "The example scenes of a user's own case (studies/scenes/examples/), each run, pictured and costed.",
        report_files: &["table.md"],
        rules: &[
            Rule::Extreme {
                file: "table.csv",
                column: "wall_put_backs",
                goal: Goal::Highest,
                by: &[],
                label: &["example"],
            },
            Rule::Extreme {
                file: "table.csv",
                column: "Mparticle_steps_per_s",
                goal: Goal::Lowest,
                by: &[],
                label: &["example"],
            },
        ],
        headline: Some(Headline::Extreme {
            what: "most wall put-backs in an example",
            file: "table.csv",
            column: "wall_put_backs",
            goal: Goal::Highest,
            by: &[],
            label: &["example"],
            target: None,
        }),
        run: examples::run,
    },
    &Study::<taylor_green::TaylorGreenArgs> {
        name: "taylor-green",
        description: "Taylor–Green vortex, Re = 100, to t = 2: decay, L2 and PySPH's L1 speed error against the exact solution, a series per scene.",
        report_files: &[],
        rules: &[
            Rule::Extreme {
                file: "table.csv",
                column: "L2 rel error at t_end",
                goal: Goal::Lowest,
                by: &[],
                label: &["case", "dx"],
            },
            Rule::Extreme {
                file: "table.csv",
                column: "l1_speed_error",
                goal: Goal::Lowest,
                by: &[],
                label: &["case", "dx"],
            },
        ],
        headline: Some(Headline::Extreme {
            what: "PySPH's L1 speed error at t_end, by case",
            file: "table.csv",
            column: "l1_speed_error",
            goal: Goal::Lowest,
            by: &["case"],
            label: &[],
            target: Some("target_l1_speed_error"),
        }),
        run: taylor_green::run,
    },
    &Study::<cavity::CavityArgs> {
        name: "cavity",
        description: "Lid-driven cavity at Re = 100 and 1000 against Ghia et al. (1982).",
        report_files: &[],
        rules: &[
            Rule::Extreme {
                file: "table.csv",
                column: "rms_u_vs_ghia",
                goal: Goal::Lowest,
                by: &["Re"],
                label: &["run"],
            },
            Rule::Count { file: "table.csv", column: "meets_target", named: &["no"], label: &["run"] },
        ],
        headline: Some(Headline::Extreme {
            what: "RMS of u against Ghia et al. (1982)",
            file: "table.csv",
            column: "rms_u_vs_ghia",
            goal: Goal::Lowest,
            by: &["Re"],
            label: &["run"],
            target: Some("target_rms_u"),
        }),
        run: cavity::run,
    },
    &Study::<SceneArgs> {
        name: "channel-flows",
        description: "Start-up Poiseuille and Couette flow against their series solutions.",
        report_files: &[],
        rules: &[Rule::Extreme {
            file: "table.csv",
            column: "max_profile_error_%_of_steady",
            goal: Goal::Lowest,
            by: &["flow"],
            label: &["dx"],
        }],
        headline: Some(Headline::Extreme {
            what: "centre-line speed's error against the series at the end, % (judged once steady)",
            file: "table.csv",
            column: "end_centre_error_%",
            goal: Goal::Highest,
            by: &["flow"],
            label: &["dx", "t"],
            target: Some("target_end_centre_error_%"),
        }),
        run: channel_flows::run,
    },
    &Study::<SceneArgs> {
        name: "box-at-rest",
        description: "A closed box full of water at rest under gravity for 20 s: it must stay at rest.",
        report_files: &[],
        rules: &[Rule::Extreme {
            file: "table.csv",
            column: "max_speed/sqrt(gH)",
            goal: Goal::Highest,
            by: &[],
            label: &["dx", "t_end"],
        }],
        headline: Some(Headline::Extreme {
            what: "largest spurious speed over √(gH)",
            file: "table.csv",
            column: "max_speed/sqrt(gH)",
            goal: Goal::Highest,
            by: &[],
            label: &["dx", "t_end"],
            target: Some("target_max_speed/sqrt(gH)"),
        }),
        run: box_at_rest::run,
    },
    &Study::<scheme_cost::SchemeCostArgs> {
        name: "scheme-cost",
        description: "Explicit ISPH against semi-implicit ISPH and δ-SPH on the cavity, and the paper's Table 1 (δ-SPH, Riemann-SPH) on the dam breaks: cost against N, accuracy, largest stable CFL.",
        report_files: &["cost.md", "accuracy.md", "table1.md", "ladder_summary.md", "ladder.md"],
        rules: &[
            Rule::Extreme {
                file: "accuracy.csv",
                column: "rms_u_vs_ghia",
                goal: Goal::Lowest,
                by: &["dx"],
                label: &["scheme"],
            },
            Rule::Extreme { file: "cost.csv", column: "wall_s", goal: Goal::Lowest, by: &["dx"], label: &["scheme"] },
        ],
        headline: Some(Headline::Extreme {
            what: "most accurate scheme against Ghia et al.",
            file: "accuracy.csv",
            column: "rms_u_vs_ghia",
            goal: Goal::Lowest,
            by: &["dx"],
            label: &["scheme"],
            target: None,
        }),
        run: scheme_cost::run,
    },
    &Study::<SceneArgs> {
        name: "jacobi-lag",
        description: "The explicit scheme's pressure against the exact PPE solution, by CFL, Δx and sweeps.",
        report_files: &["summary.md", "table.md"],
        rules: &[
            Rule::Extreme {
                file: "table.csv",
                column: "late_lag_l2",
                goal: Goal::Lowest,
                by: &["flow"],
                label: &["dx", "cfl", "sweeps"],
            },
            Rule::Extreme {
                file: "table.csv",
                column: "late_lag_l2",
                goal: Goal::Highest,
                by: &["flow"],
                label: &["dx", "cfl", "sweeps"],
            },
            Rule::Count { file: "table.csv", column: "status", named: &["failed"], label: &["case"] },
        ],
        headline: Some(Headline::Extreme {
            what: "smallest late lag of the Jacobi pressure behind the exact PPE solution",
            file: "table.csv",
            column: "late_lag_l2",
            goal: Goal::Lowest,
            by: &["flow"],
            label: &["dx", "cfl", "sweeps"],
            target: None,
        }),
        run: jacobi_lag::run,
    },
    &Study::<dam_break::DamBreakArgs> {
        name: "dam-break",
        description: "2D dam break against a wall: wall pressure against Buchner (2002), surge front against Martin \
                      & Moyce.",
        report_files: &["table.md", "surge_front.md", "tank_at_rest.md"],
        rules: &[
            Rule::Extreme {
                file: "table.csv",
                column: "peak_error_pct",
                goal: Goal::NearestZero,
                by: &[],
                label: &["scheme", "detector", "dx"],
            },
            Rule::Extreme {
                file: "table.csv",
                column: "p1_rms",
                goal: Goal::Lowest,
                by: &[],
                label: &["scheme", "detector", "dx"],
            },
            Rule::Count {
                file: "table.csv",
                column: "meets_target",
                named: &["failed", "no"],
                label: &["scheme", "detector", "dx"],
            },
        ],
        headline: Some(Headline::Passing {
            what: "judged cases meeting the P1 first-impact target",
            file: "table.csv",
            column: "meets_target",
            pass: &["yes"],
            ignore: &["-"],
            label: &["scheme", "detector", "dx"],
        }),
        run: dam_break::run,
    },
    &Study::<dam_break_3d::DamBreak3dArgs> {
        name: "dam-break-3d",
        description: "3D dam break against a box (Kleefsman et al. 2005): pressures on the box and water heights \
                      against the experiment.",
        report_files: &["pressures.md", "heights.md", "run.md"],
        rules: &[],
        headline: None,
        run: dam_break_3d::run,
    },
    &Study::<CommonArgs> {
        name: "free-surface",
        description: "The three free-surface detectors against particle sets whose surface is known.",
        report_files: &["table.md", "best.md", "notes.md"],
        rules: &[Rule::Count { file: "best.csv", column: "best (F1)", named: &[], label: &[] }],
        headline: Some(Headline::Extreme {
            what: "worst shape's best detector F1",
            file: "best.csv",
            column: "F1",
            goal: Goal::Lowest,
            by: &["dim"],
            label: &["shape", "lattice", "best (F1)"],
            target: None,
        }),
        run: free_surface::run,
    },
    &Study::<hard_cases::HardCasesArgs> {
        name: "hard-cases",
        description: "The stability suite: hard cases at full size against their criteria, with wall times.",
        report_files: &["cases.md", "table.md"],
        rules: &[
            Rule::Count { file: "cases.csv", column: "result", named: &["FAIL"], label: &["case"] },
            Rule::Count { file: "table.csv", column: "result", named: &["FAIL"], label: &["case", "criterion"] },
        ],
        headline: Some(Headline::Passing {
            what: "hard-case criteria passed",
            file: "table.csv",
            column: "result",
            pass: &["pass"],
            ignore: &[],
            label: &["case", "criterion"],
        }),
        run: hard_cases::run,
    },
    &Study::<cylinder::CylinderArgs> {
        name: "cylinder",
        description: "Flow past a circular cylinder, Re = 10–100: drag curve, Cp(θ), wake length.",
        report_files: &["table.md", "wake_lengths.md"],
        rules: &[
            Rule::Extreme {
                file: "table.csv",
                column: "dev_vs_Wu2009_pct",
                goal: Goal::FarthestFromZero,
                by: &[],
                label: &["Re", "D_over_dx"],
            },
            Rule::Extreme {
                file: "table.csv",
                column: "dev_vs_Wu2009_pct",
                goal: Goal::NearestZero,
                by: &[],
                label: &["Re", "D_over_dx"],
            },
        ],
        headline: Some(Headline::Extreme {
            what: "largest deviation of Cd from Wu & Shu (2009), %",
            file: "table.csv",
            column: "abs_dev_vs_Wu2009_pct",
            goal: Goal::Highest,
            by: &["Re"],
            label: &["D_over_dx"],
            target: Some("target_abs_dev_vs_Wu2009_pct"),
        }),
        run: cylinder::run,
    },
    &Study::<SweepArgs> {
        name: "sweep",
        description: "Any study spec file: its sweeps, table and plots under `results/<spec name>/`.",
        report_files: &[],
        rules: &[],
        headline: None,
        run: crate::run_sweep,
    },
    &SpecStudy {
        name: "cfl-sweep",
        description: "CFL from 0.05 up to where the run fails, on the cavity and the 2D dam break.",
        headline: Some(Headline::Extreme {
            what: "highest CFL that completed",
            file: "table.csv",
            column: "time.cfl",
            goal: Goal::Highest,
            by: &["sweep"],
            label: &[],
            target: None,
        }),
    },
    &SpecStudy {
        name: "xsph-sweep",
        description: "XSPH ε from 0 to 1: error, particle disorder and stability.",
        headline: Some(Headline::swept_lowest("lowest Taylor–Green L2 error", "tg_l2_error")),
    },
    &SpecStudy {
        name: "kernel-sweep",
        description: "The four kernels at equal h/Δx and at equal neighbour count: error and cost.",
        headline: Some(Headline::swept_lowest("lowest Taylor–Green L2 error", "tg_l2_error")),
    },
    &SpecStudy {
        name: "taylor-green-h-growing",
        description: "Taylor–Green Re = 100 to t = 2, Wendland C2, h/Δx growing ×4/3 a halving of Δx: order and GCI.",
        headline: Some(Headline::swept_lowest("lowest Taylor–Green L2 error", "tg_l2_error")),
    },
    &SpecStudy {
        name: "convergence",
        description: "Resolution sweeps on Taylor–Green, Poiseuille and the cavity: orders, Richardson, GCI.",
        headline: Some(Headline::Extreme {
            what: "lowest observed order",
            file: "orders.csv",
            column: "order",
            goal: Goal::Lowest,
            by: &["quantity"],
            label: &["group"],
            target: None,
        }),
    },
    &SpecStudy {
        name: "background-pressure",
        description: "The background pressure of eq 12 on the cavity and Taylor–Green: offset, minimum, disorder, \
                      error.",
        headline: Some(Headline::swept_lowest("lowest Taylor–Green L2 error", "tg_l2_error")),
    },
    &SpecStudy {
        name: "cost-accuracy",
        description: "Error against wall time by scheme, resolution and CFL on the cavity and the dam break: Pareto \
                      fronts.",
        headline: Some(Headline::swept_lowest("lowest cavity RMS of u against Ghia et al.", "ghia_rms_u")),
    },
    &SpecStudy {
        name: "free-surface-sweep",
        description: "The free-surface detectors and the intrinsic treatment on the dam break and the tank at rest: \
                      noise, error, cost.",
        headline: Some(Headline::swept_lowest("lowest P1 RMS against Buchner (2002)", "p1_rms")),
    },
    &Study::<ReportArgs> {
        name: "report",
        description: "Collect every study's table and plots into `results/REPORT.md` and `REPORT.html`.",
        report_files: &[],
        rules: &[],
        headline: None,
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
            assert!(d.reading_rules().iter().all(|r| r.file().ends_with(".csv")), "{}: rules read CSV", d.name());
            assert!(d.headline().is_none_or(|h| h.file().ends_with(".csv")), "{}: headline of a CSV", d.name());
            // A study the report shows its own files of is read or has a headline; dam-break-3d
            // has neither yet (its tables are per run, under `dam-break-3d/<label>/`).
            let judged = d.headline().is_some() || !d.reading_rules().is_empty();
            if d.name() == "dam-break-3d" {
                assert!(!judged, "dam-break-3d has a headline or rules: drop its exception here");
            } else if !d.report_files().is_empty() {
                assert!(judged, "{}: report files but neither a headline nor reading rules", d.name());
            }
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
        for name in &specs {
            let d = driver(name).unwrap();
            assert!(d.headline().is_some(), "{name}: a spec study has a headline");
            assert!(d.reading_rules().is_empty(), "{name}: a spec study is read through its spec's plots");
        }
        assert!(specs.len() >= 7, "{specs:?}");
    }
}
