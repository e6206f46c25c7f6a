//! `REPRODUCTION.md`: the reproduction report, formatted from a computed
//! [`amfc_paper::Reproduction`]. Every number in it is a field of that value (which
//! `numbers.json` holds in full); the only text typed here is prose, headings and the paper's own
//! claims, quoted from the core.

use std::fmt::Write as _;

use amfc_paper::{
    matrix_rows, Choice, DesignRecord, Evidence, FigureRecord, MetricsRecord, Reproduction,
    RunRecord, TuneRecord, Verdict,
};

/// What the report needs besides the numbers: the design reports (title, text) and the figures
/// (file name, caption), in order.
#[derive(Debug, Clone, Default)]
pub struct ReportInputs {
    /// `amfc design`'s readable report for each design shown, with a title.
    pub design_reports: Vec<(String, String)>,
    /// The figure files written beside the report, with captions.
    pub figures: Vec<(String, String)>,
    /// The scenario files the report was computed from.
    pub scenario_files: Vec<String>,
}

/// `x` with `n` significant digits, trailing zeros dropped, an exponent outside [1e-3, 1e5) and
/// wherever the integer part has more than `n` digits (so no digit printed is a padding zero):
/// `1946`, `2.732e4`, `2.4e-5`, `0.005005`.
pub fn sig(x: f64, n: usize) -> String {
    if x == 0.0 {
        return "0".into();
    }
    if !x.is_finite() {
        return amfc_core::Num(x).to_string();
    }
    let trim = |s: String| {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    };
    // Round first, so 99999.7 becomes 1e5 and takes the exponent form.
    let rounded: f64 = format!("{x:.prec$e}", prec = n.saturating_sub(1))
        .parse()
        .unwrap_or(x);
    let exp = rounded.abs().log10().floor() as i32;
    if (-3..(n as i32).min(5)).contains(&exp) {
        let decimals = (n as i32 - 1 - exp).max(0) as usize;
        trim(format!("{rounded:.decimals$}"))
    } else {
        let s = format!("{rounded:.prec$e}", prec = n.saturating_sub(1));
        match s.split_once('e') {
            Some((m, e)) => format!("{}e{e}", trim(m.to_string())),
            None => s,
        }
    }
}

/// 4 significant digits.
fn s4(x: f64) -> String {
    sig(x, 4)
}

fn opt(x: Option<f64>, f: impl Fn(f64) -> String) -> String {
    x.filter(|v| v.is_finite()).map_or_else(|| "-".into(), f)
}

/// Fixed decimals, with `-0.0000` written `0.0000`.
fn fixed(x: f64, decimals: usize) -> String {
    let s = format!("{x:.decimals$}");
    match s.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| matches!(c, '0' | '.')) => rest.to_string(),
        _ => s,
    }
}

fn sci(x: f64) -> String {
    format!("{x:.4e}")
}

fn evidence(e: &Evidence) -> String {
    let value = match e.value {
        Some(v) if v.is_finite() => s4(v),
        _ => "none".into(),
    };
    if e.unit.is_empty() {
        format!("{}: {value}", e.label)
    } else {
        format!("{}: {value} {}", e.label, e.unit)
    }
}

/// Text for a table cell: a `|` would end the cell.
fn cell(s: &str) -> String {
    s.replace('|', "\\|")
}

fn verdict_cell(v: Verdict) -> String {
    match v {
        Verdict::Reproduced => "**reproduced**".into(),
        Verdict::Partly => "**partly reproduced**".into(),
        Verdict::NotReproduced => "**not reproduced**".into(),
    }
}

/// `C = 4.9e6` or `C = 4.9e6 + 9.8e5 sin(2 pi 20 t)`.
pub fn load_text(f: &FigureRecord) -> String {
    if f.load_amplitude > 0.0 {
        format!(
            "C = {} + {} sin(2 pi {} t)",
            s4(f.load_coefficient),
            s4(f.load_amplitude),
            s4(f.load_frequency_hz)
        )
    } else {
        format!("C = {}", s4(f.load_coefficient))
    }
}

