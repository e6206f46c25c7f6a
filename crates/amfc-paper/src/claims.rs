//! The paper's claims (docs/model.md §7 and the paper's §4.2, Table 2 and conclusions), each
//! with the measured numbers that decide it and a verdict computed from them.

use super::{ChoiceKey, Claim, ClaimId, Evidence, EvidenceKey, Fig, Reproduction, Verdict};

fn verdict(ok: bool) -> Verdict {
    if ok {
        Verdict::Reproduced
    } else {
        Verdict::NotReproduced
    }
}

fn ev(key: EvidenceKey, label: &str, value: Option<f64>, unit: &str) -> Evidence {
    Evidence::new(key, label, value, unit)
}

/// A claim whose verdict is `ok`; the reason is `yes` when it holds and `no` when it does not,
/// so the prose always matches the numbers.
fn claim(
    id: ClaimId,
    source: &str,
    paper: &str,
    evidence: Vec<Evidence>,
    ok: bool,
    yes: &str,
    no: &str,
) -> Claim {
    Claim {
        id,
        source: source.into(),
        paper: paper.into(),
        evidence,
        verdict: verdict(ok),
        reason: if ok { yes } else { no }.into(),
    }
}

/// A claim with a verdict and reason of its own (a partly reproduced one).
fn claim_with(
    id: ClaimId,
    source: &str,
    paper: &str,
    evidence: Vec<Evidence>,
    verdict: Verdict,
    reason: &str,
) -> Claim {
    Claim {
        id,
        source: source.into(),
        paper: paper.into(),
        evidence,
        verdict,
        reason: reason.into(),
    }
}

/// `a < b` when both exist.
fn lt(a: Option<f64>, b: Option<f64>) -> bool {
    matches!((a, b), (Some(a), Some(b)) if a < b)
}

