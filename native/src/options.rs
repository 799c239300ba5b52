//! The options of a bind, described once: [`Options`] as the core takes them, and [`OPTIONS`] (name,
//! label, description, default and range or choices) as Python exports it (`_native.OPTIONS`), so the
//! add-on's properties and the `.pyi`'s literals come from here instead of being copied. Which options
//! apply to which method is in [`crate::method::METHODS`].

use crate::base::{BoundaryKind, Form, Outside, SolverKind};
use crate::method::Method;
use crate::error::Limit;
use crate::{Error, Result};
use serde::Serialize;

#[derive(Debug, Clone)]
pub struct Options {
    pub method: Method,
    /// Cells along the cage's longest axis, [`MIN_RESOLUTION`]..=[`MAX_RESOLUTION`].
    pub resolution: usize,
    pub boundary: BoundaryKind,
    pub solver: SolverKind,
    /// Relative residual every handle's solve must reach ([`DEFAULT_TOL`] unless set).
    pub tol: f64,
    /// Iteration cap; `None` picks a default per solver.
    pub max_iterations: Option<usize>,
    /// Damping of the Jacobi reference.
    pub jacobi_omega: f64,
    /// What to do with points outside the cage.
    pub outside: Outside,
    /// Refuse a bind whose estimated memory exceeds this many bytes; `None`: half the physical memory.
    pub memory_budget: Option<usize>,
    /// The weights as a dense matrix, or through the grid ([`crate::GridForm`]).
    pub form: Form,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            method: crate::method::METHODS[0].method,
            resolution: DEFAULT_RESOLUTION,
            boundary: BoundaryKind::Mvc,
            solver: SolverKind::Multigrid,
            tol: DEFAULT_TOL,
            max_iterations: None,
            jacobi_omega: 0.8,
            outside: Outside::Deform,
            memory_budget: None,
            form: Form::Dense,
        }
    }
}

/// The default relative residual of every handle's solve, matched to what the weights need: Blender stores
/// them as float32 attributes (rounding 6e-8), and at 1e-8 every weight of the shipped models agrees with a
/// tol = 1e-13 solve to 7e-8 at resolution 64 and 1.5e-7 at 128, where 1e-10 cost 20% to 25% more CG
/// iterations (`scripts/bench_bind.py --tolerance-check 64 128`).
pub const DEFAULT_TOL: f64 = 1e-8;
/// The tolerances a user is offered (the core accepts any 0 < tol < 1): below 1e-14 round-off stalls the
/// solve, above 1e-3 the weights are visibly off.
pub const TOL_RANGE: (f64, f64) = (1e-14, 1e-3);

pub const MIN_RESOLUTION: usize = 16;
pub const MAX_RESOLUTION: usize = 256;
/// Cells along the longest axis by default: every shipped model binds in about a second at 64, and its
/// weights agree with 128's to the float32 the add-on stores them in on the smooth models.
pub const DEFAULT_RESOLUTION: usize = 64;

/// One choice of an option with a fixed set of names, as a user sees it.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Choice {
    pub name: &'static str,
    pub label: &'static str,
    pub description: &'static str,
}

/// An option's values: its default and range, or its choices (the first is the default).
#[derive(Debug, Clone, Copy, Serialize)]
#[serde(tag = "type", rename_all = "lowercase")]
pub enum Values {
    Int { default: i64, min: i64, max: i64 },
    Float { default: f64, min: f64, max: f64 },
    Choice { choices: &'static [Choice] },
    /// An integer with no default (unset: the core picks), such as an iteration cap or a byte budget.
    Optional,
}

/// One option of `bind`, as Python and the add-on show it.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct OptionSpec {
    pub name: &'static str,
    pub label: &'static str,
    pub description: &'static str,
    /// Serialised flat beside the name: `type`, then `default`, `min`, `max` or `choices`.
    #[serde(flatten)]
    pub values: Values,
}