fn metrics_cells(m: &MetricsRecord) -> String {
    format!(
        "{} | {} | {} | {} | {} | {} | {} | {}",
        fixed(m.final_velocity_m_per_s, 7),
        opt(m.ss_error_pct, |x| fixed(x, 4)),
        opt(m.rise_time_ms, |x| fixed(x, 2)),
        opt(m.overshoot_pct, |x| fixed(x, 4)),
        sci(m.ise),
        opt(m.ise_model, sci),
        opt(m.saturated_fraction, |x| fixed(x, 5)),
        opt(m.ripple_pct, |x| fixed(x, 4)),
    )
}

/// The header of [`metrics_cells`], for runs of `duration_s`.
fn metrics_header(duration_s: f64) -> String {
    format!(
        "v({}) m/s | ss err % | rise ms | OS % | ISE(r-v) | ISE(vm-v) | sat | ripple %",
        s4(duration_s)
    )
}

/// The duration of the paper's runs (s).
fn duration(r: &Reproduction) -> f64 {
    r.figures.first().map_or(f64::NAN, |f| f.duration_s)
}

/// The paper's step, in us.
fn dt_us(r: &Reproduction) -> String {
    s4(r.figures.first().map_or(f64::NAN, |f| f.dt_s) * 1e6)
}

/// The report.
pub fn markdown(r: &Reproduction, inputs: &ReportInputs) -> String {
    let mut md = String::new();
    header(&mut md, r, inputs);
    claims(&mut md, r);
    metrics(&mut md, r);
    figures(&mut md, r, inputs);
    design(&mut md, r, inputs);
    printed_p(&mut md, r);
    theta(&mut md, r);
    tuning(&mut md, r);
    accuracy(&mut md, r);
    choices(&mut md, r);
    files(&mut md, inputs);
    md
}

fn header(md: &mut String, r: &Reproduction, inputs: &ReportInputs) {
    let n = &r.summary;
    let scenarios: Vec<String> = inputs
        .scenario_files
        .iter()
        .map(|s| format!("`{s}`"))
        .collect();
    writeln!(
        md,
        "# Reproduction of Yun & Cho (1988): adaptive model-following control of an electrohydraulic velocity servo\n\n\
         Generated by `amfc reproduce`; do not edit by hand (`tests/test_reproduction.py` regenerates it and fails when \
         it is stale). Every number below is computed by that command from the paper's scenarios ({}), whose \
         parameters are reconstructed in `RECONSTRUCTION.md`; `numbers.json` holds all of them, machine-readable, \
         under the same names.\n\n\
         Of the paper's {} claims checked, {} are reproduced, {} partly and {} not.\n",
        scenarios.join(", "),
        n.claims,
        n.reproduced,
        n.partly,
        n.not_reproduced,
    )
    .ok();
}

fn claims(md: &mut String, r: &Reproduction) {
    md.push_str("## 1. The paper's claims\n\n");
    md.push_str(
        "Each claim as the paper makes it (paraphrased), the measured numbers that decide it, and a verdict \
         computed from those numbers by `amfc_paper::claims`.\n\n",
    );
    md.push_str(
        "| id | source | the paper says | measured | verdict | why |\n|---|---|---|---|---|---|\n",
    );
    for c in &r.claims {
        let measured: Vec<String> = c.evidence.iter().map(|e| cell(&evidence(e))).collect();
        writeln!(
            md,
            "| `{}` | {} | {} | {} | {} | {} |",
            c.id,
            cell(&c.source),
            cell(&c.paper),
            measured.join("<br>"),
            verdict_cell(c.verdict),
            cell(&c.reason)
        )
        .ok();
    }
    md.push('\n');
}