/// The claims of the paper, decided by the numbers of `r` (every other field of it must be
/// computed; [`super::reproduce`] calls this last).
pub fn claims(r: &Reproduction) -> Vec<Claim> {
    let a = r.figure(Fig::Fig4a);
    let b = r.figure(Fig::Fig4b);
    let c = r.figure(Fig::Fig4c);
    let f5 = r.figure(Fig::Fig5);
    let m = |run: &super::RunRecord| run.metrics;
    let mut out = Vec::new();

    // Fig. 4(a).
    let lag_ratio = m(&a.amfc).ise_model.map(|x| x / m(&a.model).ise);
    out.push(claim(ClaimId::Fig4aLag, "Fig. 4(a)",
        "At C = 4.9e6 the AMFC's velocity lags slightly behind the model's.",
        vec![
            ev(EvidenceKey::AmfcRiseMs, "AMFC rise time", m(&a.amfc).rise_time_ms, "ms"),
            ev(EvidenceKey::ModelRiseMs, "model rise time", m(&a.model).rise_time_ms, "ms"),
            ev(EvidenceKey::AmfcIseModel, "AMFC ISE(v_m - v)", m(&a.amfc).ise_model, "(m/s)^2 s"),
            ev(EvidenceKey::IseModelOverModelIse, "AMFC ISE(v_m - v) / model ISE(r - v_m)",
                lag_ratio,
                "",
            ),
            ev(EvidenceKey::AmfcMaxModelError, "AMFC max abs(v_m - v)",
                Some(a.amfc.extras.max_model_error_m_per_s),
                "m/s",
            ),
        ],
        lt(m(&a.model).rise_time_ms, m(&a.amfc).rise_time_ms) && lt(lag_ratio, Some(0.1)),
        "The AMFC rises more slowly than the model, and its squared error against the model is a small fraction of the model's own squared error against the step.",
        "The AMFC does not lag the model as described: see its rise time and its error against the model.",
    ));

    let measured = m(&a.amfc).ss_error_pct;
    let paper_ss = r.settings.paper_ss_error_pct;
    let ratio = measured.map(|x| x / paper_ss);
    let k_i = r.choices.iter().find(|ch| ch.key == ChoiceKey::FlowGain);
    let ki_used = k_i
        .and_then(|ch| ch.evidence.iter().find(|e| e.key == EvidenceKey::KIUsed))
        .and_then(|e| e.value);
    let ki_row = |fig: Fig| k_i.and_then(|ch| ch.rows.iter().find(|row| row.fig == fig));
    let ki_evidence = |key: EvidenceKey| {
        k_i.and_then(|ch| ch.evidence.iter().find(|e| e.key == key))
            .and_then(|e| e.value)
    };
    let g_alt = ki_evidence(EvidenceKey::GAlt);
    let ss_no = format!(
        "An error persists, but {} the stated one (the ratio above). It is set by K_i, theta, xi_b \
         and q11, as the prediction of §4.1, which agrees with the simulation, shows: the stated \
         value needs a K_i whose mantissa is not the reconstructed one. The alternative (larger) K_i \
         would give a smaller error by §4.1, {}",
        if ratio.is_some_and(|q| q > 1.0) { "larger than" } else { "smaller than" },
        if g_alt.is_some_and(|g| g >= 2.0) {
            "but with the same P it raises the fast-loop gain G to 2 or more (G times the error is \
             fixed, docs/model.md §4.3), so at 50 us the current chatters and the simulated error is \
             not the predicted one."
        } else {
            "and keeps the sampled loop stable; it does not saturate as claim fig4c_saturation needs \
             (see the choice of K_i below)."
        }
    );
    out.push(claim(
        ClaimId::Fig4aSsError,
        "Fig. 4(a)",
        "A small steady-state error, about 0.8 % of the desired value, persists.",
        vec![
            ev(
                EvidenceKey::PaperPct,
                "the paper's value",
                Some(paper_ss),
                "%",
            ),
            ev(
                EvidenceKey::MeasuredPct,
                "AMFC steady-state error",
                measured,
                "%",
            ),
            ev(
                EvidenceKey::PredictedPct,
                "predicted by docs/model.md §4.1 (u_ss = k p12 e1)",
                Some(a.predicted_ss_error_pct),
                "%",
            ),
            ev(EvidenceKey::Ratio, "measured / paper", ratio, ""),
            ev(
                EvidenceKey::KIForPaperValue,
                "K_i that would give the paper's value (the error goes as 1/K_i)",
                match (ki_used, ratio) {
                    (Some(k), Some(q)) => Some(k * q),
                    _ => None,
                },
                "m^4/(s mA sqrt(N))",
            ),
            ev(
                EvidenceKey::AltKIPredictedPct,
                "predicted by §4.1 with the alternative K_i",
                ki_evidence(EvidenceKey::PredictedSsErrorAltPct),
                "%",
            ),
            ev(
                EvidenceKey::AltKIG,
                "fast-loop gain G with the alternative K_i",
                g_alt,
                "",
            ),
            ev(
                EvidenceKey::AltKIErrorPct,
                "simulated AMFC steady-state error with the alternative K_i",
                ki_row(Fig::Fig4a).and_then(|row| row.alternative.metrics.ss_error_pct),
                "%",
            ),
            ev(
                EvidenceKey::AltKISignChange,
                "its current's sign-change fraction, last 50 ms",
                ki_row(Fig::Fig4a).and_then(|row| {
                    row.alternative
                        .extras
                        .current_sign_change_fraction_last_50ms
                }),
                "",
            ),
        ],
        ratio.is_some_and(|q| (0.75..=1.0 / 0.75).contains(&q)),
        "The steady-state error is about the stated one.",
        &ss_no,
    ));

    out.push(claim(ClaimId::Fig4aPid, "Fig. 4(a)",
        "The PID is slightly faster than the AMFC, shows no steady-state error, and performs better at the disturbance it was tuned for.",
        vec![
            ev(EvidenceKey::PidRiseMs, "PID rise time", m(&a.pid).rise_time_ms, "ms"),
            ev(EvidenceKey::AmfcRiseMs, "AMFC rise time", m(&a.amfc).rise_time_ms, "ms"),
            ev(EvidenceKey::PidSsErrorPct, "PID steady-state error", m(&a.pid).ss_error_pct, "%"),
            ev(EvidenceKey::PidIse, "PID ISE(r - v)", Some(m(&a.pid).ise), "(m/s)^2 s"),
            ev(EvidenceKey::AmfcIse, "AMFC ISE(r - v)", Some(m(&a.amfc).ise), "(m/s)^2 s"),
        ],
        lt(m(&a.pid).rise_time_ms, m(&a.amfc).rise_time_ms)
                && m(&a.pid).ss_error_pct.is_some_and(|e| e.abs() < 0.1)
                && m(&a.pid).ise < m(&a.amfc).ise,
        "The ISE-tuned PID rises faster, has no steady-state error (its integral gain is high) and a lower ISE.",
        "The ISE-tuned PID is not faster, not free of steady-state error or not better in ISE here: see the numbers.",
    ));

    // Fig. 4(b).
    let b_ratio = m(&b.amfc).ise_model.map(|x| x / m(&b.model).ise);
    out.push(claim(ClaimId::Fig4bAmfc, "Fig. 4(b)",
        "At C = 0 the AMFC's velocity is almost identical to the model's, apart from a small steady-state error.",
        vec![
            ev(EvidenceKey::AmfcIseModel, "AMFC ISE(v_m - v)", m(&b.amfc).ise_model, "(m/s)^2 s"),
            ev(EvidenceKey::IseModelOverModelIse, "AMFC ISE(v_m - v) / model ISE(r - v_m)",
                b_ratio,
                "",
            ),
            ev(EvidenceKey::AmfcSsErrorPct, "AMFC steady-state error", m(&b.amfc).ss_error_pct, "%"),
            ev(EvidenceKey::AmfcRiseMs, "AMFC rise time", m(&b.amfc).rise_time_ms, "ms"),
            ev(EvidenceKey::ModelRiseMs, "model rise time", m(&b.model).rise_time_ms, "ms"),
        ],
        lt(b_ratio, Some(0.05)) && lt(m(&b.amfc).ss_error_pct, Some(5.0)),
        "The AMFC follows the model closely (its squared error against the model is a few percent of the model's own against the step); the steady-state error of §4.1 remains.",
        "The AMFC departs from the model at C = 0 more than \"almost identical\": see the numbers.",
    ));

    out.push(claim(ClaimId::Fig4bPid, "Fig. 4(b)",
        "The PID tuned at C = 4.9e6 oscillates strongly at C = 0.",
        vec![
            ev(EvidenceKey::PidRipplePct, "PID ripple, last 50 ms", m(&b.pid).ripple_pct, "%"),
            ev(EvidenceKey::PidSaturatedFraction, "PID saturated fraction",
                m(&b.pid).saturated_fraction,
                "",
            ),
            ev(EvidenceKey::PidVMin, "PID min v, last 50 ms",
                Some(b.pid.extras.v_min_last_50ms_m_per_s),
                "m/s",
            ),
            ev(EvidenceKey::PidVMax, "PID max v, last 50 ms",
                Some(b.pid.extras.v_max_last_50ms_m_per_s),
                "m/s",
            ),
            ev(EvidenceKey::PidOscillationHz, "PID oscillation frequency",
                b.pid.extras.oscillation_hz,
                "Hz",
            ),
        ],
        m(&b.pid).ripple_pct.is_some_and(|x| x > r.settings.oscillation_ripple_pct),
        "A limit cycle: the velocity swings over the whole range and the current sits at its limits almost all the time.",
        "The PID does not oscillate at C = 0 here.",
    ));

    out.push(claim(ClaimId::Fig4bCause, "Fig. 4(b)",
        "The oscillation is caused by the small damping ratio z_p of the hydraulic system.",
        vec![
            ev(EvidenceKey::ZPC0, "z_p at C = 0 (v* = r)", Some(b.z_p), ""),
            ev(EvidenceKey::ZPFig4a, "z_p at C = 4.9e6 (v* = r)", Some(a.z_p), ""),
            ev(EvidenceKey::FamilyWithinWide, "PID gain sets within the wide ISE tolerance",
                Some(r.pid_family.within_wide as f64),
                "",
            ),
            ev(EvidenceKey::FamilyWithinWideOscillating, "of them, oscillating at C = 0",
                Some(r.pid_family.within_wide_oscillating as f64),
                "",
            ),
        ],
        b.z_p < 0.05,
        "Without the load's damping D = 2 C v the plant is lightly damped, and the PID tuned with the load's heavy damping oscillates. Gain sets of nearly the same ISE that do not oscillate exist (the family counts), so the tuning decides it as much as the plant.",
        "The plant is not lightly damped at C = 0 here.",
    ));

    // Fig. 4(c), 4(d).
    let sat_c = m(&c.amfc).saturated_fraction;
    let sat_a = m(&a.amfc).saturated_fraction;
    let sat_last = c.amfc.extras.saturation_last_ms;
    out.push(claim(ClaimId::Fig4cSaturation, "Fig. 4(c), 4(d)",
        "At C = 9.8e6 the AMFC lags further behind the model in the transient, because the control input saturates.",
        vec![
            ev(EvidenceKey::AmfcRiseMs, "AMFC rise time at C = 9.8e6", m(&c.amfc).rise_time_ms, "ms"),
            ev(EvidenceKey::AmfcRiseFig4aMs, "AMFC rise time at C = 4.9e6", m(&a.amfc).rise_time_ms, "ms"),
            ev(EvidenceKey::AmfcIseModel, "AMFC ISE(v_m - v) at C = 9.8e6", m(&c.amfc).ise_model, "(m/s)^2 s"),
            ev(EvidenceKey::AmfcIseModelFig4a, "AMFC ISE(v_m - v) at C = 4.9e6", m(&a.amfc).ise_model, "(m/s)^2 s"),
            ev(EvidenceKey::SaturationFirstMs, "first sample at 15 mA", c.amfc.extras.saturation_first_ms, "ms"),
            ev(EvidenceKey::SaturationLastMs, "last sample at 15 mA", sat_last, "ms"),
            ev(EvidenceKey::SaturatedFraction, "saturated fraction at C = 9.8e6", sat_c, ""),
            ev(EvidenceKey::SaturatedFractionFig4a, "saturated fraction at C = 4.9e6", sat_a, ""),
        ],
        lt(m(&a.amfc).rise_time_ms, m(&c.amfc).rise_time_ms)
                && lt(sat_a, sat_c)
                && lt(sat_last, Some(100.0)),
        "The current is at its limit through the early transient and not after it; the rise is slower and the error against the model larger than at C = 4.9e6.",
        "The current does not saturate in the transient only, or the lag does not grow: see the numbers.",
    ));

    let f = &r.pid_family;
    let pid_err_no = if f.fig4c_error_above_amfc == 0 {
        "The ISE-optimal PID has a high integral gain, so no steady-state error at any constant load. \
         The PID is ill-determined (docs/model.md §5), but no gain set within the narrow ISE tolerance \
         shows the larger error either."
    } else {
        "The ISE-optimal PID has a high integral gain, so no steady-state error at any constant load. \
         The PID is ill-determined (docs/model.md §5): some gain sets within the narrow ISE tolerance \
         do show the larger error (the count above)."
    };
    let fig5_no = if f.fig5_ripple_above_amfc > 0 {
        "The ISE-optimal PID has less ripple than the AMFC. Some PIDs with nearly the same ISE do \
         oscillate more than the AMFC at Fig. 5 (the count above), at the price of a steady-state error \
         at C = 4.9e6: the ISE criterion with saturation does not select one."
    } else {
        "The ISE-optimal PID has less ripple than the AMFC, and so does every PID with nearly the same ISE."
    };
    out.push(claim(
        ClaimId::Fig4cPidError,
        "Fig. 4(c)",
        "Compared with the AMFC, the PID shows a larger steady-state error at C = 9.8e6.",
        vec![
            ev(
                EvidenceKey::PidSsErrorPct,
                "PID steady-state error",
                m(&c.pid).ss_error_pct,
                "%",
            ),
            ev(
                EvidenceKey::AmfcSsErrorPct,
                "AMFC steady-state error",
                m(&c.amfc).ss_error_pct,
                "%",
            ),
            ev(
                EvidenceKey::FamilyWithinNarrow,
                "PID gain sets within the narrow ISE tolerance",
                Some(f.within_narrow as f64),
                "",
            ),
            ev(
                EvidenceKey::FamilyErrorAboveAmfc,
                "of them, with the larger error at C = 9.8e6",
                Some(f.fig4c_error_above_amfc as f64),
                "",
            ),
        ],
        match (m(&c.pid).ss_error_pct, m(&c.amfc).ss_error_pct) {
            (Some(p), Some(q)) => p.abs() > q.abs(),
            _ => false,
        },
        "The PID has the larger steady-state error.",
        pid_err_no,
    ));

    let rises = [
        m(&b.amfc).rise_time_ms,
        m(&a.amfc).rise_time_ms,
        m(&c.amfc).rise_time_ms,
    ];
    out.push(claim(
        ClaimId::SlowerWithLoad,
        "Fig. 4",
        "The AMFC responds more slowly as the disturbance C grows.",
        vec![
            ev(
                EvidenceKey::RiseC0Ms,
                "AMFC rise time, C = 0",
                rises[0],
                "ms",
            ),
            ev(
                EvidenceKey::RiseC49Ms,
                "AMFC rise time, C = 4.9e6",
                rises[1],
                "ms",
            ),
            ev(
                EvidenceKey::RiseC98Ms,
                "AMFC rise time, C = 9.8e6",
                rises[2],
                "ms",
            ),
        ],
        lt(rises[0], rises[1]) && lt(rises[1], rises[2]),
        "The rise time grows with C.",
        "The rise time does not grow with C.",
    ));

    let ise_models = [
        m(&b.amfc).ise_model,
        m(&a.amfc).ise_model,
        m(&c.amfc).ise_model,
    ];
    out.push(claim(ClaimId::DampingWithLoad, "text, §4.2",
        "As C grows, the plant damping ratio z_p grows, so the plant moves away from the model and the error grows.",
        vec![
            ev(EvidenceKey::ZPC0, "z_p, C = 0", Some(b.z_p), ""),
            ev(EvidenceKey::ZPC49, "z_p, C = 4.9e6", Some(a.z_p), ""),
            ev(EvidenceKey::ZPC98, "z_p, C = 9.8e6", Some(c.z_p), ""),
            ev(EvidenceKey::IseModelC0, "AMFC ISE(v_m - v), C = 0", ise_models[0], "(m/s)^2 s"),
            ev(EvidenceKey::IseModelC49, "AMFC ISE(v_m - v), C = 4.9e6", ise_models[1], "(m/s)^2 s"),
            ev(EvidenceKey::IseModelC98, "AMFC ISE(v_m - v), C = 9.8e6", ise_models[2], "(m/s)^2 s"),
        ],
        b.z_p < a.z_p
                && a.z_p < c.z_p
                && lt(ise_models[0], ise_models[1])
                && lt(ise_models[1], ise_models[2]),
        "z_p, linearised at v* = r, grows with the load's damping D = 2 C v*, and the AMFC's error against the model grows with it.",
        "z_p or the AMFC's error against the model does not grow with C.",
    ));

    // Fig. 5.
    let hz = f5.amfc.extras.oscillation_hz;
    let f_load = f5.load_frequency_hz;
    out.push(claim(ClaimId::Fig5Amfc, "Fig. 5",
        "Under the time-varying load the AMFC lags slightly in the transient and shows a small steady oscillation due to the high-frequency disturbance.",
        vec![
            ev(EvidenceKey::AmfcRipplePct, "AMFC ripple, last 50 ms", m(&f5.amfc).ripple_pct, "%"),
            ev(EvidenceKey::AmfcOscillationHz, "AMFC oscillation frequency", hz, "Hz"),
            ev(EvidenceKey::LoadFrequencyHz, "load frequency", Some(f_load), "Hz"),
            ev(EvidenceKey::AmfcRiseMs, "AMFC rise time", m(&f5.amfc).rise_time_ms, "ms"),
            ev(EvidenceKey::ModelRiseMs, "model rise time", m(&f5.model).rise_time_ms, "ms"),
        ],
        m(&f5.amfc).ripple_pct.is_some_and(|x| x > 0.1 && x < 20.0)
                && hz.is_some_and(|h| (h - f_load).abs() < 0.1 * f_load)
                && lt(m(&f5.model).rise_time_ms, m(&f5.amfc).rise_time_ms),
        "A small ripple at the load's frequency, and a slower rise than the model's.",
        "The AMFC's steady oscillation is not small or not at the load's frequency, or it does not lag the model: see the numbers.",
    ));

    out.push(claim(ClaimId::Fig5Pid, "Fig. 5",
        "The PID oscillates very strongly under the time-varying load.",
        vec![
            ev(EvidenceKey::PidRipplePct, "PID ripple, last 50 ms", m(&f5.pid).ripple_pct, "%"),
            ev(EvidenceKey::AmfcRipplePct, "AMFC ripple, last 50 ms", m(&f5.amfc).ripple_pct, "%"),
            ev(EvidenceKey::FamilyRippleAboveAmfc, "PID gain sets within the narrow ISE tolerance with a larger Fig. 5 ripple than the AMFC",
                Some(f.fig5_ripple_above_amfc as f64),
                "",
            ),
            ev(EvidenceKey::ExampleFig5RipplePct, "the family member with the largest Fig. 5 ripple: its ripple",
                f.example.and_then(|e| e.fig5_ripple_pct),
                "%",
            ),
            ev(EvidenceKey::ExampleFig4aSsErrorPct, "its steady-state error at C = 4.9e6",
                f.example.and_then(|e| e.fig4a_ss_error_pct),
                "%",
            ),
        ],
        lt(m(&f5.amfc).ripple_pct, m(&f5.pid).ripple_pct),
        "The PID oscillates more than the AMFC under the time-varying load.",
        fig5_no,
    ));

    // Conclusions.
    let amfc_runs: Vec<_> = r.figures.iter().map(|f| f.amfc.metrics).collect();
    let fold = |f: &dyn Fn(&amfc_core::metrics::Metrics) -> Option<f64>, max: bool| {
        amfc_runs
            .iter()
            .filter_map(f)
            .reduce(|x, y| if max { x.max(y) } else { x.min(y) })
    };
    let ss_min = fold(&|m| m.ss_error_pct, false);
    let ss_max = fold(&|m| m.ss_error_pct, true);
    let ripple_max = fold(&|m| m.ripple_pct, true);
    out.push(claim(ClaimId::Robust, "conclusions",
        "The AMFC gives satisfactory responses for unknown and time-varying disturbances alike.",
        vec![
            ev(EvidenceKey::SsErrorMinPct, "smallest AMFC steady-state error over the four figures", ss_min, "%"),
            ev(EvidenceKey::SsErrorMaxPct, "largest", ss_max, "%"),
            ev(EvidenceKey::RippleMaxPct, "largest AMFC ripple", ripple_max, "%"),
            ev(EvidenceKey::PidFig4bRipplePct, "the PID's ripple at C = 0, for contrast", m(&b.pid).ripple_pct, "%"),
        ],
        lt(ss_max, Some(5.0)) && lt(ripple_max, Some(10.0)),
        "Across the four loads the AMFC's error stays within a few percent and it never oscillates beyond the load's own ripple, where the fixed-gain PID breaks into a limit cycle at C = 0. The size of the error is claim fig4a_ss_error's.",
        "The AMFC's error or ripple is beyond \"satisfactory\" in some scenario: see the numbers.",
    ));

    // theta.
    let theta_a: Vec<_> = r.theta.iter().filter(|t| t.fig == Fig::Fig4a).collect();
    let first = theta_a.first();
    let last_finite = theta_a.iter().rev().find(|t| t.theta.is_some());
    let relay = theta_a.iter().find(|t| t.theta.is_none());
    let sign = |t: Option<&&super::ThetaRow>| {
        t.and_then(|t| t.amfc.extras.current_sign_change_fraction_last_50ms)
    };
    out.push(claim(ClaimId::Theta, "text, §4.1",
        "theta was varied from 100 to infinity; it changes the stability and the error of the response.",
        vec![
            ev(EvidenceKey::ThetaFirst, "smallest theta", first.and_then(|t| t.theta), ""),
            ev(EvidenceKey::SsErrorFirstPct, "its steady-state error (Fig. 4(a))", first.and_then(|t| t.amfc.metrics.ss_error_pct), "%"),
            ev(EvidenceKey::GFirst, "its fast-loop gain G", first.and_then(|t| t.fast_loop_gain), ""),
            ev(EvidenceKey::ThetaLast, "largest finite theta", last_finite.and_then(|t| t.theta), ""),
            ev(EvidenceKey::SsErrorLastPct, "its steady-state error", last_finite.and_then(|t| t.amfc.metrics.ss_error_pct), "%"),
            ev(EvidenceKey::GLast, "its fast-loop gain G", last_finite.and_then(|t| t.fast_loop_gain), ""),
            ev(EvidenceKey::SignChangeLast, "its current's sign-change fraction, last 50 ms", sign(last_finite), ""),
            ev(EvidenceKey::SignChangeRelay, "the relay's current sign-change fraction", sign(relay), ""),
        ],
        lt(
                last_finite.and_then(|t| t.amfc.metrics.ss_error_pct.map(f64::abs)),
                first.and_then(|t| t.amfc.metrics.ss_error_pct.map(f64::abs)),
            ) && sign(relay).is_some_and(|x| x > 0.5),
        "A larger theta lowers the steady-state error (u_ss = k p12 e1 with k proportional to theta) but raises the sampled fast-loop gain G; from G >= 2 on, and for the relay, the current chatters between its limits.",
        "The error or the stability does not change with theta as described: see the numbers.",
    ));

    // Table 2.
    let d = &r.design;
    let pa = r.printed_p.rows.iter().find(|row| row.fig == Fig::Fig4a);
    out.push(claim(ClaimId::Table2P, "Table 2",
        "P = [[76.62, 0.005], [0.005, 0.0024]], chosen so that Q and Qtilde are positive definite (eqns 31, 32, 41).",
        vec![
            ev(EvidenceKey::Q12Printed, "q12 that the printed P implies", Some(d.printed_p.design.q[(0, 1)]), ""),
            ev(EvidenceKey::P11ForQ12Zero, "p11 that q12 = 0 would force", Some(d.printed_p.p11_for_q12_zero), ""),
            ev(EvidenceKey::PrintedQtildeMinEig, "smallest eigenvalue of Qtilde at Z2min, printed P", Some(d.printed_p.design.qtilde[0].eigenvalues[0]), ""),
            ev(EvidenceKey::PrintedG, "fast-loop gain G, printed P", d.printed_p.fast_loop_gain(), ""),
            ev(EvidenceKey::PrintedSsErrorPct, "AMFC steady-state error with the printed P (Fig. 4(a))", pa.and_then(|p| p.printed.metrics.ss_error_pct), "%"),
            ev(EvidenceKey::PrintedSignChange, "its current's sign-change fraction, last 50 ms", pa.and_then(|p| p.printed.extras.current_sign_change_fraction_last_50ms), ""),
            ev(EvidenceKey::PrintedChatterPeriod, "its current's period, last 50 ms", pa.and_then(|p| p.printed.extras.chatter_period_samples.map(|n| n as f64)), "samples"),
            ev(EvidenceKey::Eqn41P11, "p11 of the eqn-41 P", Some(d.eqn41.design.p[(0, 0)]), ""),
            ev(EvidenceKey::Eqn41QtildeMinEig, "smallest eigenvalue of Qtilde at Z2min, eqn-41 P", Some(d.eqn41.design.qtilde[0].eigenvalues[0]), ""),
            ev(EvidenceKey::Q22ScanBestMinEig, "best smallest eigenvalue at Z2min over the q22 scan", Some(d.q22_scan.best_min_eigenvalue), ""),
            ev(EvidenceKey::UsedG, "fast-loop gain G, P in use", d.paper.fast_loop_gain(), ""),
        ],
        d.printed_p.design.qtilde_positive_definite()
                && d.printed_p.fast_loop_gain().is_some_and(|g| g < 2.0),
        "The printed P makes Qtilde positive definite and the sampled loop smooth.",
        "The printed P is not the solution of any Q with q12 = 0, its Qtilde is not positive definite, and at 50 us its sampled fast loop (G >> 2) chatters: the current jumps between its limits with a short fixed period, and the error is large. Eqn 41 drops the Qtilde12 term, so no q22 makes Qtilde positive definite at Z2min for this plant. The simulation uses the P of the design report instead, with a much smaller p22.",
    ));

    out.push(claim(ClaimId::Table2XiB, "Table 2, eqn 26",
        "xi_b = 1946.1, from eqn 26.",
        vec![
            ev(EvidenceKey::XiBPrinted, "xi_b printed", Some(d.paper.design.xi_b), "1/s^2"),
            ev(EvidenceKey::XiBEqn26, "xi_b from eqn 26", Some(d.paper.design.xi_b_eqn26), "1/s^2"),
            ev(EvidenceKey::XiBFloor, "smallest xi_b eqn 26 gives for any K_i or unit of u", Some(d.paper.xi_b_floor), "1/s^2"),
        ],
        d.paper.design.xi_b >= d.paper.xi_b_floor,
        "Eqn 26 can give the printed value.",
        "The K_q range of eqn 33 has the ratio sqrt((1 + C_p)/(1 - C_p)), so eqn 26 cannot give less than the floor, whatever the valve gain or the unit of u. The printed value is used as a design parameter.",
    ));

    let reference = r.choices.iter().find(|ch| ch.key == ChoiceKey::Reference);
    let ref_row = |fig: Fig| {
        reference.and_then(|ch| {
            ch.rows
                .iter()
                .find(|row| row.fig == fig && row.default.controller == "amfc")
        })
    };
    let sat_text = ref_row(Fig::Fig4c).and_then(|row| row.alternative.metrics.saturated_fraction);
    out.push(claim(ClaimId::Reference, "text, §4.1, §4.2",
        "The reference velocity was kept at 0.0015 m/s.",
        vec![
            ev(EvidenceKey::RText, "r of the text", Some(r.settings.paper_text_reference_m_per_s), "m/s"),
            ev(EvidenceKey::RUsed, "r in use", Some(a.reference_m_per_s), "m/s"),
            ev(EvidenceKey::Fig4cSaturatedFractionText, "AMFC saturated fraction at C = 9.8e6, r of the text", sat_text, ""),
            ev(EvidenceKey::Fig4cSaturatedFractionUsed, "the same, r in use", m(&c.amfc).saturated_fraction, ""),
            ev(EvidenceKey::Fig4cPeakLoadText, "peak load force at C = 9.8e6, r of the text", ref_row(Fig::Fig4c).map(|row| row.alternative.extras.peak_load_force_n), "N"),
            ev(EvidenceKey::Fig4cPeakLoadUsed, "the same, r in use", Some(c.amfc.extras.peak_load_force_n), "N"),
        ],
        sat_text.is_some_and(|s| s > 0.0),
        "The text's reference reproduces the saturation of Fig. 4(d).",
        "At the text's value the load C v^2 is tiny and the current never saturates at C = 9.8e6, so Fig. 4(d) and claim (c) cannot be produced; the figures' axes fit ten times that value, which the simulation uses.",
    ));

    // The PID tuning.
    let t = &r.tuning;
    let ise_spread = [t.nelder_mead.ise, t.rosenbrock_alternative.ise]
        .iter()
        .map(|x| (x - t.rosenbrock.ise).abs() / t.rosenbrock.ise)
        .fold(0.0, f64::max);
    let kd_ratio = t.nelder_mead.kd.max(t.rosenbrock_alternative.kd) / t.rosenbrock.kd;
    out.push(claim_with(ClaimId::PidTuning, "text, §4.2",
        "The PID's gains were optimised for least ISE at C = 4.9e6 with Rosenbrock's direct search (the gains are illegible in the copy).",
        vec![
            ev(EvidenceKey::RosenbrockIse, "Rosenbrock ISE", Some(t.rosenbrock.ise), "(m/s)^2 s"),
            ev(EvidenceKey::RosenbrockEvaluations, "its evaluations", Some(t.rosenbrock.evaluations as f64), ""),
            ev(EvidenceKey::RosenbrockKd, "its Kd", Some(t.rosenbrock.kd), "mA s^2/m"),
            ev(EvidenceKey::NelderMeadIse, "Nelder-Mead ISE", Some(t.nelder_mead.ise), "(m/s)^2 s"),
            ev(EvidenceKey::NelderMeadKd, "its Kd", Some(t.nelder_mead.kd), "mA s^2/m"),
            ev(EvidenceKey::AlternativeIse, "Rosenbrock (alternative expansion) ISE", Some(t.rosenbrock_alternative.ise), "(m/s)^2 s"),
            ev(EvidenceKey::AlternativeKd, "its Kd", Some(t.rosenbrock_alternative.kd), "mA s^2/m"),
            ev(EvidenceKey::IseSpread, "largest relative ISE difference between the three", Some(ise_spread), ""),
            ev(EvidenceKey::FamilyWithinWide, "grid gain sets within the wide ISE tolerance", Some(f.within_wide as f64), ""),
        ],
        if ise_spread < 0.01 && kd_ratio > 1.1 {
            Verdict::Partly
        } else {
            Verdict::Reproduced
        },
        "The searches reach the same ISE at different gains: the input saturates during the rise, so any high-gain PID approaches the time-optimal ISE. The method is reproduced; the gains are ill-determined and cannot be compared with the illegible ones.",
    ));

    let worst_sub = r
        .accuracy
        .iter()
        .map(|a| a.substeps_max_dv_m_per_s)
        .fold(0.0, f64::max);
    let worst_held_amfc = r
        .accuracy
        .iter()
        .filter(|a| a.controller == "amfc")
        .map(|a| a.held_max_dv_m_per_s)
        .fold(0.0, f64::max);
    let n = r.settings.fine_substeps;
    out.push(claim(ClaimId::Rk4, "text, §4.1",
        "The equations were solved by 4th-order Runge-Kutta with a 50 us step.",
        vec![
            ev(EvidenceKey::SubstepsMaxDv, &format!("largest abs(v) change from {n} RK4 substeps under the same controller period"), Some(worst_sub), "m/s"),
            ev(EvidenceKey::HeldAmfcMaxDv, &format!("largest AMFC abs(v) change at dt / {n} held (controller period shortened too)"), Some(worst_held_amfc), "m/s"),
        ],
        worst_sub < 1e-6,
        "At 50 us RK4 is accurate for this plant: the integration error is far below anything visible in the figures. Shortening the step with the controller held per step changes the controller's period, hence the loop itself.",
        "RK4 at 50 us is not accurate for this plant: more substeps change the result.",
    ));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lt_needs_both() {
        assert!(lt(Some(1.0), Some(2.0)));
        assert!(!lt(None, Some(2.0)));
        assert!(!lt(Some(3.0), Some(2.0)));
        assert_eq!(verdict(true), Verdict::Reproduced);
    }
}
