//! Every coordinate method, described once: what it needs (a grid or not, which equation, which boundary
//! data, whether each row is projected onto the identities Σw = 1, Σw c = p), which options apply, and how
//! it is shown to a user. [`bind`](crate::bind::bind) dispatches once on [`MethodSpec::plan`]; Python
//! exports [`METHODS`] as `_native.METHODS`, and the Blender add-on builds its method menu, its panel
//! and the `.pyi`'s `Method` literal is checked against it.
//!
//! Adding a method: a variant of [`Method`], its row in [`METHODS`], and (if no existing [`Plan`] computes
//! it) the stage that does.

use crate::base::{BoundaryKind, Equation};
use crate::{Error, Result};
use serde::Serialize;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    Stokes,
    Harmonic,
    /// Harmonic coordinates with each row projected onto Σw = 1, Σw c = p: exact, and the smoothest
    /// deformer measured (see docs/comparison.md).
    ProjectedHarmonic,
    Mvc,
    /// Green coordinates: vertex and face coordinates in closed form; detail-preserving (conformal in
    /// spirit), not affine.
    Green,
}

/// The closed forms (no grid, no solve).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    /// Mean value coordinates: one weight per cage vertex, exact for affine motions.
    MeanValue,
    /// Green coordinates: a weight per cage vertex and per cage triangle (the face terms follow the
    /// deformed triangles' normals and stretch).
    Green,
}

/// Where a method's boundary data come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoundarySource {
    /// Always these data; the `boundary` option does not apply.
    Fixed(BoundaryKind),
    /// The user's `boundary` option.
    Chosen,
}

/// When a method's rows are projected onto Σw = 1, Σw c = p after sampling.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Polish {
    Never,
    Always,
    /// Only with these boundary data (the exact discrete solution satisfies both identities; the polish
    /// removes the solver's round-off).
    With(BoundaryKind),
}

/// What a method computes on, as a description.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Needs {
    /// A closed form at every point: no grid, no solve.
    ClosedForm(Kernel),
    /// A solve on the voxel grid of the cage's interior.
    Grid { equation: Equation, boundary: BoundarySource, polish: Polish },
}

/// One method: its names, how it is shown, what it needs, and which options of
/// [`OPTIONS`](crate::options::OPTIONS) apply to it.
#[derive(Debug, Clone, Copy)]
pub struct MethodSpec {
    pub method: Method,
    /// The name the parser accepts first (and the add-on's identifier, upper-cased).
    pub name: &'static str,
    /// Other names the parser accepts.
    pub aliases: &'static [&'static str],
    pub label: &'static str,
    pub description: &'static str,
    /// When to pick it, in a few words (the add-on's Bind panel shows it under the menu).
    pub when: &'static str,
    pub needs: Needs,
    /// The options of `bind` that change this method's weights.
    pub options: &'static [&'static str],
}

/// Every method, the default first.
pub const METHODS: &[MethodSpec] = &[
    MethodSpec {
        method: Method::ProjectedHarmonic,
        name: "projected_harmonic",
        aliases: &[],
        label: "Projected Harmonic",
        description: "Harmonic coordinates made exactly affine: of the exact deformers the smoothest measured (squash and stretch, shears and scales move the mesh exactly)",
        when: "Exact: squash, stretch, shear and scale move the mesh exactly",
        needs: Needs::Grid { equation: Equation::Laplace, boundary: BoundarySource::Fixed(BoundaryKind::Clamped), polish: Polish::Always },
        options: &["resolution", "tol", "solver", "max_iterations", "outside", "memory_budget", "form"],
    },
    MethodSpec {
        method: Method::Stokes,
        name: "stokes",
        aliases: &[],
        label: "Stokes",
        description: "Biharmonic Stokes coordinates, the paper's method (exactly linearly precise)",
        when: "The paper's method, exact; bends and shears more than the default",
        needs: Needs::Grid { equation: Equation::Biharmonic, boundary: BoundarySource::Chosen, polish: Polish::With(BoundaryKind::Mvc) },
        options: &["resolution", "tol", "boundary", "solver", "max_iterations", "outside", "memory_budget", "form"],
    },
    MethodSpec {
        method: Method::Harmonic,
        name: "harmonic",
        aliases: &[],
        label: "Harmonic",
        description: "Harmonic coordinates on the same grid (what Mesh Deform computes)",
        when: "What Mesh Deform computes, on our grid",
        needs: Needs::Grid { equation: Equation::Laplace, boundary: BoundarySource::Fixed(BoundaryKind::Clamped), polish: Polish::Never },
        options: &["resolution", "tol", "solver", "max_iterations", "outside", "memory_budget", "form"],
    },
    MethodSpec {
        method: Method::Mvc,
        name: "mvc",
        aliases: &["mean_value"],
        label: "Mean Value",
        description: "Mean value coordinates: closed form, no grid, fastest",
        when: "No grid, fastest to bind; smooth but less local",
        needs: Needs::ClosedForm(Kernel::MeanValue),
        options: &["outside"],
    },
    MethodSpec {
        method: Method::Green,
        name: "green",
        aliases: &["green_coordinates"],
        label: "Green",
        description: "Green coordinates: keep surface detail best (bend and shear least of all measured), but not affine: squash, stretch and shear of the cage move the mesh only roughly so",
        when: "Keeps surface detail best; squash and stretch only roughly (not affine)",
        needs: Needs::ClosedForm(Kernel::Green),
        // resolution and memory_budget only with form = grid (the coordinates at grid nodes, interpolated)
        options: &["outside", "form", "resolution", "memory_budget"],
    },
];

