//! The `amfc bode --plot` figure: the gain (dB) and the unwrapped phase (deg) of the plant, the
//! reference model and the PID's and the AMFC's closed loops over a log frequency axis, from
//! core's [`FrequencyResponse`], drawn by [`crate::xy`]; the PID open loop's margins in the title.

use amfc_core::format::significant;
use amfc_core::frequency::FrequencyResponse;

use crate::panels::PALETTE;
use crate::xy::{self, XAxis, XyPanel, XySeries};

/// The (f, value) points of a column where it exists.
fn points(f_hz: &[f64], column: &[Option<f64>]) -> Vec<(f64, f64)> {
    f_hz.iter()
        .zip(column)
        .filter_map(|(f, v)| v.map(|v| (*f, v)))
        .collect()
}

fn text(x: Option<f64>, unit: &str) -> String {
    x.map_or_else(
        || "none".into(),
        |x| format!("{} {unit}", significant(x, 3, -3..6)),
    )
}

/// The gain and phase plots of `response` for the scenario `name`, as SVG text.
pub fn render(name: &str, response: &FrequencyResponse) -> crate::Result<String> {
    let r = response;
    let f = &r.f_hz;
    let columns = [
        (
            "plant i -> v",
            &r.plant_gain_db,
            &r.plant_phase_deg,
            PALETTE[3],
        ),
        (
            "model r -> v_m",
            &r.model_gain_db,
            &r.model_phase_deg,
            PALETTE[0],
        ),
        (
            "PID loop r -> v",
            &r.pid_loop_gain_db,
            &r.pid_loop_phase_deg,
            PALETTE[2],
        ),
        (
            "AMFC loop r -> v",
            &r.amfc_loop_gain_db,
            &r.amfc_loop_phase_deg,
            PALETTE[1],
        ),
    ];
    let series = |gain: bool| -> Vec<XySeries> {
        columns
            .iter()
            .map(|(label, g, p, color)| XySeries {
                label: (*label).into(),
                color: *color,
                points: points(f, if gain { g } else { p }),
                band: Vec::new(),
                markers: Vec::new(),
            })
            .filter(|s| !s.points.is_empty())
            .collect()
    };
    let m = &r.margins;
    let margin = |value: Option<f64>, unit: &str, at: Option<f64>, none: &str| match (value, at) {
        (Some(v), Some(f)) => format!("{} at {}", text(Some(v), unit), text(Some(f), "Hz")),
        _ => none.to_string(),
    };
    let title = format!(
        "{name} at v* = {} m/s: PID gain margin {}, phase margin {}",
        significant(r.operating_point.velocity_m_per_s, 3, -3..6),
        margin(
            m.gain_margin_db,
            "dB",
            m.phase_crossover_hz,
            "none (no phase crossover)"
        ),
        margin(
            m.phase_margin_deg,
            "deg",
            m.gain_crossover_hz,
            "none (no gain crossover)"
        ),
    );
    xy::render_with_legend(
        &title,
        &XAxis {
            label: "f (Hz, log scale)".into(),
            log: true,
            reversed: false,
        },
        &[
            XyPanel {
                y_label: "gain (dB)".into(),
                series: series(true),
                limit: None,
            },
            XyPanel {
                y_label: "phase (deg)".into(),
                series: series(false),
                limit: None,
            },
        ],
        // Low frequencies, low gains and phases: where no curve goes.
        plotters::prelude::SeriesLabelPosition::LowerLeft,
    )
}
