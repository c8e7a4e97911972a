//! What a report holds, per session and per patient: the patient as the
//! clinic records them, the session's side and movement, the assessment's
//! figures against their norms (or why there are none), the validation
//! figures where an encoder was used, the therapist. One typed structure
//! serves both the JSON a records system takes (`GET /api/sessions/{id}/
//! report`, `GET /api/patients/{id}/report`) and the dashboard's printable
//! page (`web/report.html`), which renders this JSON and nothing else, so
//! the printed and the exported figures cannot differ.

use serde::Serialize;

use crate::analysis::assessment::Assessment;
use crate::records::store::{Patient, ResultRow, Session, Store, StoreResult};
use crate::records::summary::RangeOfMotion;

pub const FORMAT: &str = "gonio-report/1";

#[derive(Debug, Serialize)]
pub struct ReportPatient {
    pub id: i64,
    pub name: String,
    /// The clinic's record number (MRN).
    pub code: Option<String>,
    pub date_of_birth: Option<String>,
    pub sex: String,
    pub affected_side: String,
    pub diagnosis: String,
}

impl From<&Patient> for ReportPatient {
    fn from(p: &Patient) -> Self {
        ReportPatient {
            id: p.id,
            name: p.name.clone(),
            code: p.code.clone(),
            date_of_birth: p.date_of_birth.clone(),
            sex: p.sex.clone(),
            affected_side: p.side.clone(),
            diagnosis: p.diagnosis.clone(),
        }
    }
}

/// One whole-session validation figure against the encoder.
#[derive(Debug, Serialize)]
pub struct Validation {
    pub algorithm: String,
    pub method: String,
    pub rmse_deg: f64,
    pub mean_error_deg: f64,
    pub max_error_deg: f64,
    pub correlation: f64,
}

#[derive(Debug, Serialize)]
pub struct SessionPart {
    pub id: i64,
    /// UTC, RFC 3339; the page shows it in the reader's local time.
    pub started_at: String,
    pub ended_at: Option<String>,
    pub therapist: String,
    /// The side measured (none on sessions recorded before it was asked).
    pub side: Option<String>,
    pub movement: String,
    /// `validation` (the thesis' protocol), `assessment-active`,
    /// `assessment-passive` (a guided assessment), or what a client set.
    pub protocol: String,
    /// The patient's age in whole years on the session's day.
    pub age_years: Option<u32>,
    pub configuration: String,
    pub algorithm: String,
    pub method: String,
    pub status: String,
    pub notes: String,
    pub range_of_motion: Option<RangeOfMotion>,
    /// The figures, or `None` with `not_assessed` saying why.
    pub assessment: Option<Assessment>,
    pub not_assessed: Option<String>,
    pub validation: Vec<Validation>,
    /// An exercise's target and, once stopped, its counts (as stored).
    pub exercise: Option<serde_json::Value>,
}

#[derive(Debug, Serialize)]
pub struct SessionReport {
    pub format: &'static str,
    pub generated_at: String,
    pub patient: Option<ReportPatient>,
    pub session: SessionPart,
}

#[derive(Debug, Serialize)]
pub struct PatientReport {
    pub format: &'static str,
    pub generated_at: String,
    pub patient: ReportPatient,
    /// Every session, oldest first: the progress.
    pub sessions: Vec<SessionPart>,
    /// Left against right, from each side's latest assessed session of
    /// flexion–extension (none until both sides have one).
    pub asymmetry: Option<Asymmetry>,
    /// The same for pronation–supination.
    pub pronation_asymmetry: Option<PronationAsymmetry>,
}

#[derive(Debug, Serialize)]
pub struct PronationAsymmetry {
    pub left_session_id: i64,
    pub right_session_id: i64,
    pub max_pronation_percent: Option<f64>,
    pub max_supination_percent: Option<f64>,
    pub arc_percent: Option<f64>,
}

#[derive(Debug, Serialize)]
pub struct Asymmetry {
    pub left_session_id: i64,
    pub right_session_id: i64,
    pub max_flexion_percent: Option<f64>,
    pub arc_percent: Option<f64>,
}

/// Whole years from `dob` to `on` (both starting `YYYY-MM-DD`).
pub fn age_years(dob: &str, on: &str) -> Option<u32> {
    let ymd = |s: &str| -> Option<(i32, u32, u32)> {
        let s = s.get(..10)?;
        Some((s.get(..4)?.parse().ok()?, s.get(5..7)?.parse().ok()?, s.get(8..10)?.parse().ok()?))
    };
    let ((y0, m0, d0), (y1, m1, d1)) = (ymd(dob)?, ymd(on)?);
    let years = y1 - y0 - i32::from((m1, d1) < (m0, d0));
    u32::try_from(years).ok()
}

