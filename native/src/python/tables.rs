//! The method and option tables as Python sees them: the names each option accepts, every method's
//! description and every option's default and range or choices (the add-on builds its properties and panel
//! from these; the stub's Literals are checked against them both ways, tests/test_errors_and_stub.py).

use super::to_dict;
use pyo3::prelude::*;
use serde::Serialize;

pub(super) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("MIN_RESOLUTION", crate::MIN_RESOLUTION)?;
    m.add("MAX_RESOLUTION", crate::MAX_RESOLUTION)?;
    m.add("DEFAULT_TOL", crate::DEFAULT_TOL)?;
    let names = pyo3::types::PyDict::new(m.py());
    names.set_item("method", crate::Method::names().collect::<Vec<_>>())?;
    names.set_item("boundary", crate::BoundaryKind::NAMES.iter().map(|x| x.0).collect::<Vec<_>>())?;
    names.set_item("solver", crate::SolverKind::NAMES.iter().map(|x| x.0).collect::<Vec<_>>())?;
    names.set_item("outside", crate::Outside::NAMES.iter().map(|x| x.0).collect::<Vec<_>>())?;
    names.set_item("form", crate::Form::NAMES.iter().map(|x| x.0).collect::<Vec<_>>())?;
    m.add("OPTION_NAMES", names)?;
    m.add("METHODS", to_dict(m.py(), &crate::METHODS.iter().map(MethodRow::from).collect::<Vec<_>>())?)?;
    m.add("OPTIONS", to_dict(m.py(), &crate::OPTIONS)?)?;
    Ok(())
}

/// A method's description as Python sees it (`_native.pyi`'s `MethodInfo`).
#[derive(Serialize)]
struct MethodRow {
    name: &'static str,
    aliases: &'static [&'static str],
    label: &'static str,
    description: &'static str,
    when: &'static str,
    /// Whether it solves on the voxel grid (and so takes `resolution`).
    grid: bool,
    /// "laplace", "biharmonic" or None (closed form).
    equation: Option<&'static str>,
    /// The boundary data it always uses, or None where the `boundary` option chooses.
    boundary: Option<&'static str>,
    /// "always", "never", or the boundary data with which rows are projected onto the identities.
    polish: &'static str,
    /// Whether its bindings have face coordinates beside the vertex weights (Green coordinates).
    face_terms: bool,
    options: &'static [&'static str],
}

impl From<&crate::MethodSpec> for MethodRow {
    fn from(s: &crate::MethodSpec) -> MethodRow {
        use crate::method::{BoundarySource, Needs, Polish};
        let boundary_name = |k: crate::BoundaryKind| crate::BoundaryKind::NAMES.iter().find(|x| x.1 == k).map(|x| x.0).unwrap_or("?");
        let (equation, boundary, polish) = match s.needs {
            Needs::ClosedForm(_) => (None, None, "never"),
            Needs::Grid { equation, boundary, polish } => (
                Some(match equation {
                    crate::Equation::Laplace => "laplace",
                    crate::Equation::Biharmonic => "biharmonic",
                }),
                match boundary {
                    BoundarySource::Fixed(k) => Some(boundary_name(k)),
                    BoundarySource::Chosen => None,
                },
                match polish {
                    Polish::Never => "never",
                    Polish::Always => "always",
                    Polish::With(k) => boundary_name(k),
                },
            ),
        };
        MethodRow {
            name: s.name,
            aliases: s.aliases,
            label: s.label,
            description: s.description,
            when: s.when,
            grid: s.needs_grid(),
            equation,
            boundary,
            polish,
            face_terms: s.face_terms(),
            options: s.options,
        }
    }
}