fn metrics(md: &mut String, r: &Reproduction) {
    md.push_str("## 2. Metrics of the four scenarios (as RECONSTRUCTION §6)\n\n");
    writeln!(
        md,
        "Metrics as defined in RECONSTRUCTION §9: the steady-state error over the last 20 ms, the 10-90 % rise, \
         the ISE as a rectangle sum over every {} us sample, the saturated fraction of samples and the ripple \
         (peak to peak) over the last 50 ms, all of y = v / r.\n",
        dt_us(r)
    )
    .ok();
    writeln!(
        md,
        "| fig | load | controller | {} |",
        metrics_header(duration(r))
    )
    .ok();
    md.push_str("|---|---|---|---|---|---|---|---|---|---|---|\n");
    for (i, f) in r.figures.iter().enumerate() {
        for run in [&f.model, &f.amfc, &f.pid] {
            if i > 0 && run.controller == "model" {
                continue;
            }
            let (fig, load) = if run.controller == "model" {
                ("-".to_string(), "-".to_string())
            } else {
                (f.fig.name().to_string(), load_text(f))
            };
            writeln!(
                md,
                "| {fig} | {load} | {} | {} |",
                run.controller,
                metrics_cells(&run.metrics)
            )
            .ok();
        }
    }
    md.push_str("\nFurther numbers of each run:\n\n");
    md.push_str(
        "| fig | controller | z_p at v* = r | predicted ss err % (§4.1) | max abs(v_m - v) m/s | peak abs(i) mA | at 15 mA from ms | to ms | v range, last 50 ms (m/s) | oscillation Hz |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    for f in &r.figures {
        for run in [&f.amfc, &f.pid] {
            let e = &run.extras;
            writeln!(
                md,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} to {} | {} |",
                f.fig,
                run.controller,
                s4(f.z_p),
                if run.controller == "amfc" {
                    s4(f.predicted_ss_error_pct)
                } else {
                    "-".into()
                },
                s4(e.max_model_error_m_per_s),
                opt(e.peak_current_ma, s4),
                opt(e.saturation_first_ms, s4),
                opt(e.saturation_last_ms, s4),
                s4(e.v_min_last_50ms_m_per_s),
                s4(e.v_max_last_50ms_m_per_s),
                opt(e.oscillation_hz, s4),
            )
            .ok();
        }
    }
    md.push('\n');
}

fn figures(md: &mut String, r: &Reproduction, inputs: &ReportInputs) {
    md.push_str("## 3. Figures\n\n");
    writeln!(
        md,
        "Each plot shows, per bucket of consecutive samples, the minimum and the maximum of each signal, so a \
         current that chatters from one {} us step to the next shows as a band.\n",
        dt_us(r)
    )
    .ok();
    for (file, caption) in &inputs.figures {
        writeln!(
            md,
            "**{caption}** ([{file}]({file}))\n\n![{caption}]({file})\n"
        )
        .ok();
    }
}

fn p_cell(p: &[[f64; 2]; 2]) -> String {
    format!(
        "[[{}, {}], [{}, {}]]",
        s4(p[0][0]),
        s4(p[0][1]),
        s4(p[1][0]),
        s4(p[1][1])
    )
}