/// Every option of `bind` but the method (whose choices are [`crate::method::METHODS`]).
pub const OPTIONS: &[OptionSpec] = &[
    OptionSpec {
        name: "resolution",
        label: "Resolution",
        description: "Grid cells along the cage's longest axis",
        values: Values::Int { default: DEFAULT_RESOLUTION as i64, min: MIN_RESOLUTION as i64, max: MAX_RESOLUTION as i64 },
    },
    OptionSpec {
        name: "tol",
        label: "Tolerance",
        description: "Relative residual of every solve",
        values: Values::Float { default: DEFAULT_TOL, min: TOL_RANGE.0, max: TOL_RANGE.1 },
    },
    OptionSpec {
        name: "boundary",
        label: "Boundary Data",
        description: "What the weights are held to on the cage faces",
        values: Values::Choice {
            choices: &[
                Choice { name: "mvc", label: "Mean Value Slopes", description: "Exactly linearly precise: affine cage motions move the mesh affinely" },
                Choice { name: "clamped", label: "Clamped", description: "Zero slope at the cage (the paper's no-slip reading)" },
                Choice { name: "free", label: "Free", description: "Nothing imposed on the cage faces, only the cage vertices (exact; one direct solve)" },
            ],
        },
    },
    OptionSpec {
        name: "solver",
        label: "Solver",
        description: "How every handle's system is solved",
        values: Values::Choice {
            choices: &[
                Choice { name: "multigrid", label: "Multigrid", description: "Multigrid-preconditioned CG (fast, the default)" },
                Choice { name: "direct", label: "Direct", description: "Sparse Cholesky (exact, small grids)" },
                Choice { name: "jacobi", label: "Jacobi", description: "The paper's damped Jacobi (a reference on tiny grids)" },
            ],
        },
    },
    OptionSpec { name: "max_iterations", label: "Iteration Cap", description: "Stop every solve after this many iterations (unset: a default per solver)", values: Values::Optional },
    OptionSpec {
        name: "outside",
        label: "Outside Vertices",
        description: "What happens to points outside the cage",
        values: Values::Choice {
            choices: &[
                Choice { name: "deform", label: "Deform", description: "Extend the weights outside the cage (finite, sum to one, continuous)" },
                Choice {
                    name: "fixed",
                    label: "Leave Fixed",
                    description: "Vertices outside the cage do not move: the natural choice for a small cage over part of the mesh (a face, a hand), layered over a body cage",
                },
                Choice { name: "refuse", label: "Refuse", description: "Stop with an error if any vertex lies outside the cage" },
            ],
        },
    },
    OptionSpec {
        name: "form",
        label: "Storage",
        description: "How the binding holds its weights",
        values: Values::Choice {
            choices: &[
                Choice { name: "dense", label: "Dense", description: "Every weight of every vertex (N x C numbers)" },
                Choice {
                    name: "grid",
                    label: "Grid",
                    description: "Weights at the grid nodes the mesh's cells use, interpolated per vertex: exact, and far smaller on dense meshes",
                },
            ],
        },
    },
    OptionSpec { name: "memory_budget", label: "Memory Budget", description: "Refuse a bind estimated above this many bytes (unset: half the RAM)", values: Values::Optional },
];

/// Refuses options no bind can run with, saying which values would do.
pub(crate) fn check(opts: &Options) -> Result<()> {
    let gridded = opts.method.spec().needs_grid() || opts.form == Form::Grid;
    if gridded && !(MIN_RESOLUTION..=MAX_RESOLUTION).contains(&opts.resolution) {
        return Err(Error::OutOfRange(Limit::Resolution {
            value: opts.resolution,
            min: MIN_RESOLUTION,
            max: MAX_RESOLUTION,
            default: DEFAULT_RESOLUTION,
        }));
    }
    if !(opts.tol > 0.0 && opts.tol < 1.0) {
        return Err(Error::OutOfRange(Limit::Tol { value: opts.tol, default: DEFAULT_TOL }));
    }
    if opts.form == Form::Grid && !opts.method.spec().needs_grid() && !opts.method.spec().face_terms() {
        return Err(Error::NoGridForm { method: opts.method.spec().name });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_option_a_method_names_exists() {
        for spec in crate::method::METHODS {
            for o in spec.options {
                assert!(OPTIONS.iter().any(|x| x.name == *o), "{}: {o}", spec.name);
            }
        }
    }

    /// The choices shown to users are exactly the primary names the parsers accept, defaults first.
    #[test]
    fn choices_parse_and_defaults_match_options_default() {
        let d = Options::default();
        for spec in OPTIONS {
            if let Values::Choice { choices } = spec.values {
                for c in choices {
                    let ok = match spec.name {
                        "boundary" => c.name.parse::<BoundaryKind>().is_ok(),
                        "solver" => c.name.parse::<SolverKind>().is_ok(),
                        "outside" => c.name.parse::<Outside>().is_ok(),
                        "form" => c.name.parse::<Form>().is_ok(),
                        other => panic!("a choice option without a parser: {other}"),
                    };
                    assert!(ok, "{}: {}", spec.name, c.name);
                }
                let first = choices[0].name;
                match spec.name {
                    "boundary" => assert_eq!(first.parse::<BoundaryKind>().unwrap(), d.boundary),
                    "solver" => assert_eq!(first.parse::<SolverKind>().unwrap(), d.solver),
                    "form" => assert_eq!(first.parse::<Form>().unwrap(), d.form),
                    _ => assert_eq!(first.parse::<Outside>().unwrap(), d.outside),
                }
            }
        }
        // Boundary data and outside rules have no aliases: every name they accept is shown.
        let shown = |name: &str| match OPTIONS.iter().find(|o| o.name == name).map(|o| o.values) {
            Some(Values::Choice { choices }) => choices.iter().map(|c| c.name).collect::<Vec<_>>(),
            _ => panic!("{name} has no choices"),
        };
        assert_eq!(shown("boundary"), BoundaryKind::NAMES.iter().map(|x| x.0).collect::<Vec<_>>());
        assert_eq!(shown("outside"), Outside::NAMES.iter().map(|x| x.0).collect::<Vec<_>>());
    }
}
