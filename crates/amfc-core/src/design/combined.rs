//! What `amfc design` reports ([`DesignReport`]): the AMFC's design ([`AmfcDesign`], its keys
//! first, as before) and the observer section of the real loop
//! ([`crate::state_observer::ObserverDesign`], under `observer`), one serialisation for
//! `amfc design --json` and Python's `amfc.design()`, and one text.

use serde::Serialize;

use super::AmfcDesign;
use crate::state_observer::ObserverDesign;

/// The design report of a scenario: the AMFC's design, and the observer section (the design
/// rule's window and choice, b0, the observer the loop runs).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DesignReport {
    /// The AMFC design (its keys at the top level of the JSON).
    #[serde(flatten)]
    pub amfc: AmfcDesign,
    /// The observer section (`observer` in the JSON).
    pub observer: ObserverDesign,
}

impl DesignReport {
    /// The readable report: the AMFC's ([`AmfcDesign::report_text`]), then the observer's
    /// ([`ObserverDesign::report_text`]).
    pub fn report_text(&self, name: &str) -> String {
        format!(
            "{}\n{}",
            self.amfc.report_text(name),
            self.observer.report_text()
        )
    }
}