/// How one bind runs: the method's [`Needs`] resolved against the options.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Plan {
    /// A closed form at every point (mean value or Green coordinates).
    ClosedForm(Kernel),
    /// Boundary data on the exterior layer, a solve per handle, trilinear sampling, and the polish.
    Grid { equation: Equation, boundary: BoundaryKind, polish: bool },
    /// Least Hessian energy under the cage-vertex constraints: one factorisation for every handle
    /// (`solve/free_boundary.rs`), then the polish.
    FreeBoundary,
}

impl MethodSpec {
    /// The plan for these boundary data (ignored where the method fixes its own).
    pub fn plan(&self, boundary: BoundaryKind) -> Plan {
        match self.needs {
            Needs::ClosedForm(kernel) => Plan::ClosedForm(kernel),
            Needs::Grid { equation, boundary: source, polish } => {
                let kind = match source {
                    BoundarySource::Fixed(kind) => kind,
                    BoundarySource::Chosen => boundary,
                };
                if kind == BoundaryKind::Free {
                    return Plan::FreeBoundary;
                }
                let polish = match polish {
                    Polish::Never => false,
                    Polish::Always => true,
                    Polish::With(k) => k == kind,
                };
                Plan::Grid { equation, boundary: kind, polish }
            }
        }
    }

    pub fn needs_grid(&self) -> bool {
        matches!(self.needs, Needs::Grid { .. })
    }

    /// Whether a binding of this method has face coordinates beside the vertex weights.
    pub fn face_terms(&self) -> bool {
        matches!(self.needs, Needs::ClosedForm(Kernel::Green))
    }
}

impl Method {
    pub fn spec(self) -> &'static MethodSpec {
        METHODS.iter().find(|s| s.method == self).expect("every method has a row in METHODS")
    }

    /// Every name the parser accepts (primary names, then aliases): Python's `OPTION_NAMES["method"]`,
    /// which the typed stub is checked against.
    pub fn names() -> impl Iterator<Item = &'static str> {
        METHODS.iter().map(|s| s.name).chain(METHODS.iter().flat_map(|s| s.aliases.iter().copied()))
    }
}

impl std::str::FromStr for Method {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match METHODS.iter().find(|spec| spec.name == s || spec.aliases.contains(&s)) {
            Some(spec) => Ok(spec.method),
            None => {
                let list: Vec<String> = METHODS.iter().map(|m| format!("\"{}\" ({})", m.name, m.label)).collect();
                Err(Error::UnknownChoice { option: "method", value: s.into(), allowed: list.join(", ") })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_method_has_one_row_and_parses_by_each_name() {
        for spec in METHODS {
            assert_eq!(METHODS.iter().filter(|s| s.method == spec.method).count(), 1, "{}", spec.name);
            assert_eq!(spec.name.parse::<Method>().unwrap(), spec.method);
            for a in spec.aliases {
                assert_eq!(a.parse::<Method>().unwrap(), spec.method);
            }
            assert_eq!(spec.method.spec().name, spec.name);
        }
        assert!("nope".parse::<Method>().unwrap_err().to_string().contains("\"projected_harmonic\""));
    }

    #[test]
    fn plans_follow_the_descriptions() {
        use BoundaryKind::*;
        assert_eq!(Method::Mvc.spec().plan(Mvc), Plan::ClosedForm(Kernel::MeanValue));
        assert_eq!(Method::Green.spec().plan(Free), Plan::ClosedForm(Kernel::Green));
        assert!(Method::Green.spec().face_terms() && !Method::Mvc.spec().face_terms());
        assert_eq!(Method::Stokes.spec().plan(Free), Plan::FreeBoundary);
        assert_eq!(Method::Stokes.spec().plan(Mvc), Plan::Grid { equation: Equation::Biharmonic, boundary: Mvc, polish: true });
        assert_eq!(Method::Stokes.spec().plan(Clamped), Plan::Grid { equation: Equation::Biharmonic, boundary: Clamped, polish: false });
        // The harmonic methods fix their data: the user's boundary option does not reach them.
        for b in [Mvc, Clamped, Free] {
            assert_eq!(Method::Harmonic.spec().plan(b), Plan::Grid { equation: Equation::Laplace, boundary: Clamped, polish: false });
            assert_eq!(Method::ProjectedHarmonic.spec().plan(b), Plan::Grid { equation: Equation::Laplace, boundary: Clamped, polish: true });
        }
    }
}