fn design(md: &mut String, r: &Reproduction, inputs: &ReportInputs) {
    let d = &r.design;
    md.push_str("## 4. The AMFC design (eqns 26-43)\n\n");
    md.push_str(
        "The design report of `amfc design`, computed from the parameters (RECONSTRUCTION §3). The design does \
         not see the load, so it is the same for the four scenarios.\n\n",
    );
    for (title, text) in &inputs.design_reports {
        writeln!(md, "{title}:\n\n```text\n{}```\n", text).ok();
    }
    md.push_str("The three P matrices side by side:\n\n");
    md.push_str("| | P in use | printed P (Table 2) | P of eqn 41 (q22 at its bound) |\n|---|---|---|---|\n");
    let row = |md: &mut String, label: &str, f: &dyn Fn(&DesignRecord) -> String| {
        writeln!(
            md,
            "| {label} | {} | {} | {} |",
            f(&d.paper),
            f(&d.printed_p),
            f(&d.eqn41)
        )
        .ok();
    };
    writeln!(
        md,
        "| how | the scenarios | {} | {} |",
        d.printed_p_variant, d.eqn41_variant
    )
    .ok();
    row(md, "Q", &|x| p_cell(&matrix_rows(&x.design.q)));
    row(md, "P", &|x| p_cell(&matrix_rows(&x.design.p)));
    row(md, "p11 that q12 = 0 forces", &|x| s4(x.p11_for_q12_zero));
    for (i, at) in ["Z2min", "Z2 = 1", "Z2max"].iter().enumerate() {
        row(md, &format!("Qtilde eigenvalues at {at}"), &|x| {
            let q = &x.design.qtilde[i];
            format!(
                "{}, {} ({})",
                s4(q.eigenvalues[0]),
                s4(q.eigenvalues[1]),
                if q.is_positive_definite() {
                    "positive definite"
                } else {
                    "not positive definite"
                }
            )
        });
    }
    row(md, "fast-loop gain G = b k p22 dt", &|x| {
        opt(x.fast_loop_gain(), s4)
    });
    row(md, "invariant G (e1/v) = w_p^2 dt p22/p12", &|x| {
        s4(x.invariant_g_times_error)
    });
    let s = &d.q22_scan;
    writeln!(
        md,
        "\nEqn 41 drops the Qtilde12 term. Scanning q22 over {} log-spaced values from {} to {} (q11 as in use), \
         the largest smallest eigenvalue of Qtilde at Z2min is {} (at q22 = {}); {} of the values make Qtilde \
         positive definite there. xi_b from eqn 26 is {}, and no flow gain or unit of u can bring it below {}; \
         the printed {} is used as a design parameter.\n",
        s.points,
        s4(s.q22_min),
        s4(s.q22_max),
        s4(s.best_min_eigenvalue),
        s4(s.best_q22),
        s.positive_definite_count,
        s4(d.paper.design.xi_b_eqn26),
        s4(d.paper.xi_b_floor),
        s4(d.paper.design.xi_b),
    )
    .ok();
}

fn printed_p(md: &mut String, r: &Reproduction) {
    let p = &r.printed_p;
    let d = &r.design;
    writeln!(md, "## 5. Why the printed P chatters at {} us\n", dt_us(r)).ok();
    writeln!(
        md,
        "Through e2 = a_m - a the law closes a fast loop on the plant's acceleration; sampled every {} us its \
         gain is G = b k p22 dt, stable (held) for G < 2. G times the steady-state error e1/v is fixed by \
         w_p^2 dt p22/p12 (RECONSTRUCTION §4.3), whatever K_i, theta or xi_b. With the printed P, G = {} and \
         a smooth loop would need an error above {} %; with the P in use, G = {} and the bound is {} %. \
         Variant: {}.\n",
        dt_us(r),
        opt(d.printed_p.fast_loop_gain(), s4),
        s4(p.smooth_loop_error_needed_pct),
        opt(d.paper.fast_loop_gain(), s4),
        s4(p.smooth_loop_error_needed_used_pct),
        p.variant,
    )
    .ok();
    writeln!(
        md,
        "| fig | P | v({}) m/s | ss err % | ripple % | sat | current sign changes, last 50 ms | chatter period (samples) | peak abs(i) mA |\n\
         |---|---|---|---|---|---|---|---|---|",
        s4(duration(r))
    )
    .ok();
    for row in &p.rows {
        for (label, run) in [
            ("in use", &row.used),
            ("printed", &row.printed),
            ("eqn 41", &row.eqn41),
        ] {
            let m = &run.metrics;
            let e = &run.extras;
            writeln!(
                md,
                "| {} | {label} | {} | {} | {} | {} | {} | {} | {} |",
                row.fig,
                fixed(m.final_velocity_m_per_s, 7),
                opt(m.ss_error_pct, |x| fixed(x, 4)),
                opt(m.ripple_pct, |x| fixed(x, 4)),
                opt(m.saturated_fraction, |x| fixed(x, 5)),
                opt(e.current_sign_change_fraction_last_50ms, |x| fixed(x, 4)),
                e.chatter_period_samples
                    .map_or_else(|| "-".to_string(), |n| n.to_string()),
                opt(e.peak_current_ma, s4),
            )
            .ok();
        }
    }
    md.push('\n');
}

