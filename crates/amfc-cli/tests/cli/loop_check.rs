//! The loop check of `amfc design` (docs/model.md §14) as a user meets it: the design report's
//! section for a scenario whose AMFC fast loop is unstable (Fig. 4(b) with a 628 rad/s valve),
//! and the warning `amfc run` prints there, silenced by `--quiet`; the paper's own scenarios
//! print none for the AMFC, nor for the PID but at Fig. 4(b), whose PID loop the check finds
//! unstable (the limit cycle of the paper's Fig. 4(b)).

use crate::run;
use crate::snap::snapshot;

const VALVE_628: [&str; 6] = [
    "--set",
    "valve.model=\"second_order\"",
    "--set",
    "valve.natural_frequency_rad_per_s=628",
    "--set",
    "valve.damping_ratio=0.7",
];

#[test]
fn design_fig4b_with_a_628_rad_per_s_valve() {
    let mut cmd = crate::amfc();
    cmd.args(["design", "scenarios/fig4b.toml"]).args(VALVE_628);
    snapshot!("design_fig4b_valve_628", &mut cmd);
}

/// The `warning:` lines of the loop check in `stderr`.
fn loop_warnings(stderr: &str) -> Vec<&str> {
    stderr
        .lines()
        .filter(|l| l.contains(" loop is unstable at v* = "))
        .collect()
}

#[test]
fn run_warns_once_per_unstable_loop_and_quiet_silences_it() {
    let short = ["--json", "--set", "simulation.duration_s=0.01"];
    let mut args = vec!["run", "scenarios/fig4b.toml"];
    args.extend(VALVE_628);
    args.extend(short);
    let out = run(&args);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let lines = loop_warnings(&out.stderr);
    assert_eq!(lines.len(), 2, "{}", out.stderr);
    assert!(
        lines[0].starts_with(
            "warning: scenarios/fig4b.toml: the AMFC's fast loop is unstable at v* = 0.015 m/s (gain margin -23.1"
        ) && lines[0].contains("expect a limit cycle between the current limits")
            && lines[0].contains("needs w_v >= ")
            && lines[0].ends_with(
                "; details: amfc design scenarios/fig4b.toml --set valve.model=\"second_order\" --set valve.natural_frequency_rad_per_s=628 --set valve.damping_ratio=0.7 --set simulation.duration_s=0.01"
            ),
        "{}",
        lines[0]
    );
    assert!(
        lines[1].starts_with("warning: scenarios/fig4b.toml: the PID's loop is unstable"),
        "{}",
        lines[1]
    );
    // Only the controllers that run: the PID's loop alone.
    let mut pid_only = args.clone();
    pid_only.extend(["--set", "controllers=[\"pid\"]"]);
    let out = run(&pid_only);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let lines = loop_warnings(&out.stderr);
    assert_eq!(lines.len(), 1, "{}", out.stderr);
    assert!(lines[0].contains("the PID's loop"), "{}", lines[0]);
    // --quiet: nothing on stderr, the same run.
    let mut quiet = args.clone();
    quiet.push("--quiet");
    let q = run(&quiet);
    assert_eq!((q.code, q.stderr.as_str()), (0, ""));
}

#[test]
fn the_papers_scenarios_warn_only_for_the_pid_limit_cycle_of_fig4b() {
    for fig in ["fig4a", "fig4b", "fig4c", "fig5"] {
        let path = format!("scenarios/{fig}.toml");
        let out = run(&["run", &path, "--set", "simulation.duration_s=0.01"]);
        assert_eq!(out.code, 0, "{}", out.stderr);
        let lines = loop_warnings(&out.stderr);
        if fig == "fig4b" {
            assert_eq!(lines.len(), 1, "{}", out.stderr);
            assert!(
                lines[0].starts_with(
                    "warning: scenarios/fig4b.toml: the PID's loop is unstable at v* = 0.015 m/s (gain margin -51.6"
                ),
                "{}",
                lines[0]
            );
        } else {
            assert!(lines.is_empty(), "{fig}: {}", out.stderr);
        }
    }
}