async fn session_part(store: &Store, s: &Session, patient: Option<&Patient>) -> StoreResult<SessionPart> {
    // Read once: the assessment and the range of motion both come from them.
    let joint = crate::records::summary::joint_angles(store, s.id).await?;
    let (assessment, not_assessed) = match crate::analysis::assessment::of_session(s, &joint) {
        Ok(a) => (Some(a), None),
        Err(e) => (None, Some(e.to_string())),
    };
    let validation = store
        .results(s.id)
        .await?
        .into_iter()
        .filter(|r: &ResultRow| r.segment == "session")
        .map(|r| Validation {
            algorithm: r.algorithm,
            method: r.method,
            rmse_deg: r.rmse_deg,
            mean_error_deg: r.mean_error_deg,
            max_error_deg: r.max_error_deg,
            correlation: r.correlation,
        })
        .collect();
    Ok(SessionPart {
        id: s.id,
        started_at: s.started_at.clone(),
        ended_at: s.ended_at.clone(),
        therapist: s.therapist.clone(),
        side: s.side.clone(),
        movement: s.movement.clone(),
        protocol: s.protocol.clone(),
        age_years: patient.and_then(|p| p.date_of_birth.as_deref()).and_then(|d| age_years(d, &s.started_at)),
        configuration: s.configuration.clone(),
        algorithm: s.algorithm.clone(),
        method: s.method.clone(),
        status: s.status.clone(),
        notes: s.notes.clone(),
        range_of_motion: crate::records::summary::session_rom_of(store, s, &joint).await?,
        assessment,
        not_assessed,
        validation,
        exercise: s.exercise.as_deref().and_then(|j| serde_json::from_str(j).ok()),
    })
}

pub async fn session_report(store: &Store, session: &Session) -> StoreResult<SessionReport> {
    let patient = match session.patient_id {
        Some(id) => Some(store.patient(id).await?),
        None => None,
    };
    Ok(SessionReport {
        format: FORMAT,
        generated_at: crate::records::store::now(),
        session: session_part(store, session, patient.as_ref()).await?,
        patient: patient.as_ref().map(ReportPatient::from),
    })
}

pub async fn patient_report(store: &Store, patient: &Patient, sessions: &[Session]) -> StoreResult<PatientReport> {
    let mut parts = Vec::new();
    for s in sessions {
        parts.push(session_part(store, s, Some(patient)).await?);
    }
    Ok(PatientReport {
        format: FORMAT,
        generated_at: crate::records::store::now(),
        patient: ReportPatient::from(patient),
        asymmetry: asymmetry(&parts),
        pronation_asymmetry: pronation_asymmetry(&parts),
        sessions: parts,
    })
}

/// Each side's latest session assessed in `movement`.
fn latest_each_side(
    parts: &[SessionPart],
    movement: crate::records::store::clinical::Movement,
) -> Option<(&SessionPart, &SessionPart)> {
    use crate::records::store::clinical::Side;
    let latest = |side: Side| {
        parts.iter().rev().find(|p| {
            p.side.as_deref() == Some(side.as_str()) && p.assessment.is_some() && p.movement == movement.as_str()
        })
    };
    Some((latest(Side::Left)?, latest(Side::Right)?))
}

/// Each side's latest assessed flexion–extension session, compared.
fn asymmetry(parts: &[SessionPart]) -> Option<Asymmetry> {
    let (l, r) = latest_each_side(parts, crate::records::store::clinical::Movement::FlexionExtension)?;
    let (la, ra) = (l.assessment.as_ref()?.flexion()?, r.assessment.as_ref()?.flexion()?);
    Some(Asymmetry {
        left_session_id: l.id,
        right_session_id: r.id,
        max_flexion_percent: crate::analysis::assessment::asymmetry_percent(la.max_flexion_deg, ra.max_flexion_deg),
        arc_percent: crate::analysis::assessment::asymmetry_percent(la.arc_deg, ra.arc_deg),
    })
}

/// Each side's latest assessed pronation–supination session, compared.
fn pronation_asymmetry(parts: &[SessionPart]) -> Option<PronationAsymmetry> {
    let (l, r) = latest_each_side(parts, crate::records::store::clinical::Movement::PronationSupination)?;
    let (la, ra) = (l.assessment.as_ref()?.pronation()?, r.assessment.as_ref()?.pronation()?);
    let pct = crate::analysis::assessment::asymmetry_percent;
    Some(PronationAsymmetry {
        left_session_id: l.id,
        right_session_id: r.id,
        max_pronation_percent: pct(la.max_pronation_deg, ra.max_pronation_deg),
        max_supination_percent: pct(la.max_supination_deg, ra.max_supination_deg),
        arc_percent: pct(la.arc_deg, ra.arc_deg),
    })
}

#[cfg(test)]
mod tests {
    use super::age_years;

    #[test]
    fn age_counts_whole_years_to_the_day() {
        assert_eq!(age_years("1960-05-20", "2026-05-19T10:00:00.000Z"), Some(65));
        assert_eq!(age_years("1960-05-20", "2026-05-20T10:00:00.000Z"), Some(66));
        assert_eq!(age_years("2030-01-01", "2026-05-20"), None, "born after the session");
        assert_eq!(age_years("garbage", "2026-05-20"), None);
    }
}