fn theta(md: &mut String, r: &Reproduction) {
    md.push_str("## 6. The theta study\n\n");
    md.push_str(
        "The paper varied theta \"from 100 to infinity\" and kept 100. Here the AMFC runs with each theta (inf is \
         the relay); k = theta (w_m^2 - xi_b) is the law's gain and G the sampled fast-loop gain.\n\n",
    );
    md.push_str(
        "| fig | theta | k (mA) | G | ss err % | rise ms | ripple % | sat | current sign changes, last 50 ms | chatter period (samples) |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    for t in &r.theta {
        let m = &t.amfc.metrics;
        let e = &t.amfc.extras;
        writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            t.fig,
            t.theta_label,
            opt(t.effective_gain, s4),
            opt(t.fast_loop_gain, s4),
            opt(m.ss_error_pct, |x| fixed(x, 4)),
            opt(m.rise_time_ms, |x| fixed(x, 2)),
            opt(m.ripple_pct, |x| fixed(x, 4)),
            opt(m.saturated_fraction, |x| fixed(x, 5)),
            opt(e.current_sign_change_fraction_last_50ms, |x| fixed(x, 4)),
            e.chatter_period_samples
                .map_or_else(|| "-".to_string(), |n| n.to_string()),
        )
        .ok();
    }
    md.push('\n');
}

fn tune_row(md: &mut String, t: &TuneRecord) {
    writeln!(
        md,
        "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
        t.label,
        s4(t.kp),
        s4(t.ki),
        s4(t.kd),
        sci(t.ise),
        t.evaluations,
        t.stages,
        t.stop,
        opt(t.fig4b_ripple_pct, |x| fixed(x, 4)),
        opt(t.fig4c_ss_error_pct, |x| fixed(x, 4)),
        opt(t.fig5_ripple_pct, |x| fixed(x, 4)),
    )
    .ok();
}

