//! Contacts as a host gives them (docs/python.md): a list of dicts that
//! name controllers, characters by session handle, read by the engine's
//! [`ContactSpec`].

use crate::errors::argument;
use croquis_engine::session::Session;
use croquis_engine::tools::contact::Contact;
use croquis_engine::tools::contact_spec::ContactSpec;
use pyo3::PyResult;

/// The contacts of `json` (a list of contact dicts), their controller
/// names looked up in the session's rigs.
pub(crate) fn parse(session: &Session, json: &str) -> PyResult<Vec<Contact>> {
    let specs: Vec<ContactSpec<usize>> =
        serde_json::from_str(json).map_err(|e| argument(format!("contacts: {e}")))?;
    specs
        .iter()
        .enumerate()
        .map(|(i, spec)| {
            spec.resolve(|&c| Ok(c), |c| session.rig(c).ok())
                .map_err(|what| argument(format!("contact {i}: {what}")))
        })
        .collect()
}