fn tuning(md: &mut String, r: &Reproduction) {
    let t = &r.tuning;
    let f = &r.pid_family;
    md.push_str("## 7. The PID: ISE tuning and how flat the ISE is\n\n");
    writeln!(
        md,
        "The PID is tuned at Fig. 4(a) for least ISE with the input saturated, on log10 gains (RECONSTRUCTION §5; \
         `amfc tune scenarios/fig4a.toml`). The scenarios use the Rosenbrock gains to 5 digits: Kp = {}, KI = {}, \
         Kd = {}. Each result is also run at C = 0, at Fig. 4(c) and at Fig. 5.\n",
        s4(t.scenario_kp),
        s4(t.scenario_ki),
        s4(t.scenario_kd)
    )
    .ok();
    md.push_str(
        "| search | Kp mA/(m/s) | KI mA/m | Kd mA s^2/m | ISE (m/s)^2 s | evaluations | stages | stop | fig4b ripple % | fig4c ss err % | fig5 ripple % |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for tr in [&t.rosenbrock, &t.nelder_mead, &t.rosenbrock_alternative] {
        tune_row(md, tr);
    }
    writeln!(
        md,
        "\nOn a grid of {} gain sets ({} failed at Fig. 4(a)), the best ISE is {} (Kp = {}, KI = {}, Kd = {}). \
         {} gain sets reach an ISE within {} % of it, and {} of those oscillate at C = 0 (ripple above {} %). \
         Within {} %: {} sets, {} of them oscillating at C = 0; {} have a larger Fig. 5 ripple than the AMFC's \
         {} %, {} a larger steady-state error at Fig. 4(c) than the AMFC's {} %, and {} both. The ISE does not \
         select one PID, so the paper's PID claims depend on which of these it was.\n",
        f.sets,
        f.failed,
        sci(f.best_ise),
        s4(f.best_kp),
        s4(f.best_ki),
        s4(f.best_kd),
        f.within_wide,
        s4(f.wide_tolerance * 100.0),
        f.within_wide_oscillating,
        s4(f.oscillation_ripple_pct),
        s4(f.narrow_tolerance * 100.0),
        f.within_narrow,
        f.within_narrow_oscillating,
        f.fig5_ripple_above_amfc,
        opt(f.amfc_fig5_ripple_pct, s4),
        f.fig4c_error_above_amfc,
        opt(f.amfc_fig4c_ss_error_pct, s4),
        f.both_claims,
    )
    .ok();
    let header = "| Kp | KI | Kd | ISE | ISE / best | fig4a ss err % | fig4b ripple % | fig4c ss err % | fig5 ripple % |\n\
                  |---|---|---|---|---|---|---|---|---|\n";
    let member_row = |md: &mut String, m: &amfc_paper::FamilyMember| {
        writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            s4(m.kp),
            s4(m.ki),
            s4(m.kd),
            sci(m.ise),
            fixed(m.ise_ratio, 4),
            opt(m.fig4a_ss_error_pct, |x| fixed(x, 4)),
            opt(m.fig4b_ripple_pct, |x| fixed(x, 4)),
            opt(m.fig4c_ss_error_pct, |x| fixed(x, 4)),
            opt(m.fig5_ripple_pct, |x| fixed(x, 4)),
        )
        .ok();
    };
    let shown = f.members.len().min(10);
    writeln!(
        md,
        "The {shown} members with the lowest ISE (`numbers.json` lists all {}):\n",
        f.members.len()
    )
    .ok();
    md.push_str(header);
    for m in f.members.iter().take(shown) {
        member_row(md, m);
    }
    let above = |m: &&amfc_paper::FamilyMember| {
        let ripple =
            matches!((m.fig5_ripple_pct, f.amfc_fig5_ripple_pct), (Some(a), Some(b)) if a > b);
        let error = matches!((m.fig4c_ss_error_pct, f.amfc_fig4c_ss_error_pct), (Some(a), Some(b)) if a.abs() > b.abs());
        ripple || error
    };
    let claimants: Vec<_> = f.members.iter().filter(above).collect();
    if !claimants.is_empty() {
        writeln!(
            md,
            "\nThe {} members that show one of the paper's PID claims (a larger Fig. 5 ripple or a larger Fig. 4(c) \
             steady-state error than the AMFC):\n",
            claimants.len()
        )
        .ok();
        md.push_str(header);
        for m in claimants {
            member_row(md, m);
        }
    }
    md.push('\n');
}

fn accuracy(md: &mut String, r: &Reproduction) {
    md.push_str("## 8. RK4 accuracy\n\n");
    let (fine, period) = r.accuracy.first().map_or((f64::NAN, f64::NAN), |a| {
        (a.fine_dt_s, a.controller_period_s)
    });
    writeln!(
        md,
        "Each run at its {} us step against the same run with {} RK4 substeps of {} s under the same {} s \
         controller period (the integration error), and against a held-sampling run at {} s, where the \
         controller's period shrinks with the step (a different closed loop: large for the PID's limit cycle \
         at C = 0). Largest abs(v) difference at the common times:\n",
        dt_us(r),
        r.settings.fine_substeps,
        s4(fine),
        s4(period),
        s4(fine)
    )
    .ok();
    md.push_str(
        "| fig | controller | substeps, same controller period (m/s) | held at the fine step (m/s) |\n|---|---|---|---|\n",
    );
    for a in &r.accuracy {
        writeln!(
            md,
            "| {} | {} | {} | {} |",
            a.fig,
            a.controller,
            s4(a.substeps_max_dv_m_per_s),
            s4(a.held_max_dv_m_per_s)
        )
        .ok();
    }
    md.push('\n');
}

fn run_cells(run: &RunRecord) -> String {
    let m = &run.metrics;
    format!(
        "{} | {} | {} | {} | {} | {} | {}",
        fixed(m.final_velocity_m_per_s, 7),
        opt(m.ss_error_pct, |x| fixed(x, 4)),
        opt(m.rise_time_ms, |x| fixed(x, 2)),
        opt(m.ripple_pct, |x| fixed(x, 4)),
        opt(m.saturated_fraction, |x| fixed(x, 5)),
        opt(m.ise_model, sci),
        opt(run.extras.peak_current_ma, s4),
    )
}

fn choice(md: &mut String, n: usize, c: &Choice, duration_s: f64) {
    writeln!(md, "### 9.{n}. {}\n", c.setting).ok();
    writeln!(md, "- default (the paper's scenarios): {}", c.default).ok();
    if c.variant.is_empty() {
        writeln!(md, "- alternative: {}", c.alternative).ok();
    } else {
        writeln!(md, "- alternative: {} ({})", c.alternative, c.variant).ok();
    }
    if !c.evidence.is_empty() {
        let items: Vec<String> = c.evidence.iter().map(evidence).collect();
        writeln!(md, "- {}", items.join("; ")).ok();
    }
    writeln!(
        md,
        "\n| fig | run | controller | v({}) m/s | ss err % | rise ms | ripple % | sat | ISE(vm-v) | peak abs(i) mA | max abs(dv) m/s |\n\
         |---|---|---|---|---|---|---|---|---|---|---|",
        s4(duration_s)
    )
    .ok();
    for row in &c.rows {
        writeln!(
            md,
            "| {} | default | {} | {} | |",
            row.fig,
            row.default.controller,
            run_cells(&row.default)
        )
        .ok();
        writeln!(
            md,
            "| {} | alternative | {} | {} | {} |",
            row.fig,
            row.alternative.controller,
            run_cells(&row.alternative),
            opt(row.max_velocity_difference_m_per_s, s4)
        )
        .ok();
    }
    md.push('\n');
}

fn choices(md: &mut String, r: &Reproduction) {
    md.push_str("## 9. Reconstruction choices and their alternatives (RECONSTRUCTION §8)\n\n");
    md.push_str(
        "Each choice the reconstruction had to make, with the default of the paper's scenarios against its \
         alternative, at every figure. \"max abs(dv)\" is the largest velocity difference between the two runs at \
         the same samples. The theta study (section 6) and the controller period (section 8) are the other \
         two choices.\n\n",
    );
    for (i, c) in r.choices.iter().enumerate() {
        choice(md, i + 1, c, duration(r));
    }
}

fn files(md: &mut String, inputs: &ReportInputs) {
    md.push_str("## 10. Files\n\n");
    md.push_str("- `REPRODUCTION.md`: this report\n- `numbers.json`: every number of it\n");
    for (file, caption) in &inputs.figures {
        writeln!(md, "- [`{file}`]({file}): {caption}").ok();
    }
    md.push('\n');
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sig_gives_significant_digits() {
        assert_eq!(sig(1946.1, 4), "1946");
        assert_eq!(sig(27317.2, 4), "2.732e4");
        assert_eq!(sig(10454.4, 4), "1.045e4");
        assert_eq!(sig(54550.1, 6), "54550.1");
        assert_eq!(sig(2.4e-5, 4), "2.4e-5");
        assert_eq!(sig(0.005005, 4), "0.005005");
        assert_eq!(sig(4.9e6, 4), "4.9e6");
        assert_eq!(sig(99999.7, 4), "1e5");
        assert_eq!(sig(-0.0132, 4), "-0.0132");
        assert_eq!(sig(0.0, 4), "0");
        assert_eq!(sig(100.0, 4), "100");
        assert_eq!(sig(f64::INFINITY, 4), "inf");
    }

    #[test]
    fn fixed_has_no_negative_zero() {
        assert_eq!(fixed(-1e-9, 4), "0.0000");
        assert_eq!(fixed(-0.05, 4), "-0.0500");
    }
}
